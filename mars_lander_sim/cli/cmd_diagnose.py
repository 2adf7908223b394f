"""`mars-lander diagnose REAL_BAG`: where sim and recording differ, what is missing, the fit."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from mars_lander_sim.cli.argtypes import positive_int


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `diagnose` subcommand."""
    p = subparsers.add_parser(
        "diagnose", help="compare a touchdown recording with the simulation and name the missing physics",
        description="Align a drop-test or flight recording (rosbag2 MCAP following a profile of docs/icd.md) "
                    "with the simulation of the same touchdown, locate the mismatch, fit the candidate "
                    "physics terms, rank them by BIC and report (docs/diagnose.md).")
    p.add_argument("bag", help="the recording (bag directory or .mcap); never modified")
    p.add_argument("--config", help="lander YAML (default config/lander.yaml)")
    p.add_argument("--conditions", nargs="+", metavar="FIELD=VALUE",
                   help="touchdown conditions (user units, e.g. v_x=2.9 theta_y_deg=0.5); default: from the bag")
    p.add_argument("--candidate", action="append", default=[], metavar="PKG.MOD:CLASS",
                   help="add a user candidate term (dotted path); repeatable")
    p.add_argument("--only", nargs="+", metavar="NAME", help="test only these candidates")
    p.add_argument("--check", metavar="OTHER_BAG", help="check the fitted term on another recording of the same rig")
    p.add_argument("--json", action="store_true", help="print the machine-readable verdict")
    p.add_argument("--out", help="directory for report.txt, verdict.json, residuals.png, improved model")
    p.add_argument("--workers", type=positive_int, metavar="N",
                   help="processes for the re-simulations: 2 uses both cores where the diagnosis runs alone "
                        "(the same verdict; default $MARS_LANDER_DIAGNOSE_WORKERS, else 1)")
    p.set_defaults(func=run)
    q = subparsers.add_parser(
        "import-csv", help="turn a CSV of profile channels into a recording bag",
        description="Write a rosbag2 MCAP bag following a recording profile from a CSV (columns t and "
                    "<channel>.<key>_<component>, docs/icd.md 'Recording profiles') and a setup YAML.")
    q.add_argument("csv", help="input CSV")
    q.add_argument("bag", help="bag directory to create (must not exist)")
    q.add_argument("--profile", default="drop_rig", help="drop_rig (default) or flight")
    q.add_argument("--setup", required=True, help="setup YAML (lander, terrain, environment, planned_conditions)")
    q.set_defaults(func=run_import)


def run_import(args: argparse.Namespace) -> int:
    """CSV -> bag."""
    from mars_lander_sim.diagnose.csv_import import import_csv

    print(f"wrote {import_csv(args.csv, args.bag, args.profile, args.setup)}")
    return 0


def parse_conditions(items: list[str] | None) -> dict[str, float] | None:
    """FIELD=VALUE strings -> dict (ConditionsError on a bad item)."""
    from mars_lander_sim.core.conditions import FIELDS
    from mars_lander_sim.common.errors import ConditionsError

    if not items:
        return None
    out = {}
    for it in items:
        key, sep, val = it.partition("=")
        if not sep or key not in FIELDS:
            raise ConditionsError(f"--conditions: {it!r} is not FIELD=VALUE with FIELD one of {', '.join(FIELDS)}")
        try:
            out[key] = float(val)
        except ValueError as err:
            raise ConditionsError(f"--conditions: {key} = {val!r} is not a number") from err
    return out


def run(args: argparse.Namespace) -> int:
    """Diagnose; print the report (or JSON); write files with --out."""
    from mars_lander_sim.core.config import load_lander_config
    from mars_lander_sim.diagnose.fitting import Diagnoser, strict_json
    from mars_lander_sim.diagnose.report import write_outputs

    from mars_lander_sim.diagnose.report import check_out_dir

    if args.out:
        check_out_dir(args.out, args.bag)
    cfg = load_lander_config(args.config)
    if getattr(args, "workers", None) is not None:
        from mars_lander_sim.diagnose import simpool
        simpool.set_workers(args.workers)
    d = Diagnoser(cfg=cfg, candidates=args.only, extra_candidates=args.candidate,
                  conditions=parse_conditions(args.conditions)).fit(Path(args.bag))
    result = d.to_dict()
    if args.check:
        result["check"] = d.check(Path(args.check))
    files = write_outputs(d, args.out, source=args.bag) if args.out else {}
    if args.json:
        result["files"] = files
        print(json.dumps(strict_json(result), indent=1, allow_nan=False))
    else:
        print(d.report())
        if args.check:
            c = result["check"]
            print(f"\nCheck on {c['recording']}: chi^2 {c['chi2_nominal']:.1f} (nominal) -> {c['chi2_with_term']:.1f} "
                  f"with {c['candidate']} at the fitted parameters ({100 * c['improvement']:.0f} % of the excess removed).")
        for k, v in files.items():
            print(f"wrote {k}: {v}")
    return 0
