"""Outside-effect evaluation of the diagnosis (issue 16): diagnose a corpus blind, then score it.

    python scripts/diagnose_outside_eval.py run CORPUS OUT [I,J,...]     # one verdict JSON per bag in OUT
    python scripts/diagnose_outside_eval.py locate CORPUS OUT [I,J,...]  # the detection stage only (~10 s CPU each)
    python scripts/diagnose_outside_eval.py summary CORPUS OUT           # per recording and per kind

CORPUS is a directory written by `mars-lander corpus` (bags/ and key.yaml, e.g. with
`--truth-effect pkg.mod:Class` for effects outside the library). `summary` prints, per recording,
the verdict, the legs, the onset error (the verdict's onset_s minus the key's onset, ms), the
force scan's score and the proposal's out-of-sample share, and the pad-local evidence of an unexplained
verdict (padlocal.refine: the best pad, its margin, taken or not, the located legs); per kind the counts of unexplained,
right leg first, onset within 10 ms, all three, and proposals. Runs already in OUT are skipped.
``locate`` stops after the located onset (``Diagnoser._locate_only``: verdict "located" or "none",
no fit, no proposal); ``summary`` then counts "detected" (not "none") with the right leg and the
onset within 10 ms. With CORPUS/visibility.json (`scripts/effect_visibility.py CORPUS --json
CORPUS/visibility.json`) each recording also shows its effect's matched-filter SNR (an upper bound), the time its signature first departs by 3 sigma, and the onset error against that
time as well ("onset10_visible" per kind: an effect that builds up slowly shows in the data later
than its force starts, and no method can place it earlier).
"""
from __future__ import annotations

import json
import sys
import time
from collections import defaultdict
from pathlib import Path

import yaml


def run(corpus: Path, out: Path, which: str | None, locate_only: bool = False) -> None:
    from mars_lander_sim.diagnose.fitting import Diagnoser
    from mars_lander_sim.diagnose.locate import legs_involved

    out.mkdir(parents=True, exist_ok=True)
    key = yaml.safe_load((corpus / "key.yaml").read_text())
    idx = [int(x) for x in which.split(",")] if which else range(len(key["recordings"]))
    for i in idx:
        e = key["recordings"][i]
        p = out / f"{Path(e['bag']).name}.json"
        if p.exists():
            continue
        t, c = time.time(), time.process_time()
        d = Diagnoser()
        d._locate_only = locate_only
        d.fit(corpus / e["bag"])
        v = d.to_dict() if not locate_only else {
            "verdict": d.verdict_, "legs": legs_involved(d.mismatches_), "onset_s": d.onset_,
            "onset_kind": d.onset_kind_, "force_scan": d.force_scan_, "sparse_proposal": None,
            "mismatches": [m.as_dict(d.alignment_.t_touch_rec) for m in d.mismatches_]}
        v["_eval"] = {"wall_s": time.time() - t, "cpu_s": time.process_time() - c,
                    "onset_changepoint": getattr(d, "onset_changepoint_", None)}
        p.write_text(json.dumps(v, indent=1, allow_nan=False, default=str))
        print(i, e["effect"], v["verdict"], "%.0f s wall %.0f s cpu" % (time.time() - t, time.process_time() - c), flush=True)


def summary(corpus: Path, vd: Path) -> None:
    key = yaml.safe_load((corpus / "key.yaml").read_text())
    kinds = defaultdict(lambda: defaultdict(int))
    vis_p = corpus / "visibility.json"  # scripts/effect_visibility.py --json: the effect's own SNR upper bound
    vis = {f"rec_{r['index']:03d}": r for r in json.loads(vis_p.read_text())} if vis_p.is_file() else {}
    for e in key["recordings"]:
        p = vd / (Path(e["bag"]).name + ".json")
        if not p.exists():
            continue
        v = json.loads(p.read_text())
        k = e["effect"] or "clean"
        td = e["touchdown_recording_s"]
        on_t = e.get("onset_recording_s")
        err = None if (v["onset_s"] is None or on_t is None) else 1e3 * (v["onset_s"] - on_t)
        sp = v.get("sparse_proposal") or {}
        share = sp.get("share_out_of_sample")
        legs = v.get("legs") or []
        right_leg = None if e.get("leg") is None else (bool(legs) and legs[0] == e["leg"])
        unexpl = v["verdict"] == "unexplained"
        named = v["verdict"] not in ("unexplained", "none", "located")
        ok = unexpl and (right_leg is not False) and err is not None and abs(err) <= 10.0
        det_ok = v["verdict"] != "none" and (right_leg is not False) and err is not None and abs(err) <= 10.0
        K = kinds[k]
        K["n"] += 1
        K["unexplained"] += unexpl
        K["named"] += named
        K["none"] += v["verdict"] == "none"
        K["ok_all"] += ok
        K["detected_leg_onset"] += det_ok
        K["onset10"] += (err is not None and abs(err) <= 10)
        K["right_leg"] += bool(right_leg)
        K["leg_n"] += right_leg is not None
        K["proposed"] += sp.get("status") == "proposed"
        fsd = v.get("force_scan") or {}
        th = (v.get("acceptance") or {}).get("time_holdout") or {}
        th_s = f' time hold-out rejected {v.get("best_candidate")}' if th.get("worse") else ""
        vr = vis.get(Path(e["bag"]).name)
        if vr is not None:  # the first 3-sigma departure of the effect's own signature: the data's onset
            fv = vr.get("first_visible_s")
            err_v = None if (v["onset_s"] is None or fv is None) else 1e3 * (v["onset_s"] - (td + fv))
            K["onset10_visible"] += err_v is not None and abs(err_v) <= 10.0
            th_s += (f' SNR {vr["snr"]:.0f} ({vr.get("snr_given_conditions", float("nan")):.0f} given conditions), '
                     f'visible from {"-" if fv is None else f"{1e3 * fv:.0f}"} ms, onset err vs visible '
                     f'{"-" if err_v is None else f"{err_v:+.1f}"} ms')
        pl = v.get("pad_local") or {}  # padlocal.refine (session 15): the pad scan's leg and onset, when taken
        if pl:
            th_s += (f' pad-local pad {pl.get("leg")} margin {pl.get("margin_q") or float("nan"):.1f} '
                     f'{"taken" if pl.get("taken") else "not taken"} (located legs {pl.get("legs_located")})')
        print(f'{Path(e["bag"]).name} {k:20s} leg {str(e.get("leg")):4s} -> {v["verdict"]:20s} legs {str(legs):12s} onset err '
              f'{"-" if err is None else f"{err:+.1f}"} ms (truth {"-" if on_t is None else f"{1e3 * (on_t - td):.0f}"} ms, {v.get("onset_kind")}) '
              f'fs Z {fsd.get("z", float("nan")):.1f}/{fsd.get("z_accel_floor") or float("nan"):.1f} {fsd.get("branch", "")} added {fsd.get("added")} '
              f'proposal {sp.get("status", "-")[:12]} {"" if share is None else f"{share:.2f}"} cpu {v.get("_eval", {}).get("cpu_s", float("nan")):.0f}{th_s}')
    print()
    tot = defaultdict(int)
    for k, K in kinds.items():
        print(f'{k:20s} n {K["n"]} unexplained {K["unexplained"]} named {K["named"]} none {K["none"]} right-leg {K["right_leg"]}/{K["leg_n"]} onset<=10ms {K["onset10"]} all-three {K["ok_all"]} detected+leg+onset {K["detected_leg_onset"]} proposed {K["proposed"]}')
        if k != "clean":
            for q in K:
                tot[q] += K[q]
    print('affected total', dict(tot))


if __name__ == "__main__":
    if len(sys.argv) < 4 or sys.argv[1] not in ("run", "locate", "summary"):
        sys.exit(__doc__)
    if sys.argv[1] in ("run", "locate"):
        run(Path(sys.argv[2]), Path(sys.argv[3]), sys.argv[4] if len(sys.argv) > 4 else None, sys.argv[1] == "locate")
    else:
        summary(Path(sys.argv[2]), Path(sys.argv[3]))
