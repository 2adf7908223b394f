#!/usr/bin/env python3
"""Benchmark a paired Monte Carlo campaign: wall time, landings per second, peak memory.

Usage: scripts/bench_campaign.py [SAMPLES] [--workers N] [--batch-size N] [--out DIR]
       [--no-report] [--baseline] [--against TREE [--rounds R]] [--profile]

Runs SAMPLES samples (default 1500) with the thrusters on and the same samples off, from an
empty run directory (a temporary one unless --out is given; an existing --out resumes, and
only the landings computed now are counted). Peak memory is the maximum resident set size of
this process and of its largest worker (resource.getrusage, RUSAGE_SELF / RUSAGE_CHILDREN).
The report (report.md with its figures) is written and timed too, unless --no-report: the
issue-13 target (2 x 1500 in <= 40 s) counts start-up, terrain, Parquet and the report.

Printed: wall time (runner; and the whole command from this process's start), landings per
second, CPU seconds per landing, peak memory, the CPU breakdown by part (kernel,
observations, control, patches and set-up, trajectory, terrain, start-up, Parquet, report,
other), summed over every process (mars_lander_sim.campaign.runner.RunSummary.times), and the
idle core-seconds (cpus x wall - CPU: start-up, the tail, the serial report, or other jobs).
The CPU includes the forkserver and the workers forked from it, which are not children of
this process (RunSummary.detached_cpu_s, read from /proc; docs/performance.md, "Campaign
overheads, session 5").

--against TREE: the same campaign with the code of another checkout TREE (e.g. a
`git worktree add --detach /tmp/old <commit>`), each run a fresh process, alternated
(old, new, old, new ... for --rounds R), at the same machine load: the wall and CPU ratios
and whether the two tables' observations are identical.

--baseline: first run the same campaign with the numerics before issue 13 (explicit gear,
sim.dt 2e-4 s, impact window 1 s, pow(); a temporary copy of config/lander.yaml), then the
current one, in this one run, and print the wall-time ratio and the largest change of each
observation between the two (both runs see the same machine load, one after the other).
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

_T_START = time.perf_counter()
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mars_lander_sim.campaign.config import load_campaign_config  # noqa: E402
from mars_lander_sim.campaign.runner import run_campaign  # noqa: E402


def _cpu() -> float:
    """CPU seconds of this process and its finished children so far."""
    ru_self = resource.getrusage(resource.RUSAGE_SELF)
    ru_child = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru_self.ru_utime + ru_self.ru_stime + ru_child.ru_utime + ru_child.ru_stime


#: profile groups: (label, substrings of "file:function" of the functions whose own time counts)
GROUPS = (("kernel (numba step)", ("kernel.py:",)), ("terrain patches / queries", ("features.py", "surface.py")),
          ("observations (criteria)", ("criteria.py", "criteria_kernels.py")), ("attitude sensing (frames, scipy)", ("frames.py", "_rotation")),
          ("trajectory phases", ("trajectory.py",)))


def _profile(n: int) -> int:
    """cProfile one batch of n samples per arm (in-process, after a warm-up batch of one), and
    the CPU seconds by part of the same batches (engine.run_task_timed)."""
    import cProfile
    import pstats

    from mars_lander_sim.campaign.config import config_hash
    from mars_lander_sim.campaign.engine import RunSpec, Task, _context, run_task_timed

    cfg = load_campaign_config(None, samples=n, workers=1, batch_size=n)
    spec = RunSpec(cfg, config_hash(cfg, {}, {}))
    _context(spec)
    run_task_timed(spec, Task(True, (0,)))  # kernel cache, terrain
    prof = cProfile.Profile()
    parts: dict[str, float] = {}
    t0, c0, s0 = time.perf_counter(), time.process_time(), os.times().system
    prof.enable()
    for on in (True, False):
        for key, dt in run_task_timed(spec, Task(on, tuple(range(n))))[1].items():
            parts[key] = parts.get(key, 0.0) + dt
    prof.disable()
    wall, cpu, sys_cpu = time.perf_counter() - t0, time.process_time() - c0, os.times().system - s0
    st = pstats.Stats(prof)
    own: dict[str, float] = {}
    other: list[tuple[float, str]] = []
    total = 0.0
    for (file, _, func), (_, _, tt, _, _) in st.stats.items():  # type: ignore[attr-defined]
        key = f"{Path(file).name}:{func}"
        total += tt
        label = next((g for g, subs in GROUPS if any(x in key for x in subs)), "other")
        own[label] = own.get(label, 0.0) + tt
        if label == "other":
            other.append((tt, key))
    print(f"profile of 2 x {n} landings in one process: {wall:.1f} s wall, {wall / (2 * n):.3f} s per landing; "
          f"CPU {cpu:.1f} s (system {sys_cpu:.1f} s), load average {os.getloadavg()[0]:.1f}, numpy huge pages "
          f"{'on' if os.environ.get('MARS_LANDER_NUMPY_HUGEPAGES') == '1' else 'off'}")
    for label, t in sorted(own.items(), key=lambda kv: -kv[1]):
        print(f"  {label:36s} {t:7.2f} s  {100 * t / total:5.1f} %")
    print("  largest in 'other': " + ", ".join(f"{k} {t:.2f} s" for t, k in sorted(other, reverse=True)[:5]))
    print("CPU by part (profiler overhead included): " + ", ".join(
        f"{k} {v:.2f} s ({1e3 * v / (2 * n):.1f} ms per landing)" for k, v in sorted(parts.items(), key=lambda kv: -kv[1])))
    return 0


#: sim settings of config/lander.yaml before issue 13
OLD_SIM = {"dt": 2.0e-4, "impact_window": 1.0, "integrator": "explicit", "contact_power": "pow",
           "recontact_hold": 0.0}


def _compare(a: Any, b: Any, name: str = "baseline") -> None:
    """Largest change of each observation (mm, deg, %) and the verdict flips between two tables
    (`name` is the first one's), and whether every observation is bit for bit the same."""
    import numpy as np

    from mars_lander_sim.campaign.table import normalise

    def cols(t: Any) -> dict[str, Any]:
        d = normalise(t).to_pydict()  # a baseline from before the one schema gets its columns renamed
        order = np.lexsort((np.asarray(d["sample"]), np.asarray(d["thrusters_on"])))
        return {k: np.asarray(v)[order] for k, v in d.items()}

    ca, cb = cols(a), cols(b)
    parts = []
    for key, scale, unit in (("l_min_m", 1e3, "mm"), ("h_min_m", 1e3, "mm"), ("alpha_e_max_deg", 1.0, "deg"),
                             ("d_s_max_m", 1e3, "mm"), ("psi_deg", 1.0, "deg")):
        parts.append(f"{key} {np.nanmax(np.abs(cb[key] - ca[key])) * scale:.3g} {unit}")
    rel = np.abs(cb["a_max_m_s2"] - ca["a_max_m_s2"]) / np.abs(ca["a_max_m_s2"])
    parts.append(f"a_max_m_s2 {np.nanmax(rel) * 100:.3g} %")
    flip = ca["failure"] != cb["failure"]
    detail = ", ".join(f"sample {s} {'on' if t else 'off'} {x} -> {y}" for s, t, x, y in
                       zip(ca["sample"][flip], ca["thrusters_on"][flip], ca["failure"][flip], cb["failure"][flip]))
    same = all(np.array_equal(ca[k], cb[k], equal_nan=True) for k in
               ("l_min_m", "h_min_m", "alpha_e_max_deg", "d_s_max_m", "psi_deg", "a_max_m_s2"))
    print(f"bit for bit the same observations as the {name}: {'yes' if same else 'no'}")
    print(f"largest change against the {name}: {', '.join(parts)}; verdict flips: {int(flip.sum())} of "
          f"{len(ca['failure'])}" + (f" ({detail})" if detail else ""))


#: breakdown lines: (label, keys of RunSummary.times summed into it)
PARTS = (("kernel (compiled step, patch re-centring)", ("kernel",)),
         ("observations (criteria)", ("observations",)),
         ("control (attitude sensing, GNC law)", ("control",)),
         ("patches and set-up (Stepper: state, patches, outputs)", ("setup",)),
         ("trajectory (outputs, phases)", ("trajectory",)),
         ("terrain (Algorithm 1: parent and each worker)", ("terrain", "prepare_terrain")),
         ("start-up (forkserver warm-up, worker imports, configs)",
          ("startup", "imports", "config", "prepare_config", "forkserver")),
         ("Parquet (parts, consolidation, run files)", ("parquet_parts", "parquet_consolidate", "prepare_files")),
         ("report", ("report",)))


def _breakdown(times: dict[str, float], cpu: float, landings: int) -> None:
    """Print the CPU seconds by part (all processes), per landing and as a share of `cpu`."""
    print(f"breakdown, CPU s of every process (total {cpu:.1f} s = {1e3 * cpu / max(landings, 1):.1f} ms per landing):")
    known = 0.0
    for label, keys in PARTS + (("bench start-up (this process's imports)", ("bench_startup",)),):
        t = sum(times.get(k, 0.0) for k in keys)
        known += t
        print(f"  {label:56s} {t:8.2f} s {1e3 * t / max(landings, 1):7.2f} ms {100 * t / max(cpu, 1e-9):5.1f} %")
    rest = cpu - known
    print(f"  {'other (spawn, pickling, pool, exit; not timed by part)':56s} {rest:8.2f} s "
          f"{1e3 * rest / max(landings, 1):7.2f} ms {100 * rest / max(cpu, 1e-9):5.1f} %")


#: run one campaign in a fresh process with the code of the tree in its working directory
_TREE_RUN = r"""
import json, os, resource, sys, tempfile, time
sys.path.insert(0, os.getcwd())
t0 = time.perf_counter()
from mars_lander_sim.campaign.config import load_campaign_config
from mars_lander_sim.campaign.runner import run_campaign
a = json.loads(sys.argv[1])
cfg = load_campaign_config(None, samples=a["samples"], workers=a["workers"], batch_size=a["batch_size"])
with tempfile.TemporaryDirectory(prefix="bench_against_") as d:
    t1 = time.perf_counter()
    s = run_campaign(cfg, d, progress=False)
    t2 = time.perf_counter()
    if a["report"]:
        from mars_lander_sim.campaign.report import write_report
        write_report(d, cfg, s.table)
    t3 = time.perf_counter()
    import pyarrow.parquet as pq
    pq.write_table(s.table, a["table"])
ru, rc = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
print("BENCH " + json.dumps({"wall": t3 - t0, "runner": t2 - t1, "report": t3 - t2, "computed": s.computed,
      "cpu": ru.ru_utime + ru.ru_stime + rc.ru_utime + rc.ru_stime + getattr(s, "detached_cpu_s", 0.0),
      "worker_mb": max(rc.ru_maxrss / 1024, getattr(s, "worker_max_rss_mb", 0.0)),
      "parent_mb": ru.ru_maxrss / 1024}))
"""


def _against(tree: Path, args: argparse.Namespace) -> int:
    """Alternate the campaign with the code of `tree` (old) and of this checkout (new), each in a
    fresh process; print each run, the ratios of the medians and the tables' differences."""
    import json
    import statistics
    import subprocess

    import pyarrow.parquet as pq

    here = Path(__file__).resolve().parents[1]
    cfg = load_campaign_config(None, samples=args.samples, workers=args.workers, batch_size=args.batch_size)
    res: dict[str, list[dict[str, float]]] = {"old": [], "new": []}
    tables: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="bench_against_tables_") as td:
        for r in range(args.rounds):
            for tag, root in (("old", tree), ("new", here)):
                arg = {"samples": cfg.samples, "workers": cfg.workers, "batch_size": cfg.batch_size,
                       "report": not args.no_report, "table": str(Path(td) / f"{tag}.parquet")}
                load = os.getloadavg()[0]
                proc = subprocess.run([sys.executable, "-c", _TREE_RUN, json.dumps(arg)], cwd=root,
                                      capture_output=True, text=True, check=False)
                line = next((x for x in proc.stdout.splitlines() if x.startswith("BENCH ")), None)
                if proc.returncode != 0 or line is None:
                    print(f"{tag} ({root}) failed:\n{proc.stderr[-2000:]}")
                    return 1
                d = json.loads(line[6:])
                d["load"] = load
                res[tag].append(d)
                print(f"round {r + 1} {tag:3s} ({root}): wall {d['wall']:.1f} s (runner {d['runner']:.1f}, report "
                      f"{d['report']:.1f}), {d['computed'] / d['wall']:.2f} landings/s, CPU {d['cpu']:.1f} s = "
                      f"{d['cpu'] / d['computed']:.3f} s per landing, largest worker {d['worker_mb']:.0f} MB, "
                      f"load {load:.1f}", flush=True)
                tables[tag] = pq.read_table(Path(td) / f"{tag}.parquet")
    med = {t: {k: statistics.median(x[k] for x in v) for k in ("wall", "cpu", "worker_mb")} for t, v in res.items()}
    print(f"old / new (medians of {args.rounds} rounds): wall x{med['old']['wall'] / med['new']['wall']:.2f}, "
          f"CPU x{med['old']['cpu'] / med['new']['cpu']:.2f}, largest worker "
          f"{med['old']['worker_mb']:.0f} -> {med['new']['worker_mb']:.0f} MB")
    _compare(tables["old"], tables["new"], "old tree")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print one `key: value` line per figure."""
    cpu_start = time.process_time()  # this process's imports so far (numpy, pyarrow, the runner)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("samples", nargs="?", type=int, default=1500)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--batch-size", type=int, default=None)
    ap.add_argument("--out", default=None)
    ap.add_argument("--no-report", action="store_true", help="do not write (and time) report.md")
    ap.add_argument("--report", action="store_true", help=argparse.SUPPRESS)  # the default now
    ap.add_argument("--baseline", action="store_true", help="also run the pre-issue-13 numerics, side by side")
    ap.add_argument("--against", type=Path, default=None, metavar="TREE",
                    help="alternate with the code of another checkout TREE, fresh processes, and compare")
    ap.add_argument("--rounds", type=int, default=2, help="--against: rounds of (old, new)")
    ap.add_argument("--profile", action="store_true",
                    help="instead: cProfile one in-process batch of SAMPLES per arm and print where the time goes")
    args = ap.parse_args(argv)
    if args.profile:
        return _profile(args.samples)
    if args.against is not None:
        return _against(args.against.resolve(), args)
    cfg = load_campaign_config(None, samples=args.samples, workers=args.workers,
                               batch_size=args.batch_size)
    base_table = None
    if args.baseline:
        with tempfile.TemporaryDirectory(prefix="bench_baseline_") as tmpd:
            lander = Path(tmpd) / "lander.yaml"
            data = yaml.safe_load((Path(__file__).resolve().parents[1] / "config" / "lander.yaml").read_text())
            data["sim"].update(OLD_SIM)
            lander.write_text(yaml.safe_dump(data))
            bcfg = load_campaign_config(None, samples=args.samples, workers=args.workers,
                                        batch_size=args.batch_size, lander_config=str(lander))
            t0 = time.perf_counter()
            bsum = run_campaign(bcfg, Path(tmpd) / "run", progress=False)
            base_wall = time.perf_counter() - t0
            base_table = bsum.table
        print(f"baseline (pre-issue-13 numerics): wall time {base_wall:.1f} s, "
              f"{bsum.computed / base_wall:.2f} landings per second")
    tmp = None
    out = args.out
    if out is None:
        tmp = tempfile.TemporaryDirectory(prefix="bench_campaign_")
        out = tmp.name
    cpu0 = _cpu()
    t0 = time.perf_counter()
    summary = run_campaign(cfg, out, progress=sys.stderr.isatty())
    wall = time.perf_counter() - t0
    times = dict(summary.times)
    report_wall = report_detached = 0.0
    if summary.table is not None and not args.no_report:
        from mars_lander_sim.campaign.report import write_report

        from mars_lander_sim.campaign.runner import forkserver_cpu

        tr, t1, fs0 = time.process_time(), time.perf_counter(), forkserver_cpu()
        path = write_report(out, cfg, summary.table)
        report_wall = time.perf_counter() - t1
        report_detached = forkserver_cpu() - fs0  # figures drawn in processes forked from the forkserver
        times["report"] = time.process_time() - tr + report_detached
        print(f"report: {path} ({report_wall:.1f} s wall)")
    ru_self = resource.getrusage(resource.RUSAGE_SELF)
    ru_child = resource.getrusage(resource.RUSAGE_CHILDREN)
    self_mb = ru_self.ru_maxrss / 1024.0
    child_mb = max(ru_child.ru_maxrss / 1024.0, summary.worker_max_rss_mb)
    # the forkserver and its workers are not this process's children: their CPU comes from
    # /proc (runner.RunSummary.detached_cpu_s)
    cpu = _cpu() - cpu0 + summary.detached_cpu_s + report_detached
    times["bench_startup"] = cpu_start
    times["forkserver"] = summary.forkserver_cpu_s
    total = wall + report_wall
    print(f"samples per arm: {cfg.samples} (paired: {cfg.paired}), workers: {cfg.workers}, "
          f"batch size: {cfg.batch_size}, cpus: {os.cpu_count()}, load average {os.getloadavg()[0]:.1f}")
    print(f"landings computed: {summary.computed} (resumed {summary.reused})")
    print(f"wall time: {total:.1f} s (campaign {wall:.1f} s incl. set-up and Parquet, report {report_wall:.1f} s; "
          f"from the script's imports {time.perf_counter() - _T_START:.1f} s)")
    print(f"landings per second: {summary.computed / total:.2f}")
    print(f"peak memory: parent {self_mb:.0f} MB, largest worker {child_mb:.0f} MB")
    n_cpu = min(cfg.workers, os.cpu_count() or 1)
    print(f"cpu time: {cpu:.0f} s ({cpu / max(summary.computed, 1):.3f} s per landing); on "
          f"{n_cpu} free cores the wall time would be about {cpu / n_cpu:.0f} s "
          f"(this run shared the machine if that is far below the wall time)")
    _breakdown(times, cpu + cpu_start, summary.computed)
    idle = n_cpu * total - (cpu + cpu_start)
    print(f"idle: {idle:.1f} core-s of {n_cpu} x {total:.1f} s wall not used by this run "
          f"({100 * idle / max(n_cpu * total, 1e-9):.0f} %; start-up, the tail of the last batches, "
          f"the serial report - or other sessions' jobs on a shared machine: load average "
          f"{os.getloadavg()[0]:.1f})")
    if summary.table is not None:
        ok = summary.table.column("stable").to_pylist()
        on = summary.table.column("thrusters_on").to_pylist()
        n_on = sum(on)
        print(f"stable: on {sum(o for o, t in zip(ok, on) if t) / max(n_on, 1):.3f}, off "
              f"{sum(o for o, t in zip(ok, on) if not t) / max(len(on) - n_on, 1):.3f}")
    if base_table is not None and summary.table is not None:
        print(f"speed-up over the baseline, same samples, one run: x{base_wall / wall:.2f} (wall)")
        _compare(base_table, summary.table, "baseline")
    if summary.interrupted:
        print("interrupted")
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
