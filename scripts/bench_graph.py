#!/usr/bin/env python3
"""Benchmark: throughput of the ROS 2 node graph, in simulated seconds per wall second.

Runs one 10 s landing (default case near-tip, GNC gnc_node at its default rate, the paper's
1 ms output step, recorded to an MCAP bag) as separate processes on an isolated domain, and
prints the lockstep loop's throughput (from the dynamics node's own timing, excluding start-up)
and the whole run's (start-up, discovery, shutdown included), beside the in-process run.

    python scripts/bench_graph.py [--case NAME] [--t-end S] [--no-record]
"""
from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def main(argv: list[str] | None = None) -> int:
    from mars_lander_sim.ros.graph import Graph, dynamics_params, landing_nodes, resolve_landing
    from mars_lander_sim.core.simulate import simulate

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--case", default="near-tip")
    parser.add_argument("--t-end", type=float, default=10.0)
    parser.add_argument("--no-record", action="store_true", help="run without the recorder")
    args = parser.parse_args(argv)
    lg = resolve_landing(args.case, t_end=args.t_end)
    t0 = time.perf_counter()
    simulate(lg.cfg, lg.conditions, lg.plane(), np.array([lg.site]),
             thrusters_on=lg.thrusters_on, t_end=lg.t_end)
    inproc = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        bag = None if args.no_record else Path(tmp) / "bag"
        status = Path(tmp) / "status.json"
        graph = Graph(landing_nodes(dynamics_params(lg, status_file=str(status)), bag=bag), Path(tmp) / "log",
                      timeout_s=max(600.0, 60 * args.t_end))
        res = graph.run()
        log = graph.log_path("dynamics_node").read_text(errors="replace")
        timing = json.loads(status.read_text()).get("timing", {}) if status.is_file() else {}
    m = re.search(r"run ended at t=([\d.]+) s .*?(\d+) missed commands, .*?([\d.]+) s wall", log)
    if not m or res.returncodes.get("dynamics_node") != 0:
        print(f"graph run failed: {res.returncodes}\n{log[-1500:]}", file=sys.stderr)
        return 1
    sim_t, missed, loop_wall = float(m.group(1)), int(m.group(2)), float(m.group(3))
    print(f"case {args.case}, {sim_t:g} s landing, control period {lg.cfg.sim.control_period} s, "
          f"output step {lg.cfg.sim.output_dt} s, recorder {'off' if bag is None else 'on'}")
    print(f"graph lockstep loop: {loop_wall:.2f} s wall -> {sim_t / loop_wall:.2f} sim s per wall s "
          f"({missed} missed commands)")
    print(f"graph whole run (start-up + shutdown): {res.wall_s:.2f} s wall -> "
          f"{sim_t / res.wall_s:.2f} sim s per wall s")
    if timing:
        n = max(1, round(sim_t / lg.cfg.sim.control_period))
        print("lockstep loop by part, ms per control period: " + ", ".join(
            f"{k.removesuffix('_s')} {1e3 * v / n:.2f}" for k, v in timing.items()))
    print(f"in-process simulate(): {inproc:.2f} s wall -> {sim_t / inproc:.2f} sim s per wall s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
