"""`mars-lander campaign`: the Monte Carlo stability campaign of Section 6 (Fig. 13).

Generates the terrain (Algorithm 1), draws sites and touchdown conditions, simulates every
sample with the thrusters on and (paired twin) off, writes DIR/results.parquet and
DIR/report.md. Killed or Ctrl-C'd, the same command resumes without recomputing a sample.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `campaign` subcommand."""
    p = subparsers.add_parser(
        "campaign", help="run (or resume) the Monte Carlo stability campaign of Section 6",
        description="Run the paper's Monte Carlo campaign (Section 6.2, Fig. 13) and its paired "
                    "twin with the thrusters off (Section 6.3) into DIR: results.parquet, "
                    "report.md and figures. Re-running the same command resumes a killed run.")
    p.add_argument("--config", default=None,
                   help="campaign YAML (default: the shipped config/campaign.yaml)")
    p.add_argument("--out", required=True, metavar="DIR", help="run directory")
    p.add_argument("--samples", type=int, default=None, metavar="N",
                   help="samples per arm (default from the config: 1500)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes, spawn start method (1 = in this process)")
    p.add_argument("--batch-size", type=int, default=None, metavar="N",
                   help="samples stepped together per task (does not change any result)")
    p.add_argument("--seed", type=int, default=None, help="campaign seed (default from config)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask distributed scheduler, e.g. tcp://host:8786 (workers need this "
                        "package installed)")
    p.add_argument("--lander", default=None, metavar="LANDER.yaml",
                   help="lander config (default from the campaign config: config/lander.yaml), e.g. "
                        "the improved_lander.yaml of `mars-lander diagnose --out`")
    p.add_argument("--extensions", default=None, metavar="FILE",
                   help="model_extensions.yaml of fitted terms to add to the model (from "
                        "`mars-lander diagnose --out`; docs/diagnose.md)")
    p.add_argument("--no-paired", action="store_true",
                   help="run the thrusters-on arm only (no thrusters-off twin)")
    p.add_argument("--no-report", action="store_true", help="skip report.md and figures")
    p.add_argument("--report-only", action="store_true",
                   help="only rewrite report.md from DIR/results.parquet")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run or resume; exit 0 when complete, 130 when interrupted (finished batches kept)."""
    from mars_lander_sim.campaign.config import load_campaign_config
    from mars_lander_sim.campaign.report import write_report
    from mars_lander_sim.campaign.runner import run_campaign
    from mars_lander_sim.campaign.table import read_results

    overrides = {"samples": args.samples, "workers": args.workers,
                 "batch_size": args.batch_size, "seed": args.seed}
    if args.no_paired:
        overrides["paired"] = False
    for key, val in (("lander_config", args.lander), ("extensions", args.extensions)):
        if val is not None:  # command-line paths are relative to the working directory
            overrides[key] = str(Path(val).resolve())
    cfg = load_campaign_config(args.config, **overrides)
    if args.report_only:
        path = write_report(args.out, cfg, read_results(args.out))
        print(f"report: {path}")
        return 0
    summary = run_campaign(cfg, args.out, scheduler=args.scheduler,
                           progress=not args.no_progress)
    done = summary.reused + summary.computed
    if summary.interrupted or summary.table is None:
        print(f"mars-lander: campaign interrupted: {done} of {summary.total} landings kept in "
              f"{args.out}; run the same command again to resume", file=sys.stderr)
        return 130
    rate = summary.computed / summary.wall_s if summary.wall_s > 0 else float("nan")
    print(f"results: {summary.out / 'results.parquet'} ({summary.total} landings; "
          f"{summary.computed} computed now in {summary.wall_s:.1f} s, {rate:.2f} landings/s; "
          f"{summary.reused} resumed)")
    if not args.no_report:
        path = write_report(args.out, cfg, summary.table)
        print(f"report: {path}")
    return 0
