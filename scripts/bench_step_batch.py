#!/usr/bin/env python3
"""What a fine step costs in a diagnosis' batch: batch size, per-interval kernel calls, settled steps.

    python scripts/bench_step_batch.py BAG [--sizes 1 4 16 34 64] [--t-end 1.2] [--repeat 1] [--modes none steady interval]
                                       [--lander] [--env '{"gravity": 3.71, "engine": false}']

Simulates the touchdown of recording BAG (its planned conditions and ground plane; the diagnosis' numerics:
``sim.dt_impact`` 5e-5 s, output step 5e-4 s, the step after the impact 5e-4 s, the rig's gravity) with N
identical samples, from t = 0 to ``--t-end`` s, in one batch (no chunks, no prefix, one process), three ways:
``none``: no terms (the kernel called once per control period, settled steps allowed: the campaign's
stepping); ``steady``: one term whose compiled law adds exact zeros from the start (forcescan.ForceBoxes at
its null row: stepped per control period like ``none``, but a run with extensions has settled steps off,
Stepper: ``P_DT_SET`` 0); ``interval``: the same term with its box after the run's end, so its law is applied
and the kernel called once per 0.5 ms output interval throughout (what a term's chunk does while its
window is open). All three give the nominal's forces (zero extension inputs); the kernel's work differs
only by the settled steps (``none`` against ``steady``) and by the calls (``steady`` against
``interval``). Prints per (mode, N): CPU s (time.process_time), the fine / coarse / settled steps per
sample, the kernel calls, the us per fine step (CPU over fine steps, as scripts/profile_diagnose.py
prints it) and the CPU ms per sample; then the marginal cost of a per-interval kernel call per sample
(``interval`` - ``steady``, over the sample-intervals). Times in s; CPU of this process only.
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


def setup(bag: Path, t_end: float, rig: bool = True, env: dict[str, Any] | None = None) -> tuple[Any, Any, tuple[float, float]]:
    """(config, LandingConditions, plane (rad)) of recording ``bag``'s touchdown for ``t_end`` s; ``rig``
    False: the lander config's own planet and engine (the campaign's physics) instead of the rig's;
    ``env``: this environment instead (rig_config's ``environment``: gravity m/s^2, engine true/false)."""
    from mars_lander_sim.core.conditions import LandingConditions
    from mars_lander_sim.core.config import load_lander_config
    from mars_lander_sim.diagnose.recording import read_bag
    from mars_lander_sim.diagnose.simchannels import rig_config

    rec = read_bag(bag)
    planned = dict(rec.setup.get("planned_conditions", {}) or {})
    terr = rec.setup.get("terrain", {}) or {}
    planned["alpha_s_deg"] = float(terr.get("alpha_s_deg", 0.0))
    planned["beta_s_deg"] = float(terr.get("beta_s_deg", 0.0))
    setup_ = {"environment": env} if env is not None else (rec.setup if rig else {})
    cfg = rig_config(load_lander_config(), setup_, 5e-5, 5e-4, t_end, 5e-4)
    return cfg, LandingConditions(**planned), rec.plane()


def one(cfg: Any, cond: Any, plane: tuple[float, float], n: int, mode: str) -> dict[str, float]:
    """One batch of ``n`` samples in ``mode`` (module doc): CPU s and what the Stepper did."""
    from mars_lander_sim.diagnose import simchannels as sc
    from mars_lander_sim.diagnose.forcescan import ForceBoxes
    from mars_lander_sim.diagnose.simcount import SimCount

    terms: list[Any] = []
    if mode != "none":
        row = [p.null for p in ForceBoxes.params]
        if mode == "interval":
            row[0] = 1e3  # s: the box opens long after the run's end (its law adds zeros every interval)
        terms = [(ForceBoxes, np.tile(np.array(row, dtype=float), (n, 1)))]
    with SimCount() as cnt:
        c0 = time.process_time()
        sc.run_terms(cfg, cond, plane, terms, n, chunk=0, parallel=False)
        cpu = time.process_time() - c0
    ta = cnt.tally["all"]
    return {"cpu": cpu, "fine": ta.fine_steps / n, "coarse": ta.coarse_steps / n, "calls": ta.kernel_calls,
            "kernel_s": ta.kernel_s, "forces_s": ta.forces_s, "settled": ta.settled_steps / n}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("bag", type=Path)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 4, 16, 34, 64])
    ap.add_argument("--t-end", type=float, default=1.2)
    ap.add_argument("--repeat", type=int, default=1, help="runs per (mode, N); the least CPU is printed")
    ap.add_argument("--lander", action="store_true",
                    help="the lander config's planet (gravity) and main engine instead of the rig's (the campaign's physics)")
    ap.add_argument("--modes", nargs="+", default=["none", "steady", "interval"], choices=["none", "steady", "interval"])
    ap.add_argument("--env", type=json.loads, default=None,
                    help='an environment instead of the recording\'s, e.g. \'{"gravity": 3.71, "engine": false}\'')
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    cfg, cond, plane = setup(args.bag, args.t_end, not args.lander, args.env)
    one(cfg, cond, plane, 1, "interval")  # load the kernel and the law (untimed)
    print(f"{args.bag}: {cond}, plane {plane} rad, t_end {args.t_end} s")
    print("| mode | N | CPU s | fine steps / sample | coarse / sample | of them settled | kernel calls | kernel CPU s | forces CPU s "
          "| us per fine step | CPU ms per sample |\n|---|---|---|---|---|---|---|---|---|---|---|")
    res: dict[tuple[str, int], dict[str, float]] = {}
    for n in args.sizes:
        for mode in args.modes:
            best = min((one(cfg, cond, plane, n, mode) for _ in range(args.repeat)), key=lambda r: r["cpu"])
            res[(mode, n)] = best
            print(f"| {mode} | {n} | {best['cpu']:.3f} | {best['fine']:.0f} | {best['coarse']:.0f} | {best['settled']:.0f} | {best['calls']} "
                  f"| {best['kernel_s']:.3f} | {best['forces_s']:.3f} | {1e6 * best['cpu'] / max(n * best['fine'], 1):.2f} "
                  f"| {1e3 * best['cpu'] / n:.1f} |", flush=True)
    n_int = int(round(args.t_end / 5e-4))
    for n in args.sizes:
        a, b = res.get(("steady", n)), res.get(("interval", n))
        if a and b:
            extra = b["cpu"] - a["cpu"]
            print(f"N {n}: per-interval calls cost {extra:.3f} CPU s more than per control period: "
                  f"{1e6 * extra / (n * n_int):.1f} us per sample-interval, {1e6 * extra / max(b['calls'] - a['calls'], 1):.1f} "
                  f"us per extra call")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
