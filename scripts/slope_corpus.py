#!/usr/bin/env python3
"""A corpus of only the slope landings of ``generate(n, seed)``: clean recordings on the 8-degree slope.

    python scripts/slope_corpus.py N SEED OUT [--truth-effect PKG.MOD:CLASS ...]

``corpus.generate(N, SEED)`` draws each recording's terrain (level or the 8-degree slope, Table 4
cases 1 and 2) with its own generator, so recording k is the same whatever N is. This writes only
the recordings k < N whose drawn slope is not zero, under their own names (rec_XXX, k), with the
same truth, noise and key as ``mars-lander corpus --n N --seed SEED`` would (the plan filtered, nothing
else changed: ``corpus.generate(..., keep=...)``). With ``--truth-effect test.outside_dev_effects:NoEffect`` (test/ on PYTHONPATH) every
recording is clean. Cost: one truth simulation (1 s at 1.25e-5 s) per slope recording, ~10 s CPU each.
"""
from __future__ import annotations

import argparse
import sys

from mars_lander_sim.core.extensions.plugins import load_term
from mars_lander_sim.diagnose import corpus


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("n", type=int)
    ap.add_argument("seed", type=int)
    ap.add_argument("out")
    ap.add_argument("--truth-effect", action="append", default=None)
    a = ap.parse_args(argv)
    effects = None if a.truth_effect is None else [load_term(e) for e in a.truth_effect]
    key = corpus.generate(a.n, a.seed, a.out, effects=effects, keep=lambda it: it.true["alpha_s_deg"] != 0.0)
    print(f"wrote the slope recordings of generate({a.n}, {a.seed}): {key}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
