"""Compare GNCs in-process on one named landing: thrusters off, the paper's law, the flight GNC.

    python -m mars_lander_sim.campaign.gnc_compare CASE [CASE ...]      (cases of config/cases.yaml)

Prints, per controller, L_min (mm), psi (deg), alpha_Emax (deg), the verdict, the total thruster
impulse (N s, sum over the ten thrusters of the integral of thrust) and the wall time. The
landing is on the case's plane (alpha_s, beta_s), site (0, 0), config/lander.yaml (cases that
override the model, the Table 4 drop-rig ones, are refused).
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from mars_lander_gnc.errors import GncError
from mars_lander_gnc.flight import FlightGnc
from mars_lander_gnc.law import PaperAttitudeLaw
from mars_lander_sim.common.errors import LanderError


def compare_case(name: str) -> list[str]:
    """One line per controller for case `name`."""
    from mars_lander_sim.core.conditions import ConditionsBatch, case
    from mars_lander_sim.core.config import load_lander_config
    from mars_lander_sim.core.criteria import observations
    from mars_lander_sim.core.simulate import simulate
    from mars_lander_terrain.surface import PlaneSurface

    cond, overrides = case(name)
    cfg = load_lander_config()
    if overrides:  # the Table 4 drop-rig cases: Earth gravity, no engine, no thrusters
        raise GncError(f"case {name!r} changes the lander model ({', '.join(overrides)}); pick a Mars case")
    batch = ConditionsBatch.from_conditions([cond])
    surf = PlaneSurface(math.radians(cond.alpha_s_deg), math.radians(cond.beta_s_deg))
    lines = [f"case {name}"]
    for label, ctrl, on in (("off", None, False), ("paper", PaperAttitudeLaw(), True), ("flight", FlightGnc(), True)):
        t0 = time.perf_counter()
        tr = simulate(cfg, batch, surf, np.zeros((1, 2)), controller=ctrl, thrusters_on=on)
        o = observations(tr, surf, cfg)
        impulse = float(tr.thrust[0].sum() * cfg.sim.output_dt)
        lines.append(f"  {label:6s} L_min {o.l_min[0] * 1e3:7.1f} mm  psi {math.degrees(o.psi[0]):5.2f} deg  "
                     f"alpha_Emax {math.degrees(o.alpha_e_max[0]):5.2f} deg  {'stable' if o.stable[0] else 'UNSTABLE'} "
                     f"({o.failure[0]})  impulse {impulse:6.1f} N s  [{time.perf_counter() - t0:.1f} s wall]")
    return lines


def main(argv: list[str] | None = None) -> int:
    """Entry point: one block per case."""
    parser = argparse.ArgumentParser(prog="python -m mars_lander_sim.campaign.gnc_compare", description=__doc__.splitlines()[0])
    parser.add_argument("cases", nargs="+", help="case names of config/cases.yaml")
    args = parser.parse_args(argv)
    try:
        for name in args.cases:
            print("\n".join(compare_case(name)))
    except (GncError, LanderError) as err:
        print(f"compare: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
