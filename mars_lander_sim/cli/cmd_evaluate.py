"""`mars-lander evaluate BAG`: the six observations and the verdict from a recorded bag.

Reads /lander/state (every output instant) and /terrain/description, rebuilds the trajectory
and the terrain, and runs the same `criteria.observations` as an in-process landing, with
the lander config recorded in the bag's metadata (custom_data), or --config / --set.

--json prints {"bag": ..., "observations": {...}, "stable": ..., "failure": ...}, the
observations under the keys of mars_lander_sim/core/obs_schema.py (units in the names:
l_min_m, alpha_e_max_deg, ...; null for a value that is not finite), as `land --json` does.
"""
from __future__ import annotations

import argparse
import json


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `evaluate` subcommand."""
    parser = subparsers.add_parser("evaluate", help="six observations and the verdict from a bag",
                                   description=__doc__.split("\n\n")[1])
    parser.add_argument("bag", help="rosbag2 MCAP bag directory (or its .mcap file)")
    parser.add_argument("--config", default=None, help="lander config YAML (default: the bag's)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="dotted lander-config override (with --config or the bag's)")
    parser.add_argument("--json", action="store_true",
                        help="print JSON (keys l_min_m, h_min_m, alpha_e_max_deg, d_s_max_m, a_max_m_s2, psi_deg)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Evaluate; exit 0 (an unreadable bag: one line, exit 2)."""
    from mars_lander_sim.cli.options import parse_set
    from mars_lander_sim.core.config import load_lander_config
    from mars_lander_sim.core.obs_schema import observation_record
    from mars_lander_sim.ros import bag_eval, bagio

    cfg = None
    if args.config or args.set:
        if args.config:
            cfg = load_lander_config(args.config)
        else:
            with bagio.BagReader(args.bag) as reader:
                cfg = bag_eval.config_from_custom(reader.custom_data)
        over = parse_set(args.set)  # the one --set parser (cli/options.py)
        cfg = cfg.with_updates(**over) if over else cfg
    obs = bag_eval.evaluate_bag(args.bag, cfg)
    if args.json:
        rec = observation_record(obs, 0)
        print(json.dumps({"bag": str(args.bag), "observations": rec, "stable": rec["stable"],
                          "failure": rec["failure"]}, indent=2, allow_nan=False))
    else:
        print("\n".join(obs.summary_lines(0)))
    return 0
