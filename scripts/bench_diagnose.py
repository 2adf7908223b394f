#!/usr/bin/env python3
"""Time the diagnosis of a few generated recordings, optionally side by side with another checkout.

    python scripts/bench_diagnose.py [--n 3] [--seed 0] [--baseline /path/to/other/checkout]

Generates a corpus with this checkout (`generate(n, seed)`: clean, Stribeck friction, slosh, ...
in rotation), then diagnoses each bag in a fresh process, this checkout and the baseline
alternating, one process at a time (so both see the same machine load), and prints the wall
time of each and the ratio. Each process pays its own imports and numba cache load.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CODE = "import sys; from mars_lander_sim.diagnose.fitting import Diagnoser; print(Diagnoser().fit(sys.argv[1]).verdict_)"


def timed(checkout: Path, bag: Path) -> tuple[float, str]:
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-c", CODE, str(bag)], cwd=checkout, env=env,
                         capture_output=True, text=True, timeout=900)
    dt = time.perf_counter() - t0
    if res.returncode != 0:
        raise SystemExit(f"bench_diagnose: {checkout} failed on {bag}: {res.stderr.strip().splitlines()[-1]}")
    return dt, res.stdout.strip().splitlines()[-1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=3, help="recordings (default 3)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--baseline", type=Path, help="another checkout of this project to compare with")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from mars_lander_sim.diagnose.corpus import generate

    with tempfile.TemporaryDirectory(prefix="bench-diagnose-") as tmp:
        t0 = time.perf_counter()
        generate(args.n, args.seed, tmp)
        print(f"corpus of {args.n}: {time.perf_counter() - t0:.1f} s")
        print(f"{'bag':10s} {'this s':>8s} {'verdict':16s}" + (f" {'baseline s':>10s} {'verdict':16s} {'ratio':>6s}"
                                                               if args.baseline else ""))
        for bag in sorted((Path(tmp) / "bags").iterdir()):
            t_new, v_new = timed(ROOT, bag)
            line = f"{bag.name:10s} {t_new:8.1f} {v_new:16s}"
            if args.baseline:
                t_old, v_old = timed(args.baseline.resolve(), bag)
                line += f" {t_old:10.1f} {v_old:16s} {t_new / t_old:6.2f}"
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
