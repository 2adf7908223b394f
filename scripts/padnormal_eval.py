"""The pad-normal scan's before / after on a corpus in ONE diagnosis per recording (padnormal.py, session 18).

    python scripts/padnormal_eval.py CORPUS OUT [I,J,...]

padnormal.refine is the verdict's last step (decide.decide calls it after the proposal, on unexplained
verdicts only; it changes the leg order, the onset, its kind, the reason and adds ``pad_normal``), so
the verdict without it is the same diagnosis stopped one step earlier. Per recording of CORPUS
(``mars-lander corpus``: bags/ and key.yaml) this fits a Diagnoser with padnormal.ENABLED = False and
writes OUT/old/<bag>.json (today's pipeline without the scan), then runs padnormal.refine on the same
Diagnoser with the scan on and writes OUT/new/<bag>.json (the shipped pipeline). ``_eval`` holds the
fit's CPU s and the scan's own CPU s. Score them with
``python scripts/diagnose_outside_eval.py summary CORPUS OUT/old`` (and OUT/new) and compare with
``python scripts/check_diagnose_verdicts.py --tolerant OUT/old OUT/new``. Recordings already in
OUT/new are skipped.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import yaml


def main(argv: list[str]) -> None:
    from mars_lander_sim.diagnose import padnormal
    from mars_lander_sim.diagnose.fitting import Diagnoser

    corpus, out = Path(argv[0]), Path(argv[1])
    which = argv[2] if len(argv) > 2 else None
    (out / "old").mkdir(parents=True, exist_ok=True)
    (out / "new").mkdir(parents=True, exist_ok=True)
    key = yaml.safe_load((corpus / "key.yaml").read_text())
    idx = [int(x) for x in which.split(",")] if which else range(len(key["recordings"]))
    for i in idx:
        e = key["recordings"][i]
        name = f"{Path(e['bag']).name}.json"
        if (out / "new" / name).exists():
            continue
        c0 = time.process_time()
        padnormal.ENABLED = False
        d = Diagnoser()
        d.fit(corpus / e["bag"])
        c1 = time.process_time()
        v = d.to_dict()
        v["_eval"] = {"cpu_s": c1 - c0}
        (out / "old" / name).write_text(json.dumps(v, indent=1, allow_nan=False, default=str))
        padnormal.ENABLED = True
        if getattr(d, "pad_normal_called_", False):  # decide's unexplained branch ran (the hook returned at once)
            padnormal.refine(d)
        c2 = time.process_time()
        w = d.to_dict()
        w["_eval"] = {"cpu_s": c2 - c0, "cpu_fit_s": c1 - c0, "cpu_pad_normal_s": c2 - c1}
        (out / "new" / name).write_text(json.dumps(w, indent=1, allow_nan=False, default=str))
        pn = w.get("pad_normal") or {}
        print(i, e["effect"], e.get("leg"), v["verdict"], "legs", v["legs"], "->", w["legs"],
              "pad", pn.get("leg"), "margin %.1f" % pn.get("margin_q1", float("nan")), "taken", pn.get("taken"),
              "cpu %.0f + %.0f s" % (c1 - c0, c2 - c1), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
