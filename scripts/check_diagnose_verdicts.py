#!/usr/bin/env python3
"""Compare the diagnosis' verdict JSONs of two runs on the same bags (a speed change's check).

    python scripts/check_diagnose_verdicts.py [--tolerant] BEFORE_DIR AFTER_DIR

Each directory holds <bag>.json verdicts (``Diagnoser.to_dict``, e.g. written by
``scripts/bench_diagnose.py --verdicts DIR``: DIR/old and DIR/new). Per bag: identical when the
verdict, the named term, the best candidate, the alternatives, the ambiguous set, the legs, the
mismatching signals (channel, signal), whether the force scan added a mismatch and whether a
term was proposed are the same, and every parameter of the best candidate moved by at most its
reported uncertainty (the larger ``param_std`` of the two runs). Also printed: the largest
parameter move in units of that uncertainty, the relative change of the nominal chi^2, and the
CPU and wall s when the JSONs carry ``_timing``. Exit status 1 when any bag differs or misses.

``--tolerant``: issue 16's "unchanged verdicts" for a speed change (docs/diagnose.md, "Session 10:
diagnosis speed"): the verdict status (named / unexplained / ambiguous / none), the named term,
the best candidate, the legs, the alternatives, the ambiguous names, the mismatching signals and
every accept/reject decision (each boolean of ``acceptance``, ``force_scan`` and ``joint_order``,
by its path; whether a term was proposed) identical; each parameter of the best candidate within
the BEFORE run's reported 1 sd of its before value (a parameter without a finite positive sd:
equal to 1e-9 relative); ``onset_s`` and ``onset_located_s`` within 2 ms (or both null).
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

KEYS = ("verdict", "named", "best_candidate", "alternatives", "ambiguous", "legs")


def labels(d: dict[str, Any]) -> dict[str, Any]:
    """What must be identical: the verdict's names and the located signals."""
    out = {k: d.get(k) for k in KEYS}
    out["mismatches"] = sorted((m.get("channel"), m.get("signal")) for m in (d.get("mismatches") or []))
    out["force_scan_added"] = (d.get("force_scan") or {}).get("added")
    out["proposal"] = bool(d.get("sparse_proposal"))
    return out


def param_moves(b: dict[str, Any], a: dict[str, Any]) -> dict[str, float]:
    """Per parameter of the best candidate: |after - before| / the larger reported std (inf if
    the std is 0 or missing and the values differ; a parameter missing after: inf)."""
    pb, pa = b.get("params") or {}, a.get("params") or {}
    sb, sa = b.get("param_std") or {}, a.get("param_std") or {}
    out = {}
    for k, vb in pb.items():
        va = pa.get(k)
        if va is None or vb is None:
            out[k] = 0.0 if va == vb else math.inf
            continue
        stds = [s for s in (sb.get(k), sa.get(k)) if s is not None and math.isfinite(s)]
        s = max(stds, default=0.0)
        out[k] = abs(va - vb) / s if s > 0 else (0.0 if va == vb else math.inf)
    return out


#: --tolerant: the largest onset move, s
ONSET_TOL_S = 0.002


def decisions(obj: Any, path: str = "") -> dict[str, bool]:
    """Every boolean leaf of a verdict's sub-tree by its path (list items by their ``name`` or
    ``held_out`` key when they have one, else their index): the accept/reject decisions."""
    out: dict[str, bool] = {}
    if isinstance(obj, bool):
        out[path] = obj
    elif isinstance(obj, dict):
        for k, v in obj.items():
            out.update(decisions(v, f"{path}.{k}"))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            tag = v.get("name", v.get("held_out", i)) if isinstance(v, dict) else i
            out.update(decisions(v, f"{path}[{tag}]"))
    return out


def tolerant_diffs(b: dict[str, Any], a: dict[str, Any]) -> list[str]:
    """What differs between two verdicts under the --tolerant rule (empty: unchanged)."""
    diffs = []
    lb, la = labels(b), labels(a)
    lb["ambiguous"] = sorted(x.get("name") for x in (b.get("ambiguous") or []))
    la["ambiguous"] = sorted(x.get("name") for x in (a.get("ambiguous") or []))
    diffs += [f"{k}: {lb[k]} -> {la[k]}" for k in lb if k != "force_scan_added" and lb[k] != la[k]]
    db = {k: v for part in ("acceptance", "force_scan", "joint_order") for k, v in decisions(b.get(part), part).items()}
    da = {k: v for part in ("acceptance", "force_scan", "joint_order") for k, v in decisions(a.get(part), part).items()}
    diffs += [f"decision {k}: {db.get(k)} -> {da.get(k)}" for k in sorted(set(db) | set(da)) if db.get(k) != da.get(k)]
    pb, pa, sb = b.get("params") or {}, a.get("params") or {}, b.get("param_std") or {}
    for k in sorted(set(pb) | set(pa)):
        vb, va, s = pb.get(k), pa.get(k), sb.get(k)
        if vb is None or va is None:
            if vb != va:
                diffs.append(f"parameter {k}: {vb} -> {va}")
            continue
        if s is not None and math.isfinite(s) and s > 0:
            if abs(va - vb) > s:
                diffs.append(f"parameter {k}: {vb:.6g} -> {va:.6g}, {abs(va - vb) / s:.3g} of its before sd {s:.3g}")
        elif abs(va - vb) > 1e-9 * max(abs(vb), 1e-300):
            diffs.append(f"parameter {k}: {vb:.6g} -> {va:.6g} (no before sd)")
    for k in ("onset_s", "onset_located_s"):
        ob, oa = b.get(k), a.get(k)
        if (ob is None) != (oa is None) or (ob is not None and abs(oa - ob) > ONSET_TOL_S):
            diffs.append(f"{k}: {ob} -> {oa}")
    return diffs


def compare(before: Path, after: Path, tolerant: bool = False) -> tuple[list[str], int]:
    """Report lines and the number of bags that differ (or miss an after)."""
    lines, bad = [], 0
    files = sorted(before.glob("*.json"))
    if not files:
        return [f"no verdict JSONs in {before}"], 1
    for pb in files:
        pa = after / pb.name
        if not pa.exists():
            lines.append(f"{pb.stem}: MISSING in {after}")
            bad += 1
            continue
        b, a = json.loads(pb.read_text()), json.loads(pa.read_text())
        lb, la = labels(b), labels(a)
        moves = param_moves(b, a)
        diffs = [f"{k}: {lb[k]} -> {la[k]}" for k in lb if lb[k] != la[k]]
        diffs += [f"{k} moved {v:.3g} std" for k, v in moves.items() if v > 1.0]
        if tolerant:
            diffs = tolerant_diffs(b, a)
        cb, ca = float(b.get("chi2_nominal") or 0.0), float(a.get("chi2_nominal") or 0.0)
        tb, ta = b.get("_timing") or {}, a.get("_timing") or {}
        timing = ""
        if tb and ta:
            timing = (f"; CPU {tb.get('cpu_s', 0) + tb.get('worker_cpu_s', 0):.1f} -> "
                      f"{ta.get('cpu_s', 0) + ta.get('worker_cpu_s', 0):.1f} s, wall {tb.get('wall_s', 0):.1f} -> "
                      f"{ta.get('wall_s', 0):.1f} s")
        bad += bool(diffs)
        lines.append(f"{pb.stem}: {'DIFFERENT' if diffs else 'identical'} ({la['verdict']}"
                     f"{', ' + str(la['best_candidate']) if la['named'] else ''}); largest parameter move "
                     f"{max(moves.values(), default=0.0):.3g} std; nominal chi^2 relative change "
                     f"{abs(ca - cb) / max(abs(cb), 1e-300):.1e}{timing}" + ("".join(f"\n    {d}" for d in diffs)))
    lines.append(f"{len(files) - bad}/{len(files)} {'unchanged (--tolerant)' if tolerant else 'identical'}")
    return lines, bad


def main() -> int:
    args = sys.argv[1:]
    tolerant = "--tolerant" in args
    args = [x for x in args if x != "--tolerant"]
    if len(args) != 2:
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        return 2
    lines, bad = compare(Path(args[0]), Path(args[1]), tolerant)
    print("\n".join(lines))
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
