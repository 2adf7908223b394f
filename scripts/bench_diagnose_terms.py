#!/usr/bin/env python3
"""Cost of one diagnosis re-simulation per term: CPU ms per sample, and how much of it is the kernel.

    python scripts/bench_diagnose_terms.py [--n 16] [--t-end 0.8] [--repeat 2] [--terms NAME ...]

Simulates the drop rig's touchdown (v_x = 3 m/s, level ground, the diagnosis' numerics:
rig_config(dt 5e-5 s, output 5e-4 s, after the impact 5e-4 s)) as one chunk of ``--n`` samples
(simchannels.run_chunk, from t = 0, no shared prefix): once without terms and once per library term
(one parameter row, its ``scale``, for every sample), each on the generic path (snapshot and numpy
hooks; fastlaws.ENABLED = False) and on the fast path (fastlaws.py), alternating. Prints per case and
path the CPU s of the chunk, CPU ms per sample, the CPU s inside ``kernel.advance`` and its calls (the
rest: the Stepper's Python per output interval, the snapshot and the terms' laws), best of
``--repeat`` runs, and the generic / fast ratio. The kernel is loaded
first by a short untimed run. Used for docs/diagnose.md "Diagnosis speed, session 14 (dspeed14)".
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=16, help="samples in the chunk (default 16, simchannels.CHUNK)")
    ap.add_argument("--t-end", type=float, default=0.8, help="simulated span, s (default 0.8)")
    ap.add_argument("--repeat", type=int, default=2, help="runs per case, the best is printed (default 2)")
    ap.add_argument("--terms", nargs="*", default=None, help="term names (default: every library term)")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))

    import numpy as np

    from mars_lander_sim.core.conditions import LandingConditions
    from mars_lander_sim.core.config import load_lander_config
    from mars_lander_sim.core.model import kernel as K
    from mars_lander_sim.diagnose import fastlaws, simchannels as sc
    from mars_lander_sim.diagnose.sensors import full_candidate_library, LEG_CANDIDATES
    from mars_lander_sim.diagnose.forcescan import ForceBoxes

    cfg = sc.rig_config(load_lander_config(), {"environment": {"gravity": 9.81, "engine": False}},
                        5e-5, 5e-4, args.t_end, 5e-4)
    cond = LandingConditions(v_x=3.0)
    plane = (0.0, 0.0)
    lib: dict[str, Any] = {c.name: c for c in full_candidate_library().values()}
    lib.update({c.name: c for c in LEG_CANDIDATES[1]})
    lib[ForceBoxes.name] = ForceBoxes
    names = args.terms if args.terms is not None else [k for k, c in lib.items() if not getattr(c, "sensor", None)]
    kern = [0.0, 0]
    real = K.advance

    def timed_adv(*a: Any) -> Any:
        c0 = time.process_time()
        try:
            return real(*a)
        finally:
            kern[0] += time.process_time() - c0
            kern[1] += 1

    sc.run_chunk(cfg, [cond], plane, [], 0)  # load the kernel, untimed
    K.advance = timed_adv  # type: ignore[assignment]
    print(f"| term | path | CPU s / chunk of {args.n} | CPU ms / sample | kernel.advance CPU s | calls | rest CPU s "
          "| generic / fast |")
    print("|---|---|---|---|---|---|---|---|")
    for name in ["(none)"] + list(names):
        if name == "(none)":
            terms: list[Any] = []
        else:
            cls = lib[name]
            row = [p.scale if p.null == 0.0 else p.null for p in cls.params]
            if cls is ForceBoxes:
                row = [0.2, 400.0, 0.0]
            terms = [(cls, np.tile(np.array(row, dtype=float), (args.n, 1)))]
        best: dict[bool, tuple[float, float, float]] = {}
        for _ in range(args.repeat):
            for fast in (False, True):
                fastlaws.ENABLED = fast
                kern[:] = [0.0, 0]
                c0 = time.process_time()
                sc.run_chunk(cfg, [cond] * args.n, plane, terms, 0)
                c = time.process_time() - c0
                if fast not in best or c < best[fast][0]:
                    best[fast] = (c, kern[0], kern[1])
        for fast in (False, True):
            c, kc, calls = best[fast]
            ratio = f"{best[False][0] / c:.2f}" if fast else ""
            print(f"| {name} | {'fast' if fast else 'generic'} | {c:.2f} | {1e3 * c / args.n:.1f} | {kc:.2f} | {calls} "
                  f"| {c - kc:.2f} | {ratio} |", flush=True)
    fastlaws.ENABLED = True
    K.advance = real
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
