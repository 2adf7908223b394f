"""Samplers of feature diameters from a cumulative law N(D): Algorithm 1 and an exact sampler.

Both take a law (mars_lander_terrain.laws), the field area S (m^2), the smallest kept
diameter d_min (m) and a seeded numpy Generator, and return a sorted float64 array of
diameters (m). `SAMPLERS` maps the names used in presets, the CLI and the node to them.

`algorithm1` is the paper's Algorithm 1 (Section 4), Step 1, line by line; our reading:
- line 5: D_max solves N(D) S = 1 (for Eq. 8 and S = 2500 m^2: sqrt(0.1 * 2500) = 15.81 m);
- line 7-8: p ~ U[0, 1), D_now = p D_max (so D_now may fall below d_min);
- line 9-10: N_used = card{D in I : D > D_now}, the already drawn features larger than D_now;
- line 11: N_t = N(D_now) * S. The printed N_t = N_c(D_now) is a density per m^2; compared
  with a count N_used it must be multiplied by the area, otherwise a 50 m x 50 m field would
  stop after a handful of craters;
- line 12-18: N_r = N_t - N_used; if N_r < 0 the upper bound shrinks, D_max = D_now, and nothing
  is added (line 15, D_now = 0, has no further effect); otherwise D_now joins I;
- line 6: the loop runs while D_max > d_min.
- Draws below d_min are kept while the loop runs (as written they are members of I) and are
  removed at the end, as Section 4 says ("craters with D_c < 0.2 m ... are removed").
The result fills the cumulative curve from above: counts track S N(D) almost
deterministically (far less scatter than a Poisson field), see docs/terrain.md.

`exact` draws a Poisson count with mean S (N(d_min) - N(d_max)) and the diameters by inverse
transform of the truncated law, F(D) = (N(d_min) - N(D)) / (N(d_min) - N(d_max)): an
inhomogeneous Poisson point process whose expected cumulative count is exactly S N(D).
"""
from __future__ import annotations

import bisect
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from mars_lander_terrain.errors import TerrainSamplerError
from mars_lander_terrain.laws import _LawBase

FloatArray = NDArray[np.float64]

#: hard stop for Algorithm 1's loop (iterations); the paper's laws need ~2e4 for 50 m x 50 m
MAX_ALG1_ITERATIONS = 5_000_000


def algorithm1(law: _LawBase, area: float, d_min: float, rng: np.random.Generator,
               d_max: float | None = None, progress: Callable[[int], None] | None = None) -> FloatArray:
    """Paper's Algorithm 1, Step 1 (or Step 2 for rocks): diameters (m), sorted ascending.

    law: cumulative law N(D) per m^2; area: S = l1 l2 in m^2; d_min: smallest kept diameter (m);
    d_max: start bound (m), default the solution of N(D) S = 1 (line 5); progress: called with
    the number of accepted draws of at least d_min every 4096 iterations and at the end.
    """
    if area <= 0.0 or d_min <= 0.0:
        raise TerrainSamplerError(f"algorithm1: need area > 0 and d_min > 0 (got {area}, {d_min})")
    d_cmax = law.d_for_one(area) if d_max is None else float(d_max)
    drawn: list[float] = []  # I, kept sorted so card{D > D_now} is a bisection
    cumulative = law.cumulative
    iterations = 0
    while d_cmax > d_min:                                   # line 6
        iterations += 1
        if iterations > MAX_ALG1_ITERATIONS:
            raise TerrainSamplerError(f"algorithm1: no convergence after {MAX_ALG1_ITERATIONS} draws")
        if progress is not None and iterations % 4096 == 0:
            progress(len(drawn) - bisect.bisect_left(drawn, d_min))
        p = rng.random()                                    # line 7
        d_now = p * d_cmax                                  # line 8
        if d_now <= 0.0:
            continue  # N(0) is infinite: such a draw is always accepted, but carries no size
        n_used = len(drawn) - bisect.bisect_right(drawn, d_now)  # lines 9-10
        n_t = float(cumulative(d_now)) * area               # line 11 (times S, see docstring)
        n_r = n_t - n_used                                  # line 12
        if n_r < 0.0:                                       # line 13
            d_cmax = d_now                                  # line 14
        else:
            bisect.insort(drawn, d_now)                     # line 17
    out = np.asarray(drawn, dtype=float)
    out = out[out >= d_min]
    if progress is not None:
        progress(out.size)
    return out


def exact(law: _LawBase, area: float, d_min: float, rng: np.random.Generator,
          d_max: float | None = None, progress: Callable[[int], None] | None = None) -> FloatArray:
    """Poisson count and inverse-transform sizes of the law truncated to [d_min, d_max] (m).

    d_max defaults to the upper end of the law's stated range (Eq. 8: 40 m, Eq. 9: 2 m).
    """
    if area <= 0.0 or d_min <= 0.0:
        raise TerrainSamplerError(f"exact: need area > 0 and d_min > 0 (got {area}, {d_min})")
    upper = law.d_hi if d_max is None else float(d_max)
    if not upper > d_min:
        raise TerrainSamplerError(f"exact: d_max={upper} m must exceed d_min={d_min} m")
    n_lo = float(law.cumulative(d_min))
    n_hi = float(law.cumulative(upper))
    mean = area * (n_lo - n_hi)
    count = int(rng.poisson(mean))
    u = rng.random(count)
    # N(D) = n_lo - u (n_lo - n_hi) is uniform between the bounds: inverse transform
    d = law.inverse(n_lo - u * (n_lo - n_hi))
    if progress is not None:  # vectorised: one step
        progress(count)
    return np.sort(np.clip(d, d_min, upper))


Sampler = Callable[..., FloatArray]

SAMPLERS: dict[str, Sampler] = {"algorithm1": algorithm1, "exact": exact}


def get_sampler(name: str) -> Sampler:
    """The sampler called `name` ('algorithm1' or 'exact')."""
    try:
        return SAMPLERS[name]
    except KeyError as err:
        raise TerrainSamplerError(f"unknown sampler '{name}' (choose one of {sorted(SAMPLERS)})") from err


def truncated_cdf(law: _LawBase, d_min: float, d_max: float) -> Callable[[FloatArray], FloatArray]:
    """CDF F(D) = (N(d_min) - N(D)) / (N(d_min) - N(d_max)) on [d_min, d_max], for KS tests."""
    n_lo = float(law.cumulative(d_min))
    n_hi = float(law.cumulative(d_max))

    def cdf(d: FloatArray) -> FloatArray:
        dd = np.clip(np.asarray(d, dtype=float), d_min, d_max)
        return (n_lo - law.cumulative(dd)) / (n_lo - n_hi)

    return cdf


def dispersion_test(counts: FloatArray, mean: float) -> tuple[float, float]:
    """Poisson index-of-dispersion test of counts against a known mean.

    Returns (statistic, two-sided p): X = sum (n_i - mu)^2 / mu ~ chi^2 with len(counts) dof
    for Poisson counts of mean mu.
    """
    from scipy import stats

    c = np.asarray(counts, dtype=float)
    x = float(np.sum((c - mean) ** 2) / mean)
    dof = c.size
    p_low = float(stats.chi2.cdf(x, dof))
    return x, float(min(1.0, 2.0 * min(p_low, 1.0 - p_low)))


def alg1_start_bound(law: _LawBase, area: float) -> float:
    """D_max of Algorithm 1 line 5, m (solves N(D) S = 1)."""
    return law.d_for_one(area)


__all__ = ["algorithm1", "exact", "SAMPLERS", "get_sampler", "truncated_cdf",
           "dispersion_test", "alg1_start_bound"]
