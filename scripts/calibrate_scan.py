"""Calibrate the whitened box scan's threshold for flagging a signal on its own (detect.DETECT_THRESHOLD) on clean recordings.

    python scripts/calibrate_scan.py stats CORPUS_DIR [CORPUS_DIR ...] --out STATS_DIR
    python scripts/calibrate_scan.py fit STATS_DIR [STATS_DIR ...] [--margin 1.1] [--alpha 0.05]
    python scripts/calibrate_scan.py fit-shapes STATS_DIR [STATS_DIR ...] [--margin 1.1] [--alpha 0.05]

``stats`` runs the diagnosis up to its model uncertainty (``Diagnoser`` with ``_locate_only``, no
force scan) on every clean recording of the corpora and stores, per recording, the scan's max
|Z| per group class and time bin (detect.scan_profile, detect.group_class; bins ``BINS_MS`` after
touchdown) in ``STATS_DIR/scan_<corpus>_<rec>.json``.

``fit`` (the protocol of session 6): the recording's statistic is its max |Z| over every class
and bin; the threshold is ``margin`` x the largest of the n clean maxima; its false-alarm rate is
measured leave-one-out (each clean recording against margin x the largest of the others) and
bounded one-sided at 95 % (1 - 0.05^(1/n) with none). It also prints the thresholds a per-cell
rule (class x bin) would need, each the larger of the cells' clean max and the 1 - alpha / n_cells
quantile of a Gumbel fitted to log M (a Frechet law; method of moments), with that rule's own
leave-one-out false alarms: the clean maxima are heavy-tailed and spread over the settling phase
(300-900 ms: the accelerometer's Z reached 41 on a clean recording), so per-cell thresholds did not
control the rate (docs/diagnose.md, "Session 6").
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import yaml

BINS_MS = (-20.0, 50.0, 100.0, 150.0, 200.0, 300.0, 500.0, 5000.0)
CLASSES = ("accel", "pose_pos", "pose_att", "strokes", "imu")


def binned_maxima(d: object, by_shape: bool = False) -> dict[str, Any]:
    """Class -> max |Z| per bin of a located Diagnoser ``d`` (detect.scan_profile); with
    ``by_shape`` class -> shape family -> max |Z| per bin (detect.scan_profile_shapes)."""
    from mars_lander_sim.diagnose.detect import SHAPES, group_class, scan_profile, scan_profile_shapes, series_of

    res = d.residuals_before_  # type: ignore[attr-defined]
    rec = d.recording_  # type: ignore[attr-defined]
    td = float(d.alignment_.t_touch_rec)  # type: ignore[attr-defined]
    ser = series_of(res, {n: rec.channels[n].t for n in res}, d.alignment_.sigma, d.basis_,  # type: ignore[attr-defined]
                    {n: rec.profile.channels[n].signals for n in res}, td - 0.05, d.interp_var_)  # type: ignore[attr-defined]
    if by_shape:
        outs: dict[str, dict[str, list[float]]] = {c: {f: [0.0] * (len(BINS_MS) - 1) for f in SHAPES} for c in CLASSES}
        for key, fams in scan_profile_shapes(ser, td - 0.02).items():
            c = group_class(key)
            if c is None:
                continue
            for f, (t, z) in fams.items():
                tt = 1e3 * (t - td)
                for k in range(len(BINS_MS) - 1):
                    w = (tt >= BINS_MS[k]) & (tt < BINS_MS[k + 1])
                    if w.any():
                        outs[c][f][k] = max(outs[c][f][k], float(z[w].max()))
        return outs
    out = {c: [0.0] * (len(BINS_MS) - 1) for c in CLASSES}
    for key, (t, z) in scan_profile(ser, td - 0.02).items():
        c = group_class(key)
        if c is None:
            continue
        tt = 1e3 * (t - td)
        for k in range(len(BINS_MS) - 1):
            w = (tt >= BINS_MS[k]) & (tt < BINS_MS[k + 1])
            if w.any():
                out[c][k] = max(out[c][k], float(z[w].max()))
    return out


def cmd_stats(dirs: list[str], out: str) -> None:
    from mars_lander_sim.diagnose.fitting import Diagnoser

    Path(out).mkdir(parents=True, exist_ok=True)
    for dd in dirs:
        key = yaml.safe_load((Path(dd) / "key.yaml").read_text())
        for e in key["recordings"]:
            if e["effect"] not in (None, "no_effect"):
                continue
            p = Path(out) / f"scan_{Path(dd).name}_{Path(e['bag']).name}.json"
            if p.exists():
                continue
            d = Diagnoser()
            d._locate_only = True
            d.force_scan = False
            d.fit(Path(dd) / e["bag"])
            shp = binned_maxima(d, by_shape=True)
            mx = {c: [max(v[k] for v in shp[c].values()) for k in range(len(BINS_MS) - 1)] for c in shp}
            p.write_text(json.dumps({"bag": str(Path(dd) / e["bag"]), "bins_ms": BINS_MS, "max_z": mx, "max_z_shape": shp}))
            print(p, flush=True)


def cell_thresholds(M: np.ndarray, alpha: float) -> np.ndarray:
    """(classes, bins) per-cell thresholds from clean maxima M (n, classes, bins) (module doc)."""
    from mars_lander_sim.diagnose.detect import THRESHOLD

    n_cells = M.shape[1] * M.shape[2]
    y = -math.log(-math.log(1.0 - alpha / n_cells))
    L = np.log(np.maximum(M, 1.0))
    beta = L.std(axis=0, ddof=1) * math.sqrt(6.0) / math.pi
    mu = L.mean(axis=0) - 0.5772 * beta
    return np.maximum(np.maximum(M.max(axis=0), np.exp(mu + y * beta)), THRESHOLD)


def _name(row: dict) -> str:
    return Path(row["bag"]).parent.parent.name + "/" + Path(row["bag"]).name


def cmd_fit(dirs: list[str], margin: float, alpha: float) -> None:
    files = sorted(p for dd in dirs for p in Path(dd).glob("scan_*.json"))
    rows = [json.loads(p.read_text()) for p in files]
    M = np.array([[r["max_z"].get(c, [0.0] * (len(BINS_MS) - 1)) for c in CLASSES] for r in rows])  # (n, classes, bins)
    n = len(rows)
    if n < 3:
        sys.exit(f"{n} clean recordings: too few to calibrate")
    top = M.reshape(n, -1).max(axis=1)
    T = margin * float(top.max())
    fa = [_name(rows[i]) for i in range(n) if top[i] > margin * float(np.delete(top, i).max())]
    print(f"{n} clean recordings; per-recording max |Z|: " + " ".join(f"{x:.1f}" for x in sorted(top)))
    print(f"single threshold = {margin} x {top.max():.1f} = {T:.1f}; leave-one-out false alarms {len(fa)} of {n} {fa}"
          + (f" (one-sided 95 % upper bound {100 * (1.0 - 0.05 ** (1.0 / n)):.0f} %)" if not fa else ""))
    C = cell_thresholds(M, alpha)
    fa_c = [_name(rows[i]) for i in range(n) if np.any(M[i] > cell_thresholds(np.delete(M, i, axis=0), alpha))]
    print(f"per-cell rule (bins {BINS_MS} ms), alpha {alpha}:")
    for c, row, mx in zip(CLASSES, C, M.max(axis=0)):
        print(f"  {c:9s} thresholds {' '.join(f'{x:6.1f}' for x in row)}   clean max {' '.join(f'{x:6.1f}' for x in mx)}")
    print(f"  leave-one-out false alarms {len(fa_c)} of {n} {fa_c}")


#: The late-shape cells judged by their own thresholds (detect.SHAPE_THRESHOLDS): the ramp to the end
#: on the accelerometer and on the pose (session 8: the late accelerometer drift and late pose changes).
LATE_CELLS = (("accel", "ramp"), ("pose_pos", "ramp"), ("pose_att", "ramp"))


def _gumbel_quantile(x: np.ndarray, p: float) -> float:
    """The p quantile of a Gumbel law fitted to log max(x, 1) by the method of moments (Frechet in x)."""
    from mars_lander_sim.diagnose.detect import gumbel_quantile

    return float(math.exp(gumbel_quantile(np.log(np.maximum(x, 1.0)), p)))


def shape_thresholds(C: np.ndarray, margin: float, alpha: float) -> np.ndarray:
    """Per late cell, from the clean maxima C (n, cells): the larger of margin x the largest and the
    1 - alpha / n_cells Gumbel quantile (``_gumbel_quantile``), never below detect.THRESHOLD."""
    from mars_lander_sim.diagnose.detect import THRESHOLD

    q = 1.0 - alpha / C.shape[1]
    return np.array([max(margin * float(C[:, j].max()), _gumbel_quantile(C[:, j], q), THRESHOLD) for j in range(C.shape[1])])


def cmd_fit_shapes(dirs: list[str], margin: float, alpha: float, detect_threshold: float) -> None:
    """Thresholds of the late-shape cells (``LATE_CELLS``) and the leave-one-out false alarms of the
    whole rule: a clean recording is a false alarm when its overall max |Z| exceeds
    ``detect_threshold`` or any late cell exceeds the threshold fitted without it."""
    files = sorted(p for dd in dirs for p in Path(dd).glob("scan_*.json"))
    rows = [json.loads(p.read_text()) for p in files if "max_z_shape" in json.loads(p.read_text())]
    n = len(rows)
    if n < 3:
        sys.exit(f"{n} clean recordings with shape statistics: too few to calibrate")
    C = np.array([[max(r["max_z_shape"][c][f]) for c, f in LATE_CELLS] for r in rows])   # (n, cells)
    top = np.array([max(max(v) for v in r["max_z"].values()) for r in rows])
    T = shape_thresholds(C, margin, alpha)
    for j, (c, f) in enumerate(LATE_CELLS):
        print(f"  {c:9s} {f:5s} threshold {T[j]:6.1f}   clean maxima " + " ".join(f"{x:.1f}" for x in sorted(C[:, j])))
    fa = [_name(rows[i]) for i in range(n) if top[i] > detect_threshold
          or np.any(C[i] > shape_thresholds(np.delete(C, i, axis=0), margin, alpha))]
    print(f"{n} clean recordings; overall max |Z| over {detect_threshold}: {int((top > detect_threshold).sum())}; "
          f"leave-one-out false alarms of the whole rule {len(fa)} of {n} {fa}"
          + (f" (one-sided 95 % upper bound {100 * (1.0 - 0.05 ** (1.0 / n)):.0f} %)" if not fa else ""))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("stats")
    s.add_argument("dirs", nargs="+")
    s.add_argument("--out", required=True)
    f = sub.add_parser("fit")
    f.add_argument("dirs", nargs="+")
    f.add_argument("--margin", type=float, default=1.1)
    f.add_argument("--alpha", type=float, default=0.05)
    g = sub.add_parser("fit-shapes")
    g.add_argument("dirs", nargs="+")
    g.add_argument("--margin", type=float, default=1.1)
    g.add_argument("--alpha", type=float, default=0.05)
    g.add_argument("--detect-threshold", type=float, default=49.0)
    a = ap.parse_args()
    if a.cmd == "stats":
        cmd_stats(a.dirs, a.out)
    elif a.cmd == "fit-shapes":
        cmd_fit_shapes(a.dirs, a.margin, a.alpha, a.detect_threshold)
    else:
        cmd_fit(a.dirs, a.margin, a.alpha)


if __name__ == "__main__":
    main()
