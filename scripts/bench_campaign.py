#!/usr/bin/env python3
"""Benchmark a paired Monte Carlo campaign: wall time, landings per second, peak memory.

Usage: scripts/bench_campaign.py [SAMPLES] [--workers N] [--batch-size N] [--out DIR]
       [--report] [--baseline]

Runs SAMPLES samples (default 1500) with the thrusters on and the same samples off, from an
empty run directory (a temporary one unless --out is given; an existing --out resumes, and
only the landings computed now are counted). Peak memory is the maximum resident set size of
this process and of its largest worker (resource.getrusage, RUSAGE_SELF / RUSAGE_CHILDREN).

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
          ("observations (criteria)", ("criteria.py",)), ("attitude sensing (frames, scipy)", ("frames.py", "_rotation")),
          ("trajectory phases", ("trajectory.py",)))


def _profile(n: int) -> int:
    """cProfile one batch of n samples per arm (in-process, after a warm-up batch of one)."""
    import cProfile
    import pstats

    from mars_lander_sim.campaign.config import config_hash
    from mars_lander_sim.campaign.engine import RunSpec, Task, _context, run_task

    cfg = load_campaign_config(None, samples=n, workers=1, batch_size=n)
    spec = RunSpec(cfg, config_hash(cfg, {}, {}))
    _context(spec)
    run_task(spec, Task(True, (0,)))  # kernel cache, terrain
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    for on in (True, False):
        run_task(spec, Task(on, tuple(range(n))))
    prof.disable()
    wall = time.perf_counter() - t0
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
    print(f"profile of 2 x {n} landings in one process: {wall:.1f} s wall, {wall / (2 * n):.3f} s per landing")
    for label, t in sorted(own.items(), key=lambda kv: -kv[1]):
        print(f"  {label:36s} {t:7.2f} s  {100 * t / total:5.1f} %")
    print("  largest in 'other': " + ", ".join(f"{k} {t:.2f} s" for t, k in sorted(other, reverse=True)[:5]))
    return 0


#: sim settings of config/lander.yaml before issue 13
OLD_SIM = {"dt": 2.0e-4, "impact_window": 1.0, "integrator": "explicit", "contact_power": "pow",
           "recontact_hold": 0.0}


def _compare(a: Any, b: Any) -> None:
    """Largest change of each observation (mm, deg, %) and the verdict flips between two tables."""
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
    print(f"largest change against the baseline: {', '.join(parts)}; verdict flips: {int(flip.sum())} of "
          f"{len(ca['failure'])}" + (f" ({detail})" if detail else ""))


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print one `key: value` line per figure."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("samples", nargs="?", type=int, default=1500)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--batch-size", type=int, default=None)
    ap.add_argument("--out", default=None)
    ap.add_argument("--report", action="store_true", help="also write report.md (timed apart)")
    ap.add_argument("--baseline", action="store_true", help="also run the pre-issue-13 numerics, side by side")
    ap.add_argument("--profile", action="store_true",
                    help="instead: cProfile one in-process batch of SAMPLES per arm and print where the time goes")
    args = ap.parse_args(argv)
    if args.profile:
        return _profile(args.samples)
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
    ru_self = resource.getrusage(resource.RUSAGE_SELF)
    ru_child = resource.getrusage(resource.RUSAGE_CHILDREN)
    self_mb = ru_self.ru_maxrss / 1024.0
    child_mb = ru_child.ru_maxrss / 1024.0
    cpu = _cpu() - cpu0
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
    if base_table is not None and summary.table is not None:
        print(f"speed-up over the baseline, same samples, one run: x{base_wall / wall:.2f} (wall)")
        _compare(base_table, summary.table)
    if summary.interrupted:
        print("interrupted")
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
