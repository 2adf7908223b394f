#!/usr/bin/env python3
"""Benchmark: throughput of the ROS 2 node graph against the in-process landing, side by side.

Each round runs, one after the other on an isolated ROS domain (interleaved, so that the
machine's load hits every figure alike):

1. the in-process landing (``simulate()``, same spec);
2. the graph without the recorder (dynamics_node + gnc_node through ``Graph``);
3. the whole ``mars-lander graph`` command as a user runs it (a subprocess: CLI start-up, every
   node's start-up and discovery, the recorded landing, shutdown, the offline evaluation of
   the bag).

It prints per round and as medians: the lockstep loop's real-time factor (sim s per wall s,
from the dynamics node's own status: the loop only) without and with the recorder (the latter
from the command's run), the whole command's wall time and real-time factor, the in-process
time, and the loop's wall time by part per control period.

    python scripts/bench_graph.py [--case NAME] [--t-end S] [--rounds N]
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def _cli() -> list[str]:
    exe = shutil.which("mars-lander") or str(Path(sys.executable).parent / "mars-lander")
    return [exe]


def in_process(lg: Any) -> float:
    """Wall s of simulate() for the spec (the in-process landing)."""
    from mars_lander_sim.core.simulate import simulate

    t0 = time.perf_counter()
    simulate(lg.cfg, lg.conditions, lg.plane(), np.array([lg.site]), thrusters_on=lg.thrusters_on,
             t_end=lg.t_end)
    return time.perf_counter() - t0


def graph_no_record(lg: Any, tmp: Path, domain: int) -> dict[str, Any]:
    """The graph without recorder: the dynamics' status (loop_wall_s, end_t_s, timing) + wall."""
    from mars_lander_sim.ros.graph import Graph, dynamics_params, landing_nodes

    status = tmp / "status.json"
    graph = Graph(landing_nodes(dynamics_params(lg, status_file=str(status)), bag=None), tmp / "log",
                  domain_id=domain, timeout_s=max(600.0, 60 * lg.t_end))
    res = graph.run()
    if res.status is None or res.exit_code != 0:
        log = graph.log_path("dynamics_node").read_text(errors="replace")
        raise SystemExit(f"graph run failed: {res.returncodes}\n{log[-1500:]}")
    return {**res.status, "wall_s": res.wall_s}


def whole_command(case: str, t_end: float, tmp: Path, domain: int) -> dict[str, Any]:
    """`mars-lander graph --record` as a subprocess: its wall time and the dynamics' status."""
    rec = tmp / "run"
    cmd = [*_cli(), "graph", "--case", case, "--t-end", f"{t_end:g}", "--record", str(rec),
           "--domain-id", str(domain)]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=max(600.0, 60 * t_end))
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} exited {proc.returncode}:\n{proc.stdout[-1500:]}\n{proc.stderr[-1500:]}")
    status = json.loads((rec / "log" / "dynamics_status.json").read_text())
    return {**status, "wall_s": wall}


def per_period(timing: dict[str, float], periods: int) -> str:
    n = max(1, periods)
    return " / ".join(f"{k.removesuffix('_s')} {1e3 * v / n:.2f}" for k, v in timing.items())


def main(argv: list[str] | None = None) -> int:
    from mars_lander_sim.ros.graph import resolve_landing

    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("--case", default="near-tip")
    parser.add_argument("--t-end", type=float, default=10.0)
    parser.add_argument("--rounds", type=int, default=2, help="interleaved rounds (default 2)")
    args = parser.parse_args(argv)
    lg = resolve_landing(args.case, t_end=args.t_end)
    domain = int(os.environ.get("ROS_DOMAIN_ID", "") or (os.getpid() % 90 + 5))
    in_process(resolve_landing(args.case, t_end=0.2))  # compile / load the kernel first
    print(f"case {args.case}, t_end {lg.t_end:g} s, control period {lg.cfg.sim.control_period} s, "
          f"output step {lg.cfg.sim.output_dt} s, ROS_DOMAIN_ID {domain}, load {os.getloadavg()[0]:.1f}")
    rows: dict[str, list[float]] = {k: [] for k in ("inproc", "loop_norec", "loop_rec", "cmd_wall", "cmd_rtf")}
    for r in range(args.rounds):
        with tempfile.TemporaryDirectory() as tmp:
            ip = in_process(lg)
            nr = graph_no_record(lg, Path(tmp) / "norec", domain)
            wc = whole_command(args.case, lg.t_end, Path(tmp) / "cmd", domain)
        sim_t = float(wc["end_t_s"])
        vals = {"inproc": sim_t / ip, "loop_norec": float(nr["end_t_s"]) / nr["loop_wall_s"],
                "loop_rec": sim_t / wc["loop_wall_s"], "cmd_wall": wc["wall_s"], "cmd_rtf": sim_t / wc["wall_s"]}
        for k, v in vals.items():
            rows[k].append(v)
        print(f"round {r + 1}: sim {sim_t:g} s | in-process {ip:.2f} s ({vals['inproc']:.1f}x) | "
              f"loop, no recorder {nr['loop_wall_s']:.2f} s ({vals['loop_norec']:.2f}x, "
              f"{nr['missed']} missed) | loop, recorder {wc['loop_wall_s']:.2f} s ({vals['loop_rec']:.2f}x, "
              f"{wc['missed']} missed) | whole command {wc['wall_s']:.2f} s ({vals['cmd_rtf']:.2f}x) | "
              f"load {os.getloadavg()[0]:.1f}")
        print(f"  ms per control period, no recorder: {per_period(nr.get('timing', {}), nr['periods'])}; "
              f"recorder: {per_period(wc.get('timing', {}), wc['periods'])}")
    med = {k: statistics.median(v) for k, v in rows.items()}
    print(f"median of {args.rounds}: lockstep loop {med['loop_norec']:.2f}x without the recorder, "
          f"{med['loop_rec']:.2f}x with it; whole `mars-lander graph` {med['cmd_wall']:.2f} s wall = "
          f"{med['cmd_rtf']:.2f}x; in-process {med['inproc']:.1f}x real time")
    return 0


if __name__ == "__main__":
    sys.exit(main())
