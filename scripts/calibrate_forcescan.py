"""Calibrate the force scan's clean floor (config/diagnose_force_null.yaml) on clean recordings.

    python scripts/calibrate_forcescan.py stats CORPUS_DIR [CORPUS_DIR ...] [--clean-only] [--tag T]
    python scripts/calibrate_forcescan.py fit --cal DIR... [--held-out DIR...] [--write]
    python scripts/calibrate_forcescan.py inject --cal DIR... --held-out DIR...

``stats`` runs the diagnosis up to its model uncertainty (``Diagnoser`` with ``_locate_only``)
on every recording of a corpus (``mars-lander corpus`` or ``corpus.generate``), simulates the
elementary force boxes (forcescan.templates) and stores per recording ``stats_rec_XXX.npz``:
b, G over all channels and over the accelerometer alone, the element starts, touchdown and the
key's row. ``fit`` takes the clean recordings of the --cal corpora: the floor s^2(a, L) from all
of them; the threshold = the largest leave-one-out max Z (each clean recording scanned against
the floor of the others) times ``--margin``; then the false-alarm rate on the clean recordings
of --held-out and the detections of its affected ones. ``inject`` adds the model's response to
a force box of P newtons (world x or y, linear in P) to the held-out clean recordings and
reports the smallest P detected with its box start within 10 ms in >= 90 % of them per box length
and start: the detectable amplitude curve (linear injection: optimistic where the model's own
response to a small force is not additive, see docs/diagnose.md).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import yaml

from mars_lander_sim.diagnose import forcescan as fs


def cmd_stats(dirs: list[str], clean_only: bool = False, tag: str = "") -> None:
    from mars_lander_sim.diagnose.fitting import Diagnoser

    for dd in dirs:
        key = yaml.safe_load((Path(dd) / "key.yaml").read_text())
        for e in key["recordings"]:
            out = Path(dd) / f"stats{tag}_{Path(e['bag']).name}.npz"
            if out.exists() or (clean_only and e["effect"] is not None):
                continue
            d = Diagnoser()
            d._locate_only = True
            d.fit(Path(dd) / e["bag"])
            ser, H, times, names, t_elem = fs.templates(d)
            b, G = fs.element_stats(ser, H, times, names)
            acc = fs.accel_channel(d)
            ba, Ga = fs.element_stats(ser, H, times, names, channels=(acc,))
            np.savez(out, b=b, G=G, ba=ba, Ga=Ga, t_elem=t_elem, t_td=d.alignment_.t_touch_rec,
                     key=yaml.safe_dump(e))
            print(out, flush=True)


def load(dirs: list[str], tag: str = "") -> list[dict]:
    out = []
    for dd in dirs:
        for p in sorted(Path(dd).glob(f"stats{tag}_rec_*.npz")):
            z = np.load(p)
            out.append({"path": str(p), "b": z["b"], "G": z["G"], "ba": z["ba"], "Ga": z["Ga"],
                        "t_elem": z["t_elem"], "t_td": float(z["t_td"]), "key": yaml.safe_load(str(z["key"]))})
    return out


def estimates(S: list[dict], min_len: int, max_len: int, accel: bool = False) -> list[tuple[np.ndarray, np.ndarray]]:
    return [fs.box_estimates(s["ba" if accel else "b"], s["Ga" if accel else "G"], min_len, max_len) for s in S]


def _rounded(data: dict) -> dict:
    """The table's variances to 4 significant digits (the floor is known to a few per cent at best)."""
    return {**data, "s2": [[float(f"{v:.4g}") for v in row] for row in data["s2"]], "threshold": round(data["threshold"], 3)}


def cmd_fit(a: argparse.Namespace) -> None:
    lo, hi = int(round(fs.MIN_BOX_S / fs.ELEM_S)), int(round(fs.MAX_BOX_S / fs.ELEM_S))
    cal = [s for s in load(a.cal, a.tag) if s["key"]["effect"] is None]
    est = estimates(cal, lo, hi)
    loo = []
    for i in range(len(cal)):
        s2 = fs.floor_variance([e for j, e in enumerate(est) if j != i])
        loo.append(fs.best_box(*est[i], s2)[2])
    s2 = fs.floor_variance(est)
    thr = float(max(loo) * a.margin)
    print(f"calibration: {len(cal)} clean recordings, leave-one-out max Z: "
          + ", ".join(f"{z:.2f}" for z in sorted(loo)) + f"; threshold {thr:.2f}")
    if a.held_out:
        H = load(a.held_out, a.tag)
        fa, det = [], []
        for s, (F, V) in zip(H, estimates(H, lo, hi)):
            aa, L, z = fs.best_box(F, V, s2)
            aa, L = fs.locate_box(F, V, s2, thr)
            e = s["key"]
            t0 = s["t_elem"][aa] - s["t_td"]
            on = None if e.get("onset_recording_s") is None else e["onset_recording_s"] - s["t_td"]
            (fa if e["effect"] is None else det).append(z > thr)
            print(f"  {Path(s['path']).name} {e['effect']}: Z {z:.2f} box [{1e3 * t0:.0f}, {1e3 * (t0 + L * fs.ELEM_S):.0f}] ms"
                  + ("" if on is None else f", truth onset {1e3 * on:.1f} ms {e['params']}"))
        print(f"held out: false alarms {sum(fa)} of {len(fa)} clean, detected {sum(det)} of {len(det)} affected")
    if a.write:
        nt = fs.null_from(s2, thr, lo, hi, f"scripts/calibrate_forcescan.py fit --cal {' '.join(a.cal)} "
                                           f"--margin {a.margin}: {len(cal)} clean recordings, leave-one-out "
                                           f"max Z {max(loo):.2f}")
        path = Path(__file__).resolve().parents[1] / "config" / fs.NULL_FILE
        path.write_text("# The force scan's clean floor (mars_lander_sim/diagnose/forcescan.py); written by\n"
                        "# scripts/calibrate_forcescan.py fit --write. s2[a]: N^2 per axis, boxes starting at\n"
                        "# element a, lengths min_len, min_len + 1, ... elements of elem_s.\n"
                        + yaml.safe_dump(_rounded(nt.model_dump()), sort_keys=False, width=120, default_flow_style=None))
        print("wrote", path)


def cmd_inject(a: argparse.Namespace) -> None:
    nt = fs.load_null()
    s2 = nt.table()
    clean = [s for s in load(a.held_out, a.tag) if s["key"]["effect"] is None]
    amps = [100, 200, 400, 800, 1600, 3200]
    print(f"{len(clean)} held-out clean recordings x (world x, world y), threshold {nt.threshold:.2f}: share "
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
                        b = s["b"] + np.einsum("eiwj,wj->ei", s["G"][:, :, a0:a0 + L, :], np.tile(Fv, (L, 1)))
                        F, V = fs.box_estimates(b, s["G"], nt.min_len, nt.max_len)
                        aa, LL, z = fs.best_box(F, V, s2)
                        aa, LL = fs.locate_box(F, V, s2, nt.threshold)
                        det += z > nt.threshold
                        loc += z > nt.threshold and abs(aa - a0) <= 1
                n = 2 * len(clean)
                cells.append(f"{det / n:4.0%}/{loc / n:4.0%}")
            print(f"  {start_ms:4d}ms {L_ms:5d}ms  " + "  ".join(f"{c:>9s}" for c in cells))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("stats")
    p.add_argument("dirs", nargs="+")
    p.add_argument("--clean-only", action="store_true")
    p.add_argument("--tag", default="", help="file-name tag of the stats (several code versions side by side)")
    p = sub.add_parser("fit")
    p.add_argument("--tag", default="")
    p.add_argument("--cal", nargs="+", required=True)
    p.add_argument("--held-out", nargs="*", default=[])
    p.add_argument("--margin", type=float, default=1.0)
    p.add_argument("--write", action="store_true")
    p = sub.add_parser("inject")
    p.add_argument("--held-out", nargs="+", required=True)
    p.add_argument("--tag", default="")
    a = ap.parse_args(argv)
    if a.cmd == "stats":
        cmd_stats(a.dirs, a.clean_only, a.tag)
    elif a.cmd == "fit":
        cmd_fit(a)
    else:
        cmd_inject(a)


if __name__ == "__main__":
    main(sys.argv[1:])
