#!/usr/bin/env python3
"""Compare the diagnosis' verdict JSONs of two runs on the same bags (a speed change's check).

    python scripts/check_diagnose_verdicts.py BEFORE_DIR AFTER_DIR

Each directory holds <bag>.json verdicts (``Diagnoser.to_dict``, e.g. written by
``scripts/bench_diagnose.py --verdicts DIR``: DIR/old and DIR/new). Per bag: identical when the
verdict, the named term, the best candidate, the alternatives, the ambiguous set, the legs, the
mismatching signals (channel, signal), whether the force scan added a mismatch and whether a
term was proposed are the same, and every parameter of the best candidate moved by at most its
reported uncertainty (the larger ``param_std`` of the two runs). Also printed: the largest
parameter move in units of that uncertainty, the relative change of the nominal chi^2, and the
CPU and wall s when the JSONs carry ``_timing``. Exit status 1 when any bag differs or misses.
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


def compare(before: Path, after: Path) -> tuple[list[str], int]:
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
    lines.append(f"{len(files) - bad}/{len(files)} identical")
    return lines, bad


def main() -> int:
    if len(sys.argv) != 3:
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        return 2
    lines, bad = compare(Path(sys.argv[1]), Path(sys.argv[2]))
    print("\n".join(lines))
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
