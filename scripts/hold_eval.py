"""The held body-force family (holdpropose.py, session 17) on diagnosed corpora: onset and proposal, before and after.

    python scripts/hold_eval.py CORPUS VERDICTS [CORPUS VERDICTS ...]

CORPUS: a directory written by `mars-lander corpus` (key.yaml; with CORPUS/visibility.json from
`scripts/effect_visibility.py CORPUS --truth-effect ... --json CORPUS/visibility.json` the bound "visible",
the first 3-sigma departure of the effect's own signature, is shown too); VERDICTS: the verdict JSONs of
`scripts/diagnose_outside_eval.py run CORPUS VERDICTS`. Prints per recording the verdict, the key's onset
(the effect's 5 % point, truth.TruthEffect.onset) and the visible bound after touchdown (ms), the onset
error before (the onset the held force replaced, else the reported one: what main reports) and after (the
reported onset), both against the truth and the visible bound (ms), the out-of-sample shares of the
previous best family and of the held force, its fitted |F| (N) and t_0 against the truth's A and t_s; then
per kind the counts within 10 ms (truth / visible) and proposed, before and after, and the median |error|.
"""
from __future__ import annotations

import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import yaml


def _hold(sp: dict) -> dict:
    if sp.get("family") == "held body force":
        return sp
    return next((a for a in sp.get("also") or [] if a.get("family") == "held body force"), {})


def _prev_share(sp: dict) -> float | None:
    """The best share of the families other than the held force, proposed or not (main's answer)."""
    fams = [sp] + list(sp.get("also") or [])
    vals = [f.get("share_out_of_sample") for f in fams if f.get("family") != "held body force"]
    vals = [float(v) for v in vals if v is not None]
    return max(vals) if vals else None


def _prev_proposed(sp: dict) -> bool:
    fams = [sp] + list(sp.get("also") or [])
    return any(f.get("status") == "proposed" for f in fams if f.get("family") != "held body force")


def rows(corpus: Path, vd: Path) -> list[dict]:
    key = yaml.safe_load((corpus / "key.yaml").read_text())
    vis_p = corpus / "visibility.json"
    vis = {f"rec_{r['index']:03d}": r for r in json.loads(vis_p.read_text())} if vis_p.is_file() else {}
    out = []
    for e in key["recordings"]:
        name = Path(e["bag"]).name
        p = vd / f"{name}.json"
        if not p.exists():
            continue
        v = json.loads(p.read_text())
        td, on = e["touchdown_recording_s"], e.get("onset_recording_s")
        sp = v.get("sparse_proposal") or {}
        h = _hold(sp)
        after = v.get("onset_s")
        before = h.get("onset_before_s", after) if sp.get("onset_taken") else after
        fv = (vis.get(name) or {}).get("first_visible_s")

        def err(x: float | None, ref: float | None) -> float | None:
            return None if x is None or ref is None else 1e3 * (x - ref)
        out.append({"rec": name, "kind": e["effect"] or "clean", "verdict": v["verdict"],
                    "truth_ms": None if on is None else 1e3 * (on - td), "visible_ms": None if fv is None else 1e3 * fv,
                    "before": err(before, on), "after": err(after, on),
                    "before_vis": err(before, None if fv is None else td + fv),
                    "after_vis": err(after, None if fv is None else td + fv),
                    "prev_share": _prev_share(sp), "prev_proposed": _prev_proposed(sp),
                    "hold_share": h.get("share_out_of_sample"), "hold_proposed": h.get("status") == "proposed",
                    "F": float(np.linalg.norm([h["params"][k] for k in ("F_x", "F_y", "F_z")])) if h.get("params") else None,
                    "t0_ms": 1e3 * h["params"]["t_0"] if h.get("params") else None,
                    "A": e["params"].get("A"), "t_s_ms": 1e3 * e["params"]["t_s"] if "t_s" in e["params"] else None,
                    "cpu_hold": h.get("cpu_s"), "cpu": (v.get("_eval") or {}).get("cpu_s")})
    return out


def _f(x: float | None, fmt: str = "+.1f") -> str:
    return "-" if x is None else format(x, fmt)


def main(argv: list[str]) -> int:
    if len(argv) < 2 or len(argv) % 2:
        sys.exit(__doc__)
    allr = []
    for c, v in zip(argv[::2], argv[1::2]):
        allr += rows(Path(c), Path(v))
    for r in allr:
        print(f'{r["rec"]} {r["kind"]:21s} {r["verdict"]:11s} truth {_f(r["truth_ms"], ".0f")} vis {_f(r["visible_ms"], ".0f")} ms | '
              f'onset err before {_f(r["before"])} ({_f(r["before_vis"])} vs vis) after {_f(r["after"])} ({_f(r["after_vis"])}) | '
              f'share prev {_f(r["prev_share"], ".2f")} hold {_f(r["hold_share"], ".2f")}{" P" if r["hold_proposed"] else ""} | '
              f'|F| {_f(r["F"], ".0f")} (A {_f(r["A"], ".0f")}) t0 {_f(r["t0_ms"], ".0f")} (t_s {_f(r["t_s_ms"], ".0f")}) | '
              f'cpu hold {_f(r["cpu_hold"], ".0f")} of {_f(r["cpu"], ".0f")} s')
    kinds: dict[str, list[dict]] = defaultdict(list)
    for r in allr:
        kinds[r["kind"]].append(r)
    print()
    for k, rs in kinds.items():
        def n10(key: str, rs: list[dict] = rs) -> int:
            return sum(r[key] is not None and abs(r[key]) <= 10.0 for r in rs)

        def med(key: str, rs: list[dict] = rs) -> str:
            xs = [abs(r[key]) for r in rs if r[key] is not None]
            return _f(float(np.median(xs)) if xs else None, ".1f")
        print(f'{k:21s} n {len(rs)} unexplained {sum(r["verdict"] == "unexplained" for r in rs)} | within 10 ms of truth '
              f'{n10("before")} -> {n10("after")}, of visible {n10("before_vis")} -> {n10("after_vis")} | median |err| '
              f'{med("before")} -> {med("after")} ms | proposed {sum(r["prev_proposed"] for r in rs)} -> '
              f'{sum(r["prev_proposed"] or r["hold_proposed"] for r in rs)}')
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
