"""The late-onset stage (mars_lander_sim/diagnose/lateonset.py) on a corpus: stage once, re-run the fit offline.

    python scripts/late_onset_eval.py stage CORPUS OUT [I,J,...]   # locate-only diagnosis + templates, pickled
    python scripts/late_onset_eval.py onset CORPUS OUT             # lateonset.refine's rule on the pickles: errors

``stage`` runs the detection stage of the diagnosis (``Diagnoser._locate_only``, as
scripts/diagnose_outside_eval.py ``locate``) and the template batch of lateonset.templates (70
re-simulations), and pickles what the onset stage needs (OUT/rec_XXX.pkl: the templates, touchdown, the
located onset and its kind, the earliest alarm, the verdict, the legs); runs already in OUT are skipped.
``onset`` applies lateonset's fit and gates (``lateonset.locate_late``, ``judge``) to each pickle and prints, per
recording, the key's onset after touchdown, the located onset's error before (effect_onset: the shipped
onset of a located-only run) and after (the reported onset with lateonset's rule), the model, shape,
|Z| and 68 % interval, then per kind the count within 10 ms before and after and the median |error|.
Errors are the onset minus the key's onset (the truth effect's 5 % point, truth.TruthEffect.onset), ms.
The clean recordings show whether the rule could move anything there (it only moves onsets; a clean
recording is "none" or a false alarm already).
"""
from __future__ import annotations

import pickle
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import yaml


def stage(corpus: Path, out: Path, which: str | None) -> None:
    from mars_lander_sim.diagnose import lateonset as lo
    from mars_lander_sim.diagnose.fitting import Diagnoser
    from mars_lander_sim.diagnose.locate import legs_involved

    out.mkdir(parents=True, exist_ok=True)
    key = yaml.safe_load((corpus / "key.yaml").read_text())
    idx = [int(x) for x in which.split(",")] if which else range(len(key["recordings"]))
    for i in idx:
        e = key["recordings"][i]
        p = out / f"{Path(e['bag']).name}.pkl"
        if p.exists():
            continue
        c = time.process_time()
        d = Diagnoser()
        d._locate_only = True
        d.fit(corpus / e["bag"])
        c1 = time.process_time()
        row = {"verdict": d.verdict_, "legs": legs_involved(d.mismatches_), "onset_s": d.onset_,
               "onset_kind": d.onset_kind_, "first_alarm_s": lo.first_alarm(d) if d.onset_ is not None else None,
               "t_td": float(d.alignment_.t_touch_rec), "changepoint": getattr(d, "onset_changepoint_", None),
               "tm": None}
        if d.verdict_ != "none":
            row["tm"] = lo.templates(d)
        c2 = time.process_time()
        row["cpu_s"] = {"locate": c1 - c, "templates": c2 - c1}
        p.write_bytes(pickle.dumps(row))
        print(i, e["effect"], d.verdict_, f"locate {c1 - c:.0f} s, templates {c2 - c1:.0f} s cpu", flush=True)


def onset(corpus: Path, out: Path) -> None:
    from mars_lander_sim.diagnose import lateonset as lo

    key = yaml.safe_load((corpus / "key.yaml").read_text())
    kinds: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for e in key["recordings"]:
        p = out / f"{Path(e['bag']).name}.pkl"
        if not p.exists():
            continue
        row = pickle.loads(p.read_bytes())
        k = e["effect"] or "clean"
        on_t = e.get("onset_recording_s")
        td = row["t_td"]
        before, after, info = row["onset_s"], row["onset_s"], "-"
        if row["tm"] is not None:
            c = time.process_time()
            b = lo.judge(lo.locate_late(row["tm"]), td)
            if b["taken"]:
                after = b["onset_s"]
            if "onset_s" in b:
                iv = b["interval_s"]
                info = (f'{"TAKEN" if b["taken"] else "kept"} cross {1e3 * (b["local_crossing_s"] - td):.0f} ms '
                        f'{b["model"]}, {b["shape"]} Z {b["z"]:.1f} 68% [{1e3 * (iv[0] - b["onset_s"]):+.1f}, '
                        f'{1e3 * (iv[1] - b["onset_s"]):+.1f}] ms ({time.process_time() - c:.0f} s cpu)')
            else:
                info = b["why"]
        eb, ea = (None if x is None or on_t is None else 1e3 * (x - on_t) for x in (before, after))
        kinds[k]["before"].append(np.nan if eb is None else eb)
        kinds[k]["after"].append(np.nan if ea is None else ea)
        print(f'{Path(e["bag"]).name} {k:16s} leg {str(e.get("leg")):4s} truth '
              f'{"-" if on_t is None else f"{1e3 * (on_t - td):.0f}"} ms  {row["verdict"]:8s} legs {str(row["legs"]):10s} '
              f'err before {"-" if eb is None else f"{eb:+.1f}"} after {"-" if ea is None else f"{ea:+.1f}"} ms  {info}', flush=True)
    print()
    for k, K in kinds.items():
        if k == "clean":
            continue
        for w in ("before", "after"):
            a = np.abs(np.array(K[w]))
            det = a[np.isfinite(a)]
            print(f'{k:16s} {w:6s} n {a.size} located {det.size} within 10 ms {int((det <= 10).sum())} '
                  f'median |err| {np.median(det) if det.size else float("nan"):.1f} ms')


if __name__ == "__main__":
    if len(sys.argv) < 4 or sys.argv[1] not in ("stage", "onset"):
        sys.exit(__doc__)
    if sys.argv[1] == "stage":
        stage(Path(sys.argv[2]), Path(sys.argv[3]), sys.argv[4] if len(sys.argv) > 4 else None)
    else:
        onset(Path(sys.argv[2]), Path(sys.argv[3]))
