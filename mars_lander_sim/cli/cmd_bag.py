"""`mars-lander bag info BAG`: topics, types, message counts, time span and run metadata.

Reads the bag with the project's one bag module (rosbags, Jazzy typestore) without changing
it; errors (missing, not a bag, truncated, a failed CRC, ...) are one line and exit 2.
The time span is that of the messages themselves (first and last log time over every
topic), and the integrity line says which CRCs were present and verified.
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
        from mars_lander_sim.common.errors import BagError
        raise BagError("bag: choose an action: info (see mars-lander bag --help)")
    with bagio.BagReader(args.bag) as reader:
        topics, counts, custom = reader.topics, reader.counts, reader.custom_data
        integrity = reader.integrity
        first: dict[str, int] = {}
        last: dict[str, int] = {}
        seen: dict[str, int] = {}
        for topic, _type, t_ns, _data in reader.raw_messages():
            first.setdefault(topic, t_ns)
            first[topic] = min(first[topic], t_ns)
            last[topic] = max(last.get(topic, t_ns), t_ns)
            seen[topic] = seen.get(topic, 0) + 1
    if seen != {t: c for t, c in counts.items() if c}:
        from mars_lander_sim.common.errors import BagError
        bad = sorted(t for t in set(seen) | set(counts) if seen.get(t, 0) != counts.get(t, 0))
        raise BagError(f"corrupt bag {args.bag}: the index counts {counts.get(bad[0], 0)} messages on {bad[0]}, "
                       f"the file holds {seen.get(bad[0], 0)}")
    span = (min(first.values()), max(last.values())) if first else (0, 0)
    n_chunks = sum(i.chunks for i in integrity)
    n_crc = sum(i.chunks_with_crc for i in integrity)
    verified = all(i.verified for i in integrity)
    check = (f"CRC-verified ({n_chunks} chunks, data and summary sections)" if verified else
             f"{n_crc} of {n_chunks} chunks carry a CRC (verified); the rest written without CRCs, unchecked")
    if args.json:
        print(json.dumps({"topics": {t: {"type": topics[t], "count": counts.get(t, 0),
                                         "start_ns": first.get(t), "end_ns": last.get(t)}
                                     for t in sorted(topics)},
                          "start_ns": span[0], "end_ns": span[1], "duration_s": (span[1] - span[0]) * 1e-9,
                          "crc_verified": verified, "chunks": n_chunks, "chunks_with_crc": n_crc,
                          "custom_data": custom}, indent=2))
        return 0
    print(f"bag {args.bag}: {sum(counts.values())} messages, t = {span[0] * 1e-9:.3f} .. "
          f"{span[1] * 1e-9:.3f} s ({(span[1] - span[0]) * 1e-9:.3f} s)")
    print(f"  integrity: {check}")
    for t in sorted(topics):
        when = (f"  {first[t] * 1e-9:9.3f} .. {last[t] * 1e-9:9.3f} s" if t in first else "")
        print(f"  {t:24s} {topics[t]:45s} {counts.get(t, 0):7d}{when}")
    for key, value in sorted(custom.items()):
        print(f"  {key} = {value}")
    return 0
