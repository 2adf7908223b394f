"""Goodness of fit of the two samplers against their own law (the figures of docs/terrain.md).

Run: .venv/bin/python scripts/terrain_gof.py [--seeds 40] [--preset paper-lunar]
For craters and rocks, and for each sampler: pooled-size KS test against the truncated law,
mean and variance of the total count against S (N(d_min) - N(d_top)) (Poisson: variance =
mean), the index-of-dispersion test, per-class mean counts against expectation, and the
spread of the largest feature.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
from scipy import stats  # noqa: E402

from mars_lander_terrain.presets import load_preset  # noqa: E402
from mars_lander_terrain.sampling import dispersion_test, get_sampler, truncated_cdf  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=40)
    ap.add_argument("--preset", default="paper-lunar")
    ap.add_argument("--area", type=float, default=2500.0)
    args = ap.parse_args()
    p = load_preset(args.preset)
    area = args.area
    for label, fs in (("craters", p.craters), ("rocks", p.rocks)):
        law = fs.build()
        d_one = law.d_for_one(area)
        edges = np.unique(np.r_[fs.d_min, [e for e in (0.1, 0.2, 0.5, 1, 2, 5, 10) if fs.d_min < e < d_one], d_one, fs.d_max])
        print(f"== {args.preset} {label}: d_min {fs.d_min} m, D(N S = 1) = {d_one:.3f} m, law range up to {fs.d_max} m")
        print("   expected per class " + " ".join(f"[{a:g},{b:.3g}):{law.expected_count(area, a, b):.2f}"
                                                  for a, b in zip(edges[:-1], edges[1:])))
        for name in ("algorithm1", "exact"):
            draw = get_sampler(name)
            top = d_one if name == "algorithm1" else fs.d_max
            sizes, counts, hists, largest = [], [], [], []
            for s in range(args.seeds):
                d = draw(law, area, fs.d_min, np.random.default_rng(s), d_max=None if name == "algorithm1" else fs.d_max)
                sizes.append(d)
                counts.append(d.size)
                hists.append(np.histogram(d, edges)[0])
                largest.append(d.max())
            pooled = np.concatenate(sizes)
            ks = stats.kstest(pooled, truncated_cdf(law, fs.d_min, top))
            mu = law.expected_count(area, fs.d_min, top)
            c = np.array(counts, dtype=float)
            x, pval = dispersion_test(c, mu)
            h = np.array(hists)
            print(f"-- {name}: KS D = {ks.statistic:.5f} (p = {ks.pvalue:.3g}) on {pooled.size} sizes; "
                  f"count mean {c.mean():.1f} vs {mu:.1f} ({100 * (c.mean() / mu - 1):+.2f} %), "
                  f"variance {c.var(ddof=1):.1f} (Poisson {mu:.1f}, ratio {c.var(ddof=1) / mu:.4f}), "
                  f"dispersion p = {pval:.3g}")
            print("   mean per class     " + " ".join(f"{v:.2f}" for v in h.mean(0)))
            print("   variance per class " + " ".join(f"{v:.2f}" for v in h.var(0, ddof=1)))
            q = np.percentile(largest, [10, 50, 90])
            print(f"   largest: 10/50/90 % = {q[0]:.3f} / {q[1]:.3f} / {q[2]:.3f} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
