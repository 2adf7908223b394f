"""Benchmark the terrain queries: 10^5 points per call on the default 50 m x 50 m terrain.

Run: .venv/bin/python scripts/bench_terrain.py [--points 100000] [--repeat 5] [--seed 0]
Prints the best and median wall time per call of height() and height_normal(), and of a
dynamics-like batch (N landings x 37 points: 4 footpads x 9 disc points + nozzle).
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from mars_lander_terrain.generate import generate_terrain  # noqa: E402


def _time(fn, repeat: int) -> tuple[float, float]:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--preset", default="paper-lunar")
    args = ap.parse_args()
    t0 = time.perf_counter()
    terrain = generate_terrain(args.preset, args.seed)
    print(f"generate ({args.preset}, seed {args.seed}): {time.perf_counter() - t0:.3f} s, "
          f"{terrain.n_craters} craters, {terrain.n_rocks} rocks")
    rng = np.random.default_rng(1)
    x = rng.uniform(0.0, 50.0, args.points)
    y = rng.uniform(0.0, 50.0, args.points)
    for name, fn in (("height", lambda: terrain.height(x, y)),
                     ("height_normal", lambda: terrain.height_normal(x, y))):
        best, med = _time(fn, args.repeat)
        print(f"{name}: {args.points} points per call: best {best * 1e3:.1f} ms, median {med * 1e3:.1f} ms "
              f"({best / args.points * 1e9:.0f} ns/point)")
    for n_land in (1, 100, 1000):
        xs, ys = x[: 37 * n_land], y[: 37 * n_land]
        best, med = _time(lambda xs=xs, ys=ys: terrain.height_normal(xs, ys), max(args.repeat, 20))
        print(f"height_normal, {n_land} landings x 37 points: best {best * 1e6:.0f} us, median {med * 1e6:.0f} us")
    local = terrain.local_surface((25.0, 25.0), 3.0)
    xs, ys = 25.0 + rng.uniform(-2, 2, 37), 25.0 + rng.uniform(-2, 2, 37)
    best, med = _time(lambda: local.height_normal(xs, ys), 50)
    print(f"local_surface (r = 3 m, {local.n_craters + local.n_rocks} features), 37 points: "
          f"best {best * 1e6:.0f} us, median {med * 1e6:.0f} us")
    best, med = _time(lambda: terrain.local_patch((25.0, 25.0), 2.5, 0.02), 3)
    print(f"local_patch 5 m x 5 m at 0.02 m (251x251 nodes): best {best * 1e3:.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
