"""`mars-lander bag info BAG`: topics, types, message counts, time span and run metadata.

Reads the bag with the project's one bag module (rosbags, Jazzy typestore) without changing
it; errors (missing, not a bag, truncated, ...) are one line and exit 2.
"""
from __future__ import annotations

import argparse
import json


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `bag` subcommand with `info`."""
    parser = subparsers.add_parser("bag", help="inspect a rosbag2 MCAP bag",
                                   description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="bag_command", metavar="ACTION")
    info = sub.add_parser("info", help="topics, counts, time span, custom data")
    info.add_argument("bag", help="bag directory (or its .mcap file)")
    info.add_argument("--json", action="store_true", help="print JSON")
    info.set_defaults(func=run)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the summary; 2 without an action."""
    from mars_lander_sim.ros import bagio

    if getattr(args, "bag_command", None) != "info":
        print("mars-lander bag: choose an action: info")
        return 2
    with bagio.BagReader(args.bag) as reader:
        topics, counts, custom = reader.topics, reader.counts, reader.custom_data
        stamps = [t for _, _, t, _ in reader.raw_messages()]
    span = (min(stamps), max(stamps)) if stamps else (0, 0)
    if args.json:
        print(json.dumps({"topics": {t: {"type": topics[t], "count": counts.get(t, 0)}
                                     for t in sorted(topics)},
                          "start_ns": span[0], "end_ns": span[1], "custom_data": custom}, indent=2))
        return 0
    print(f"bag {args.bag}: {sum(counts.values())} messages, t = {span[0] * 1e-9:.3f} .. "
          f"{span[1] * 1e-9:.3f} s")
    for t in sorted(topics):
        print(f"  {t:24s} {topics[t]:45s} {counts.get(t, 0):7d}")
    for key, value in sorted(custom.items()):
        print(f"  {key} = {value}")
    return 0
