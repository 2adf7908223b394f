#!/usr/bin/env python3
"""Count the leaves of two runs' verdict JSONs that differ (a speed change's bit-level check).

    python scripts/diff_verdict_fields.py BEFORE_DIR AFTER_DIR [--show 5]

Per bag present in both directories (<bag>.json, e.g. scripts/bench_diagnose.py --verdicts DIR's
DIR/old and DIR/new): the number of leaves (numbers, strings, booleans, nulls; every list and dict
walked; ``_timing`` left out), how many differ, and the largest relative difference of a number;
``--show N`` prints the first N differing paths. Complements scripts/check_diagnose_verdicts.py
(which judges the decisions): 0 differing leaves is "identical to the bit".
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any, Iterator


def leaves(x: Any, path: str = "") -> Iterator[tuple[str, Any]]:
    """(path, value) of every leaf of a JSON value."""
    if isinstance(x, dict):
        for k in sorted(x):
            if k != "_timing":
                yield from leaves(x[k], f"{path}.{k}")
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from leaves(v, f"{path}[{i}]")
    else:
        yield path, x


def diff(a: Any, b: Any) -> tuple[int, list[str], float]:
    """(leaves of a, differing paths (a path missing on one side counts), largest relative number difference)."""
    la, lb = dict(leaves(a)), dict(leaves(b))
    bad, rel = [], 0.0
    for p in sorted(set(la) | set(lb)):
        va, vb = la.get(p, "<missing>"), lb.get(p, "<missing>")
        if va == vb or (isinstance(va, float) and isinstance(vb, float) and math.isnan(va) and math.isnan(vb)):
            continue
        bad.append(p)
        if isinstance(va, (int, float)) and isinstance(vb, (int, float)) and not isinstance(va, bool):
            rel = max(rel, abs(va - vb) / max(abs(va), abs(vb), 1e-300))
    return len(la), bad, rel


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--show", type=int, default=0, help="print the first N differing paths per bag")
    args = ap.parse_args()
    for fa in sorted(args.before.glob("*.json")):
        fb = args.after / fa.name
        if not fb.exists():
            continue
        n, bad, rel = diff(json.loads(fa.read_text()), json.loads(fb.read_text()))
        print(f"{fa.stem}: {len(bad)} of {n} leaves differ (largest relative difference {rel:.2g})")
        for p in bad[: args.show]:
            print(f"    {p}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
