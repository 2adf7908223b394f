#!/usr/bin/env python3
"""Benchmark a paired Monte Carlo campaign: wall time, landings per second, peak memory.

Usage: scripts/bench_campaign.py [SAMPLES] [--workers N] [--batch-size N] [--out DIR]
       [--report]

Runs SAMPLES samples (default 1500) with the thrusters on and the same samples off, from an
empty run directory (a temporary one unless --out is given; an existing --out resumes, and
only the landings computed now are counted). Peak memory is the maximum resident set size of
this process and of its largest worker (resource.getrusage, RUSAGE_SELF / RUSAGE_CHILDREN).
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mars_lander_sim.campaign.config import load_campaign_config  # noqa: E402
from mars_lander_sim.campaign.runner import run_campaign  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print one `key: value` line per figure."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("samples", nargs="?", type=int, default=1500)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--batch-size", type=int, default=None)
    ap.add_argument("--out", default=None)
    ap.add_argument("--report", action="store_true", help="also write report.md (timed apart)")
    args = ap.parse_args(argv)
    cfg = load_campaign_config(None, samples=args.samples, workers=args.workers,
                               batch_size=args.batch_size)
    tmp = None
    out = args.out
    if out is None:
        tmp = tempfile.TemporaryDirectory(prefix="bench_campaign_")
        out = tmp.name
    t0 = time.perf_counter()
    summary = run_campaign(cfg, out, progress=sys.stderr.isatty())
    wall = time.perf_counter() - t0
    ru_self = resource.getrusage(resource.RUSAGE_SELF)
    ru_child = resource.getrusage(resource.RUSAGE_CHILDREN)
    self_mb = ru_self.ru_maxrss / 1024.0
    child_mb = ru_child.ru_maxrss / 1024.0
    cpu = ru_self.ru_utime + ru_self.ru_stime + ru_child.ru_utime + ru_child.ru_stime
    print(f"samples per arm: {cfg.samples} (paired: {cfg.paired}), workers: {cfg.workers}, "
          f"batch size: {cfg.batch_size}, cpus: {os.cpu_count()}")
    print(f"landings computed: {summary.computed} (resumed {summary.reused})")
    print(f"wall time: {wall:.1f} s (runner {summary.wall_s:.1f} s, setup included above)")
    print(f"landings per second: {summary.computed / wall:.2f}")
    print(f"peak memory: parent {self_mb:.0f} MB, largest worker {child_mb:.0f} MB")
    n_cpu = min(cfg.workers, os.cpu_count() or 1)
    print(f"cpu time: {cpu:.0f} s ({cpu / max(summary.computed, 1):.2f} s per landing); on "
          f"{n_cpu} free cores the wall time would be about {cpu / n_cpu:.0f} s "
          f"(this run shared the machine if that is far below the wall time)")
    if summary.table is not None:
        ok = summary.table.column("stable").to_pylist()
        on = summary.table.column("thrusters_on").to_pylist()
        n_on = sum(on)
        print(f"stable: on {sum(o for o, t in zip(ok, on) if t) / max(n_on, 1):.3f}, off "
              f"{sum(o for o, t in zip(ok, on) if not t) / max(len(on) - n_on, 1):.3f}")
        if args.report:
            from mars_lander_sim.campaign.report import write_report

            t1 = time.perf_counter()
            path = write_report(out, cfg, summary.table)
            print(f"report: {path} ({time.perf_counter() - t1:.1f} s)")
    if summary.interrupted:
        print("interrupted")
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
