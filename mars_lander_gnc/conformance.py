"""GNC conformance check, pure part: scripted scenarios, the judging of replies, the report.

The ROS driver (`conformance_node.py`, executable `gnc_conformance`) starts a GNC executable on
an isolated domain and plays each scenario in lockstep: for every step it publishes /clock = t,
the step's PhaseEvents, then one Imu stamped t, and waits for the ThrusterCommand. This module
builds the scenarios and judges what came back against docs/icd.md (GNC side):

- every Imu gets exactly one reply, stamped with the Imu's stamp, within `timeout_s`
  ("no reply", "wrong stamp", "more than one reply"), and within `late_s` ("late reply");
- sequence increases by 1 per reply ("sequence not incremented");
- every thrust is finite, >= 0 and <= its limit F_M1 (A1, A2) or F_M2 (B1..B8)
  ("NaN thrust", "negative thrust", "over-limit thrust");
- zero thrust outside the window t_off <= t < t_off + window_s ("thrust outside the window");
- for a known attitude error or rate on one control axis, the applied torque summed over the
  window (thrusts x arms x `law.torque_directions()`) opposes it ("wrong sign of response to a
  known attitude error" / "... rate"); all-zero thrust is "no response to a known ...".
Each scenario starts a new run (its first stamp is earlier than the previous scenario's last).
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import signal
import subprocess
import sys
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from mars_lander_gnc.errors import ConformanceError
from mars_lander_gnc.law import THRUSTER_NAMES, PaperGains, torque_directions
from mars_lander_gnc.runtime import ENGINE_OFF, NS_PER_S, THRUSTERS_WINDOW_OVER
from mars_lander_sim.common.frames import FloatArray, R_world_from_body_zxy, body_from_control_vectors, quat_from_R

AXES = ("X", "Y", "Z")


@dataclass(frozen=True)
class Step:
    """One Imu to publish: stamp (ns), body->world quaternion xyzw, body rates rad/s, events before it."""

    t_ns: int
    quat: tuple[float, float, float, float]
    omega: tuple[float, float, float]
    events: tuple[tuple[int, int], ...] = ()  # (PhaseEvent code, stamp ns), published just before
    active: bool = False  # inside the thruster window by the ICD rule


@dataclass(frozen=True)
class Scenario:
    """A scripted run; `axis`/`sign`/`kind` say which restoring response is expected."""

    name: str
    description: str
    steps: tuple[Step, ...]
    kind: str = "none"  # "attitude", "rate", "window" (any thrust expected) or "none"
    axis: int = -1
    sign: float = 0.0


@dataclass(frozen=True)
class Reply:
    """A received ThrusterCommand: stamp (ns), sequence, ten thrusts (N), latency from the Imu (s)."""

    stamp_ns: int
    sequence: int
    thrust: tuple[float, ...]
    latency_s: float


@dataclass
class StepResult:
    """What came back while waiting for one step's reply (the matching one and any other)."""

    step: Step
    replies: list[Reply] = field(default_factory=list)


@dataclass(frozen=True)
class Violation:
    """One contract violation: its kind (a fixed phrase), the scenario, and the evidence."""

    kind: str
    scenario: str
    detail: str


def imu_state(attitude_deg: tuple[float, float, float], rates_dps: tuple[float, float, float]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Body->world quaternion (xyzw) and body rates (rad/s) for paper angles (theta_X, theta_Y, theta_Z) deg
    and control-axis rates (omega_X, omega_Y, omega_Z) deg/s, through `mars_lander_sim.common.frames`."""
    tx, ty, tz = np.deg2rad(attitude_deg)
    q = quat_from_R(R_world_from_body_zxy(tz, tx, ty))
    w = body_from_control_vectors(np.deg2rad(rates_dps))
    return tuple(float(v) for v in q), tuple(float(v) for v in w)


def _run(name: str, desc: str, att: tuple[float, float, float], rate: tuple[float, float, float], rate_hz: float,
         n_steps: int, t_off_step: int | None, window_s: float, over: bool = False, **kw: object) -> Scenario:
    q, w = imu_state(att, rate)
    dt_ns = int(round(NS_PER_S / rate_hz))
    win_ns = int(round(window_s * NS_PER_S))
    t_off = None if t_off_step is None else t_off_step * dt_ns
    steps = []
    for k in range(n_steps):
        t = k * dt_ns
        ev: list[tuple[int, int]] = []
        if t_off is not None and t == t_off:
            ev.append((ENGINE_OFF, t))
        if over and t_off is not None and t == t_off + win_ns:
            ev.append((THRUSTERS_WINDOW_OVER, t))
        active = t_off is not None and t_off <= t < t_off + win_ns
        steps.append(Step(t, q, w, tuple(ev), active))  # type: ignore[arg-type]
    return Scenario(name, desc, tuple(steps), **kw)  # type: ignore[arg-type]


def build_scenarios(rate_hz: float = 100.0, window_s: float = 2.0, error_deg: float = 5.0,
                    rate_dps: float = 5.0, active_steps: int = 25, full_window: bool = True) -> list[Scenario]:
    """The scripted scenarios: idle, +-attitude error and +-rate per axis, malformed Imu, window end."""
    pre = 5  # inactive Imu before ENGINE_OFF in every run
    out = [_run("idle", f"no ENGINE_OFF, attitude ({error_deg}, {error_deg}, {error_deg}) deg",
                (error_deg,) * 3, (0.0, 0.0, 0.0), rate_hz, 20, None, window_s)]
    for kind, unit in (("attitude", "deg"), ("rate", "deg/s")):
        for j, ax in enumerate(AXES):
            for sign in (1.0, -1.0):
                v = [0.0, 0.0, 0.0]
                v[j] = sign * (error_deg if kind == "attitude" else rate_dps)
                att, rate = (tuple(v), (0.0, 0.0, 0.0)) if kind == "attitude" else ((0.0, 0.0, 0.0), tuple(v))
                sym = f"theta_{ax}" if kind == "attitude" else f"omega_{ax}"
                out.append(_run(f"{kind}_{ax}{'+' if sign > 0 else '-'}", f"{sym} = {v[j]:+g} {unit}", att, rate,  # type: ignore[arg-type]
                                rate_hz, pre + active_steps, pre, window_s, kind=kind, axis=j, sign=sign))
    base = _run("malformed", "one Imu with a NaN quaternion inside the window", (0.0, error_deg, 0.0),
                (0.0, 0.0, 0.0), rate_hz, pre + 10, pre, window_s)
    steps = list(base.steps)
    nan = (math.nan,) * 4
    steps[pre + 5] = Step(steps[pre + 5].t_ns, nan, steps[pre + 5].omega, (), True)
    out.append(Scenario(base.name, base.description, tuple(steps)))
    if full_window:
        n = pre + int(round(window_s * rate_hz)) + 10
        out.append(_run("window", f"theta_Y = {error_deg:+g} deg through the {window_s} s window and past its end",
                        (0.0, error_deg, 0.0), (0.0, 0.0, 0.0), rate_hz, n, pre, window_s, over=True, kind="window"))
    return out


def applied_torques(thrusts: FloatArray, gains: PaperGains) -> FloatArray:
    """Applied torque (N, 3) N m on (X_c, Y_c, Z_c) of thrusts (N, 10) N, paper layout and arms."""
    return np.asarray(thrusts, dtype=float) @ (gains.torque_arms()[:, None] * torque_directions())


def judge(scenario: Scenario, results: list[StepResult], gains: PaperGains, late_s: float) -> list[Violation]:
    """Contract violations of one scenario's replies (see the module docstring)."""
    out: list[Violation] = []
    limits = gains.thrust_limits()

    def add(kind: str, detail: str) -> None:
        out.append(Violation(kind, scenario.name, detail))

    active_thrust: list[tuple[float, ...]] = []
    for res in results:
        st = res.step
        t = st.t_ns / NS_PER_S
        match = [r for r in res.replies if r.stamp_ns == st.t_ns]
        for r in res.replies:
            if r.stamp_ns != st.t_ns:
                add("wrong stamp", f"reply stamped {r.stamp_ns / NS_PER_S:.9f} s to the Imu stamped {t:.9f} s")
        if not match:
            add("no reply", f"no ThrusterCommand for the Imu at t = {t:.3f} s (timeout)")
            continue
        if len(match) > 1:
            add("more than one reply", f"{len(match)} replies to the Imu at t = {t:.3f} s")
        r = match[0]
        if r.latency_s > late_s:
            add("late reply", f"reply to t = {t:.3f} s after {r.latency_s * 1e3:.1f} ms (limit {late_s * 1e3:.0f} ms)")
        f = np.asarray(r.thrust, dtype=float)
        if f.shape != (10,):
            add("malformed reply", f"{f.size} thrusts instead of 10 at t = {t:.3f} s")
            continue
        bad = ~np.isfinite(f)
        if bad.any():
            add("NaN thrust", f"{_names(bad)} not finite at t = {t:.3f} s")
            continue
        if (f < 0).any():
            add("negative thrust", f"{_names(f < 0)} = {f[f < 0].min():.4g} N at t = {t:.3f} s")
        over = f > limits * (1 + 1e-9)
        if over.any():
            add("over-limit thrust", f"{_names(over)} = {f[over].max():.4g} N > limit at t = {t:.3f} s")
        if not st.active and (f > 0).any():
            add("thrust outside the window", f"{_names(f > 0)} firing at t = {t:.3f} s")
        if st.active:
            active_thrust.append(tuple(f))
    if scenario.kind in ("attitude", "rate", "window") and not any(v.kind == "no reply" for v in out):
        what = "rate" if scenario.kind == "rate" else "attitude error"
        tau = applied_torques(np.array(active_thrust).reshape(-1, 10), gains).sum(axis=0)
        if not np.any(np.array(active_thrust) > 0):
            add(f"no response to a known {what}", f"{scenario.description}: zero thrust all through the window")
        elif scenario.axis >= 0 and tau[scenario.axis] * scenario.sign >= 0:
            ax = AXES[scenario.axis]
            add(f"wrong sign of response to a known {what}",
                f"{scenario.description}: applied torque on {ax}_c summed over the active replies "
                f"{tau[scenario.axis]:+.4g} N m, expected {'< 0' if scenario.sign > 0 else '> 0'} (restoring)")
    return out


def check_sequence(replies: list[Reply]) -> list[Violation]:
    """'sequence not incremented' where a reply's sequence is not the previous one's + 1."""
    out = []
    for prev, cur in zip(replies, replies[1:]):
        if cur.sequence != prev.sequence + 1:
            out.append(Violation("sequence not incremented", "all",
                                 f"sequence {prev.sequence} then {cur.sequence} (stamps {prev.stamp_ns}, {cur.stamp_ns} ns)"))
    return out


def _names(mask: np.ndarray) -> str:
    return ",".join(n for n, m in zip(THRUSTER_NAMES, mask) if m)


def report(gnc: str, scenarios: list[Scenario], results: dict[str, list[StepResult]], violations: list[Violation]) -> str:
    """Human-readable verdict: PASS/FAIL, counts and latency, then each violation kind with examples."""
    replies = [r for rs in results.values() for res in rs for r in res.replies]
    n_imu = sum(len(rs) for rs in results.values())
    lat = [r.latency_s for r in replies]
    lat_txt = f", latency median {np.median(lat) * 1e3:.2f} ms, max {max(lat) * 1e3:.2f} ms" if lat else ""
    head = (f"{'PASS' if not violations else 'FAIL'} {gnc}: {len(scenarios)} scenarios, {n_imu} Imu, "
            f"{len(replies)} replies{lat_txt}")
    lines = [head]
    if violations:
        kinds = Counter(v.kind for v in violations)
        lines.append(f"{len(violations)} violations: " + ", ".join(f"{k} x{n}" for k, n in kinds.items()))
        for kind in kinds:
            ex = [v for v in violations if v.kind == kind][:3]
            for v in ex:
                lines.append(f"  {kind}: [{v.scenario}] {v.detail}")
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of `gnc_conformance` and `mars-lander gnc-check` (the same set)."""
    parser.add_argument("executable", help="GNC executable: a name on PATH or in lib/mars_lander, or a path (.py runs with this Python)")
    parser.add_argument("gnc_args", nargs=argparse.REMAINDER, help="arguments passed to the GNC (e.g. --ros-args -p ...)")
    parser.add_argument("--timeout", type=float, default=2.0, help="wall seconds to wait for each reply (default 2.0)")
    parser.add_argument("--late", type=float, default=0.1, help="wall seconds after which a reply is late (default 0.1)")
    parser.add_argument("--startup-timeout", type=float, default=30.0, help="wall seconds for the GNC to appear (default 30)")
    parser.add_argument("--rate", type=float, default=100.0, help="Imu rate in sim time, Hz (default 100)")
    parser.add_argument("--domain", type=int, default=None, help="ROS_DOMAIN_ID to isolate the check (default: from the pid)")
    parser.add_argument("--quick", action="store_true", help="skip the 2 s window-end scenario")
    parser.add_argument("--log", default=None, help="file for the GNC's output (default: a temp file, shown on failure)")


def resolve_command(executable: str, args: list[str]) -> list[str]:
    """The argv that starts the GNC: a path, a name on PATH, or <prefix>/lib/mars_lander/<name>."""
    cands = [executable, shutil.which(executable) or ""]
    cands += [os.path.join(p, "lib", "mars_lander", executable) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(":") if p]
    for c in cands:
        if c and os.path.isfile(c):
            if c.endswith(".py"):
                return [sys.executable, c, *args]
            if os.access(c, os.X_OK):
                return [os.path.abspath(c), *args]
    raise ConformanceError(f"GNC executable {executable!r} not found (path, PATH or lib/mars_lander)")


def pick_domain(domain: int | None) -> int:
    """A ROS domain id for the check: the one given, else 101..200 from the process id."""
    d = domain if domain is not None else 101 + os.getpid() % 100
    if not 0 <= d <= 232:
        raise ConformanceError(f"ROS domain id {d} out of 0..232")
    return d


def start_gnc(cmd: list[str], domain: int, log_path: str) -> subprocess.Popen[bytes]:
    """Start the GNC in its own session on `domain`, localhost discovery, sim time, output to `log_path`."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    full = [*cmd] if "--ros-args" in cmd else [*cmd, "--ros-args"]
    full += ["-p", "use_sim_time:=true"]
    with open(log_path, "wb") as log:
        try:
            return subprocess.Popen(full, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        except OSError as err:
            raise ConformanceError(f"cannot start {cmd[0]}: {err}") from err


def stop_gnc(proc: subprocess.Popen[bytes], grace_s: float = 5.0) -> int | None:
    """SIGINT, then SIGKILL after `grace_s`, to the GNC's process group; its exit code."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGINT)
            proc.wait(timeout=grace_s)
        except (subprocess.TimeoutExpired, ProcessLookupError):
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait(timeout=grace_s)
    return proc.returncode


def log_tail(path: str, n: int = 15) -> str:
    """The last `n` lines of the GNC's output, indented, for a failure message."""
    try:
        with open(path, errors="replace") as f:
            lines = f.read().splitlines()[-n:]
    except OSError:
        return ""
    return "\n".join("    | " + ln for ln in lines)
