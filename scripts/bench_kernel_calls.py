#!/usr/bin/env python3
"""What a kernel call per output interval costs against one per control period, at equal physics.

    python scripts/bench_kernel_calls.py [--t-end 0.8] [--sizes 1 4 16] [--repeat 2]

Steps the diagnosis' drop-rig touchdown (v_x = 3 m/s, level ground, rig_config(dt 5e-5 s, output
5e-4 s, after the impact 5e-4 s)), no extensions and settled steps off (as a run with terms), once
with one ``kernel.advance`` call per 10 ms control period and once with one call per 0.5 ms output
interval, for N samples. Prints CPU s of each, ms per sample, the extra cost per sample and
interval (us), and whether the two trajectories are equal to the bit (pos, vel, stroke,
pad_force, accel). Then, for 16 samples, the Python cost of one call: ``Stepper._kernel(0)``
(arguments, dispatch, the Stepper's checks) and ``kernel.advance`` with the arguments built once
(numba's dispatch of the 70 arguments), us per call, mean of 2000. Used for docs/diagnose.md "Diagnosis speed, session 14 (dspeed14)".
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
    ap.add_argument("--t-end", type=float, default=0.8, help="simulated span, s (default 0.8)")
    ap.add_argument("--sizes", type=int, nargs="*", default=[1, 4, 16], help="samples per batch")
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))

    import numpy as np

    from mars_lander_sim.core.conditions import LandingConditions
    from mars_lander_sim.core.config import load_lander_config
    from mars_lander_sim.core.model import kernel as K
    from mars_lander_sim.diagnose import simchannels as sc

    cfg = sc.rig_config(load_lander_config(), {"environment": {"gravity": 9.81, "engine": False}},
                        5e-5, 5e-4, args.t_end, 5e-4)
    cond = LandingConditions(v_x=3.0)

    def run(n: int, per_interval: bool) -> tuple[float, Any]:
        st = sc._stepper_class()(cfg, sc._batch_of([cond] * n), sc._plane_surface((0.0, 0.0)), np.zeros((n, 2)),
                                 thrusters_on=False, extensions=[], t_end=cfg.sim.t_end)
        st.par[K.P_DT_SET] = 0.0  # as with extensions: no settled steps
        thr = np.zeros((n, 10))
        c0 = time.process_time()
        while not st.done:
            if per_interval:
                for _ in range(st.n_ctrl):
                    st._kernel(1, thr)
            else:
                st._kernel(st.n_ctrl, thr)
        return time.process_time() - c0, st

    run(1, False)  # load the kernel
    for _ in range(args.repeat):
        for n in args.sizes:
            a, sa = run(n, False)
            b, sb = run(n, True)
            same = all(np.array_equal(sa.out[k], sb.out[k]) for k in ("pos", "vel", "stroke", "pad_force", "accel"))
            n_int = sa.interval
            print(f"N={n}: per control period {a:.3f} s ({1e3 * a / n:.1f} ms/sample), per interval {b:.3f} s "
                  f"({1e3 * b / n:.1f} ms/sample): +{1e6 * (b - a) / n / n_int:.1f} us per sample-interval; "
                  f"trajectories equal: {same}", flush=True)
    st = run(16, False)[1]
    thr = np.zeros((16, 10))
    captured: list[Any] = []
    real = K.advance

    def capture(*a: Any) -> Any:
        captured[:] = a
        return real(*a)

    K.advance = capture  # type: ignore[assignment]
    st._kernel(0, thr)
    K.advance = real

    def per_call(f: Any, reps: int = 2000) -> float:
        c0 = time.process_time()
        for _ in range(reps):
            f()
        return 1e6 * (time.process_time() - c0) / reps

    print(f"per call, 16 samples: Stepper._kernel(0) {per_call(lambda: st._kernel(0, thr)):.1f} us, "
          f"kernel.advance(0, ...) {per_call(lambda: real(*captured)):.1f} us, Stepper.done {per_call(lambda: st.done):.1f} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
