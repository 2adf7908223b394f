"""`mars-lander diagnose-benchmark`: corpus -> blind diagnosis -> score table."""
from __future__ import annotations

import argparse
import json
import sys


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `diagnose-benchmark` subcommand."""
    p = subparsers.add_parser(
        "diagnose-benchmark", help="score the diagnosis blind on a generated concealed-effect corpus",
        description="Generate a corpus, diagnose every bag without the key, score against the key and print "
                    "the table (named first, false alarms, parameter error, residual reduction, onset error of "
                    "the reported and of the residual-only onset). Each recording's diagnosis takes about 0.5-1.5 "
                    "CPU min (measured in sessions 12-13 on a 2-core AMD EPYC; docs/diagnose.md).")
    p.add_argument("--n", type=int, default=30,
                   help="recordings (default 30): clean and each of the library's truth effects in turn "
                        "(docs/diagnose.md, 'The corpus and the benchmark')")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", help="keep the corpus, its key and every verdict (verdicts/rec_XXX.json) in this new "
                                 "directory (default: a temporary one)")
    p.add_argument("--json", action="store_true", help="print rows and summary as JSON")
    p.add_argument("--truth-effect", action="append", default=[], metavar="NAME|PKG.MOD:CLASS",
                   help="rotate over these truth effects instead of the library's (repeatable); e.g. effects "
                        "written outside the library")
    p.add_argument("--profile", default="drop_rig", help="recording profile: drop_rig (default) or flight")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run and print the table; exit 0 (the figures are reported, not asserted)."""
    from mars_lander_sim.diagnose.benchmark import run_benchmark, table

    def progress(row: dict) -> None:
        print(f"  {row['bag']}: {row['verdict']} ({row['seconds']:.1f} s)", file=sys.stderr, flush=True)

    from mars_lander_sim.diagnose.profiles import get_profile
    from mars_lander_sim.diagnose.truth import truth_effects

    effects = truth_effects(args.truth_effect) if args.truth_effect else None
    rows, summ = run_benchmark(args.n, args.seed, args.out, progress=progress, effects=effects,
                               profile=get_profile(args.profile))
    if args.json:
        print(json.dumps({"rows": rows, "summary": summ}, indent=1, default=float))
    else:
        print(table(rows, summ))
        print(f"corpus generation {summ['corpus_seconds']:.1f} s")
    return 0
