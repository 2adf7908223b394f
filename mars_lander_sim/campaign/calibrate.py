"""Calibrate the dispersion laws against the paper's Section 6 numbers (a small grid search).

Method: for each point of a grid over dispersion parameters (e.g. the means of v_x and v_h),
run the thrusters-on arm of the campaign at a few hundred samples with the same seed (common
random numbers: sample k keeps its site and its standard-normal draws, only the law's mean or
sigma moves it), and score the result against the paper:

    J = sum over medians m of (ours_m / paper_m - 1)^2            (L_min, alpha_Emax, D_Smax,
                                                                   A_max, psi: relative)
      + sum over rates r of ((ours_r - paper_r) / 0.02)^2          (stable, overturning, other:
                                                                   per 2 points, about one
                                                                   standard error at n = 200)

The grid and every score are printed as a table; the best point is the proposal, which a
person copies into config/dispersions.yaml (documented there). Nothing is tuned in tests.

Usage: python -m mars_lander_sim.campaign.calibrate --out DIR --samples 200 \
           --grid v_x.mean=2.0,2.5 --grid v_h.mean=0.5,1.0 [--workers 2]
       (terrain sensitivity: --grid terrain.seed=7,99 or --grid terrain.sampler=exact)
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from mars_lander_sim.campaign.analysis import PAPER, arm, display
from mars_lander_sim.campaign.config import CampaignConfig, load_campaign_config
from mars_lander_sim.campaign.runner import run_campaign
from mars_lander_sim.common.errors import CampaignError

MEDIANS = (("L_min", "l_min_m"), ("alpha_Emax", "alpha_e_max_rad"), ("D_Smax", "d_s_max_m"),
           ("A_max", "a_max_mps2"), ("psi", "psi_rad"))
RATE_SCALE = 0.02


def with_law(cfg: CampaignConfig, updates: dict[str, Any]) -> CampaignConfig:
    """A copy of cfg with dispersion parameters ({'v_x.mean': 2.0, ...}) or terrain settings
    ({'terrain.seed': 7, 'terrain.sampler': 'exact'}) replaced."""
    assert cfg.dispersions is not None
    disp, terrain = cfg.dispersions, cfg.terrain
    for key, value in updates.items():
        field, _, attr = key.partition(".")
        if field == "terrain" and attr in type(terrain).model_fields:
            if attr == "seed":
                value = int(value)
            terrain = terrain.model_copy(update={attr: value})
            continue
        if not hasattr(disp, field) or attr not in ("mean", "sigma", "low", "high"):
            raise CampaignError(f"calibrate: unknown grid key {key!r} (use e.g. v_x.mean, "
                                f"terrain.seed)")
        law = getattr(disp, field).model_copy(update={attr: float(value)})
        disp = disp.model_copy(update={field: law})
    return cfg.model_copy(update={"dispersions": disp, "terrain": terrain})


def _value(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text


def score(tbl: Any) -> dict[str, float]:
    """Rates and medians of the thrusters-on arm and the objective J against the paper."""
    on = arm(tbl, True)
    n = on.num_rows
    stable = np.asarray(on.column("stable").to_pylist(), dtype=bool)
    over = np.asarray(on.column("failure").to_pylist()) == "overturning"
    res: dict[str, float] = {"stable": stable.mean(), "overturning": over.mean(),
                             "other": float(np.mean(~stable & ~over)), "n": n}
    for name, col in MEDIANS:
        res[name] = float(np.nanmedian(display(on, col)))
    p = PAPER["on"]
    j = sum((res[name] / p[name] - 1.0) ** 2 for name, _ in MEDIANS)
    j += sum(((res[r] - p[r]) / RATE_SCALE) ** 2 for r in ("stable", "overturning", "other"))
    res["J"] = float(j)
    return res


def main(argv: list[str] | None = None) -> int:
    """Run the grid; print one line per point and the best; write DIR/calibration.json."""
    ap = argparse.ArgumentParser(description="grid calibration of the dispersion laws")
    ap.add_argument("--config", default=None)
    ap.add_argument("--out", required=True)
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--batch-size", type=int, default=None)
    ap.add_argument("--grid", action="append", default=[],
                    help="KEY=V1,V2,... e.g. v_x.mean=2.0,2.5 (repeat for more axes)")
    args = ap.parse_args(argv)
    axes: list[tuple[str, list[float | str]]] = []
    for g in args.grid:
        key, _, vals = g.partition("=")
        axes.append((key, [_value(v) for v in vals.split(",") if v]))
    base = load_campaign_config(args.config, samples=args.samples, workers=args.workers,
                                batch_size=args.batch_size, paired=False)
    out = Path(args.out)
    rows = []
    for combo in itertools.product(*[v for _, v in axes]):
        upd = {k: v for (k, _), v in zip(axes, combo)}
        tag = "_".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                       for k, v in upd.items()) or "base"
        summary = run_campaign(with_law(base, upd), out / tag, progress=False)
        if summary.table is None:
            print("interrupted", file=sys.stderr)
            return 130
        res = {**upd, **score(summary.table)}
        rows.append(res)
        print(json.dumps({k: (round(v, 4) if isinstance(v, float) else v)
                          for k, v in res.items()}), flush=True)
    best = min(rows, key=lambda r: r["J"])
    print("best:", json.dumps(best))
    (out / "calibration.json").write_text(json.dumps({"paper_on": PAPER["on"], "rows": rows,
                                                      "best": best}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
