#!/usr/bin/env python3
"""The pad scan's per-pad evidence on a corpus' recordings, beside the key (issue 16, session 15, pad15).

    python scripts/padlocal_probe.py run CORPUS OUT [I,J,...]   # one pickle + one JSON per recording in OUT
    python scripts/padlocal_probe.py show CORPUS OUT            # the table, from OUT's files

``run``: per recording the Diagnoser up to its located mismatches (``Diagnoser._locate_only``, as
scripts/diagnose_outside_eval.py locate), then the pad scan's templates (padforce.templates at each force of
padlocal.TEMPLATE_N, 192 simulations each, whether or not the shipped diagnosis would run the pad scan there) and padlocal.localise
(the leg and onset an unexplained verdict would get). Stores OUT/<bag>.pkl (the templates, the body
rival's templates, the touchdown, the located legs and onset: enough to re-run the scan offline) and
OUT/<bag>.json (the numbers). ~30-60 s CPU per recording on this machine. ``show`` prints, per
recording: the key's kind, leg and onset (ms after touchdown), the located legs and onset error
(the shipped locate stage, ms), the pad scan's pose |Z| per pad (best over the template sets, then per set), the body
rival, and padlocal's leg, onset error, profile, margin, significance and whether refine would take it
(significant and one of the located legs, or none located). Runs already in OUT are skipped.
"""
from __future__ import annotations

import json
import pickle
import sys
import time
from pathlib import Path
from typing import Any

import yaml


def run(corpus: Path, out: Path, which: str | None) -> None:
    from mars_lander_sim.diagnose import padforce, padlocal
    from mars_lander_sim.diagnose.fitting import Diagnoser
    from mars_lander_sim.diagnose.locate import legs_involved

    out.mkdir(parents=True, exist_ok=True)
    key = yaml.safe_load((corpus / "key.yaml").read_text())
    idx = [int(x) for x in which.split(",")] if which else range(len(key["recordings"]))
    for i in idx:
        e = key["recordings"][i]
        name = Path(e["bag"]).name
        if (out / f"{name}.json").exists():
            continue
        c = time.process_time()
        d = Diagnoser()
        d._locate_only = True
        d.fit(corpus / e["bag"])
        ps = getattr(d, "pad_scan_", None)
        tms = [ps["tm"] if ps and n == padforce.ELEM_N else padforce.templates(d, n) for n in padlocal.TEMPLATE_N]
        body = getattr(d, "force_templates_", None)
        t_td = float(d.alignment_.t_touch_rec)
        loc = padlocal.localise(tms, body, t_td)
        v: dict[str, Any] = {"verdict": d.verdict_, "legs": legs_involved(d.mismatches_), "onset_s": d.onset_,
                             "t_touch_s": t_td, "pad_scan_ran": ps is not None, "padlocal": loc,
                             "cpu_s": time.process_time() - c}
        with open(out / f"{name}.pkl", "wb") as f:
            pickle.dump({"tms": tms, "body": body, "t_touch": t_td, "v": v}, f)
        (out / f"{name}.json").write_text(json.dumps(v, indent=1, default=str))
        print(i, e["effect"], d.verdict_, "%.0f s cpu" % v["cpu_s"], flush=True)


def show(corpus: Path, out: Path) -> None:
    key = yaml.safe_load((corpus / "key.yaml").read_text())
    for e in key["recordings"]:
        p = out / f"{Path(e['bag']).name}.json"
        if not p.exists():
            continue
        v = json.loads(p.read_text())
        td, on = e["touchdown_recording_s"], e.get("onset_recording_s")
        loc = v["padlocal"]
        # padlocal.refine's rule: significant, and not against the strokes' legs (one of them, or none flagged)
        taken = loc["significant"] and (not v["legs"] or loc["leg"] in v["legs"])

        def err(t: float | None, on: float | None = on) -> str:
            return "-" if t is None or on is None else f"{1e3 * (t - on):+.0f}"
        zp = "/".join(f"{loc['z_pose'][str(k)]:.1f}" for k in (1, 2, 3, 4))
        za = " | ".join("/".join(f"{z[str(k)]:.1f}" for k in (1, 2, 3, 4)) for z in loc.get("z_pose_per_set", []))
        print(f"{Path(e['bag']).name} {str(e['effect'] or 'clean'):16s} leg {str(e.get('leg')):4s} on "
              f"{'-' if on is None else f'{1e3 * (on - td):.0f}':>4s} | {v['verdict']:8s} legs {str(v['legs']):12s} "
              f"err {err(v['onset_s']):>5s} | pose {zp} (per set {za}) body {loc['z_body']:.1f} | leg {loc['leg']} "
              f"err {err(loc['onset_s'])} {loc['profile']} margin {loc['margin_q']:.0f} sig {loc['significant']} taken {taken}")


if __name__ == "__main__":
    if len(sys.argv) < 4 or sys.argv[1] not in ("run", "show"):
        sys.exit(__doc__)
    if sys.argv[1] == "run":
        run(Path(sys.argv[2]), Path(sys.argv[3]), sys.argv[4] if len(sys.argv) > 4 else None)
    else:
        show(Path(sys.argv[2]), Path(sys.argv[3]))
