#!/usr/bin/env python3
"""Generate the converged equal-physics reference (test/data/equal_physics_converged.npz).

test/data/equal_physics_ref.npz holds the observations of the code before issue 13 (f2824c1) at
its own steps (5e-5 s for 1 s after first contact, 2e-4 s explicit after it). Those carry that
integrator's own discretization error. This script runs the SAME physics (the pins of
test/test_equal_physics.py: REF_LANDER, REF_TERRAIN_PRESET, REF_CASE_CONDITIONS; the same named
cases and the same 2 x 300 default-campaign samples) with the current code at a finer impact
step and stores, per observation and landing:

- `*_obs` / `*_failure`: the converged solution (sim.dt_impact = --dt-impact, 1.25e-5 s);
- `*_obs_half` / `*_failure_half`: the same at twice that step (2.5e-5 s), to show the convergence
  (first-order scheme: |obs - obs_half| estimates the error left in obs);
- `*_old_err`: |old reference - converged| (the old integrator's own error, SI);
- `*_steps`: physics steps per landing (fine, coarse, settled) of the converged run.

The post-impact steps (1 ms stiff-implicit, 5 ms settled) are the current code's; shrinking them
(sim.dt 2.5e-4, no settled step, impact window 1 s: the `post` run below) moved no observation
beyond the tolerances on samples 0-19 of both arms nor the named cases (docs/performance.md,
"The kernel, session 5").

    PYTHONPATH=. nice -n 10 python scripts/make_converged_ref.py run --dt-impact 1.25e-5 --tag conv
    PYTHONPATH=. nice -n 10 python scripts/make_converged_ref.py run --dt-impact 2.5e-5 --tag half
    PYTHONPATH=. nice -n 10 python scripts/make_converged_ref.py run --dt-impact 1.25e-5 --dt 2.5e-4 \
        --dt-settled 0 --window 1.0 --tag post --samples 20 --batch 20      # the post-impact check
    PYTHONPATH=. python scripts/make_converged_ref.py assemble --out test/data/equal_physics_converged.npz

`run` writes one part per arm and per batch under --work (resumable: parts already there are
kept); `assemble` joins the parts of the tags `conv` and `half` with the old reference.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "test"))

import test_equal_physics as EP  # noqa: E402  (the pins and the runners of the equal-physics test)


class _Capture:
    """Wraps core.simulate's Stepper so the steps per landing of every run are kept."""

    def __init__(self) -> None:
        self.steps: list[np.ndarray] = []

    def __enter__(self) -> "_Capture":
        from mars_lander_sim.core import simulate as sim_mod

        self._mod = sim_mod
        self._orig = sim_mod.Stepper
        cap = self

        class Recording(self._orig):  # type: ignore[misc, valid-type]
            def trajectory(self) -> Any:
                cap.steps.append(self.n_steps.copy())
                return super().trajectory()

        sim_mod.Stepper = Recording
        return self

    def __exit__(self, *exc: object) -> None:
        self._mod.Stepper = self._orig


def run_part(samples: list[int], on: bool, overrides: dict[str, Any]) -> dict[str, np.ndarray]:
    """Observations (K, 6), failures (K,) and steps (K, 3) of campaign samples of one arm."""
    with _Capture() as cap:
        obs, fail = EP.campaign_observations(samples, on, overrides)
    return {"obs": obs, "failure": fail, "steps": np.concatenate(cap.steps)}


def run_cases(overrides: dict[str, Any]) -> dict[str, np.ndarray]:
    ref = EP.load_reference()
    with _Capture() as cap:
        obs, fail = EP.named_case_observations(ref["case_name"], ref["case_thrusters_on"], overrides)
    return {"obs": obs, "failure": fail, "steps": np.concatenate(cap.steps)}


def overrides_of(a: argparse.Namespace) -> dict[str, Any]:
    o: dict[str, Any] = {"sim.dt_impact": a.dt_impact}
    for key, val in (("sim.dt", a.dt), ("sim.dt_settled", a.dt_settled), ("sim.impact_window", a.window)):
        if val is not None:
            o[key] = val
    return o


def cmd_run(a: argparse.Namespace) -> None:
    work = Path(a.work) / a.tag
    work.mkdir(parents=True, exist_ok=True)
    ov = overrides_of(a)
    (work / "overrides.json").write_text(json.dumps(ov))
    lo, hi = a.first, a.samples
    for b0 in range(lo, hi, a.batch):
        for on in (True, False):
            part = work / f"mc_{'on' if on else 'off'}_{b0:04d}.npz"
            if part.exists():
                continue
            s = list(range(b0, min(b0 + a.batch, hi)))
            t = time.process_time()
            np.savez(part, sample=np.array(s), **run_part(s, on, ov))
            print(f"{a.tag}: {'on' if on else 'off'} {s[0]}-{s[-1]}, {time.process_time() - t:.1f} CPU s", flush=True)
    if not a.no_cases and not (work / "cases.npz").exists():
        t = time.process_time()
        np.savez(work / "cases.npz", **run_cases(ov))
        print(f"{a.tag}: named cases, {time.process_time() - t:.1f} CPU s", flush=True)


def _load_tag(work: Path, tag: str) -> dict[str, np.ndarray]:
    d = work / tag
    out: dict[str, Any] = {}
    with np.load(d / "cases.npz") as z:
        out.update({f"case_{k}": z[k] for k in z.files})
    cols: dict[str, list[np.ndarray]] = {}
    for on in ("on", "off"):
        for p in sorted(d.glob(f"mc_{on}_*.npz")):
            with np.load(p) as z:
                for k in z.files:
                    cols.setdefault(k, []).append(z[k])
                cols.setdefault("thrusters_on", []).append(np.full(len(z["sample"]), on == "on"))
    out.update({f"mc_{k}": np.concatenate(v) for k, v in cols.items()})
    out["overrides"] = json.loads((d / "overrides.json").read_text())
    return out


def cmd_assemble(a: argparse.Namespace) -> None:
    work = Path(a.work)
    ref = EP.load_reference()
    conv = _load_tag(work, "conv")
    half = _load_tag(work, "half")
    # align with the old reference's rows
    key_ref = list(zip(ref["mc_thrusters_on"].tolist(), ref["mc_sample"].tolist()))
    def rows(d: dict[str, Any]) -> np.ndarray:
        pos = {k: i for i, k in enumerate(zip(d["mc_thrusters_on"].tolist(), d["mc_sample"].tolist()))}
        return np.array([pos[k] for k in key_ref])
    rc, rh = rows(conv), rows(half)
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    data = {
        "case_name": ref["case_name"], "case_thrusters_on": ref["case_thrusters_on"],
        "case_obs": conv["case_obs"], "case_failure": conv["case_failure"], "case_steps": conv["case_steps"],
        "case_obs_half": half["case_obs"], "case_failure_half": half["case_failure"],
        "case_old_err": np.abs(ref["case_obs"] - conv["case_obs"]),
        "mc_sample": ref["mc_sample"], "mc_thrusters_on": ref["mc_thrusters_on"],
        "mc_obs": conv["mc_obs"][rc], "mc_failure": conv["mc_failure"][rc], "mc_steps": conv["mc_steps"][rc],
        "mc_obs_half": half["mc_obs"][rh], "mc_failure_half": half["mc_failure"][rh],
        "mc_old_err": np.abs(ref["mc_obs"] - conv["mc_obs"][rc]),
    }
    meta = {"commit": commit, "obs": list(EP.TOLERANCES and [t[0] for t in EP.TOLERANCES]),
            "converged_overrides": conv["overrides"], "half_overrides": half["overrides"],
            "pins": EP.REF_LANDER, "terrain_preset": EP.REF_TERRAIN_PRESET,
            "case_conditions": EP.REF_CASE_CONDITIONS, "old_reference_commit": ref["meta"]["commit"],
            "made_by": "scripts/make_converged_ref.py run (conv, half) + assemble"}
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(a.out, meta=np.array(json.dumps(meta)), **data)
    print(json.dumps(meta))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run the reference set at the given steps, one part per arm and batch")
    r.add_argument("--dt-impact", type=float, default=1.25e-5, help="s, sim.dt_impact")
    r.add_argument("--dt", type=float, default=None, help="s, sim.dt (default: config)")
    r.add_argument("--dt-settled", type=float, default=None, help="s, sim.dt_settled (default: config)")
    r.add_argument("--window", type=float, default=None, help="s, sim.impact_window (default: config)")
    r.add_argument("--tag", default="conv")
    r.add_argument("--first", type=int, default=0)
    r.add_argument("--samples", type=int, default=300, help="samples first..samples-1 of each arm")
    r.add_argument("--batch", type=int, default=50)
    r.add_argument("--no-cases", action="store_true")
    r.add_argument("--work", default="/work/scratch/wt-kernel-conv")
    s = sub.add_parser("assemble", help="join the parts of the tags conv and half with the old reference")
    s.add_argument("--work", default="/work/scratch/wt-kernel-conv")
    s.add_argument("--out", default=str(ROOT / "test" / "data" / "equal_physics_converged.npz"))
    a = ap.parse_args(argv)
    cmd_run(a) if a.cmd == "run" else cmd_assemble(a)
    return 0


if __name__ == "__main__":
    sys.exit(main())
