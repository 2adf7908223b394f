#!/usr/bin/env python3
"""Time the diagnosis of a fixed corpus, optionally side by side with another checkout.

    python scripts/bench_diagnose.py [--n 9] [--seed 1] [--bags DIR] [--baseline /path/to/other/checkout]
                                     [--only rec_001 ...] [--json OUT.json] [--workers 2]
                                     [--verdicts DIR] [--kw NAME=VALUE ...] [--baseline-workers N]

Generates a corpus with this checkout (`generate(n, seed)`: clean, Stribeck friction, slosh, ...
in rotation; or takes the bags of ``--bags DIR``), then diagnoses each bag in a fresh process,
this checkout and the baseline alternating, one process at a time (so both see the same machine
load). Each process first loads the kernel (one short simulation, untimed), then times
``Diagnoser().fit(bag)`` with ``time.process_time`` (CPU s of the process, all its threads) and
``time.perf_counter`` (wall s). Prints, per bag, the CPU s, the verdict, the best candidate and
its parameters +- param_std of each checkout, and the median CPU s and wall s.

``--workers 2`` runs each diagnosis with one worker process (simpool.py,
``MARS_LANDER_DIAGNOSE_WORKERS``; a checkout without simpool runs serially): the worker is
started and warmed before the clock starts (as the kernel is), and the CPU s printed is this
process' plus the worker's during the fit (``cpu_s`` = total, ``main_cpu_s``, ``worker_cpu_s``).
``--baseline-workers N``: the baseline's processes (default: ``--workers``), e.g. the same
checkout as baseline with ``--workers 2 --baseline-workers 1`` for the wall time of a worker.
``--kw dt=1e-4`` passes Diagnoser keyword arguments (numbers) to this checkout's runs only (a
setting measured against the baseline's defaults). ``--verdicts DIR`` writes each bag's full verdict JSON (``Diagnoser.to_dict``, with its timing
under ``_timing``) as DIR/new/<bag>.json (and DIR/old/ for the baseline), for
``scripts/check_diagnose_verdicts.py``.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
CODE = """
import json, sys, time
import numpy as np
from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.core.conditions import LandingConditions
from mars_lander_sim.diagnose.simchannels import rig_config, run_terms
from mars_lander_sim.diagnose.fitting import Diagnoser
cfg = rig_config(load_lander_config(), {"environment": {"gravity": 9.81, "engine": False}}, 5e-5, 5e-4, 0.05, 5e-4)
try:
    run_terms(cfg, LandingConditions(v_x=3.0), (0.0, 0.0), [], 1)  # load the kernel, untimed
except Exception:
    pass
try:
    from mars_lander_sim.diagnose import simpool
    simpool.ready()  # the worker started and warm (imports, kernel), untimed like the kernel load
    k0 = simpool.worker_cpu_s()
except ImportError:
    simpool, k0 = None, 0.0
c0, w0 = time.process_time(), time.perf_counter()
import os
d = Diagnoser(**json.loads(os.environ.get("BENCH_DIAGNOSER_KW", "{}"))).fit(sys.argv[1])
cpu, wall = time.process_time() - c0, time.perf_counter() - w0
wk = simpool.worker_cpu_s() - k0 if simpool is not None else 0.0
b = d.best_ or {}
if len(sys.argv) > 2:  # the full verdict, for scripts/check_diagnose_verdicts.py
    from mars_lander_sim.diagnose.verdict import strict_json
    out = strict_json(d.to_dict())
    out["_timing"] = {"cpu_s": cpu, "worker_cpu_s": wk, "wall_s": wall}
    open(sys.argv[2], "w").write(json.dumps(out, indent=1))
print(json.dumps({"cpu_s": cpu + wk, "main_cpu_s": cpu, "worker_cpu_s": wk, "wall_s": wall,
                  "verdict": d.verdict_, "best": b.get("name"),
                  "params": b.get("params", {}), "param_std": b.get("param_std", {}),
                  "named": d.verdict_ == "named"}, default=float))
"""


def timed(checkout: Path, bag: Path, workers: int = 1, verdict: Path | None = None,
          kw: dict[str, Any] | None = None) -> dict[str, Any]:
    """One fresh process of ``checkout`` diagnosing ``bag`` with ``workers`` processes and the
    Diagnoser keyword arguments ``kw``: its JSON line (cpu_s, wall_s, verdict, ...); the full
    verdict JSON written to ``verdict`` if given."""
    env = {**os.environ, "PYTHONPATH": str(checkout), "MARS_LANDER_DIAGNOSE_WORKERS": str(workers),
           "BENCH_DIAGNOSER_KW": json.dumps(kw or {})}
    extra = [] if verdict is None else [str(verdict)]
    res = subprocess.run([sys.executable, "-c", CODE, str(bag), *extra], cwd=checkout, env=env,
                         capture_output=True, text=True, timeout=1800)
    if res.returncode != 0:
        raise SystemExit(f"bench_diagnose: {checkout} failed on {bag}: {res.stderr.strip().splitlines()[-1]}")
    out: dict[str, Any] = json.loads(res.stdout.strip().splitlines()[-1])
    return out


def parse_kw(items: list[str]) -> dict[str, Any]:
    """``--kw`` items NAME=VALUE as Diagnoser keyword arguments: integers as int, else float."""
    out: dict[str, Any] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise SystemExit(f"bench_diagnose: --kw {item!r} is not NAME=VALUE")
        out[name] = int(value) if value.lstrip("-").isdigit() else float(value)
    return out


def label(r: dict[str, Any]) -> str:
    """The verdict as the docs' table gives it: the named term, or none / unexplained."""
    return str(r["best"]) if r["named"] else str(r["verdict"])


def params_text(r: dict[str, Any]) -> str:
    if not r["named"]:
        return ""
    return ", ".join(f"{k} {v:.5g} (+-{r['param_std'].get(k, float('nan')):.2g})" for k, v in r["params"].items())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=9, help="recordings (default 9)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--bags", type=Path, help="diagnose the bags of this directory instead of a new corpus")
    ap.add_argument("--only", nargs="*", default=None, help="bag names to run (default: all)")
    ap.add_argument("--baseline", type=Path, help="another checkout of this project to compare with")
    ap.add_argument("--baseline-workers", type=int, default=None, help="the baseline's processes (default: --workers)")
    ap.add_argument("--json", type=Path, help="write every row here")
    ap.add_argument("--workers", type=int, default=1, help="processes per diagnosis (simpool.py; default 1)")
    ap.add_argument("--kw", nargs="*", default=[], metavar="NAME=VALUE",
                    help="Diagnoser keyword arguments of this checkout's runs (numbers), e.g. dt=1e-4")
    ap.add_argument("--verdicts", type=Path, help="write each full verdict JSON under DIR/new (DIR/old: baseline)")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    kw = parse_kw(args.kw)

    with tempfile.TemporaryDirectory(prefix="bench-diagnose-") as tmp:
        if args.bags is None:
            from mars_lander_sim.diagnose.corpus import generate

            generate(args.n, args.seed, tmp)
            bags_dir = Path(tmp) / "bags"
        else:
            bags_dir = args.bags
        bags = sorted(p for p in bags_dir.iterdir() if args.only is None or p.name in args.only)
        rows: list[dict[str, Any]] = []
        for bag in bags:
            vdir = {}
            if args.verdicts is not None:
                for side in ("new", "old"):
                    (args.verdicts / side).mkdir(parents=True, exist_ok=True)
                    vdir[side] = args.verdicts / side / f"{bag.name}.json"
            new = timed(ROOT, bag, args.workers, vdir.get("new"), kw)
            bw = args.workers if args.baseline_workers is None else args.baseline_workers
            old = timed(args.baseline.resolve(), bag, bw, vdir.get("old")) if args.baseline else None
            rows.append({"bag": bag.name, "new": new, "old": old})
            line = f"| {bag.name} | {label(new)} | {new['cpu_s']:.1f} | {new['wall_s']:.1f} | {params_text(new)} |"
            if old is not None:
                line = (f"| {bag.name} | {label(old)} | {label(new)} | {old['cpu_s']:.1f} | {new['cpu_s']:.1f} "
                        f"| {old['wall_s']:.1f} | {new['wall_s']:.1f} | {params_text(old)} / {params_text(new)} |")
            print(line, flush=True)
        med_new = statistics.median(r["new"]["cpu_s"] for r in rows)
        wall_new = statistics.median(r["new"]["wall_s"] for r in rows)
        text = f"median per recording ({args.workers} process(es)): CPU {med_new:.1f} s, wall {wall_new:.1f} s"
        if args.baseline:
            med_old = statistics.median(r["old"]["cpu_s"] for r in rows)
            wall_old = statistics.median(r["old"]["wall_s"] for r in rows)
            same = sum(label(r["old"]) == label(r["new"]) for r in rows)
            text = (f"median per recording ({args.workers} process(es), baseline {bw}): CPU baseline {med_old:.1f} s, this "
                    f"{med_new:.1f} s ({med_old / med_new:.2f}x); wall baseline {wall_old:.1f} s, this {wall_new:.1f} s "
                    f"({wall_old / wall_new:.2f}x); verdicts identical {same}/{len(rows)}")
        print(text)
        if args.json:
            args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
