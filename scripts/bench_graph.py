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

    python scripts/bench_graph.py [--case NAME] [--t-end S] [--rounds N] [--baseline DIR|REV]

``--baseline DIR``: a second source tree (e.g. ``git worktree add /work/scratch/base <rev>``)
measured in the same rounds, alternating with this one (its packages first on PYTHONPATH, for
this script and for every node process), so that before and after share the machine's load.
``--baseline REV`` (a git revision, not a directory): the same with a temporary worktree of
that revision, removed at the end. The node executables and the message package are this
tree's install/ (``make setup``) in both cases: only the Python sources differ.
The whole command's rows also give, per control period of its loop, each node's CPU and its
context switches (wake-ups, and preemptions) from /proc.
"""
from __future__ import annotations

import argparse
import itertools
import resource
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if "--tree" in sys.argv:  # a child measuring another source tree: import from it
    sys.path.insert(0, sys.argv[sys.argv.index("--tree") + 1])
else:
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


def _children_cpu() -> float:
    """CPU s (user + system) of every reaped descendant so far (node processes included)."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def graph_no_record(lg: Any, tmp: Path, domain: int) -> dict[str, Any]:
    """The graph without recorder: the dynamics' status (loop_wall_s, end_t_s, timing) + wall."""
    from mars_lander_sim.ros.graph import Graph, dynamics_params, landing_nodes

    status = tmp / "status.json"
    graph = Graph(landing_nodes(dynamics_params(lg, status_file=str(status)), bag=None), tmp / "log",
                  domain_id=domain, timeout_s=max(600.0, 60 * lg.t_end))
    cpu0 = _children_cpu()
    res = graph.run()
    cpu = _children_cpu() - cpu0
    if res.status is None or res.exit_code != 0:
        log = graph.log_path("dynamics_node").read_text(errors="replace")
        raise SystemExit(f"graph run failed: {res.returncodes}\n{log[-1500:]}")
    return {**res.status, "wall_s": res.wall_s, "cpu_s": cpu}


class NodeSampler(threading.Thread):
    """Every 20 ms: CPU s and context switches (all threads) of each node process whose command
    line names ``marker`` (the run's record dir), from /proc; Linux only (else no samples)."""

    def __init__(self, marker: str) -> None:
        super().__init__(daemon=True)
        self.marker, self.stop = marker, threading.Event()
        self.samples: list[tuple[float, dict[str, tuple[float, int, int]]]] = []
        self.tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100

    def scan(self) -> dict[str, tuple[float, int, int]]:
        out: dict[str, tuple[float, int, int]] = {}
        for pid in (p for p in os.listdir("/proc") if p.isdigit()):
            try:
                cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
                m = re.search(r"lib/mars_lander/(\w+) --ros-args", cmdline)
                if not m or self.marker not in cmdline:
                    continue
                fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
                vol = inv = 0
                for task in os.listdir(f"/proc/{pid}/task"):
                    text = Path(f"/proc/{pid}/task/{task}/status").read_text()
                    vol += int(re.search(r"^voluntary_ctxt_switches:\s+(\d+)", text, re.M).group(1))  # type: ignore[union-attr]
                    inv += int(re.search(r"^nonvoluntary_ctxt_switches:\s+(\d+)", text, re.M).group(1))  # type: ignore[union-attr]
                out[m.group(1)] = ((int(fields[11]) + int(fields[12])) / self.tick, vol, inv)
            except (OSError, AttributeError, IndexError, ValueError):
                continue
        return out

    def run(self) -> None:
        while not self.stop.is_set() and os.path.isdir("/proc"):
            self.samples.append((time.time(), self.scan()))
            self.stop.wait(0.02)

    def window(self, t0: float, t1: float) -> dict[str, tuple[float, int, int]]:
        """Per node: (CPU s, voluntary, involuntary context switches) between epoch t0 and t1."""
        if not self.samples:
            return {}
        a = min(self.samples, key=lambda s: abs(s[0] - t0))[1]
        b = min(self.samples, key=lambda s: abs(s[0] - t1))[1]
        zero = (0.0, 0, 0)
        return {n: (b[n][0] - a.get(n, zero)[0], b[n][1] - a.get(n, zero)[1], b[n][2] - a.get(n, zero)[2]) for n in b}


def whole_command(case: str, t_end: float, tmp: Path, domain: int) -> dict[str, Any]:
    """`mars-lander graph --record` as a subprocess: its wall time, the dynamics' status, and
    each node's CPU and context switches during the lockstep loop."""
    rec = tmp / "run"
    cmd = [*_cli(), "graph", "--case", case, "--t-end", f"{t_end:g}", "--record", str(rec),
           "--domain-id", str(domain)]
    sampler = NodeSampler(str(rec))
    sampler.start()
    t0, cpu0, epoch0 = time.perf_counter(), _children_cpu(), time.time()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=max(600.0, 60 * t_end))
    wall, cpu = time.perf_counter() - t0, _children_cpu() - cpu0
    sampler.stop.set()
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} exited {proc.returncode}:\n{proc.stdout[-1500:]}\n{proc.stderr[-1500:]}")
    status = json.loads((rec / "log" / "dynamics_status.json").read_text())
    tl = timeline(rec / "log", epoch0, status)
    nodes = sampler.window(epoch0 + tl["loop start"], epoch0 + tl["loop end"])
    return {**status, "wall_s": wall, "cpu_s": cpu, "timeline": tl, "nodes": nodes}


def timeline(log: Path, epoch0: float, status: dict[str, Any]) -> dict[str, float]:
    """Wall s after the command's launch of: each node up (its first log line), the loop's
    start and end (dynamics), the bag closed (recorder), from the nodes' log stamps."""
    def stamp(name: str, pattern: str) -> float:
        path = log / f"{name}.log"
        text = path.read_text(errors="replace") if path.is_file() else ""
        m = re.search(r"\[(\d+\.\d+)\] \[[^\]]+\]: " + pattern, text)
        return float(m.group(1)) - epoch0 if m else float("nan")

    end = stamp("dynamics_node", "run ended")
    return {"recorder up": stamp("recorder", "recording"), "gnc up": stamp("gnc", ".*ready"),
            "dynamics up": stamp("dynamics_node", "landing"), "loop start": end - status["loop_wall_s"],
            "loop end": end, "bag closed": stamp("recorder", "bag closed")}


def per_period(timing: dict[str, float], periods: int) -> str:
    n = max(1, periods)
    return " / ".join(f"{k.removesuffix('_s')} {1e3 * v / n:.2f}" for k, v in timing.items())


def one_round(case: str, t_end: float, domain: int) -> dict[str, Any]:
    """One set of measurements (this process's source tree)."""
    from mars_lander_sim.ros.graph import resolve_landing

    lg = resolve_landing(case, t_end=t_end)
    in_process(resolve_landing(case, t_end=0.2))  # compile / load the kernel first
    with tempfile.TemporaryDirectory() as tmp:
        ip = in_process(lg)
        nr = graph_no_record(lg, Path(tmp) / "norec", domain)
        wc = whole_command(case, lg.t_end, Path(tmp) / "cmd", domain)
    sim_t = float(wc["end_t_s"])
    return {"sim_t": sim_t, "inproc_s": ip, "norec": nr, "cmd": wc, "load": os.getloadavg()[0],
            "control_period": lg.cfg.sim.control_period, "output_dt": lg.cfg.sim.output_dt,
            "inproc": sim_t / ip, "loop_norec": float(nr["end_t_s"]) / nr["loop_wall_s"],
            "loop_rec": sim_t / wc["loop_wall_s"], "cmd_wall": wc["wall_s"], "cmd_rtf": sim_t / wc["wall_s"],
            "cpu_norec": nr["cpu_s"], "cpu_cmd": wc["cpu_s"]}


def run_child(tree: Path, args: argparse.Namespace, domain: int) -> dict[str, Any]:
    """one_round in a fresh interpreter importing from ``tree`` (children too: PYTHONPATH)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(tree), *[p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]])
    cmd = [sys.executable, str(Path(__file__).resolve()), "--tree", str(tree), "--case", args.case,
           "--t-end", f"{args.t_end:g}", "--domain-id", str(domain)]
    with tempfile.TemporaryDirectory() as cwd:
        proc = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=1800)
    if proc.returncode != 0:
        raise SystemExit(f"measuring {tree} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    return dict(json.loads(proc.stdout.strip().splitlines()[-1]))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("--case", default="near-tip")
    parser.add_argument("--t-end", type=float, default=10.0)
    parser.add_argument("--rounds", type=int, default=2, help="interleaved rounds (default 2)")
    parser.add_argument("--baseline", default=None, help="another source tree or a git revision, measured alternately")
    parser.add_argument("--tree", type=Path, default=None, help=argparse.SUPPRESS)  # child mode
    parser.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: from the pid)")
    args = parser.parse_args(argv)
    if args.tree is not None:
        print(json.dumps(one_round(args.case, args.t_end, args.domain_id), default=float))
        return 0
    if args.domain_id is not None:
        return measure(args, args.domain_id)
    import domain_coordinator  # reserve a ROS_DOMAIN_ID no other session uses meanwhile (as the tests do)

    start = itertools.count(os.getpid() % 100)
    with domain_coordinator.domain_id(lambda: next(start) % 100 + 1) as domain:
        return measure(args, int(domain))


def measure(args: argparse.Namespace, domain: int) -> int:
    """The interleaved rounds on ``domain``; prints each and the medians."""
    if args.baseline and not Path(args.baseline).is_dir():
        with tempfile.TemporaryDirectory(prefix="bench-graph-") as tmp:
            tree = Path(tmp) / "tree"
            subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(tree), args.baseline],
                           check=True, capture_output=True)
            try:
                return measure(argparse.Namespace(**{**vars(args), "baseline": str(tree)}), domain)
            finally:
                subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(tree)],
                               capture_output=True)
    trees = [("this", REPO)] + ([("baseline", Path(args.baseline).resolve())] if args.baseline else [])
    rows: dict[str, list[dict[str, Any]]] = {name: [] for name, _ in trees}
    print(f"case {args.case}, t_end {args.t_end:g} s, ROS_DOMAIN_ID {domain}; trees: "
          + ", ".join(f"{n} = {t}" for n, t in trees))
    for r in range(args.rounds):
        for name, tree in trees:
            v = run_child(tree, args, domain)
            rows[name].append(v)
            nr, wc = v["norec"], v["cmd"]
            print(f"round {r + 1} {name:8s}: sim {v['sim_t']:g} s | in-process {v['inproc_s']:.2f} s "
                  f"({v['inproc']:.1f}x) | loop, no recorder {nr['loop_wall_s']:.2f} s ({v['loop_norec']:.2f}x, "
                  f"{nr['missed']} missed) | loop, recorder {wc['loop_wall_s']:.2f} s ({v['loop_rec']:.2f}x, "
                  f"{wc['missed']} missed) | whole command {wc['wall_s']:.2f} s ({v['cmd_rtf']:.2f}x) | "
                  f"load {v['load']:.1f}")
            print(f"  CPU s of all processes: graph without recorder {v['cpu_norec']:.2f}, whole command "
                  f"{v['cpu_cmd']:.2f}; whole command, s after launch: "
                  + ", ".join(f"{k} {x:.2f}" for k, x in wc["timeline"].items()) + f", exit {wc['wall_s']:.2f}")
            print(f"  ms per control period, no recorder: {per_period(nr.get('timing', {}), nr['periods'])}; "
                  f"recorder: {per_period(wc.get('timing', {}), wc['periods'])}")
            n = max(1, wc["periods"])
            print("  whole command's loop, per control period: " + "; ".join(
                f"{name} CPU {1e3 * c / n:.2f} ms, wake-ups {v / n:.1f} (+{i / n:.1f} preempted)"
                for name, (c, v, i) in sorted(wc.get("nodes", {}).items())))
    for name, _ in trees:
        med = {k: statistics.median(v[k] for v in rows[name])
               for k in ("loop_norec", "loop_rec", "cmd_wall", "cmd_rtf", "inproc", "cpu_norec", "cpu_cmd")}
        print(f"median of {args.rounds}, {name}: lockstep loop {med['loop_norec']:.2f}x without the recorder, "
              f"{med['loop_rec']:.2f}x with it; whole `mars-lander graph` {med['cmd_wall']:.2f} s wall = "
              f"{med['cmd_rtf']:.2f}x; in-process {med['inproc']:.1f}x real time; CPU s (all processes) "
              f"{med['cpu_norec']:.1f} without the recorder, {med['cpu_cmd']:.1f} whole command")
    return 0


if __name__ == "__main__":
    sys.exit(main())
