"""`mars-lander gnc-check EXECUTABLE [ARGS]`: the GNC conformance check (docs/icd.md).

Runs `gnc_conformance` (mars_lander_sim.ros.nodes.conformance_node) in a child interpreter, so this CLI
process never imports rclpy. Exit 0: the GNC conforms; 1: violations (one line per kind, each
naming it: no reply, late reply, wrong stamp, NaN / negative / over-limit thrust, thrust outside
the window, wrong sign of response to a known attitude error or rate, ...); 2: could not run.
"""
from __future__ import annotations

import argparse
import subprocess
import sys


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `gnc-check` subcommand (same options as `gnc_conformance`)."""
    from mars_lander_gnc.conformance import add_arguments

    parser = subparsers.add_parser(
        "gnc-check", help="check a GNC executable against the GNC interface contract",
        description="Start a GNC executable on an isolated ROS domain, play scripted scenarios "
                    "(/clock, Imu, PhaseEvents) and report each contract violation.")
    add_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Check `args.executable`; the exit code of the checker (0 pass, 1 violations)."""
    from mars_lander_gnc.conformance import resolve_command

    resolve_command(args.executable, list(args.gnc_args))  # GncError -> one line, exit 2
    argv = ["--timeout", str(args.timeout), "--late", str(args.late),
            "--startup-timeout", str(args.startup_timeout), "--rate", str(args.rate)]
    if args.domain is not None:
        argv += ["--domain", str(args.domain)]
    if args.quick:
        argv.append("--quick")
    if args.log:
        argv += ["--log", args.log]
    argv += [args.executable, *args.gnc_args]  # options first: the GNC's own args come last
    return subprocess.call([sys.executable, "-m", "mars_lander_sim.ros.nodes.conformance_node", *argv])
