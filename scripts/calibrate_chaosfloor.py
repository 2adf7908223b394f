#!/usr/bin/env python3
"""Calibrate the chaotic floor's scale (config/diagnose_chaos_floor.yaml) on clean recordings.

    python scripts/calibrate_chaosfloor.py stats CORPUS_DIR [CORPUS_DIR ...] --out DIR [--rec 0,3]
    python scripts/calibrate_chaosfloor.py fit DIR [DIR ...] [--margin 1.0] [--write]
    python scripts/calibrate_chaosfloor.py summary DIR [DIR ...] [--scale K]

``stats`` runs the diagnosis up to its located mismatches (``Diagnoser`` with ``_locate_only``) with
the floor off (scale 0, the code before the floor), then, where the landing has a predictability
horizon and a detection at scale 0, re-runs the detection stage (the scan, the force scan, the pad
scan, the sensor scan and the corroboration, as Diagnoser.fit runs them) with the floor at the scales of
``GRID`` by bisection for the first scale at which nothing is detected (a larger floor only lowers every
statistic: detection is taken as monotone in the scale, so 3-4 re-runs, not 9) and stores per recording DIR/stats_<corpus>_rec_XXX.json: the key's kind and slope, the
horizon, the detection at each scale. Before any scale the stage is checked against the fit's own
mismatches (the same signals at scale 0), so the re-run is the fit's.

``fit`` takes the clean recordings (key kind None or NoEffect): per recording the smallest grid scale at
which it is not flagged (k_min; 0 when clean without a floor, inf when flagged at every scale); the
target is **no false alarm on the development clean recordings that have a horizon** (the floor acts only
from one; a clean recording flagged without a horizon is beyond its reach and reported): scale = margin x
their max k_min. Then leave-one-out: recording i is a false alarm when its k_min exceeds the scale the
others set. ``--write``
replaces ``scale`` and ``calibration`` in config/diagnose_chaos_floor.yaml. ``summary`` prints, per
recording, its kind, slope, horizon and whether it is detected at scale 0 and at ``--scale`` (default:
the shipped one).

Cost: one located diagnosis (~10-20 s CPU) per recording, plus 4 detection stages (each ~20-60 s CPU at
load 5: the force scan simulates its templates) on a detected recording with a horizon.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import yaml

GRID = (0.0, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)
CLEAN = (None, "no_effect")


def detect_stage(d) -> list:
    """The detection stage of Diagnoser.fit on ``d.residuals_before_`` with the current ``d.interp_var_``."""
    from mars_lander_sim.diagnose import sensorscan
    from mars_lander_sim.diagnose.detect import merge_scan
    from mars_lander_sim.diagnose.forcescan import detect as force_detect
    from mars_lander_sim.diagnose.locate import corroborated
    from mars_lander_sim.diagnose.padforce import detect as pad_detect

    res = d.residuals_before_
    d.scan_before_ = d._scan(res)
    found = merge_scan(d._locate(res), d.scan_before_, d.alignment_.t_touch_rec, d.recording_.profile.scan_threshold)
    found = pad_detect(d, force_detect(d, found))
    found = sensorscan.detect(d, found)
    return found if corroborated(found, d.threshold) else []


def _sig(found: list) -> list[str]:
    return sorted(f"{m.channel}.{m.signal}" for m in found)


def _flagged(d, base: dict, unit: dict, row: dict, k: float) -> bool:
    """Whether the detection stage flags ``d`` with the floor at scale k (its signals kept in ``row``)."""
    from mars_lander_sim.diagnose.chaosfloor import plus_floor

    d.interp_var_ = plus_floor(base, unit, k)
    found = detect_stage(d)
    row["signals"][str(k)] = _sig(found)
    return bool(found)


def stats(corpora: list[Path], out: Path, which: str | None) -> None:
    from mars_lander_sim.diagnose.chaosfloor import chaos_floor
    from mars_lander_sim.diagnose.fitting import Diagnoser

    out.mkdir(parents=True, exist_ok=True)
    for corpus in corpora:
        key = yaml.safe_load((corpus / "key.yaml").read_text())
        idx = [int(x) for x in which.split(",")] if which else range(len(key["recordings"]))
        for i in idx:
            e = key["recordings"][i]
            p = out / f"stats_{corpus.name}_{Path(e['bag']).name}.json"
            if p.exists():
                continue
            d = Diagnoser()
            d._locate_only = True
            d.chaos_scale = 0.0
            d.fit(corpus / e["bag"])
            base = dict(d.interp_var_)  # the floor off (scale 0, or no floor hook at all)
            d.chaos_scale = 1.0
            unit = chaos_floor(d)
            row = {"corpus": str(corpus), "bag": e["bag"], "kind": e.get("effect"), "slope_deg": e["conditions"]["alpha_s_deg"],
                   "predictability": d.predictability_, "flagged": {}, "signals": {}}
            if d.predictability_["nonlinear_from_s"] is None:
                row["flagged"] = {str(k): bool(d.mismatches_) for k in GRID}
            elif not d.mismatches_:
                row["flagged"] = {str(k): False for k in GRID}  # clean at scale 0: a floor only lowers every Z
            else:
                if _flagged(d, base, unit, row, 0.0) != bool(d.mismatches_) or row["signals"]["0.0"] != _sig(d.mismatches_):
                    sys.exit(f"{p.name}: the re-run detection stage ({row['signals']['0.0']}) is not the fit's ({_sig(d.mismatches_)})")
                lo, hi = 0, len(GRID)  # bisection for the first grid scale not flagged (flagged(GRID[lo]) is True)
                while hi - lo > 1:
                    mid = (lo + hi) // 2
                    lo, hi = (mid, hi) if _flagged(d, base, unit, row, GRID[mid]) else (lo, mid)
                row["flagged"] = {str(k): j < hi for j, k in enumerate(GRID)}
            p.write_text(json.dumps(row, indent=1, default=float))
            h = d.predictability_["nonlinear_after_touchdown_s"]
            print(f"{corpus.name} {Path(e['bag']).name} {str(row['kind']):<18} slope {row['slope_deg']:.0f} "
                  f"horizon {'-' if h is None else f'{h:.3f} s'} flagged {[k for k in GRID if row['flagged'][str(k)]]}", flush=True)


def _rows(dirs: list[Path]) -> list[dict]:
    return [json.loads(p.read_text()) for d in dirs for p in sorted(d.glob("stats_*.json"))]


def k_min(row: dict) -> float:
    """The smallest grid scale at which the recording is not flagged (inf: flagged at every one)."""
    return next((k for k in GRID if not row["flagged"][str(k)]), math.inf)


def fit(dirs: list[Path], margin: float, write: bool) -> None:
    clean = [r for r in _rows(dirs) if r["kind"] in CLEAN]
    ks = [k_min(r) for r in clean]
    for r, k in zip(clean, ks):
        h = r["predictability"]["nonlinear_after_touchdown_s"]
        print(f"{Path(r['corpus']).name} {Path(r['bag']).name} slope {r['slope_deg']:.0f} horizon "
              f"{'-' if h is None else f'{h:.3f}'} k_min {k}")
    # the floor acts only from a horizon: a clean recording flagged without one is beyond its reach
    # (reported, not calibrated on)
    reach = [k for r, k in zip(clean, ks) if r["predictability"]["nonlinear_from_s"] is not None]
    beyond = sum(1 for r, k in zip(clean, ks) if r["predictability"]["nonlinear_from_s"] is None and k > 0)
    scale = margin * max(reach, default=0.0)
    loo = sum(1 for i, k in enumerate(reach) if k > margin * max([0.0] + reach[:i] + reach[i + 1:]))
    n_slope = sum(1 for r in clean if r["slope_deg"] > 0)
    before = sum(1 for r in clean if r["flagged"]["0.0"])
    after = sum(1 for r in clean if any(r["flagged"][str(g)] for g in GRID if abs(g - scale) < 1e-12))
    msg = (f"scripts/calibrate_chaosfloor.py fit {' '.join(map(str, dirs))} --margin {margin}: {len(clean)} clean recordings "
           f"({n_slope} on the slope, {len(reach)} with a horizon), {before} flagged without the floor; target no false alarm "
           f"among those with a horizon: scale = {margin} x their largest k_min = {scale}; leave-one-out {loo} of "
           f"{len(reach)}; flagged at that scale {after} of {len(clean)} ({beyond} without a horizon: beyond the floor)")
    print(msg)
    if write and math.isfinite(scale):
        from mars_lander_sim.common.paths import config_file
        p = config_file("diagnose_chaos_floor.yaml")
        lines = [ln for ln in p.read_text().splitlines() if not ln.startswith(("scale:", "calibration:"))]
        lines += [f"scale: {scale}", f"calibration: {json.dumps(msg)}"]
        p.write_text("\n".join(lines) + "\n")
        print(f"wrote {p}")


def summary(dirs: list[Path], scale: float | None) -> None:
    from mars_lander_sim.diagnose.chaosfloor import load_floor

    k = load_floor().scale if scale is None else scale
    kk = min(GRID, key=lambda g: abs(g - k))
    counts: dict[str, list[int]] = {}
    for r in _rows(dirs):
        h = r["predictability"]["nonlinear_after_touchdown_s"]
        f0, fk = r["flagged"]["0.0"], r["flagged"][str(kk)]
        print(f"{Path(r['corpus']).name} {Path(r['bag']).name} {str(r['kind']):<18} slope {r['slope_deg']:.0f} "
              f"horizon {'-' if h is None else f'{h:.3f}'} detected@0 {f0} detected@{kk} {fk}")
        c = counts.setdefault(str(r["kind"]), [0, 0, 0])
        c[0] += 1
        c[1] += f0
        c[2] += fk
    for kind, (n, a, b) in sorted(counts.items()):
        print(f"{kind:<18} n {n} flagged@0 {a} flagged@{kk} {b}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("stats")
    s.add_argument("corpora", nargs="+", type=Path)
    s.add_argument("--out", type=Path, required=True)
    s.add_argument("--rec", default=None)
    f = sub.add_parser("fit")
    f.add_argument("dirs", nargs="+", type=Path)
    f.add_argument("--margin", type=float, default=1.0)
    f.add_argument("--write", action="store_true")
    m = sub.add_parser("summary")
    m.add_argument("dirs", nargs="+", type=Path)
    m.add_argument("--scale", type=float, default=None)
    a = ap.parse_args(argv)
    if a.cmd == "stats":
        stats(a.corpora, a.out, a.rec)
    elif a.cmd == "fit":
        fit(a.dirs, a.margin, a.write)
    else:
        summary(a.dirs, a.scale)
    return 0


if __name__ == "__main__":
    sys.exit(main())
