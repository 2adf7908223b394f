"""Calibrate the pad-normal scan's margin (config/diagnose_pad_normal.yaml; mars_lander_sim/diagnose/padnormal.py).

    python scripts/calibrate_padnormal.py stats CORPUS_DIR [CORPUS_DIR ...] [--clean-only]
    python scripts/calibrate_padnormal.py fit --cal DIR... [--held-out DIR...] [--target 0.01] [--write]
    python scripts/calibrate_padnormal.py show DIR...

``stats`` runs the diagnosis up to its located onset (``Diagnoser._locate_only``) on every recording
of a corpus (``mars-lander corpus``), simulates the pad-normal templates (padnormal.templates) and
stores per recording ``padnormal_rec_XXX.json``: the 1-dof q of each model (pads 1-4, the CoM's normal
force, the body moment) on the pose, the best pad, its margin over the strongest rival, and the key's row
(effect, leg, onset). ``fit`` takes the clean recordings of the --cal corpora (the protocol of
scripts/calibrate_forcescan.py): on the pad's score (padnormal.judge: its margin less its spread) the
threshold T = max(1.1 x the largest clean score, the Gumbel (1 - target) quantile of the clean scores) - a ``--target`` per-recording false-alarm rate (a
clean recording whose best pad clears T would be read as pad-local); leave-one-out: each clean
recording against the T of the others (the count that clears it is the measured LOO rate); then on
--held-out: its clean recordings' false alarms and its affected ones' significant / right pad. ``show``
prints each recording's row. ``--write`` stores T and the calibration in config/diagnose_pad_normal.yaml.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from mars_lander_sim.diagnose.detect import gumbel_quantile


def cmd_stats(dirs: list[str], clean_only: bool) -> None:
    from mars_lander_sim.diagnose import padnormal as pn
    from mars_lander_sim.diagnose.fitting import Diagnoser

    for dd in dirs:
        key = yaml.safe_load((Path(dd) / "key.yaml").read_text())
        for e in key["recordings"]:
            out = Path(dd) / f"padnormal_{Path(e['bag']).name}.json"
            if out.exists() or (clean_only and e["effect"] not in (None, "no_effect")):
                continue
            d = Diagnoser()
            d._locate_only = True
            d.fit(Path(dd) / e["bag"])
            row: dict[str, Any] = {"bag": e["bag"], "effect": e["effect"], "leg": e.get("leg"),
                                   "onset_recording_s": e.get("onset_recording_s"), "verdict": d.verdict_}
            if getattr(d, "alignment_", None) is not None and "pose" in d.residuals_before_:
                res = pn.scan_models(pn.templates(d))
                row["models"] = res  # every model's best profile with its b, A: ``fit`` judges them again
                row.update(judged(row))
            out.write_text(json.dumps(row, indent=1, default=float))
            print(dd, e["bag"], e["effect"], e.get("leg"), row.get("best_pad"), "%.1f" % row.get("margin_q1", np.nan),
                  flush=True)


def judged(row: dict[str, Any]) -> dict[str, Any]:
    """padnormal.judge of a stats row's stored profiles (margin 0): q1, best pad, margins."""
    from mars_lander_sim.diagnose import padnormal as pn

    ev = pn.judge(row["models"], 0.0)
    return {"q1": ev["q1"], "order": ev["order"], "margin_q1": ev["margin_q1"], "score": ev["score"], "margins": ev["margins"],
            "moment_axis_q": ev["moment_axis_q"], "strongest_rival": ev["strongest_rival"], "best_pad": ev["leg"]}


def rows_of(dirs: list[str]) -> list[dict[str, Any]]:
    out = []
    for dd in dirs:
        for p in sorted(Path(dd).glob("padnormal_rec_*.json")):
            r = json.loads(p.read_text())
            r["_dir"] = dd
            if "models" in r:
                r.update(judged(r))  # today's rule on the stored profiles
            out.append(r)
    return out


def threshold(m: np.ndarray, target: float) -> float:
    """T = max(1.1 x the largest score (0.9 x when it is negative: always above it), the Gumbel (1 - target)
    quantile of the scores) (module doc)."""
    big = float(np.max(m))
    t = 1.1 * big if big > 0 else 0.9 * big
    return max(t, gumbel_quantile(m, 1.0 - target)) if m.size >= 3 else t


def cmd_fit(cal: list[str], held: list[str], target: float, write: bool) -> None:
    cal_rows, held_rows = rows_of(cal), rows_of(held)  # read and judged once
    rc = [r for r in cal_rows if r["effect"] in (None, "no_effect") and "score" in r]
    m = np.array([r["score"] for r in rc])
    if m.size < 3:
        sys.exit(f"only {m.size} clean recordings with stats in {cal}")
    T = threshold(m, target)
    loo = [bool(m[i] >= threshold(np.delete(m, i), target)) for i in range(m.size)]
    print(f"clean cal: n = {m.size}, scores {m.min():.1f} .. {m.max():.1f} (median {np.median(m):.1f}); "
          f"T = {T:.2f} (max x 1.1, or x 0.9 when negative: {(1.1 if m.max() > 0 else 0.9) * m.max():.2f}; Gumbel Q{1 - target:g} {gumbel_quantile(m, 1 - target):.2f})")
    print(f"leave-one-out: {sum(loo)} of {m.size} clean recordings clear the others' T")
    for r in cal_rows + held_rows:
        if r["effect"] not in (None, "no_effect") and "score" in r:
            print(f"  {r['_dir']} {r['bag']} {r['effect']} leg {r['leg']}: best pad {r['best_pad']}, "
                  f"score {r['score']:.1f}, significant {r['score'] >= T}, right {r['best_pad'] == r['leg']}")
    hc = [r for r in held_rows if r["effect"] in (None, "no_effect") and "score" in r]
    if hc:
        fa = sum(r["score"] >= T for r in hc)
        print(f"held-out clean: {fa} of {len(hc)} clear T (scores {min(r['score'] for r in hc):.1f} .. "
              f"{max(r['score'] for r in hc):.1f})")
    if write:
        from mars_lander_sim.common.paths import config_file
        from mars_lander_sim.diagnose.padnormal import NULL_FILE

        NULL_PATH = config_file(NULL_FILE)
        cal_doc = {"rule": "max(1.1 x largest clean score (0.9 x if negative), Gumbel quantile 1 - target)", "target_per_recording": target,
                   "corpora": cal, "n_clean": int(m.size), "largest": float(m.max()),
                   "gumbel_quantile": float(gumbel_quantile(m, 1 - target)), "leave_one_out_false_alarms": int(sum(loo)),
                   "command": "python scripts/calibrate_padnormal.py fit --cal " + " ".join(cal) + " --write"}
        NULL_PATH.write_text("# the pad-normal scan's margin (padnormal.py), written by scripts/calibrate_padnormal.py\n"
                             + yaml.safe_dump({"margin_q1": round(float(T), 2), "calibration": cal_doc}, sort_keys=False))
        print("wrote", NULL_PATH)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("stats")
    s.add_argument("dirs", nargs="+")
    s.add_argument("--clean-only", action="store_true")
    f = sub.add_parser("fit")
    f.add_argument("--cal", nargs="+", required=True)
    f.add_argument("--held-out", nargs="*", default=[])
    f.add_argument("--target", type=float, default=0.01)
    f.add_argument("--write", action="store_true")
    sh = sub.add_parser("show")
    sh.add_argument("dirs", nargs="+")
    a = ap.parse_args(argv)
    if a.cmd == "stats":
        cmd_stats(a.dirs, a.clean_only)
    elif a.cmd == "fit":
        cmd_fit(a.cal, a.held_out, a.target, a.write)
    else:
        for r in rows_of(a.dirs):
            print(r["_dir"], r["bag"], r["effect"], r.get("leg"), r.get("verdict"), r.get("best_pad"),
                  None if "score" not in r else round(r["score"], 1), r.get("strongest_rival"),
                  {k: round(v, 1) for k, v in (r.get("q1") or {}).items()},
                  {k: round(v, 1) for k, v in (r.get("margins") or {}).items()})


if __name__ == "__main__":
    main()
