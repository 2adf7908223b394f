#!/usr/bin/env python3
"""Benchmark the touchdown dynamics: one 10 s landing at the paper's 1 ms output step, then a
batch of 100 dispersed landings, each timed in this one run; prints landings per second.

    python scripts/bench_dynamics.py [--batch 100] [--t-end 10]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from mars_lander_sim.core.conditions import FIELDS, ConditionsBatch, LandingConditions
from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.core.simulate import simulate
from mars_lander_terrain.surface import PlaneSurface


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batch", type=int, default=100)
    ap.add_argument("--t-end", type=float, default=10.0)
    a = ap.parse_args()
    cfg = load_lander_config()
    surf = PlaneSurface(np.deg2rad(5.0), 0.0)
    t0 = time.perf_counter()
    simulate(cfg, LandingConditions(v_x=2.0), surf, t_end=0.05)  # compile / load the kernel cache
    t_compile = time.perf_counter() - t0
    t0 = time.perf_counter()
    tr = simulate(cfg, LandingConditions(v_h=0.8, v_x=2.2, theta_y_deg=2.0), surf, t_end=a.t_end)
    t_one = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    n = a.batch
    d = {f: np.zeros(n) for f in FIELDS}
    d.update(v_h=rng.uniform(0, 1.5, n), beta_v_deg=rng.uniform(0, 360, n), v_x=rng.normal(2.2, 0.3, n),
             theta_x_deg=rng.normal(0, 2, n), theta_y_deg=rng.normal(0, 2, n), theta_z_deg=rng.normal(0, 2, n))
    t0 = time.perf_counter()
    simulate(cfg, ConditionsBatch(**d), surf, t_end=a.t_end)
    t_batch = time.perf_counter() - t0
    print(f"kernel load/compile: {t_compile:.2f} s")
    print(f"one {a.t_end:g} s landing ({tr.t.size} outputs at {cfg.sim.output_dt * 1e3:g} ms, "
          f"dt {cfg.sim.dt_impact:g}/{cfg.sim.dt:g} s): {t_one:.2f} s wall = {1 / t_one:.2f} landings/s, "
          f"{a.t_end / t_one:.1f} sim s per wall s")
    print(f"batch of {n}: {t_batch:.2f} s wall = {n / t_batch:.2f} landings/s on one core "
          f"(ratio batch/one per landing: {t_batch / n / t_one:.2f})")


if __name__ == "__main__":
    main()
