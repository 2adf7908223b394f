"""`mars-lander land`: simulate one touchdown and print the six observations and the verdict."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from mars_lander_sim.cli.options import add_landing_options, check_output_file, landing_from_options, plot_suffixes
from mars_lander_sim.core.conditions import FIELDS, load_cases


def register(subparsers: argparse._SubParsersAction) -> None:
    cases = ", ".join(sorted(load_cases()))
    p = subparsers.add_parser(
        "land", help="simulate one touchdown (six observations, verdict, plot)",
        description="Simulate one touchdown with the in-process paper GNC law and print the six "
                    f"stability observations of Section 6.1. Named cases: {cases}.")
    add_landing_options(p)
    p.add_argument("--json", action="store_true", help="print a JSON object instead of text")
    p.add_argument("--plot", metavar="FILE", help="write the time histories as an image (.png, .pdf, .svg, ...)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mars_lander_sim.core.landing import run_landing

    if args.plot:
        check_output_file(args.plot, "--plot", plot_suffixes())
    setup, row = landing_from_options(args)
    recorded = None if row is None else row["recorded"]
    traj, obs = run_landing(setup)
    rec = obs.as_records()[0]
    out = {"case": setup.name, "thrusters_on": setup.thrusters_on, "site_m": list(setup.site),
           "extensions": [cls.name for cls, _ in setup.extension_terms],
           "conditions": {f: getattr(setup.conditions, f) for f in FIELDS},
           "observations": {"l_min_m": rec["l_min"], "h_min_m": rec["h_min"],
                            "alpha_e_max_deg": float(np.rad2deg(rec["alpha_e_max"])), "d_s_max_m": rec["d_s_max"],
                            "a_max_m_s2": rec["a_max"], "psi_deg": float(np.rad2deg(rec["psi"]))},
           "stable": bool(rec["stable"]), "failure": rec["failure"],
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
