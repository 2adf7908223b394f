"""`mars-lander calibrate`: identify the paper's readings from its published numbers.

Stages (docs/fidelity.md has the protocol):
  discrete    full factorial over the discrete readings of the design (thrusters on)
  continuous  a Latin hypercube over the Table 5 parameters at the --base readings
  spread      the --base readings and --values on the design's other terrain seeds
  paired      the --base readings and --values, both arms (the held-out thrusters-off check)
  analyse     likelihood per reading, emulator and sensitivity indices -> DIR/fidelity.json
Every stage resumes: batches already on disk are not recomputed. Exit 130 when interrupted.
"""
from __future__ import annotations

import argparse
import json
import sys

from mars_lander_sim.cli.argtypes import positive_int


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `calibrate` subcommand."""
    p = subparsers.add_parser(
        "calibrate", help="identify the paper's readings (issue 14): design, fit, check",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("stage", choices=("discrete", "continuous", "spread", "paired", "analyse"))
    p.add_argument("--out", required=True, help="calibration directory (one per design)")
    p.add_argument("--design", default=None, help="design YAML (default config/calibration.yaml)")
    p.add_argument("--config", default=None, help="campaign YAML (default config/campaign.yaml)")
    p.add_argument("--samples", type=int, default=None, help="samples per candidate (design's default)")
    p.add_argument("--workers", type=positive_int, default=1, help="local worker processes (spawn)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the batches on a Dask cluster, e.g. tcp://host:8786 (instead of --workers)")
    p.add_argument("--batch-size", type=int, default=None)
    p.add_argument("--base", default=None,
                   help="discrete readings held fixed, e.g. com_height=soles,contact=si")
    p.add_argument("--values", default=None, help="continuous values, e.g. v_x.mean=2.1,v_h.mean=0.6")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--post", choices=("all", "config"), default="all",
                   help="analyse: every criteria reading (all) or only config/lander.yaml's (config)")
    p.set_defaults(func=run)


def _values(text: str | None) -> tuple[tuple[str, float], ...]:
    if not text:
        return ()
    return tuple((k, float(v)) for k, v in (item.split("=", 1) for item in text.split(",") if item))


def run(args: argparse.Namespace) -> int:
    """Run one stage; 0 when done, 130 when interrupted."""
    from mars_lander_sim.campaign import calibrate as cal

    design = cal.load_design(args.design)
    samples = args.samples or design.samples
    base = cal.parse_choice(args.base)
    unknown = [k for k in base if k not in design.readings]
    if unknown:
        from mars_lander_sim.common.errors import CampaignError
        raise CampaignError(f"calibrate: unknown reading(s) {unknown} (design has {list(design.readings)})")
    if args.stage == "analyse":
        from mars_lander_sim.campaign import calibfit

        res = calibfit.analyse_dir(design, args.out, fixed=base,
                                   post=calibfit.config_post() if args.post == "config" else None)
        from pathlib import Path
        (Path(args.out) / "fidelity.md").write_text(calibfit.markdown(res))
        print(json.dumps(res["summary"], indent=1))
        return 0
    full = cal.discrete_candidates(design, base)
    arms: tuple[bool, ...] = (True,)
    if args.stage == "discrete":
        cands = full
    else:
        if len(full) != 1:
            from mars_lander_sim.common.errors import CampaignError
            raise CampaignError("calibrate: --base must fix every discrete reading for this stage")
        c0 = full[0]
        if args.stage == "continuous":
            cands = [cal.Candidate(c0.choice, tuple(pt.items()))
                     for pt in cal.lhs(design.lhs_points, dict(design.continuous), design.lhs_seed)]
        elif args.stage == "spread":
            vals = _values(args.values)
            cands = [cal.Candidate(c0.choice, vals, s) for s in design.spread_seeds]
            arms = (True, False)
        else:
            cands = [cal.Candidate(c0.choice, _values(args.values))]
            arms = (True, False)
    try:
        n = cal.run_design(design, cands, args.out, samples, arms=arms, workers=args.workers,
                           batch_size=args.batch_size, progress=not args.no_progress,
                           config=args.config, scheduler=args.scheduler)
    except KeyboardInterrupt:
        print("mars-lander calibrate: interrupted (finished batches kept)", file=sys.stderr)
        return 130
    print(f"{len(cands)} candidates x {samples} samples x {len(arms)} arm(s): {n} landings computed now")
    return 0
