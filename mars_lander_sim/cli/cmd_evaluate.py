"""`mars-lander evaluate BAG`: the six observations and the verdict from a recorded bag.

Reads /lander/state (every output instant) and /terrain/description, rebuilds the trajectory
and the terrain, and runs the same `criteria.observations` as an in-process landing, with
the lander config recorded in the bag's metadata (custom_data), or --config / --set.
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
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Evaluate; exit 0 (an unreadable bag: one line, exit 2)."""
    import yaml

    from mars_lander_sim.ros import bag_eval, bagio
    from mars_lander_sim.core.config import load_lander_config
    from mars_lander_sim.common.errors import ConfigError

    cfg = None
    if args.config or args.set:
        if args.config:
            cfg = load_lander_config(args.config)
        else:
            with bagio.BagReader(args.bag) as reader:
                cfg = bag_eval.config_from_custom(reader.custom_data)
        over = {}
        for item in args.set:
            key, sep, value = item.partition("=")
            if not sep:
                raise ConfigError(f"--set expects KEY=VALUE, got {item!r}")
            over[key] = yaml.safe_load(value)
        cfg = cfg.with_updates(**over) if over else cfg
    obs = bag_eval.evaluate_bag(args.bag, cfg)
    if args.json:
        print(json.dumps(obs.as_records()[0], indent=2))
    else:
        print("\n".join(obs.summary_lines(0)))
    return 0
