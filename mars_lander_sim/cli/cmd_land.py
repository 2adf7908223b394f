"""`mars-lander land`: simulate one touchdown and print the six observations and the verdict."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from typing import Any

import numpy as np

from mars_lander_sim.cli.options import add_landing_options, check_output_file, landing_from_options, plot_suffixes
from mars_lander_sim.core.conditions import FIELDS, load_cases
from mars_lander_sim.core.obs_schema import observation_record


def register(subparsers: argparse._SubParsersAction) -> None:
    cases = ", ".join(sorted(load_cases()))
    p = subparsers.add_parser(
        "land", help="simulate one touchdown (six observations, verdict, plot)",
        description="Simulate one touchdown with the in-process paper GNC law and print the six "
                    f"stability observations of Section 6.1. Named cases: {cases}.")
    add_landing_options(p)
    p.add_argument("--controller", metavar="NAME", default=None,
                   help="the attitude controller: paper (Eq. 3-4, default), flight (the flight-like GNC), none "
                        "(thrusters off), or a Python class pkg.mod:Class / a mars_lander.controllers entry point "
                        "(docs/gnc.md); as the campaign's --controller")
    p.add_argument("--json", action="store_true", help="print a JSON object instead of text")
    p.add_argument("--plot", metavar="FILE", help="write the time histories as an image (.png, .pdf, .svg, ...)")
    p.set_defaults(func=run)


def _controller(spec: str | None) -> tuple[Any, str]:
    """(controller or None, its name) for --controller; None = the paper's law (the default)."""
    if spec is None:
        return None, "paper"
    from mars_lander_sim.campaign.config import ArmConfig
    from mars_lander_sim.campaign.controllers import make_controller, resolve_arm

    arm = resolve_arm(ArmConfig(controller=spec))
    if arm.kind == "ros":
        from mars_lander_sim.common.errors import ConditionsError

        raise ConditionsError(f"--controller {spec}: a ROS node runs through `mars-lander graph --gnc`, not land")
    return make_controller(arm), arm.name


def run(args: argparse.Namespace) -> int:
    from mars_lander_sim.core.landing import run_landing

    if args.plot:
        check_output_file(args.plot, "--plot", plot_suffixes())
    setup, row = landing_from_options(args)
    recorded = None if row is None else row["recorded"]
    controller, ctrl_name = _controller(args.controller)
    if args.controller is not None:
        setup = replace(setup, thrusters_on=controller is not None)
    traj, obs = run_landing(setup, controller=controller)
    rec = observation_record(obs)
    out = {"case": setup.name, "thrusters_on": setup.thrusters_on, "controller": ctrl_name,
           "site_m": list(setup.site),
           "extensions": [getattr(cls, "name", cls.__name__) for cls, _ in setup.extension_terms],
           "conditions": {f: getattr(setup.conditions, f) for f in FIELDS},
           "observations": {k: v for k, v in rec.items() if k not in ("stable", "failure")},
           "stable": rec["stable"], "failure": rec["failure"],
           "strokes_mm": np.round(traj.stroke[0, -1] * 1e3, 3).tolist(),
           "first_contact_s": float(traj.t_contact[0])}
    if recorded is not None:
        out["campaign_recorded"] = {k: recorded[k] for k in ("l_min_m", "h_min_m", "stable", "failure") if k in recorded}
    if args.plot:
        from mars_lander_sim.core.plots import plot_landing
        plot_landing(traj, setup.surface, args.plot, title=f"{setup.name}: "
                     f"{'stable' if rec['stable'] else 'unstable (' + rec['failure'] + ')'}",
                     thresholds=setup.cfg.criteria)
        out["plot"] = args.plot
    if args.json:
        json.dump(out, sys.stdout, indent=2)
        print()
        return 0
    print(f"case {setup.name}, thrusters {'on' if setup.thrusters_on else 'off'}, site {list(setup.site)} m"
          + (f", extensions {', '.join(out['extensions'])}" if out["extensions"] else ""))
    print("\n".join(obs.summary_lines()))
    print("final strut strokes [mm] (leg: strut 1, strut 2): " + "; ".join(
        f"{i + 1}: {s[0]:.1f}, {s[1]:.1f}" for i, s in enumerate(out["strokes_mm"])))
    if args.plot:
        print(f"plot: {args.plot}")
    return 0
