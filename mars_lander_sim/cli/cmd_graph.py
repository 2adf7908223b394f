"""`mars-lander graph`: one landing as the ROS 2 node graph, recorded to an MCAP bag.

Starts dynamics_node, a GNC executable (gnc_node by default), terrain_node (with
--terrain generated or --campaign) and recorder as separate processes from
<prefix>/lib/mars_lander/ on an isolated ROS domain (what `ros2 launch mars_lander
landing.launch.py` does on a real Jazzy install), waits for the landing to end, stops
everything, then evaluates the bag offline and prints the six observations, the verdict and
what happened to the commands. Bag: DIR/bag; logs, params and the dynamics' status: DIR/log.
"""
from __future__ import annotations

import argparse
import json
import os
import socket
import sys
from pathlib import Path
from typing import Any

from mars_lander_sim.cli.options import add_landing_options, check_output_dir, landing_from_options, parse_set

EPILOG = """exit codes (docs/reliability.md):
  0  the landing ran to its end, every command answered and applied (any verdict)
  2  bad input (one line), or the graph could not start
  3  missed commands: the GNC was silent or slow, the timeout policy was applied
  4  rejected commands: NaN, inf, negative or over-limit thrusts
  5  the GNC process exited during the landing
  6  aborted (--timeout-policy abort)
  7  diverged: the state became non-physical and the run was stopped
  8  a node failed (dynamics_node or recorder crashed; no usable status or bag)
several at once: the highest in the order 8 > 7 > 6 > 5 > 4 > 3."""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `graph` subcommand."""
    parser = subparsers.add_parser(
        "graph", help="run one landing as the ROS 2 node graph and record it",
        description=__doc__.split("\n\n")[1], epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    add_landing_options(parser, terrain_help="plane: the conditions' slope; generated: terrain_node's "
                        "random terrain (service patches); or a terrain file (.npz) loaded by dynamics_node")
    parser.add_argument("--gnc", default="gnc_node",
                        help="GNC executable: a name in lib/mars_lander/ or a path ('none': no GNC)")
    parser.add_argument("--gnc-set", action="append", default=[], metavar="KEY=VALUE",
                        help="a parameter of the GNC node, e.g. --gnc-set f_m2_n=150.0 (repeatable)")
    parser.add_argument("--terrain-seed", type=int, default=0, help="seed of the generated terrain")
    parser.add_argument("--terrain-preset", default="paper-lunar", help="terrain preset")
    parser.add_argument("--timeout-policy", choices=("zero", "hold", "abort"), default="zero",
                        help="what the dynamics does when a command is missing or malformed")
    parser.add_argument("--gnc-timeout", type=float, default=2.0,
                        help="wall seconds the dynamics waits for each command")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="ROS_DOMAIN_ID of the graph (default: $ROS_DOMAIN_ID if set, else a free one "
                        "in 1..100, reserved for the run as ros2's domain_coordinator does)")
    parser.add_argument("--record", required=True, metavar="DIR", help="output directory (new or empty)")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.set_defaults(func=run)


def graph_landing(args: argparse.Namespace) -> tuple[Any, dict[str, Any] | None, dict[str, Any] | None]:
    """(LandingSpec, terrain_node parameters or None, the campaign's record or None)."""
    from mars_lander_sim.common.errors import ConditionsError

    if args.campaign is not None or args.sample is not None:
        if args.terrain != "plane":
            raise ConditionsError("--campaign uses the campaign's terrain; drop --terrain")
        spec, row = landing_from_options(args, terrain="service")
        assert row is not None
        rec = {k: row["recorded"][k] for k in ("l_min_m", "h_min_m", "stable", "failure")}
        return spec, {"terrain_file": str(row["terrain_file"])}, rec
    if args.terrain == "generated":
        spec, _ = landing_from_options(args, terrain="service", site=(25.0, 25.0))
        c = spec.conditions
        return spec, {"seed": args.terrain_seed, "preset": args.terrain_preset,
                      "slope_deg": c.alpha_s_deg, "slope_azimuth_deg": c.beta_s_deg}, None
    spec, _ = landing_from_options(args)
    return spec, None, None


def _import_evaluation() -> None:
    """Import and build what evaluating the bag needs (run in a thread during the landing):
    the modules, the typestore, what opening an MCAP bag imports, and the criteria's compiled
    kernels (numba's cache loaded and its target initialised once per process: ~0.7 s)."""
    import importlib

    import mars_lander_sim.core.model.geometry  # noqa: F401
    import mars_lander_sim.core.obs_schema  # noqa: F401
    import mars_lander_sim.ros.bag_eval  # noqa: F401
    from mars_lander_sim.ros import bagio, cdrpack

    cdrpack.packers(bagio.typestore())  # the typestore (rosbags' stores, the .msg files): ~0.6 s
    for name in ("mcap.records", "mcap.stream_reader", "mcap.exceptions", "rosbags.serde.primitives", "zstandard"):
        try:  # what BagReader's first open imports (~0.5 s); a missing one fails later, not here
            importlib.import_module(name)
        except ImportError:
            pass
    try:
        _warm_criteria()
    except Exception:  # noqa: BLE001 - only a warm-up: evaluate_bag meets the same error and names it
        pass


def _warm_criteria() -> None:
    """The criteria's kernels called once with the argument types evaluate_bag gives them
    (C-contiguous float64 of the same ranks, so no second specialisation is compiled), on a
    1-sample, 2-instant trajectory; any failure here shows again, named, in the evaluation."""
    import numpy as np

    from mars_lander_sim.core import criteria_kernels as CK

    square = np.array([[1.0, 1.0, 0.0], [-1.0, 1.0, 0.0], [-1.0, -1.0, 0.0], [1.0, -1.0, 0.0]])
    CK.l_min(np.zeros((1, 2, 3)), np.ascontiguousarray(np.broadcast_to(square, (1, 2, 4, 3))), 1.0, 1.0)
    CK.max_last_axes(np.zeros((1, 2, 4)))
    CK.norm3_max(np.zeros((1, 2, 3)), 0.0)
    CK.rigid_points(np.zeros((1, 2, 3)), np.zeros((1, 2, 3, 3)), np.zeros((9, 3)))


#: domain_coordinator's convention (ROS 2 launch_testing, and test/conftest.py's ros_env): a
#: process holding TCP port PORT_BASE + id has reserved ROS_DOMAIN_ID id
DOMAIN_PORT_BASE = 32768


def reserve_domain_id(first: int | None = None) -> tuple[int, socket.socket]:
    """A ROS_DOMAIN_ID in 1..100 no other cooperating process holds, and the socket that holds
    it (keep it open for the run; closing it, or the process ending, frees the id). Searched
    from `first` (default: from the pid, so parallel runs rarely probe the same ids)."""
    from mars_lander_sim.common.errors import LanderError

    start = (os.getpid() if first is None else first - 1) % 100
    for k in range(100):
        domain = (start + k) % 100 + 1
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            sock.bind(("", DOMAIN_PORT_BASE + domain))
        except OSError:
            sock.close()
            continue
        return domain, sock
    raise LanderError("no free ROS_DOMAIN_ID in 1..100 (ports 32769-32868 all bound): pass --domain-id")


def _graph_domain(requested: int | None) -> tuple[int | None, socket.socket | None]:
    """(domain id for the graph, the socket reserving it or None): --domain-id, else
    $ROS_DOMAIN_ID (the user's choice, not reserved), else a free reserved one."""
    if requested is not None or os.environ.get("ROS_DOMAIN_ID", "").strip():
        return requested, None
    return reserve_domain_id()


def _started_as_the_cli() -> bool:
    """True when this process is the `mars-lander` command itself (not pytest or a caller of main())."""
    exe = Path(sys.argv[0]) if sys.argv and sys.argv[0] else Path()
    return exe.name == "mars-lander" or exe.resolve() == Path(__file__).with_name("main.py").resolve()


def _end_now(code: int) -> None:
    """End the `mars-lander graph` process without the interpreter's teardown (~1.5 s of module
    and numba clean-up at load 10): every output is written by now (the bag and logs are
    closed by their processes, the preload thread joined), so flush what is buffered and go.
    MARS_LANDER_FULL_EXIT=1 keeps the normal exit (e.g. for profilers that write at exit)."""
    if not _started_as_the_cli() or os.environ.get("MARS_LANDER_FULL_EXIT") == "1":
        return
    import logging

    logging.shutdown()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def run(args: argparse.Namespace) -> int:
    """Run the graph, evaluate its bag; the exit code says what happened (EPILOG)."""
    import threading

    from mars_lander_sim.common.errors import LanderError
    from mars_lander_sim.ros.exitcodes import EXIT_MEANING, EXIT_NODE_FAILED
    from mars_lander_sim.ros.graph import run_landing_graph

    if not args.gnc_timeout > 0:
        raise LanderError(f"--gnc-timeout must be > 0 s, got {args.gnc_timeout:g}")
    check_output_dir(args.record, "--record")
    spec, terrain, recorded = graph_landing(args)
    domain_id, reservation = _graph_domain(args.domain_id)
    # the offline evaluation's modules (the core, scipy) load while the nodes run, not before
    # they start nor after the landing: the CLI only waits on the processes meanwhile
    preload = threading.Thread(target=_import_evaluation, daemon=True)
    preload.start()
    try:
        result = run_landing_graph(
            spec, Path(args.record), gnc=None if args.gnc == "none" else args.gnc,
            gnc_params=parse_set(args.gnc_set), terrain_params=terrain, domain_id=domain_id,
            dynamics_extra={"timeout_policy": args.timeout_policy, "gnc_timeout_s": args.gnc_timeout})
    finally:
        if reservation is not None:  # the graph's processes have ended: the id is free again
            reservation.close()
    preload.join()
    from mars_lander_sim.core.obs_schema import observation_record
    from mars_lander_sim.ros import bag_eval

    code, problems = result.exit_code, result.problems()
    rec: dict[str, Any] | None = None
    obs = None
    try:
        assert result.bag is not None  # recorded: the caller checked
        obs = bag_eval.evaluate_bag(result.bag, spec.cfg)
        rec = observation_record(obs, 0)  # the one schema: l_min_m ... psi_deg, null if not finite
    except LanderError as err:
        problems.append(f"the bag cannot be evaluated: {' '.join(str(err).split())}")
        code = EXIT_NODE_FAILED
    summary = f"graph: {EXIT_MEANING[code]} (exit {code})" + (": " + "; ".join(problems) if problems else "")
    if args.json:
        out = {"bag": str(result.bag), "wall_s": result.wall_s, "returncodes": result.returncodes,
               "exit_code": code, "status": result.status, "problems": problems,
               "observations": rec}
        if recorded is not None:
            out["campaign_recorded"] = recorded
        print(json.dumps(out, indent=2, default=float))
    else:
        print(f"bag: {result.bag}  (graph wall time {result.wall_s:.1f} s, sim {spec.t_end:g} s)")
        if obs is not None:
            print("\n".join(obs.summary_lines(0)))
        if recorded is not None:
            print(f"campaign recorded: L_min {1e3 * recorded['l_min_m']:.0f} mm, H_min "
                  f"{1e3 * recorded['h_min_m']:.0f} mm, {'stable' if recorded['stable'] else recorded['failure']}")
        print(summary)
    if code:
        print(f"mars-lander: {summary}", file=sys.stderr)
    _end_now(code)
    return code
