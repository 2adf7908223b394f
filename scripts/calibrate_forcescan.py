"""Calibrate the force scan's clean floor (config/diagnose_force_null.yaml) on clean recordings.

    python scripts/calibrate_forcescan.py stats CORPUS_DIR [CORPUS_DIR ...] [--clean-only] [--tag T]
    python scripts/calibrate_forcescan.py fit --cal DIR... [--held-out DIR...] [--write]
    python scripts/calibrate_forcescan.py inject --cal DIR... --held-out DIR...
    python scripts/calibrate_forcescan.py stats CORPUS_DIR... --vertical-only [--clean-only]
    python scripts/calibrate_forcescan.py fit-z --cal DIR... [--held-out DIR...] [--quantile P] [--write]

``stats`` runs the diagnosis up to its model uncertainty (``Diagnoser`` with ``_locate_only``)
on every recording of a corpus (``mars-lander corpus`` or ``corpus.generate``), simulates the
elementary force boxes (forcescan.templates) and stores per recording ``stats_rec_XXX.npz``:
b, G over all channels and over the accelerometer alone, the element starts, touchdown and the
key's row. ``fit`` takes the clean recordings of the --cal corpora: the floor s^2(a, L) from all
of them; the threshold = the largest leave-one-out max Z (each clean recording scanned against
the floor of the others) or the Gumbel ``--quantile`` of those maxima, the larger, times
``--margin``, for each of the two branches (every channel; the accelerometer alone); then the
false-alarm rate on the clean recordings of --held-out and the detections of its affected ones. ``inject`` adds the model's response to
a force box of P newtons (world x or y, linear in P) to the held-out clean recordings and
reports the smallest P detected with its box start within 10 ms in >= 90 % of them per box length
and start: the detectable amplitude curve (linear injection: optimistic where the model's own
response to a small force is not additive, see docs/diagnose.md).

The vertical branch (forcevert.py, session 16) has its own floor and threshold: ``stats --vertical-only``
stores per recording ``statsz_rec_XXX.npz`` (b_z, G_z over all channels from the vertical elements,
forcevert.templates_z; no horizontal run), and ``fit-z`` computes the floor s_z^2(a, L) and the
threshold by the same rule as ``fit`` (largest leave-one-out max Z or the Gumbel ``--quantile`` of them,
the larger, times ``--margin``; 1 degree of freedom), reports the false alarms of --held-out's clean
recordings and the detections of its affected ones, and with ``--write`` replaces only the vertical
fields (span_z_s, s2_z, threshold_z, calibration_z) of config/diagnose_force_null.yaml.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import yaml

from mars_lander_sim.diagnose import forcescan as fs
from mars_lander_sim.diagnose.detect import gumbel_quantile


def cmd_stats(dirs: list[str], clean_only: bool = False, tag: str = "", vertical_only: bool = False) -> None:
    from mars_lander_sim.diagnose import forcevert as fv
    from mars_lander_sim.diagnose.fitting import Diagnoser

    for dd in dirs:
        key = yaml.safe_load((Path(dd) / "key.yaml").read_text())
        for e in key["recordings"]:
            out = Path(dd) / f"stats{'z' if vertical_only else ''}{tag}_{Path(e['bag']).name}.npz"
            if out.exists() or (clean_only and e["effect"] is not None):
                continue
            d = Diagnoser()
            d._locate_only = True
            d.force_scan = False  # the templates are simulated once, below
            d.fit(Path(dd) / e["bag"])
            if vertical_only:
                ser, times, names = fs.scan_inputs(d)
                Hz, _, t_elz = fv.templates_z(d)
                bz, Gz = fs.element_stats(ser, Hz, times, names, axes=1)
                np.savez(out, b=bz, G=Gz, t_elem=t_elz, t_td=d.alignment_.t_touch_rec, key=yaml.safe_dump(e))
                print(out, flush=True)
                continue
            ser, H, times, names, t_elem = fs.templates(d)
            b, G = fs.element_stats(ser, H, times, names)
            acc = fs.accel_channel(d)
            ba, Ga = fs.element_stats(ser, H, times, names, channels=(acc,))
            np.savez(out, b=b, G=G, ba=ba, Ga=Ga, t_elem=t_elem, t_td=d.alignment_.t_touch_rec,
                     key=yaml.safe_dump(e))
            print(out, flush=True)


def load(dirs: list[str], tag: str = "", prefix: str = "stats") -> list[dict]:
    """The saved stats of the corpora ``dirs`` (``stats``; ``prefix`` "statsz": ``stats --vertical-only``,
    which has no accelerometer branch ``ba`` / ``Ga``)."""
    out = []
    for dd in dirs:
        for p in sorted(Path(dd).glob(f"{prefix}{tag}_rec_*.npz")):
            z = np.load(p)
            out.append({"path": str(p), **{k: z[k] for k in ("b", "G", "ba", "Ga") if k in z.files},
                        "t_elem": z["t_elem"], "t_td": float(z["t_td"]), "key": yaml.safe_load(str(z["key"]))})
    return out


def estimates(S: list[dict], min_len: int, max_len: int, accel: bool = False) -> list[tuple[np.ndarray, np.ndarray]]:
    return [fs.box_estimates(s["ba" if accel else "b"], s["Ga" if accel else "G"], min_len, max_len) for s in S]


def _g4(rows: list[list[float]]) -> list[list[float]]:
    """A table's variances to 4 significant digits (the floor is known to a few per cent at best)."""
    return [[float(f"{v:.4g}") for v in row] for row in rows]


def _rounded(data: dict) -> dict:
    """The table's variances to 4 significant digits (:func:`_g4`), its thresholds to 3 decimals."""
    out = {**data, "s2": _g4(data["s2"]), "threshold": round(data["threshold"], 3)}
    if data.get("s2_accel"):
        out["s2_accel"] = _g4(data["s2_accel"])
        out["threshold_accel"] = round(data["threshold_accel"], 3)
    return out


def _branch(cal: list[dict], lo: int, hi: int, accel: bool, quantile: float, margin: float
            ) -> tuple[np.ndarray, float, np.ndarray]:
    """(floor, threshold, leave-one-out max Z) of one branch on the clean calibration recordings:
    the threshold is the larger of the largest leave-one-out max Z and the Gumbel ``quantile`` of
    them, times ``margin``."""
    est = estimates(cal, lo, hi, accel=accel)
    loo = []
    for i in range(len(cal)):
        s2 = fs.floor_variance([e for j, e in enumerate(est) if j != i])
        loo.append(fs.best_box(*est[i], s2)[2])
    z = np.array(loo)
    return fs.floor_variance(est), float(max(z.max(), gumbel_quantile(z, quantile)) * margin), z


def cmd_fit(a: argparse.Namespace) -> None:
    lo, hi = int(round(fs.MIN_BOX_S / fs.ELEM_S)), int(round(fs.MAX_BOX_S / fs.ELEM_S))
    cal = [s for s in load(a.cal, a.tag) if s["key"]["effect"] is None]
    s2, thr, loo = _branch(cal, lo, hi, False, a.quantile, a.margin)
    s2a, thra, looa = _branch(cal, lo, hi, True, a.quantile, a.margin)
    for nm, z, t in (("all channels", loo, thr), ("accelerometer", looa, thra)):
        print(f"{nm}: {len(cal)} clean recordings, leave-one-out max Z: " + ", ".join(f"{v:.2f}" for v in sorted(z))
              + f"; threshold {t:.2f}")
    if a.held_out:
        H = load(a.held_out, a.tag)
        fa, det = [], []
        for s, (F, V), (Fa, Va) in zip(H, estimates(H, lo, hi), estimates(H, lo, hi, accel=True)):
            _, _, z = fs.best_box(F, V, s2)
            _, _, za = fs.best_box(Fa, Va, s2a)
            acc_branch = za / thra > z / thr
            aa, L = fs.locate_box(Fa, Va, s2a, thra) if acc_branch else fs.locate_box(F, V, s2, thr)
            e = s["key"]
            t0 = s["t_elem"][aa] - s["t_td"]
            on = None if e.get("onset_recording_s") is None else e["onset_recording_s"] - s["t_td"]
            hit = bool(z > thr or za > thra)
            (fa if e["effect"] in (None, "no_effect") else det).append(hit)
            print(f"  {Path(s['path']).name} {e['effect']}: Z {z:.2f} / accel {za:.2f} {'DETECTED' if hit else ''} "
                  f"box [{1e3 * t0:.0f}, {1e3 * (t0 + L * fs.ELEM_S):.0f}] ms"
                  + ("" if on is None else f", truth onset {1e3 * on:.1f} ms {e['params']}"))
        print(f"held out: false alarms {sum(fa)} of {len(fa)} clean, detected {sum(det)} of {len(det)} affected")
    if a.write:
        nt = fs.null_from(s2, thr, lo, hi, f"scripts/calibrate_forcescan.py fit --cal {' '.join(a.cal)} "
                                           f"--quantile {a.quantile} --margin {a.margin}: {len(cal)} clean recordings, "
                                           f"leave-one-out max Z {loo.max():.2f} (all channels), {looa.max():.2f} "
                                           f"(accelerometer); thresholds max(largest, Gumbel {a.quantile} quantile)",
                          s2_accel=s2a, threshold_accel=thra)
        path = Path(__file__).resolve().parents[1] / "config" / fs.NULL_FILE
        path.write_text("# The force scan's clean floor (mars_lander_sim/diagnose/forcescan.py); written by\n"
                        "# scripts/calibrate_forcescan.py fit --write. s2[a]: N^2 per axis, boxes starting at\n"
                        "# element a, lengths min_len, min_len + 1, ... elements of elem_s; s2_accel: the same\n"
                        "# for the boxes fitted on the accelerometer alone (its own threshold_accel).\n"
                        + yaml.safe_dump(_rounded(nt.model_dump()), sort_keys=False, width=120, default_flow_style=None))
        print("wrote", path)


def cmd_fit_z(a: argparse.Namespace) -> None:
    """The vertical branch's floor and threshold (module doc), its held-out check, and ``--write``."""
    from mars_lander_sim.diagnose import forcevert as fv

    lo, hi = int(round(fs.MIN_BOX_S / fs.ELEM_S)), int(round(fs.MAX_BOX_S / fs.ELEM_S))
    cal = [s for s in load(a.cal, a.tag, "statsz") if s["key"]["effect"] is None]
    s2, thr, loo = _branch(cal, lo, hi, False, a.quantile, a.margin)
    print(f"vertical: {len(cal)} clean recordings, leave-one-out max Z: " + ", ".join(f"{v:.2f}" for v in sorted(loo))
          + f"; Gumbel {a.quantile} quantile {gumbel_quantile(loo, a.quantile):.2f}; threshold {thr:.2f}")
    with np.errstate(invalid="ignore"):
        for L in (2, 5, 10, 30):
            col = s2[:, L]
            print(f"  floor s_z (N, sqrt of s2) of {10 * L} ms boxes, from element 0 (-10 ms) every 50 ms: "
                  + ", ".join(f"{np.sqrt(v):.0f}" for v in col[::5] if np.isfinite(v)))
    if a.held_out:
        H = load(a.held_out, a.tag, "statsz")
        fa: list[bool] = []
        det: list[bool] = []
        for s, (F, V) in zip(H, estimates(H, lo, hi)):
            E = min(s2.shape[0], F.shape[0])
            z = fs.best_box(F[:E], V[:E], s2[:E])[2]
            aa, L = fs.locate_box(F[:E], V[:E], s2[:E], thr)
            e = s["key"]
            t0 = s["t_elem"][aa] - s["t_td"]
            on = None if e.get("onset_recording_s") is None else e["onset_recording_s"] - s["t_td"]
            hit = bool(z > thr)
            (fa if e["effect"] in (None, "no_effect") else det).append(hit)
            print(f"  {Path(s['path']).name} {e['effect']}: Z {z:.2f} {'DETECTED' if hit else ''} "
                  f"box [{1e3 * t0:.0f}, {1e3 * (t0 + L * fs.ELEM_S):.0f}] ms F_z {F[aa, L, 0]:.0f} N"
                  + ("" if on is None else f", truth onset {1e3 * on:.1f} ms {e['params']}"))
        print(f"held out: false alarms {sum(fa)} of {len(fa)} clean, detected {sum(det)} of {len(det)} affected")
    if a.write:
        path = Path(__file__).resolve().parents[1] / "config" / fs.NULL_FILE
        nt = fs.load_null(path)
        rows = fs._ragged(s2, lo, hi)
        upd = {"span_z_s": fv.SPAN_Z_S, "s2_z": _g4(rows),
               "threshold_z": round(thr, 3),
               "calibration_z": f"scripts/calibrate_forcescan.py fit-z --cal {' '.join(a.cal)} --quantile {a.quantile} "
                                f"--margin {a.margin}: {len(cal)} clean recordings, leave-one-out max Z {loo.max():.2f}; "
                                f"threshold max(largest, Gumbel {a.quantile} quantile) x margin" + (f" ({a.note})" if a.note else "")}
        text = path.read_text()
        head = text[: text.index("elem_s:")]
        data = {k: v for k, v in nt.model_dump().items() if k not in upd}
        body = yaml.safe_dump(data, sort_keys=False, width=120, default_flow_style=None)
        path.write_text(head + body + yaml.safe_dump(upd, sort_keys=False, width=120, default_flow_style=None))
        print("wrote", path)


def _injected(s: dict, nt: fs.NullTable, s2: np.ndarray, a0: int, L: int, Fv: np.ndarray) -> tuple[bool, int]:
    """(detected, located start element) of a clean recording's stats with the model's response to a
    force Fv (N, world x, y) over elements [a0, a0 + L) added linearly, both branches (forcescan.scan_force)."""
    out = []
    for bk, Gk, table, thr in (("b", "G", s2, nt.threshold), ("ba", "Ga", nt.table(accel=True), nt.threshold_accel)):
        if thr is None or (bk == "ba" and not nt.s2_accel):
            continue
        b = s[bk] + np.einsum("eiwj,wj->ei", s[Gk][:, :, a0:a0 + L, :], np.tile(Fv, (L, 1)))
        F, V = fs.box_estimates(b, s[Gk], nt.min_len, nt.max_len)
        E = min(table.shape[0], F.shape[0])
        z = fs.best_box(F[:E], V[:E], table[:E])[2]
        out.append((z / thr, z > thr, fs.locate_box(F[:E], V[:E], table[:E], thr)[0]))
    best = max(out)
    return any(o[1] for o in out), best[2]


def cmd_inject(a: argparse.Namespace) -> None:
    nt = fs.load_null()
    s2 = nt.table()
    clean = [s for s in load(a.held_out, a.tag) if s["key"]["effect"] in (None, "no_effect")]
    amps = [100, 200, 400, 800, 1600, 3200]
    print(f"{len(clean)} held-out clean recordings x (world x, world y), thresholds {nt.threshold:.2f} (all channels), "
          f"{nt.threshold_accel} (accelerometer): share "
          "detected (Z > threshold) / detected with the box start within 10 ms, per force P (N)")
    print("  start  length  " + "  ".join(f"{P:>9d}" for P in amps))
    for start_ms in (30, 150):
        for L_ms in (20, 50, 100, 200, 300):
            a0, L = (start_ms + 10) // 10, L_ms // 10
            if a0 + L > clean[0]["b"].shape[0]:
                continue
            cells = []
            for P in amps:
                det = loc = 0
                for s in clean:
                    for psi in (0.0, np.pi / 2):
                        Fv = P * np.array([np.cos(psi), np.sin(psi)])
                        hit, aa = _injected(s, nt, s2, a0, L, Fv)
                        det += hit
                        loc += hit and abs(aa - a0) <= 1
                n = 2 * len(clean)
                cells.append(f"{det / n:4.0%}/{loc / n:4.0%}")
            print(f"  {start_ms:4d}ms {L_ms:5d}ms  " + "  ".join(f"{c:>9s}" for c in cells))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("stats")
    p.add_argument("dirs", nargs="+")
    p.add_argument("--clean-only", action="store_true")
    p.add_argument("--vertical-only", action="store_true", help="only the vertical elements (statsz_*.npz)")
    p.add_argument("--tag", default="", help="file-name tag of the stats (several code versions side by side)")
    p = sub.add_parser("fit")
    p.add_argument("--tag", default="")
    p.add_argument("--cal", nargs="+", required=True)
    p.add_argument("--held-out", nargs="*", default=[])
    p.add_argument("--margin", type=float, default=1.0)
    p.add_argument("--quantile", type=float, default=0.975,
                   help="each branch's threshold: at least this Gumbel quantile of the leave-one-out max Z "
                        "(two branches: the false-alarm rates add)")
    p.add_argument("--write", action="store_true")
    p = sub.add_parser("fit-z", help="the vertical branch's floor and threshold (forcevert.py)")
    p.add_argument("--tag", default="")
    p.add_argument("--cal", nargs="+", required=True)
    p.add_argument("--held-out", nargs="*", default=[])
    p.add_argument("--margin", type=float, default=1.0)
    p.add_argument("--quantile", type=float, default=0.99)
    p.add_argument("--note", default="", help="what the --cal corpora are (kept in calibration_z)")
    p.add_argument("--write", action="store_true")
    p = sub.add_parser("inject")
    p.add_argument("--held-out", nargs="+", required=True)
    p.add_argument("--tag", default="")
    a = ap.parse_args(argv)
    if a.cmd == "stats":
        cmd_stats(a.dirs, a.clean_only, a.tag, a.vertical_only)
    elif a.cmd == "fit":
        cmd_fit(a)
    elif a.cmd == "fit-z":
        cmd_fit_z(a)
    else:
        cmd_inject(a)


if __name__ == "__main__":
    main(sys.argv[1:])
