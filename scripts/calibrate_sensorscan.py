"""Calibrate the sensor-local glitch scan's clean floor (config/diagnose_sensor_null.yaml) on clean recordings.

    python scripts/calibrate_sensorscan.py stats CORPUS_DIR [CORPUS_DIR ...] [--clean-only] [--only I,J]
    python scripts/calibrate_sensorscan.py fit --cal DIR... [--held-out DIR...] [--margin 1.1] [--write]
    python scripts/calibrate_sensorscan.py show DIR...       # per recording: the strongest glitch, its score
    python scripts/calibrate_sensorscan.py score CORPUS:OUT ...  # verdicts of diagnose_outside_eval.py run|locate

``stats`` runs the diagnosis up to its model uncertainty (``Diagnoser`` with ``_locate_only``, the force
scan off) on every recording of a corpus (``mars-lander corpus``) and stores per recording
``sstats_rec_XXX.json``: per signal and time bin after touchdown (sensorscan.BINS_S) the strongest glitch
of sensorscan.profile_max (shape, start, length, Z, amplitude), for the strongest 12 with |Z| > 5 the
sensor-side test against the body-wrench rival (sensorscan.judge), and the key's row. Only glitches
not explained by the wrench (sensor-side, or untested) count in ``fit``: the detection is both.

``fit`` takes the clean recordings of the --cal corpora. Per signal class (sensorscan.signal_class) and
time bin, the clean recordings' max |Z| over the class's signals, shapes and lengths; the threshold is
the larger of ``--margin`` x their largest and the 1 - 0.01 / K quantile of a Gumbel law fitted to them
(K classes x bins: the target, 1 % per recording over every class and bin together, shared equally). Leave-one-out: each clean
recording is scored against the thresholds of the others (the rate measured on recordings the
threshold did not see); then the false alarms of --held-out's clean recordings and the detections
(score > 1, signal, onset within 10 ms) of its affected ones. ``--write`` writes the floor.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import yaml

from mars_lander_sim.diagnose import sensorscan as ss
from mars_lander_sim.diagnose.detect import gumbel_quantile


def cmd_stats(dirs: list[str], clean_only: bool = False, only: str | None = None) -> None:
    from mars_lander_sim.diagnose.fitting import Diagnoser
    from mars_lander_sim.diagnose.forcescan import scan_inputs

    for dd in dirs:
        key = yaml.safe_load((Path(dd) / "key.yaml").read_text())
        keep = None if only is None else {int(x) for x in only.split(",")}
        for i, e in enumerate(key["recordings"]):
            out = Path(dd) / f"sstats_{Path(e['bag']).name}.json"
            if out.exists() or (clean_only and e["effect"] is not None) or (keep is not None and i not in keep):
                continue
            d = Diagnoser()
            d._locate_only = True
            d.force_scan = False
            d.sensor_scan = False
            d.fit(Path(dd) / e["bag"])
            ser, _, _ = scan_inputs(d)
            t_td = d.alignment_.t_touch_rec
            ys = ss.model_signals(d, ser)
            prof = ss.profile_max(ser, ys, t_td)
            test = sorted([h for v in prof.values() for h in v if abs(h.z) > Z_TEST], key=lambda h: -abs(h.z))[:N_TEST]
            ss.judge(d, ser, ys, test)
            rows = {k: [{"shape": h.shape, "t0_rel": h.t0 - t_td, "L": h.t1 - h.t0, "z": h.z, "amp": h.amplitude,
                         "bin": h.bin, **h.extra} for h in v] for k, v in prof.items()}
            out.write_text(json.dumps({"key": e, "t_td": t_td, "verdict": d.verdict_, "signals": rows}))
            print(out, flush=True)


#: the glitches whose sensor-side test (sensorscan.judge) ``stats`` runs: |Z| above Z_TEST, the
#: strongest N_TEST of a recording (the thresholds fitted are above 6)
Z_TEST, N_TEST = 5.0, 12


def load(dirs: list[str]) -> list[dict]:
    out = []
    for dd in dirs:
        for p in sorted(Path(dd).glob("sstats_rec_*.json")):
            out.append({"path": str(p), **json.loads(p.read_text())})
    return out


def class_max(rec: dict, n_bins: int) -> dict[str, np.ndarray]:
    """Per signal class, the largest |Z| of each bin in one recording's stats."""
    out: dict[str, np.ndarray] = {}
    for name, hits in rec["signals"].items():
        ch, sig = name.split(".", 1)
        c = ss.signal_class(ch, sig)
        a = out.setdefault(c, np.zeros(n_bins))
        for h in hits:
            if h.get("sensor_side") is not False:  # a glitch a body wrench explains is not a sensor alarm
                a[h["bin"]] = max(a[h["bin"]], abs(h["z"]))
    return out


def thresholds(recs: list[dict], margin: float, n_bins: int, rate: float = 0.01) -> dict[str, list[float]]:
    """Per class and bin: the larger of ``margin`` x the largest clean max |Z| and the Gumbel quantile of
    the clean maxima at 1 - rate / K (K classes x bins: a Bonferroni share of the per-recording rate)."""
    cm = [class_max(r, n_bins) for r in recs]
    K = len(cm[0]) * n_bins
    return {c: [float(max(margin * max(m[c][b] for m in cm), gumbel_quantile(np.array([m[c][b] for m in cm]), 1.0 - rate / K)))
                for b in range(n_bins)] for c in cm[0]}


def best(rec: dict, thr: dict[str, list[float]]) -> tuple[float, dict, str]:
    """(score, hit, signal) of one recording's strongest glitch against thresholds ``thr``."""
    top = (0.0, {}, "")
    for name, hits in rec["signals"].items():
        ch, sig = name.split(".", 1)
        t = thr.get(ss.signal_class(ch, sig))
        for h in hits:
            if h.get("sensor_side") is False:
                continue
            if t is not None and abs(h["z"]) / t[h["bin"]] > top[0]:
                top = (abs(h["z"]) / t[h["bin"]], h, name)
    return top


def _expected_signal(e: dict) -> str | None:
    eff, p = e["effect"], e.get("params", {})
    if eff in ("accel_hold", "accel_spike"):
        return "accel.f_" + "xyz"[int(p.get("col", p.get("axis", 1))) - 1]
    if eff == "stroke_hold":
        j = int(p["col"]) - 1
        return f"strokes.stroke_{j // 2 + 1}_{j % 2 + 1}"
    if eff == "pose_hold":
        return "pose." + ("x", "y", "h_m")[int(p["col"]) - 1]
    return None


def cmd_fit(cal: list[str], held: list[str], margin: float, write: bool) -> None:
    n_bins = len(ss.BINS_S) - 1
    recs = [r for r in load(cal) if r["key"]["effect"] is None]
    if len(recs) < 3:
        sys.exit("fewer than 3 clean recordings with stats in --cal")
    thr = thresholds(recs, margin, n_bins)
    print(f"{len(recs)} clean recordings; thresholds (|Z|) per class and bin {ss.BINS_S}:")
    for c, v in sorted(thr.items()):
        print(f"  {c:10s} " + " ".join(f"{x:6.1f}" for x in v))
    loo = []
    for i, r in enumerate(recs):
        t_i = thresholds([q for j, q in enumerate(recs) if j != i], margin, n_bins)
        s, h, name = best(r, t_i)
        loo.append(s)
        if s > 1.0:
            print(f"  leave-one-out false alarm: {r['path']} {name} {h['shape']} t0 {1e3 * h['t0_rel']:.0f} ms score {s:.2f}")
    n_fa = int(np.sum(np.array(loo) > 1.0))
    print(f"leave-one-out: {n_fa} of {len(recs)} clean recordings over the others' thresholds "
          f"(scores max {max(loo):.2f}, median {np.median(loo):.2f})")
    if held:
        hr = load(held)
        clean = [r for r in hr if r["key"]["effect"] is None]
        fa = [(best(r, thr)[0], r["path"]) for r in clean]
        print(f"held-out clean: {sum(s > 1 for s, _ in fa)} of {len(fa)} over the threshold "
              f"(scores {', '.join(f'{s:.2f}' for s, _ in fa)})")
        for r in hr:
            e = r["key"]
            if e["effect"] is None:
                continue
            s, h, name = best(r, thr)
            on = e.get("onset_recording_s")
            err = None if on is None or not h else 1e3 * (h["t0_rel"] + r["t_td"] - on)
            exp = _expected_signal(e)
            print(f"  {Path(r['path']).name:24s} {e['effect']:12s} score {s:6.2f} {name:20s} "
                  f"{h.get('shape', ''):5s} onset err {'' if err is None else f'{err:+.1f} ms'} "
                  f"{'right signal' if exp == name else ('' if exp is None else 'expected ' + exp)}")
    if write:
        body = {"profile": "drop_rig", "bins_s": list(ss.BINS_S), "lengths_s": list(ss.LENGTHS_S), "threshold": thr,
                "target_rate": 0.01,
                "calibration": (f"scripts/calibrate_sensorscan.py fit --cal {' '.join(cal)} --margin {margin}: "
                                f"per class and bin the larger of {margin} x the largest clean max |Z| of {len(recs)} "
                                f"clean recordings and their Gumbel 1 - 0.01 / {len(thr) * n_bins} quantile; "
                                f"leave-one-out {n_fa} of {len(recs)}")}
        p = Path(__file__).resolve().parents[1] / "config" / ss.NULL_FILE
        p.write_text("# The sensor-local glitch scan's clean floor (sensorscan.py), written by\n# "
                     + body["calibration"] + "\n" + yaml.safe_dump(body, sort_keys=False))
        print("wrote", p)


def cmd_show(dirs: list[str]) -> None:
    null = ss.load_null()
    thr = dict(null.threshold)
    for r in load(dirs):
        s, h, name = best(r, thr)
        e = r["key"]
        on = e.get("onset_recording_s")
        err = "" if on is None or not h else f"{1e3 * (h['t0_rel'] + r['t_td'] - on):+.1f} ms"
        print(f"{r['path']:50s} {str(e['effect']):12s} {s:6.2f} {name:20s} {h.get('shape', '')} "
              f"L {1e3 * h.get('L', 0):.0f} ms z {h.get('z', 0):.1f} {err} expected {_expected_signal(e)}")


def cmd_score(pairs: list[str]) -> None:
    """Per recording of each CORPUS:OUT (OUT: ``scripts/diagnose_outside_eval.py run|locate CORPUS OUT``):
    the effect, the verdict, whether the sensor scan made it (its reason), the signals flagged, the
    expected signal, the onset error (ms); then per effect: detected (not none), sensor-made, right
    signal among the flagged, onset within 10 ms, and the clean recordings' false alarms."""
    from collections import defaultdict

    tally: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    for pair in pairs:
        corpus, out = pair.split(":")
        key = yaml.safe_load((Path(corpus) / "key.yaml").read_text())
        for e in key["recordings"]:
            p = Path(out) / f"{Path(e['bag']).name}.json"
            if not p.exists():
                continue
            v = json.loads(p.read_text())
            eff = e["effect"] or "clean"
            flagged = [f"{m['channel']}.{m['signal']}" for m in v.get("mismatches") or []]
            # the sensor scan's own verdict: its reason (run), or "unexplained" from ``locate`` (which
            # otherwise answers "located": sensorscan.verdict_if_only returns before it)
            sensor = (str(v.get("reason") or "").startswith("a short sensor-side glitch")
                      or ("reason" not in v and v["verdict"] == "unexplained"))
            exp = _expected_signal(e)
            on, t = e.get("onset_recording_s"), v.get("onset_s")
            err = None if on is None or t is None else 1e3 * (t - on)
            det = v["verdict"] != "none"
            k = tally[eff]
            k["n"] += 1
            k["detected"] += det
            k["sensor_made"] += sensor
            k["right_signal"] += bool(det and exp is not None and exp in flagged)
            k["onset10"] += bool(det and err is not None and abs(err) <= 10.0)
            print(f"{p}: {eff:12s} {v['verdict']:12s} {'sensor' if sensor else '':6s} expected {exp} "
                  f"flagged {','.join(flagged[:4])}{'...' if len(flagged) > 4 else ''} "
                  f"onset err {'' if err is None else f'{err:+.1f} ms'}")
    for eff, k in sorted(tally.items()):
        print(f"{eff:12s} n {k['n']}  detected {k['detected']}  by the sensor scan {k['sensor_made']}  "
              f"right signal {k['right_signal']}  onset within 10 ms {k['onset10']}")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("stats")
    a.add_argument("dirs", nargs="+")
    a.add_argument("--clean-only", action="store_true")
    a.add_argument("--only", default=None, metavar="I,J", help="only these recording indices")
    f = sub.add_parser("fit")
    f.add_argument("--cal", nargs="+", required=True)
    f.add_argument("--held-out", nargs="*", default=[])
    f.add_argument("--margin", type=float, default=1.1)
    f.add_argument("--write", action="store_true")
    s = sub.add_parser("show")
    s.add_argument("dirs", nargs="+")
    sc = sub.add_parser("score")
    sc.add_argument("pairs", nargs="+")
    args = ap.parse_args(argv)
    if args.cmd == "stats":
        cmd_stats(args.dirs, args.clean_only, args.only)
    elif args.cmd == "fit":
        cmd_fit(args.cal, args.held_out, args.margin, args.write)
    elif args.cmd == "score":
        cmd_score(args.pairs)
    else:
        cmd_show(args.dirs)


if __name__ == "__main__":
    main()
