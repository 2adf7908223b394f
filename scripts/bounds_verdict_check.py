#!/usr/bin/env python3
"""Check 8's first clause (diagnose/bounds.py) on stored verdicts: is the best term at a bound?

Usage: python scripts/bounds_verdict_check.py VERDICT_DIR [VERDICT_DIR ...]

For every rec_*.json verdict in each directory (as written by `mars-lander diagnose-benchmark`
or scripts/diagnose_outside_eval.py), the ranking's first term's fitted parameters are tested
with `bounds.near_bound` (within 1 % of the range from a bound other than the null), and for those
at a bound the first "held" test (the bound more than 2 sd from the null). "At a bound" is
necessary for both of check 8's tests, so a verdict with no row here cannot be changed by check 8;
one with a HELD row would be answered unexplained. No re-simulation: a few seconds.
"""
from __future__ import annotations

import glob
import json
import math
import sys
from pathlib import Path

from mars_lander_sim.diagnose.bounds import SIGNIFICANCE_Z, near_bound
from mars_lander_sim.diagnose.sensors import LEG_CANDIDATES, full_candidate_library


def main(dirs: list[str]) -> int:
    if not dirs:
        print(__doc__)
        return 2
    lib = {**{c.name: c for cs in LEG_CANDIDATES.values() for c in cs}, **full_candidate_library()}
    for d in dirs:
        files = sorted(glob.glob(str(Path(d) / "rec_*.json")))
        if not files:
            print(f"error: no rec_*.json verdicts in {d}", file=sys.stderr)
            return 1
        for f in files:
            v = json.loads(Path(f).read_text())
            best = (v.get("ranking") or [{}])[0]
            rows = []
            cls = lib.get(best.get("name", ""))
            for p in getattr(cls, "params", ()):
                x = best.get("params", {}).get(p.name)
                b = None if x is None else near_bound(p, float(x))
                if b is None:
                    continue
                sd = (best.get("param_std") or {}).get(p.name)
                z = abs(b - p.null) / sd if sd and math.isfinite(sd) and sd > 0 else math.inf
                rows.append(f"{p.name}={x:.4g} at {b:g} (z_null {z:.1f}{', HELD' if z > SIGNIFICANCE_Z else ''})")
            print(f"{Path(f).parent.name}/{Path(f).name}: {v.get('verdict')}, first {best.get('name')}"
                  + (": " + "; ".join(rows) if rows else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
