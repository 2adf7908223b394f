"""The dynamics node's logic without rclpy: one landing driven one control period at a time.

`LockstepRun` wraps a `Stepper` exactly as `simulate()` drives it and yields, per control
period, the messages of the graph (docs/icd.md) as (topic, rosbags message) pairs:

- ``sensor_messages()`` at control instant t_k: ``/clock``, ``/lander/imu`` and
  ``/lander/pose`` stamped t_k (the Imu is what the GNC answers);
- ``apply(thrusts)`` advances one period with the command (zero outside the thruster
  window, as ``simulate()`` does) and returns a ``/lander/state`` for every new output instant
  (``cfg.sim.output_dt``) and a ``/lander/phase`` event at each phase change, in time order;
- ``finish()`` returns the ``/lander/observations`` of the run (``criteria.observations`` on
  the trajectory, the one home of the six).

Phase events are stamped at the first output instant carrying the new phase (the phase codes
of ``Trajectory.phase``, computed with ``trajectory.phases_from``), so a GNC's window rule
``t_off <= t < t_off + window`` on those stamps reproduces the core's `Stepper.active()` at
every control instant. The same class writes in-process bags (scripts/make_bags.py), so a
graph bag and an in-process bag of a landing hold the same values.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from mars_lander_sim.ros import graphmsgs as gm
from mars_lander_sim.ros.cdrpack import packers
from mars_lander_sim.common.frames import R_from_quat
from mars_lander_sim.core.stepper import Stepper
from mars_lander_sim.core.trajectory import phases_from
from mars_lander_sim.core.protocols import Surface
# the exit codes of a graph run: their one home is exitcodes.py (importable without the core)
from mars_lander_sim.ros.exitcodes import (EXIT_ABORTED, EXIT_DIVERGED, EXIT_GNC_EXITED,  # noqa: F401
                                           EXIT_MEANING, EXIT_MISSED, EXIT_NODE_FAILED, EXIT_OK,
                                           EXIT_REJECTED, EXIT_USAGE)

Messages = list[tuple[str, Any]]


@dataclass
class RunStatus:
    """What happened in a lockstep run, beyond the landing itself (counts of periods)."""

    periods: int = 0
    missed: int = 0          # no command for the period within the timeout (or GNC lost)
    rejected: int = 0        # a command arrived but was malformed
    aborted: str = ""        # why the run was aborted (timeout policy abort)
    diverged: str = ""       # the PhysicsError that stopped the run
    end_t_s: float = 0.0
    verdict: str = ""
    first_problem: str = ""  # the first miss or reject, e.g. "t=0.000 s: no command within 2 s"

    def exit_code(self) -> int:
        """The most severe fault: diverged > aborted > rejected > missed > ok."""
        if self.diverged:
            return EXIT_DIVERGED
        if self.aborted:
            return EXIT_ABORTED
        if self.rejected:
            return EXIT_REJECTED
        if self.missed:
            return EXIT_MISSED
        return EXIT_OK

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready, with the exit code and its meaning."""
        code = self.exit_code()
        return {**asdict(self), "exit_code": code, "meaning": EXIT_MEANING[code]}


def check_command(thrust: Any, limits: Any) -> str:
    """'' if ``thrust`` (10,) N is finite and within [0, limits], else why not (docs/icd.md 5.5)."""
    thr = np.asarray(thrust, dtype=float)
    lim = np.asarray(limits, dtype=float)
    if thr.shape == (10,) and (thr >= 0.0).all() and (thr <= lim * (1.0 + 1e-9)).all():
        return ""  # the every-period case in two comparisons (NaN fails both: the checks below)
    if thr.shape != (10,):
        return f"command has {thr.size} thrusts, not 10"
    if not np.all(np.isfinite(thr)):
        return f"non-finite thrust (NaN or inf): {thr.tolist()}"
    if np.any(thr < 0):
        return f"negative thrust: {thr.tolist()}"
    over = thr > np.asarray(limits, dtype=float) * (1.0 + 1e-9)
    if np.any(over):
        i = int(np.argmax(over))
        return f"over-limit thrust: thruster {i} commands {thr[i]:g} N > {float(np.asarray(limits)[i]):g} N"
    return ""


def recorder_missing(report: Mapping[str, Any], need_matched: Iterable[str],
                     need_received: Iterable[str] = ()) -> str:
    """What the recorder's readiness report still lacks before the first step ('' = nothing).

    ``report``: the JSON of its latched ``/recorder/ready`` (``{"topics": [...recorded],
    "matched": [...with a matched publisher], "received": {latched topic: messages taken}}``,
    nodes/recorder.py; {} if none seen). ``need_matched``: topics that must have a matched
    publisher (those the dynamics publishes, the GNC's command); ``need_received``: latched
    topics another node published before the run whose message must already be in the
    recorder's hands: terrain_node's ``/terrain/description``. A matched publisher on it proves
    nothing, since the dynamics' own publisher on that topic matches too, and the recorder may
    discover terrain_node only at its next discovery announcement (up to ~3 s after it started),
    after a short landing and the drain (docs/graph.md). Only recorded topics are required.
    """
    if not report:
        return "no recorder seen"
    topics = set(report.get("topics", []))
    missing = sorted((set(need_matched) & topics) - set(report.get("matched", [])))
    received = report.get("received", {})
    unreceived = sorted(t for t in set(need_received) & topics
                        if not (isinstance(received, Mapping) and int(received.get(t, 0)) > 0))
    why = [f"no publisher matched on {missing}"] if missing else []
    if unreceived:
        why.append(f"nothing received yet on the latched {unreceived} of the terrain node")
    return "; ".join(why) if topics else "it records no topics"


class LockstepRun:
    """One landing (N = 1) stepped by an outside controller; messages out, thrusts in."""

    def __init__(self, cfg: Any, conditions: Any, surface: Surface, site_xy: Any = (0.0, 0.0), *,
                 thrusters_on: bool = True, t_end: float | None = None,
                 extensions: Any = (), raw: bool = False) -> None:
        self.cfg = cfg
        #: raw: /clock, /lander/imu, /lander/pose and /lander/state come as CDR bytes (the
        #: same bytes rosbags would serialise, cdrpack), the rest as rosbags messages
        self.packers = packers() if raw else None
        self.surface = surface
        self.thrusters_on = thrusters_on
        self.st = Stepper(cfg, conditions, surface, np.asarray(site_xy, dtype=float).reshape(1, 2),
                          thrusters_on=thrusters_on, t_end=t_end, extensions=extensions)
        self.out_dt = cfg.sim.output_dt
        self.need = max(1, int(round(cfg.sim.rest_time / self.out_dt)))
        self.k_sent = 0          # output instants already turned into LanderState
        self.phase = 0           # phase of the last output instant sent
        self.at_rest = False
        self.seq = 0             # control periods done

    @property
    def done(self) -> bool:
        """True when the Stepper has ended (t_end reached, at rest or tipped)."""
        return self.st.done

    @property
    def t_ns(self) -> int:
        """Current control instant, integer ns."""
        return gm.to_ns(self.st.t)

    def active(self) -> bool:
        """Thruster window open at the current instant (the core's rule)."""
        return bool(self.thrusters_on and np.any(self.st.active()))

    def _instants(self, ks: np.ndarray) -> np.ndarray:
        """Times (s) of output instants ks exactly as the Stepper computes them (Stepper.t =
        intervals * output_dt), so phase boundaries agree bit for bit with Stepper.active()."""
        return ks * self.st.out_dt

    def _phases(self, k0: int, k1: int) -> np.ndarray:
        """Phase codes of output instants k0..k1-1 (Trajectory.phase, computed incrementally)."""
        if self.at_rest:
            return np.full(k1 - k0, 5, dtype=np.uint8)
        w0 = max(0, k0 - self.need)
        t = self._instants(np.arange(w0, k1))
        o = self.st.recorded(w0, k1)
        ph = phases_from(t, self.st.t_contact, self.cfg, o["vel"], o["omega"])[0]
        ph = ph[k0 - w0:]
        if np.any(ph == 5):
            self.at_rest = True
        return ph

    def _sample(self, k: int) -> dict[str, np.ndarray]:
        return dict(self.st.record_at(k))

    def start(self) -> Messages:
        """Messages of t = 0: the initial LanderState."""
        return self._new_outputs()

    def sensor_messages(self) -> Messages:
        """/clock, /lander/imu, /lander/pose at the current control instant."""
        t_ns = self.t_ns
        s = self._sample(self.st.n_recorded - 1)
        q, w, a = s["quat"][0], s["omega"][0], s["accel"][0]
        # specific force (what an accelerometer reads): R^T (a - g), g = (0, 0, -gravity)
        f_body = R_from_quat(q).T @ (a + np.array([0.0, 0.0, self.cfg.planet.gravity]))
        if self.packers is not None:
            pk = self.packers
            return [("/clock", pk.clock(t_ns)), ("/lander/imu", pk.imu(t_ns, q, w, f_body)),
                    ("/lander/pose", pk.pose(t_ns, s["pos"][0], q))]
        return [("/clock", gm.clock_msg(t_ns)), ("/lander/imu", gm.imu_msg(t_ns, q, w, f_body)),
                ("/lander/pose", gm.pose_msg(t_ns, s["pos"][0], q))]

    def apply(self, thrusts: Any) -> Messages:
        """Advance one control period with ``thrusts`` (10,) N; zero outside the window."""
        thr = np.asarray(thrusts, dtype=float).reshape(1, 10) if self.active() else np.zeros((1, 10))
        self.st.advance(thr)
        self.seq += 1
        return self._new_outputs()

    def _new_outputs(self) -> Messages:
        k0, k1 = self.k_sent, self.st.n_recorded
        msgs: Messages = []
        if self.packers is not None:
            return self._new_outputs_raw(k0, k1)
        for k, ph in zip(range(k0, k1), self._phases(k0, k1)):
            t_ns = gm.to_ns(float(self._instants(np.array([k]))[0]))
            for event in gm.new_events(self.phase, int(ph)):
                msgs.append(("/lander/phase", gm.phase_msg(t_ns, event)))
            self.phase = max(self.phase, int(ph))
            s = self._sample(k)
            s["phase"] = np.array([ph])
            msgs.append(("/lander/state", gm.state_msg(t_ns, k, s)))
        self.k_sent = k1
        return msgs

    def _new_outputs_raw(self, k0: int, k1: int) -> Messages:
        """As _new_outputs, the states encoded in one batch (cdrpack.Packers.states)."""
        assert self.packers is not None
        if k1 <= k0:
            return []
        ks = np.arange(k0, k1)
        phases = self._phases(k0, k1)
        t_ns = np.round(self._instants(ks) * 1e9).astype(np.int64)
        states = self.packers.states(t_ns, ks, self.st.recorded(k0, k1), phases)
        msgs: Messages = []
        for i, ph in enumerate(phases):
            for event in gm.new_events(self.phase, int(ph)):
                msgs.append(("/lander/phase", gm.phase_msg(int(t_ns[i]), event)))
            self.phase = max(self.phase, int(ph))
            msgs.append(("/lander/state", states[i]))
        self.k_sent = k1
        return msgs

    def finish(self, reason: str = "") -> Messages:
        """The final messages: an ABORTED event when ``reason`` is given, the observations."""
        from mars_lander_sim.core.criteria import observations

        t_ns = self.t_ns
        msgs: Messages = []
        if reason:
            msgs.append(("/lander/phase", gm.phase_msg(t_ns, 6, reason)))
        obs = observations(self.st.trajectory(), self.surface, self.cfg)
        msgs.append(("/lander/observations", gm.observations_msg(t_ns, obs)))
        self.obs = obs
        return msgs


def run_in_process(run: LockstepRun, controller: Callable[..., Any] | None,
                   sink: Callable[[str, Any], None]) -> Any:
    """Drive ``run`` with an in-process controller (as ``simulate()`` would); messages to sink.

    ``controller(t, attitude, rates, active)`` as in docs/contracts.md (None: no thrust). The
    ``/gnc/thrust_cmd`` it answers with is emitted too, so the bag matches a graph run.
    """
    for topic, msg in run.start():
        sink(topic, msg)
    while not run.done:
        for topic, msg in run.sensor_messages():
            sink(topic, msg)
        att, rates, active = run.st.sensors()
        if controller is not None and run.thrusters_on:
            thr = np.asarray(controller(run.st.t, att, rates, active), dtype=float).reshape(10)
        else:
            thr = np.zeros(10)
        sink("/gnc/thrust_cmd", gm.thrust_msg(run.t_ns, run.seq, thr))
        for topic, msg in run.apply(thr):
            sink(topic, msg)
    for topic, msg in run.finish():
        sink(topic, msg)
    return run.obs

