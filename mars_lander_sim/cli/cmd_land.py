"""`mars-lander land`: simulate one touchdown and print the six observations and the verdict."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from mars_lander_sim.core.conditions import CLI_FLAGS, FIELDS, UNITS, load_cases


def register(subparsers: argparse._SubParsersAction) -> None:
    cases = ", ".join(sorted(load_cases()))
    p = subparsers.add_parser(
        "land", help="simulate one touchdown (six observations, verdict, plot)",
        description="Simulate one touchdown with the in-process paper GNC law and print the six "
                    f"stability observations of Section 6.1. Named cases: {cases}.")
    p.add_argument("--case", help="a named case of config/cases.yaml (e.g. table4-1, table4-2)")
    p.add_argument("--campaign", metavar="DIR", help="re-run one sample of a campaign run directory (with --sample)")
    p.add_argument("--sample", type=int, metavar="K", help="the campaign sample index to re-run")
    g = p.add_argument_group("landing conditions (override the case's; paper Section 3.1)")
    for f in FIELDS:
        g.add_argument(CLI_FLAGS[f], dest=f, type=float, metavar=UNITS[f].upper().replace("/", "_"),
                       help=f"{f} in {UNITS[f]}")
    p.add_argument("--terrain", default="plane",
                   help="'plane' (slope from --alpha-s/--beta-s), 'flat', or a terrain file from "
                        "`mars-lander terrain generate` (default: plane)")
    p.add_argument("--site", nargs=2, type=float, metavar=("X", "Y"), help="landing site, world m")
    thr = p.add_mutually_exclusive_group()
    thr.add_argument("--thrusters", dest="thrusters", action="store_true", default=None, help="attitude thrusters on")
    thr.add_argument("--no-thrusters", dest="thrusters", action="store_false", help="attitude thrusters off")
    p.add_argument("--config", help="lander config YAML (default config/lander.yaml)")
    p.add_argument("--extensions", metavar="FILE",
                   help="model_extensions.yaml of fitted terms to add to the model (from `mars-lander diagnose --out`)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a lander-config field, e.g. --set sim.dt=5e-5 (repeatable)")
    p.add_argument("--t-end", type=float, help="simulated time, s (default sim.t_end)")
    p.add_argument("--json", action="store_true", help="print a JSON object instead of text")
    p.add_argument("--plot", metavar="PNG", help="write the time histories as a PNG")
    p.set_defaults(func=run)


def _overrides(items: list[str]) -> dict[str, object]:
    from mars_lander_sim.common.errors import ConfigError
    import yaml

    out: dict[str, object] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--set expects KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = yaml.safe_load(v)
    return out


def run(args: argparse.Namespace) -> int:
    from mars_lander_sim.common.errors import ConditionsError
    from mars_lander_sim.core.landing import run_landing, setup_landing

    values = {f: getattr(args, f) for f in FIELDS if getattr(args, f) is not None}
    recorded = None
    if args.campaign is not None or args.sample is not None:
        from mars_lander_sim.campaign.replay import sample_from_options  # pyarrow: only when asked

        inp = sample_from_options(args.campaign, args.sample, args.case, args.thrusters)
        recorded = inp["recorded"]
        setup = setup_landing(None, _overrides(args.set), {**inp["conditions"], **values}, str(inp["terrain_file"]),
                              tuple(args.site) if args.site else inp["site_xy"], inp["thrusters_on"],
                              args.config or inp["lander_config"], args.extensions or inp["extensions"])
        setup.name = f"campaign sample {args.sample}"
        t_end = args.t_end if args.t_end is not None else inp["t_end_s"]
    else:
        if args.case is None and "v_x" not in values:
            raise ConditionsError("give --case NAME or at least --v-x (see mars-lander land --help)")
        setup = setup_landing(args.case, _overrides(args.set), values, args.terrain,
                              tuple(args.site) if args.site else None, args.thrusters, args.config,
                              args.extensions)
        t_end = args.t_end
    traj, obs = run_landing(setup, t_end)
    rec = obs.as_records()[0]
    out = {"case": setup.name, "thrusters_on": setup.thrusters_on, "site_m": setup.site.tolist(),
           "extensions": [cls.name for cls, _ in setup.extensions],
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
    print(f"case {setup.name}, thrusters {'on' if setup.thrusters_on else 'off'}, site {setup.site.tolist()} m"
          + (f", extensions {', '.join(out['extensions'])}" if out["extensions"] else ""))
    print("\n".join(obs.summary_lines()))
    print("final strut strokes [mm] (leg: strut 1, strut 2): " + "; ".join(
        f"{i + 1}: {s[0]:.1f}, {s[1]:.1f}" for i, s in enumerate(out["strokes_mm"])))
    if args.plot:
        print(f"plot: {args.plot}")
    return 0
