"""`mars-lander graph`: one landing as the ROS 2 node graph, recorded to an MCAP bag.

Starts dynamics_node, a GNC executable (gnc_node by default), terrain_node (with
--terrain generated) and recorder as separate processes from <prefix>/lib/mars_lander/ on an
isolated ROS domain (what `ros2 launch mars_lander landing.launch.py` does on a real Jazzy
install), waits for the landing to end, stops everything, then evaluates the bag offline and
prints the six observations and the verdict. Bag: DIR/bag; logs and params: DIR/log.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from mars_lander_sim.core.conditions import CLI_FLAGS, FIELDS, UNITS


def add_landing_arguments(parser: argparse.ArgumentParser) -> None:
    """The landing options of `mars-lander land`: --case, conditions, thrusters, config."""
    parser.add_argument("--case", default="", help="named case of config/cases.yaml")
    group = parser.add_argument_group("landing conditions (override the case's; Section 3.1)")
    for f in FIELDS:
        group.add_argument(CLI_FLAGS[f], dest=f, type=float, default=None,
                           metavar=UNITS[f].upper().replace("/", "_"), help=f"{f} in {UNITS[f]}")
    thr = parser.add_mutually_exclusive_group()
    thr.add_argument("--thrusters", dest="thrusters", action="store_true", default=None,
                     help="attitude thrusters on (default: the case's setting, else on)")
    thr.add_argument("--no-thrusters", dest="thrusters", action="store_false",
                     help="attitude thrusters off")
    parser.add_argument("--t-end", type=float, default=0.0, help="end time, s (0: config sim.t_end)")
    parser.add_argument("--config", default="", help="lander config YAML (default config/lander.yaml)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="dotted lander-config override, e.g. sim.output_dt=0.01 (repeatable)")
    parser.add_argument("--site", type=float, nargs=2, default=None, metavar=("X", "Y"),
                        help="landing site, m (default 0 0; 25 25 on generated terrain)")


def landing_from_args(args: argparse.Namespace, site: tuple[float, float] = (0.0, 0.0),
                      terrain: str = "plane") -> Any:
    """The Landing the options describe (resolved by mars_lander_sim.core.landing)."""
    import yaml

    from mars_lander_sim.common.errors import ConfigError
    from mars_lander_sim.ros.graph import resolve_landing

    overrides: dict[str, Any] = {}
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"--set expects KEY=VALUE, got {item!r}")
        overrides[key.strip()] = yaml.safe_load(value)
    cond = {f: getattr(args, f) for f in FIELDS if getattr(args, f) is not None}
    return resolve_landing(args.case, cond, args.config, overrides, args.thrusters, args.t_end,
                           tuple(args.site) if args.site else site, terrain)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `graph` subcommand."""
    parser = subparsers.add_parser(
        "graph", help="run one landing as the ROS 2 node graph and record it",
        description=__doc__.split("\n\n")[1])
    add_landing_arguments(parser)
    parser.add_argument("--gnc", default="gnc_node",
                        help="GNC executable: a name in lib/mars_lander/ or a path ('none': no GNC)")
    parser.add_argument("--terrain", default="plane",
                        help="plane: the conditions' slope; generated: terrain_node's random "
                             "terrain (service patches); or a terrain file (.npz)")
    parser.add_argument("--terrain-seed", type=int, default=0, help="seed of the generated terrain")
    parser.add_argument("--terrain-preset", default="paper-lunar", help="terrain preset")
    parser.add_argument("--timeout-policy", choices=("zero", "hold", "abort"), default="zero",
                        help="what the dynamics does when a command is missing or malformed")
    parser.add_argument("--gnc-timeout", type=float, default=2.0,
                        help="wall seconds the dynamics waits for each command")
    parser.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: free)")
    parser.add_argument("--campaign", metavar="DIR",
                        help="re-run one sample of a campaign run directory (with --sample): its "
                             "conditions, site, lander and t_end; terrain_node serves DIR/terrain.npz")
    parser.add_argument("--sample", type=int, metavar="K", help="the campaign sample index to re-run")
    parser.add_argument("--record", required=True, metavar="DIR", help="output directory (new)")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the graph, evaluate its bag; exit 0."""
    from mars_lander_sim.ros import bag_eval, bagio
    from mars_lander_sim.ros.graph import run_landing_graph

    recorded = None
    if args.campaign is not None or args.sample is not None:
        from mars_lander_sim.campaign.replay import sample_from_options  # pyarrow: only when asked

        landing, terrain, recorded = campaign_landing(
            args, sample_from_options(args.campaign, args.sample, args.case, args.thrusters))
    else:
        landing, terrain = _landing_and_terrain(args)
    result = run_landing_graph(
        landing, Path(args.record), gnc=None if args.gnc == "none" else args.gnc,
        terrain_params=terrain, domain_id=args.domain_id,
        dynamics_extra={"timeout_policy": args.timeout_policy, "gnc_timeout_s": args.gnc_timeout})
    obs = bag_eval.evaluate_bag(result.bag, landing.cfg)
    rec = obs.as_records()[0]
    if args.json:
        out = {"bag": str(result.bag), "wall_s": result.wall_s, "returncodes": result.returncodes,
               "observations": rec}
        if recorded is not None:
            out["campaign_recorded"] = recorded
        print(json.dumps(out, indent=2, default=float))
    else:
        print(f"bag: {result.bag}  (graph wall time {result.wall_s:.1f} s, "
              f"sim {landing.t_end:g} s)")
        print("\n".join(obs.summary_lines(0)))
        if recorded is not None:
            print(f"campaign recorded: L_min {1e3 * recorded['l_min_m']:.0f} mm, H_min "
                  f"{1e3 * recorded['h_min_m']:.0f} mm, {'stable' if recorded['stable'] else recorded['failure']}")
    return 0


def campaign_landing(args: argparse.Namespace, inp: dict[str, Any]) -> tuple[Any, dict[str, Any], dict[str, Any]]:
    """(Landing, terrain_node parameters, recorded outcome) of the campaign sample ``inp``
    (campaign.replay.sample_from_options); the explicit options (conditions, --site, --t-end, --config)
    override the sample's."""
    from mars_lander_sim.common.errors import ConditionsError

    if args.terrain != "plane":
        raise ConditionsError("--campaign uses the campaign's terrain; drop --terrain")
    if inp.get("extensions"):
        raise ConditionsError(f"the campaign ran model extensions ({inp['extensions']}), which the graph's "
                              "dynamics_node does not load; re-run it with mars-lander land --campaign")
    for f in FIELDS:
        if getattr(args, f) is None:
            setattr(args, f, float(inp["conditions"][f]))
    args.thrusters = inp["thrusters_on"]
    if not args.t_end:
        args.t_end = float(inp["t_end_s"])
    if not args.config and inp["lander_config"]:
        args.config = str(inp["lander_config"])
    terrain_file = str(inp["terrain_file"])
    landing = landing_from_args(args, tuple(inp["site_xy"]), terrain_file)
    rec = {k: inp["recorded"][k] for k in ("l_min_m", "h_min_m", "stable", "failure")}
    return landing, {"terrain_file": terrain_file}, rec


def _landing_and_terrain(args: argparse.Namespace) -> tuple[Any, dict[str, Any] | None]:
    generated = args.terrain == "generated"
    landing = landing_from_args(args, (25.0, 25.0) if generated else (0.0, 0.0),
                                "plane" if generated else args.terrain)
    terrain = None
    if generated:
        c = landing.conditions
        terrain = {"seed": args.terrain_seed, "preset": args.terrain_preset,
                   "slope_deg": c.alpha_s_deg, "slope_azimuth_deg": c.beta_s_deg}
    return landing, terrain
