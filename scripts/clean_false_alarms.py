"""False alarms of the whole diagnosis on clean recordings (issue 16): the shipped `mars-lander diagnose` verdict per clean recording.

    python scripts/clean_false_alarms.py run CORPUS_DIR [CORPUS_DIR ...] --out OUT [--only rec_006,...] [--locate-only]
    python scripts/clean_false_alarms.py summary OUT

``run`` takes every clean recording (key effect None or ``no_effect``) of each corpus (``mars-lander
corpus`` / ``corpus.generate``). The fast path first: the diagnosis up to its located mismatches
(``Diagnoser._locate_only``: every detector - window score, box scan, force scan, pad scan - as
shipped). Its ``none`` is the full diagnosis' ``none`` (the full fit returns at the same point when
nothing is corroborated), so only a ``located`` recording is diagnosed in full (a fresh
``Diagnoser().fit``, the command's own path), unless ``--locate-only``. Per recording
``OUT/fa_<corpus>_s<seed>_<rec>.json``: the verdict, its legs, which detector added the mismatch
(the force scan's and the pad scan's ``added``, their |Z|), the CPU time of each stage. Resumable
(existing files are skipped), a progress bar on stderr.

``summary`` prints per recording the verdict and its cause, the count of false alarms (verdict not
``none``; ``located`` counted as one where the full diagnosis was not run) and the one-sided 95 %
(Clopper-Pearson) upper bound on the per-recording rate.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import yaml

CLEAN = (None, "no_effect")


def _entries(corpus: Path, only: set[str] | None) -> list[dict[str, Any]]:
    key = yaml.safe_load((corpus / "key.yaml").read_text())
    return [{**e, "seed": key["seed"]} for e in key["recordings"]
            if e["effect"] in CLEAN and (only is None or Path(e["bag"]).name in only)]


def _causes(d: Any) -> dict[str, Any]:
    fs = d.force_scan_ if isinstance(getattr(d, "force_scan_", None), dict) else {}
    pad = fs.get("pad") or {}
    return {"force_scan_added": fs.get("added"), "force_scan_z": fs.get("z"),
            "pad_scan_added": pad.get("added"), "pad_scan_z": pad.get("z"), "pad_scan_threshold": pad.get("threshold"),
            "pad_scan_leg": pad.get("leg"), "sources": sorted({str(getattr(m, "source", "")) for m in d.mismatches_})}


def diagnose_clean(bag: Path, locate_only: bool = False) -> dict[str, Any]:
    """The verdict of one clean recording by the fast path (module doc)."""
    from mars_lander_sim.diagnose.fitting import Diagnoser
    from mars_lander_sim.diagnose.locate import legs_involved

    c0 = time.process_time()
    d = Diagnoser()
    d._locate_only = True
    d.fit(bag)
    out: dict[str, Any] = {"bag": str(bag), "verdict_locate": d.verdict_, "legs": legs_involved(d.mismatches_),
                           **_causes(d), "cpu_locate_s": time.process_time() - c0, "verdict": d.verdict_,
                           "full_run": False}
    if d.verdict_ == "located" and not locate_only:
        c1 = time.process_time()
        f = Diagnoser().fit(bag)
        out.update({"verdict": f.verdict_, "legs": legs_involved(f.mismatches_), "full_run": True,
                    "best_candidate": (f.best_ or {}).get("name") if isinstance(f.best_, dict) else None,
                    "cpu_full_s": time.process_time() - c1})
    return out


def cmd_run(dirs: list[str], out: str, only: str | None, locate_only: bool) -> None:
    from tqdm import tqdm

    od = Path(out)
    od.mkdir(parents=True, exist_ok=True)
    sel = None if not only else set(only.split(","))
    todo = [(Path(dd), e) for dd in dirs for e in _entries(Path(dd), sel)]
    bar = tqdm(todo, desc="clean verdicts", unit="rec", file=sys.stderr)
    for corpus, e in bar:
        p = od / f"fa_{corpus.name}_s{e['seed']}_{Path(e['bag']).name}.json"
        if p.exists():
            continue
        bar.set_postfix_str(f"{corpus.name}/{Path(e['bag']).name}")
        s = diagnose_clean(corpus / e["bag"], locate_only)
        s.update({"corpus": str(corpus), "seed": e["seed"], "rec": Path(e["bag"]).name})
        tmp = p.with_suffix(".tmp")
        tmp.write_text(json.dumps(s, indent=1, allow_nan=False, default=str))
        os.replace(tmp, p)
        tqdm.write(f"{p.name}: {s['verdict']} legs {s['legs']} (pad scan added {s['pad_scan_added']}, "
                   f"|Z| {s['pad_scan_z']})", file=sys.stderr)


def cmd_summary(out: str) -> None:
    import importlib.util

    spec = importlib.util.spec_from_file_location("cps", Path(__file__).with_name("calibrate_padscan.py"))
    assert spec is not None and spec.loader is not None
    cps = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cps)
    rows = [json.loads(p.read_text()) for p in sorted(Path(out).glob("fa_*.json"))]
    if not rows:
        sys.exit(f"no verdicts under {out}")
    for r in rows:
        pz = r.get("pad_scan_z")
        print(f"s{r['seed']}/{r['rec']}: {r['verdict']:12s} legs {str(r['legs']):10s} sources {r['sources']} pad scan "
              f"{'-' if pz is None else f'{pz:.2f}'} added {r['pad_scan_added']} force scan added {r['force_scan_added']}"
              f"{'' if r['full_run'] or r['verdict'] == 'none' else ' (full diagnosis not run)'}")
    fa = [r for r in rows if r["verdict"] != "none"]
    print(f"{len(rows)} clean recordings: false alarms {len(fa)} (pad scan added {sum(bool(r['pad_scan_added']) for r in fa)}); "
          f"one-sided 95 % bound {100 * cps.cp_upper(len(fa), len(rows)):.1f} % per recording")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("run")
    p.add_argument("dirs", nargs="+")
    p.add_argument("--out", required=True)
    p.add_argument("--only", default=None, help="comma-separated recording names (rec_006,...)")
    p.add_argument("--locate-only", action="store_true", help="the detection stage only (no full diagnosis)")
    p = sub.add_parser("summary")
    p.add_argument("out")
    a = ap.parse_args(argv)
    if a.cmd == "run":
        cmd_run(a.dirs, a.out, a.only, a.locate_only)
    else:
        cmd_summary(a.out)


if __name__ == "__main__":
    main(sys.argv[1:])
