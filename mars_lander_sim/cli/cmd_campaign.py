"""`mars-lander campaign`: the Monte Carlo stability campaign of Section 6 (Fig. 13), any arms.

Generates the terrain (Algorithm 1), draws sites and touchdown conditions, simulates every
sample with every arm (a controller: the paper's law, the flight-like GNC, none, a user's
Python class, or a GNC ROS 2 node through the lockstep graph), writes DIR/results.parquet and
DIR/report.md with every pair of arms compared. Killed or Ctrl-C'd, the same command resumes
without recomputing a sample. Exit codes: 0 complete, 130 interrupted (what is done is kept),
2 a user error (one line), 3 a batch lost its worker process more than twice (kept, resumable).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from mars_lander_sim.cli.argtypes import positive_int

EXIT_WORKERS_LOST = 3


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `campaign` subcommand."""
    p = subparsers.add_parser(
        "campaign", help="run (or resume) the Monte Carlo stability campaign of Section 6",
        description="Run the paper's Monte Carlo campaign (Section 6.2, Fig. 13) into DIR with one "
                    "or more controller arms over the same samples (default: the paper's law and "
                    "its thrusters-off twin, Section 6.3): results.parquet, report.md with every "
                    "pair compared, figures. Re-running the same command resumes a killed run. "
                    "Guide: docs/campaign.md, docs/gnc.md.")
    p.add_argument("--config", default=None,
                   help="campaign YAML (default: the shipped config/campaign.yaml)")
    p.add_argument("--out", required=True, metavar="DIR", help="run directory")
    p.add_argument("--samples", type=int, default=None, metavar="N",
                   help="samples per arm (default from the config: 1500)")
    p.add_argument("--workers", type=positive_int, default=None, metavar="N",
                   help="local worker processes, spawn start method (1 = in this process); for "
                        "a ROS arm, N graphs in parallel, each on its own ROS_DOMAIN_ID")
    p.add_argument("--batch-size", type=int, default=None, metavar="N",
                   help="samples stepped together per task (does not change any result)")
    p.add_argument("--seed", type=int, default=None, help="campaign seed (default from config)")
    p.add_argument("--controller", default=None, metavar="NAME|pkg.mod:Class",
                   help="the controller: paper, flight, none, pkg.mod:Class or a "
                        "mars_lander.controllers entry point (with its thrusters-off twin "
                        "unless --no-paired)")
    p.add_argument("--arms", default=None, metavar="A,B,...",
                   help="several controllers over the same samples, e.g. paper,flight,none or "
                        "mine=pkg.mod:Class,paper (NAME=CONTROLLER names an arm); replaces "
                        "--controller")
    p.add_argument("--gnc", default=None, metavar="EXECUTABLE",
                   help="a GNC ROS 2 node (name in lib/mars_lander or a path; anything that "
                        "passes gnc-check) run through the lockstep graph: the arm ros:EXECUTABLE "
                        "(added to --arms, else the controller)")
    p.add_argument("--gnc-timeout", type=float, default=None, metavar="S",
                   help="wall seconds the graph's dynamics waits for each GNC command (default 2)")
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
                   help="run the controller's arm only (no thrusters-off twin)")
    p.add_argument("--no-report", action="store_true", help="skip report.md and figures")
    p.add_argument("--report-only", action="store_true",
                   help="only rewrite report.md from DIR/results.parquet")
    p.add_argument("--rerun", type=int, default=None, metavar="K",
                   help="re-run sample K of a finished campaign alone (with --arm), as the "
                        "campaign ran it, and print it beside the recorded row")
    p.add_argument("--arm", default=None, metavar="NAME", help="the arm of --rerun")
    p.add_argument("--json", action="store_true", help="with --rerun: print JSON")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _overrides(args: argparse.Namespace) -> dict[str, object]:
    overrides: dict[str, object] = {"samples": args.samples, "workers": args.workers,
                                    "batch_size": args.batch_size, "seed": args.seed,
                                    "controller": args.controller, "gnc_timeout_s": args.gnc_timeout}
    if args.no_paired:
        overrides["paired"] = False
    arms = [a for a in (args.arms or "").split(",") if a.strip()]
    if args.gnc:
        if arms:
            arms.append(f"ros:{args.gnc}")
        else:
            overrides["controller"] = f"ros:{args.gnc}"
    if arms:
        overrides["arms"] = arms
    for key, val in (("lander_config", args.lander), ("extensions", args.extensions)):
        if val is not None:  # command-line paths are relative to the working directory
            overrides[key] = str(Path(val).resolve())
    return overrides


def _rerun(args: argparse.Namespace) -> int:
    from mars_lander_sim.campaign.runner import rerun_sample
    from mars_lander_sim.common.errors import CampaignError

    if args.arm is None:
        raise CampaignError("--rerun K needs --arm NAME (the arms are in DIR/report.md)")
    res = rerun_sample(args.out, args.rerun, args.arm)
    keys = ("l_min_m", "h_min_m", "alpha_e_max_deg", "d_s_max_m", "a_max_m_s2", "psi_deg",
            "stable", "failure", "gnc_status")
    if args.json:
        print(json.dumps({"sample": args.rerun, "arm": args.arm, "notes": res["notes"],
                          "recorded": {k: res["recorded"][k] for k in keys},
                          "rerun": {k: res["rerun"][k] for k in keys}}, indent=2, default=float))
        return 0
    print(f"sample {args.rerun}, arm {args.arm}: " + "; ".join(res["notes"] or ["same code"]))
    for k in keys:
        print(f"  {k:16s} recorded {res['recorded'][k]!s:>24}   re-run {res['rerun'][k]!s:>24}")
    return 0


def run(args: argparse.Namespace) -> int:
    """Run or resume; exit 0 when complete, 130 when interrupted (finished batches kept)."""
    from mars_lander_sim.campaign.config import load_campaign_config
    from mars_lander_sim.campaign.report import write_report
    from mars_lander_sim.campaign.runner import WorkersLost, run_campaign
    from mars_lander_sim.campaign.table import read_results
    from mars_lander_sim.common.errors import CampaignError

    if args.rerun is not None:
        return _rerun(args)
    cfg = load_campaign_config(args.config, **_overrides(args))
    try:
        if args.report_only:
            path = write_report(args.out, cfg, read_results(args.out))
            print(f"report: {path}")
            return 0
        try:
            summary = run_campaign(cfg, args.out, scheduler=args.scheduler,
                                   progress=not args.no_progress)
        except WorkersLost as err:
            print(f"mars-lander: error: {err}", file=sys.stderr)
            return EXIT_WORKERS_LOST
        done = summary.reused + summary.computed
        if summary.interrupted or summary.table is None:
            print(f"mars-lander: campaign interrupted: {done} of {summary.total} landings kept in "
                  f"{args.out}; run the same command again to resume", file=sys.stderr)
            return 130
        rate = summary.computed / summary.wall_s if summary.wall_s > 0 else float("nan")
        print(f"results: {summary.out / 'results.parquet'} ({summary.total} landings, arms "
              f"{', '.join(summary.arms)}; {summary.computed} computed now in "
              f"{summary.wall_s:.1f} s, {rate:.2f} landings/s; {summary.reused} resumed"
              + (f"; {summary.restarts} worker pool restart(s)" if summary.restarts else "") + ")")
        if not args.no_report:
            path = write_report(args.out, cfg, summary.table)
            print(f"report: {path}")
        return 0
    except OSError as err:  # e.g. a read-only or full run directory
        raise CampaignError(f"cannot write in {args.out}: {err.strerror or err}"
                            + (f" ({err.filename})" if err.filename else "")) from err
