#!/usr/bin/env python3
"""Is a fine-step setting equal physics? Both criteria of test/test_equal_physics.py on any config.

Runs the reference set of test/test_equal_physics.py (its pins REF_LANDER, REF_TERRAIN_PRESET,
REF_CASE_CONDITIONS; its runners, comparisons and allowed lists, imported, not copied) with
lander-config overrides, and prints per arm (campaign thrusters on / off, and the named cases):

- the lines of the CONVERGED criterion (`compare_converged`: |new - conv| > |old - conv| + tol, a
  verdict flip where the old code agreed with the converged one, and the count rule: no more
  (landing, observation) pairs beyond tol of the converged solution than the old integrator's)
  that are not in KNOWN_CONVERGED (campaign only; the named-case test allows none): 0 lines on
  both arms and the named cases = the test would pass;
- the number of lines of the OLD-REFERENCE criterion (`compare`, KNOWN allowed on the campaign,
  the old code's fine-step run allowed on the named cases), with the lines under --verbose;
- the largest |new - converged| per observation (mm, deg, %), the physics steps per landing
  (fine, coarse, settled, recontact) and the kernel's CPU seconds per landing (kernel.advance /
  advance_w only: terrain patches, observations and the rest excluded; process time, so
  a loaded machine inflates it less than wall time; the first run after an edit of
  core/model/ includes the kernel's compile, minutes: run once before timing).

    PYTHONPATH=. python scripts/equal_physics_check.py --named                 # the default, named cases
    PYTHONPATH=. python scripts/equal_physics_check.py --samples 0:30 --named  # what the default suite checks
    PYTHONPATH=. nice -n 10 python scripts/equal_physics_check.py --samples 0:300 --named \\
        --overrides '{"sim.fine_scheme":"sdirk2","sim.dt_impact":1.25e-4}'     # a candidate, 2 x 300 + named
    PYTHONPATH=. python scripts/equal_physics_check.py --samples 154,269 --arms on \\
        --overrides '{"sim.fine_scheme":"sdirk2w","sim.dt_impact":2e-4}'      # the heavy-yield landings
    PYTHONPATH=. python scripts/equal_physics_check.py --samples 0:20 --named --save /work/scratch/me/base
    PYTHONPATH=. python scripts/equal_physics_check.py --samples 0:20 --named --against /work/scratch/me/base

--save DIR stores each arm's observations, failures and step counts (DIR/<arm>.npz, arm = on, off,
named); --against DIR compares this run with a saved one and prints per arm whether observations,
failures and step counts are bit-identical (the check that a change leaves a setting untouched).
--arms on,off restricts the campaign arms. Exit status 0 when every arm passes the converged
criterion, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "test"))

import test_equal_physics as EP  # noqa: E402  (the pins, runners and both criteria of the equal-physics test)

#: the unit of each observation in EP.worst's figures
SCALE = {"l_min": ("mm",), "h_min": ("mm",), "alpha_e_max": ("deg",), "d_s_max": ("mm",), "a_max": ("%",),
         "psi": ("deg",)}


class Meter:
    """Counts, while active, the kernel's CPU time (kernel.advance / advance_w, s) and keeps every
    finished Stepper's step counts (n_steps: fine, coarse, settled, recontact per sample)."""

    def __init__(self) -> None:
        self.cpu = 0.0
        self.steps: list[np.ndarray] = []

    def __enter__(self) -> "Meter":
        from mars_lander_sim.core import stepper as st_mod
        from mars_lander_sim.core.model import kernel as K

        self._K, self._cls = K, st_mod.Stepper
        self._orig = {name: getattr(K, name) for name in ("advance", "advance_w")}
        self._traj = st_mod.Stepper.trajectory
        meter = self

        def timed(fn: Any) -> Any:
            def call(*args: Any) -> Any:
                t = time.process_time()
                try:
                    return fn(*args)
                finally:
                    meter.cpu += time.process_time() - t
            return call

        for name, fn in self._orig.items():
            setattr(K, name, timed(fn))  # step_function reads the module's names at each call
        orig_traj = self._traj

        def trajectory(st: Any) -> Any:
            meter.steps.append(st.n_steps.copy())
            return orig_traj(st)

        st_mod.Stepper.trajectory = trajectory  # type: ignore[method-assign, assignment]
        return self

    def __exit__(self, *exc: object) -> None:
        for name, fn in self._orig.items():
            setattr(self._K, name, fn)
        self._cls.trajectory = self._traj  # type: ignore[method-assign]


def run_arm(arm: str, samples: list[int], overrides: dict[str, Any]) -> dict[str, Any]:
    """Observations (K, 6), failures (K,), steps (K, 4), labels and kernel CPU (s) of one arm."""
    ref = EP.load_reference()
    with Meter() as m:
        if arm == "named":
            obs, fail = EP.named_case_observations(ref["case_name"], ref["case_thrusters_on"], overrides)
            labels = [f"{n} {'on' if a else 'off'}" for n, a in zip(ref["case_name"], ref["case_thrusters_on"])]
        else:
            obs, fail = EP.campaign_observations(samples, arm == "on", overrides)
            labels = [f"sample {k} {arm}" for k in samples]
    return {"obs": obs, "failure": fail, "steps": np.concatenate(m.steps), "labels": labels, "cpu": m.cpu}


def criteria(arm: str, samples: list[int], run: dict[str, Any]) -> dict[str, Any]:
    """Both criteria on one arm, as test_equal_physics applies them (lines not allowed, counts)."""
    ref, conv = EP.load_reference(), EP.load_converged()
    new, fail, labels = run["obs"], run["failure"], run["labels"]
    if arm == "named":
        sel = np.arange(len(conv["case_name"]))
        c_obs, c_err, c_fail, r_fail = conv["case_obs"], conv["case_old_err"], conv["case_failure"], ref["case_failure"]
        old = EP.compare(ref["case_obs"], new, ref["case_failure"], fail, labels, ref["case_obs_fine"],
                         ref["case_failure_fine"])
        allowed_c: tuple[str, ...] = ()
        allowed_o: tuple[str, ...] = ()
    else:
        on = arm == "on"
        pos = {int(k): i for i, k in enumerate(conv["mc_sample"]) if bool(conv["mc_thrusters_on"][i]) == on}
        sel = np.array([pos[k] for k in samples])
        c_obs, c_err, c_fail, r_fail = conv["mc_obs"][sel], conv["mc_old_err"][sel], conv["mc_failure"][sel], \
            ref["mc_failure"][sel]
        assert np.array_equal(ref["mc_sample"][sel], np.array(samples))
        old = EP.compare(ref["mc_obs"][sel], new, ref["mc_failure"][sel], fail, labels)
        allowed_c, allowed_o = EP.KNOWN_CONVERGED, EP.KNOWN
    lines, c_new, c_old = EP.compare_converged(c_obs, new, c_err, c_fail, fail, r_fail, labels)
    if c_new > c_old:
        lines.append(f"{arm}: {c_new} observations beyond tol of the converged solution, the old integrator {c_old}")
    return {"converged": [b for b in lines if not b.startswith(allowed_c)],
            "converged_known": [b for b in lines if b.startswith(allowed_c)] if allowed_c else [],
            "old": [b for b in old if not b.startswith(allowed_o)] if allowed_o else old,
            "beyond": (c_new, c_old), "worst": EP.worst(c_obs, new)}


def identical(run: dict[str, Any], saved: Path) -> str:
    """Whether observations, failures and step counts equal a saved run's bit for bit."""
    if not saved.exists():
        return f"no saved run {saved}"
    with np.load(saved) as z:
        parts = []
        for key in ("obs", "failure", "steps"):
            a, b = np.asarray(run[key]), z[key]
            same = a.shape == b.shape and (np.array_equal(a, b, equal_nan=True) if a.dtype.kind == "f"
                                           else np.array_equal(a, b))
            parts.append(f"{key} {'bit-identical' if same else 'DIFFER'}")
            if not same and key == "obs" and a.shape == b.shape:
                d = np.nanmax(np.abs(a - b), axis=0)
                parts[-1] += " (max |diff| per column " + ", ".join(f"{x:.3g}" for x in d) + ")"
    return ", ".join(parts)


def report(arm: str, run: dict[str, Any], res: dict[str, Any], verbose: bool) -> None:
    n = len(run["labels"])
    st = run["steps"].mean(axis=0)
    print(f"== {arm}: {n} landings; converged criterion: {len(res['converged'])} lines "
          f"(+{len(res['converged_known'])} allowed), beyond tol of conv {res['beyond'][0]} (old {res['beyond'][1]}); "
          f"old-reference criterion: {len(res['old'])} lines not allowed")
    print(f"   steps per landing: fine {st[0]:.0f}, coarse {st[1]:.0f}, settled {st[2]:.0f}, recontact {st[3]:.0f}; "
          f"kernel CPU {run['cpu'] / n * 1e3:.1f} ms per landing ({run['cpu']:.1f} s)")
    print("   worst |new - conv|: " + ", ".join(f"{k} {v:.3g} {SCALE[k][0]}" for k, v in res["worst"].items()))
    for b in res["converged"]:
        print("   CONV " + b)
    if verbose:
        for b in res["old"]:
            print("   OLD  " + b)


#: samples per arm in the stored reference (test/data: the fixed 2 x 300 campaign sample)
N_REFERENCE = 300


def _samples(text: str) -> list[int]:
    """``lo:hi`` or ``k1,k2,...``, each a sample of the reference's 0:N_REFERENCE (argparse type)."""
    try:
        if ":" in text:
            lo, hi = (int(x) for x in text.split(":"))
            ks = list(range(lo, hi))
        else:
            ks = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not lo:hi or k1,k2,... of whole numbers") from None
    bad = [k for k in ks if not 0 <= k < N_REFERENCE]
    if not ks or bad:
        raise argparse.ArgumentTypeError(f"{text!r}: samples must lie in 0:{N_REFERENCE} (the reference's)"
                                         + (f"; out of range: {bad[:5]}" if bad else "; none given"))
    return ks


def _overrides(text: str) -> dict[str, Any]:
    """A JSON object of dotted lander-config keys (argparse type)."""
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as e:
        raise argparse.ArgumentTypeError(f"not JSON ({e.msg} at character {e.pos}): {text!r}") from None
    if not isinstance(obj, dict):
        raise argparse.ArgumentTypeError(f"must be a JSON object of dotted keys, got {type(obj).__name__}")
    return obj


def _arms(text: str) -> list[str]:
    """A comma list of on / off (argparse type)."""
    arms = [x for x in text.split(",") if x]
    bad = [x for x in arms if x not in ("on", "off")]
    if bad or not arms:
        raise argparse.ArgumentTypeError(f"{text!r}: arms are on and / or off")
    return arms


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--overrides", default={}, type=_overrides, help="JSON lander-config updates (dotted keys)")
    ap.add_argument("--samples", default=[], type=_samples, help="campaign samples lo:hi of each arm (of the "
                    f"reference's 0:{N_REFERENCE}), or a list k1,k2,...")
    ap.add_argument("--arms", default="on,off", type=_arms, help="campaign arms to run (on, off)")
    ap.add_argument("--named", action="store_true", help="the named cases (both thruster arms)")
    ap.add_argument("--save", default="", help="a directory: store each arm's observations there")
    ap.add_argument("--against", default="", help="a directory of --save: compare this run with it")
    ap.add_argument("--verbose", action="store_true", help="print the old-reference criterion's lines too")
    a = ap.parse_args(argv)
    overrides: dict[str, Any] = a.overrides
    samples: list[int] = a.samples
    arms = (["named"] if a.named else []) + (a.arms if samples else [])
    if not arms:
        ap.error("nothing to run: give --samples and / or --named")
    shown = ",".join(str(k) for k in samples) if len(samples) < 8 else f"{samples[0]}..{samples[-1]} ({len(samples)})"
    print(f"overrides {json.dumps(overrides)}; samples {shown or '-'}; arms {', '.join(arms)}", flush=True)
    ok = True
    for arm in arms:
        t = time.time()
        run = run_arm(arm, samples, overrides)
        res = criteria(arm, samples, run)
        ok &= not res["converged"]
        report(arm, run, res, a.verbose)
        if a.save:
            Path(a.save).mkdir(parents=True, exist_ok=True)
            np.savez(Path(a.save) / f"{arm}.npz", obs=run["obs"], failure=run["failure"], steps=run["steps"],
                     labels=np.array(run["labels"]), overrides=np.array(json.dumps(overrides)))
        if a.against:
            print(f"   against {a.against}: {identical(run, Path(a.against) / f'{arm}.npz')}")
        print(f"   ({time.time() - t:.0f} s wall)", flush=True)
    print("PASS: no converged-criterion line" if ok else "FAIL: converged-criterion lines above")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
