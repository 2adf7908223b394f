"""Cumulative size-frequency laws N(D) of craters and rocks (number per m^2 larger than D).

Every law here answers the same three questions, in SI units (diameters in m, N in m^-2):

- `cumulative(d)`: N(D > d) per m^2, vectorised; outside the validity range [d_lo, d_hi]
  the nearest analytic branch is extrapolated (Algorithm 1 evaluates N at D_now < d_min);
- `inverse(n)`: the diameter D with N(D) = n (for inverse-transform sampling), inside
  [d_lo, d_hi];
- `d_for_one(area)`: the diameter with N(D) * area = 1 (Algorithm 1, line 5: D_cmax).

Laws:
- `PowerLawPieces`: N(D) = c_i D^(-b_i) on [lo_i, hi_i]; the paper's Eq. 8 (craters, one piece)
  and Eq. 9 (rocks, two pieces). The two printed pieces of Eq. 9 do not meet at 0.76 m
  (10^-2.52 0.76^-2.15 = 5.446e-3 < 10^-2.62 0.76^-3.01 = 5.479e-3), so as printed N would
  *increase* by 0.6 % at 0.76 m, which a cumulative count cannot do. We use its non-increasing
  envelope (the running minimum from the left): N is flat on [0.76, 0.7615] m. This removes an
  expected 0.08 rocks from a 50 m x 50 m field (documented in docs/terrain.md).
- `GolombekRocks`: Golombek & Rapp (1997) / Golombek et al. (2003) model of the cumulative
  fractional area covered by rocks of diameter >= D, F_k(D) = k exp(-q D), q = 1.79 + 0.152/k,
  turned into counts: the area density of rocks of diameter in [D, D+dD] is -dF, each of area
  pi D^2 / 4, so the number density is n(D) = -F'(D) / (pi D^2/4) = 4 k q exp(-q D) / (pi D^2),
  and N(D) = int_D^inf n = (4 k q / pi) [exp(-q D)/D - q E1(q D)] (E1 = exponential integral).
- `HartmannCraters`: Mars crater production function of Hartmann & Daubar (2016) (decameter
  extension of Hartmann 2005), tabulated as 1-Ga isochron counts per km^2 in root-2 diameter
  bins; cumulated, interpolated log-log, scaled to a model age with the Hartmann (2005)
  chronology in the form of Michael (2013), and optionally capped by the Hartmann (1984) crater
  saturation equilibrium N_sat = 10^-1.14 D_km^-1.83 km^-2.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import exp1

from mars_lander_terrain.errors import TerrainConfigError

FloatArray = NDArray[np.float64]

_BISECT_ITERS = 80


def _bisect_inverse(fun, n: FloatArray, d_lo: float, d_hi: float) -> FloatArray:
    """Vectorised bisection in log D for a non-increasing N: D with N(D) = n, clipped.

    A 2049-node table of N on a log grid gives each root a bracket one table step wide;
    bisection then halves it _BISECT_ITERS // 2 times (to ~1e-15 relative in D).
    """
    grid = np.linspace(math.log(d_lo), math.log(d_hi), 2049)
    table = fun(np.exp(grid))  # non-increasing
    k = np.searchsorted(-table, -n, side="left")  # first node with N <= n
    k = np.clip(k, 1, grid.size - 1)
    lo = grid[k - 1]
    hi = grid[k]
    for _ in range(_BISECT_ITERS // 2):
        mid = 0.5 * (lo + hi)
        above = fun(np.exp(mid)) > n  # still too many larger than mid: the root is right of mid
        lo = np.where(above, mid, lo)
        hi = np.where(above, hi, mid)
    return np.exp(0.5 * (lo + hi))


class _LawBase:
    """Shared helpers; subclasses define cumulative(), d_lo, d_hi."""

    d_lo: float
    d_hi: float

    def cumulative(self, d: ArrayLike) -> FloatArray:  # pragma: no cover - abstract
        raise NotImplementedError

    def inverse(self, n: ArrayLike) -> FloatArray:
        """Diameter D (m) in [d_lo, d_hi] with N(D) = n (n in m^-2); by bisection."""
        n_arr = np.asarray(n, dtype=float)
        return _bisect_inverse(self.cumulative, n_arr, self.d_lo, self.d_hi)

    def d_for_one(self, area: float) -> float:
        """Diameter (m) with N(D) * area = 1 (Algorithm 1 line 5), clipped to [d_lo, d_hi]."""
        return float(self.inverse(np.array(1.0 / area)))

    def expected_count(self, area: float, d_a: float, d_b: float = math.inf) -> float:
        """Expected number of features with d_a < D <= d_b on `area` m^2: S (N(d_a) - N(d_b))."""
        n_b = 0.0 if math.isinf(d_b) else float(self.cumulative(d_b))
        return area * (float(self.cumulative(d_a)) - n_b)


@dataclass(frozen=True)
class PowerLawPieces(_LawBase):
    """Piecewise power law N(D) = coef_i * D^(-exponent_i) per m^2 on [lo_i, hi_i] (Eq. 8, 9).

    `pieces` is a sequence of (coef, exponent, lo, hi) with contiguous ranges. Below the first
    piece and above the last one the end pieces are extrapolated. The non-increasing envelope
    (running minimum from small D) is used where printed pieces do not meet (Eq. 9 at 0.76 m).
    """

    pieces: tuple[tuple[float, float, float, float], ...]
    d_lo: float = field(init=False)
    d_hi: float = field(init=False)

    def __post_init__(self) -> None:
        if not self.pieces:
            raise TerrainConfigError("power law: at least one piece is needed")
        for k, (c, b, lo, hi) in enumerate(self.pieces):
            if not (c > 0 and b > 0 and 0 < lo < hi):
                raise TerrainConfigError(f"power law piece {k}: need coef>0, exponent>0, 0<lo<hi")
            if k and abs(lo - self.pieces[k - 1][3]) > 1e-12:
                raise TerrainConfigError(f"power law piece {k}: lo={lo} does not continue hi of piece {k-1}")
        object.__setattr__(self, "d_lo", float(self.pieces[0][2]))
        object.__setattr__(self, "d_hi", float(self.pieces[-1][3]))

    def _caps(self) -> list[float]:
        """Running minimum of N at the left end of each piece (the envelope's cap), m^-2."""
        caps = [math.inf]
        for k in range(1, len(self.pieces)):
            c0, b0, _lo0, hi0 = self.pieces[k - 1]
            caps.append(min(caps[-1], c0 * hi0 ** (-b0)))
        return caps

    def cumulative(self, d: ArrayLike) -> FloatArray:
        """N(D > d) per m^2 (Eq. 8/9, envelope at piece joins), any shape."""
        d_arr = np.asarray(d, dtype=float)
        out = np.empty_like(d_arr)
        caps = self._caps()
        edges = [p[2] for p in self.pieces[1:]]
        idx = np.searchsorted(np.asarray(edges), d_arr, side="right") if edges else np.zeros(d_arr.shape, int)
        for k, (c, b, _lo, _hi) in enumerate(self.pieces):
            m = idx == k
            out[m] = np.minimum(c * d_arr[m] ** (-b), caps[k])
        return out

    def inverse(self, n: ArrayLike) -> FloatArray:
        """Closed-form inverse D = (coef/n)^(1/exponent) on the piece holding n, m."""
        n_arr = np.asarray(n, dtype=float)
        out = np.full(n_arr.shape, self.d_hi)
        caps = self._caps()
        assigned = np.zeros(n_arr.shape, bool)
        for k, (c, b, lo, hi) in enumerate(self.pieces):
            n_end = min(c * hi ** (-b), caps[k])
            m = (~assigned) & (n_arr > n_end) if k < len(self.pieces) - 1 else ~assigned
            out[m] = np.clip((c / n_arr[m]) ** (1.0 / b), lo, hi)
            assigned |= m
        return out


@dataclass(frozen=True)
class GolombekRocks(_LawBase):
    """Golombek rock model: F_k(D) = k exp(-q D), q = 1.79 + 0.152/k, as counts per m^2.

    N(D) = (4 k q / pi) [exp(-q D)/D - q E1(q D)] (derivation in the module docstring and in
    docs/terrain.md). k is the total fractional area covered by rocks (rock abundance).
    """

    k: float
    d_lo: float = 0.05
    d_hi: float = 3.0

    def __post_init__(self) -> None:
        if not (0.0 < self.k < 1.0 and 0.0 < self.d_lo < self.d_hi):
            raise TerrainConfigError("golombek rocks: need 0 < k < 1 and 0 < d_lo < d_hi")

    @property
    def q(self) -> float:
        """Exponent q(k) = 1.79 + 0.152/k, 1/m (Golombek & Rapp 1997)."""
        return 1.79 + 0.152 / self.k

    def area_fraction(self, d: ArrayLike) -> FloatArray:
        """Cumulative fractional area F_k(D) covered by rocks larger than D (dimensionless)."""
        return self.k * np.exp(-self.q * np.asarray(d, dtype=float))

    def cumulative(self, d: ArrayLike) -> FloatArray:
        """N(D > d) per m^2 from the integral of n(D) = 4 k q exp(-qD) / (pi D^2)."""
        d_arr = np.asarray(d, dtype=float)
        q = self.q
        qd = q * d_arr
        return (4.0 * self.k * q / math.pi) * (np.exp(-qd) / d_arr - q * exp1(qd))


# Hartmann & Daubar (2016) 1-Ga isochron, counts per km^2 in root-2 bins starting at
# D_L = 2^((i - 20)/2) km (i = 0 -> 0.977 m), as tabulated in craterstats' functions.txt
# ("Mars, Hartmann & Daubar (2016)", index_1km = 20).
_HD2016_H = (1.10e+05, 7.50e+04, 4.50e+04, 2.40e+04, 1.10e+04, 4.20e+03, 1.60e+03, 6.00e+02,
             1.90e+02, 6.70e+01, 2.40E+01, 9.44E+00, 3.30E+00, 1.22E+00, 4.37E-01, 1.47E-01,
             4.70E-02, 1.38E-02, 4.02E-03, 1.15E-03, 3.08E-04, 1.28E-04, 6.85E-05, 3.67E-05,
             1.98E-05, 1.06E-05, 5.68E-06, 3.04E-06, 1.62E-06, 8.71E-07, 4.67E-07, 2.40E-07,
             1.12E-07, 5.21E-08, 2.43E-08, 1.13E-08, 5.28E-09, 2.47E-09, 1.15E-09, 5.37E-10)
_HD2016_INDEX_1KM = 20


def hartmann_chronology(t_ga: float) -> float:
    """N(D > 1 km) per km^2 after t_ga Ga: a (exp(b t) - 1) + d t (Hartmann 2005, Michael 2013)."""
    a, b, d = 3.79e-14, 6.93, 5.84e-4
    return a * (math.exp(b * t_ga) - 1.0) + d * t_ga


@dataclass(frozen=True)
class HartmannCraters(_LawBase):
    """Mars craters: Hartmann & Daubar (2016) production at model age `age_ga`, per m^2.

    Cumulative 1-Ga counts at the bin edges are sum_{j >= i} H_j; between edges N is
    interpolated linearly in log N - log D (piecewise power law); below the smallest edge
    (0.977 m) the first segment is extrapolated. The count is scaled by
    hartmann_chronology(age)/hartmann_chronology(1). With `saturation`, N is capped by the
    Hartmann (1984) saturation equilibrium 10^-1.14 D_km^-1.83 per km^2 (a surface cannot hold
    more craters than that, whatever its age).
    """

    age_ga: float
    saturation: bool = True
    d_lo: float = 0.2
    d_hi: float = 40.0

    def __post_init__(self) -> None:
        if not (0.0 < self.age_ga <= 4.5 and 0.0 < self.d_lo < self.d_hi):
            raise TerrainConfigError("hartmann craters: need 0 < age_ga <= 4.5 and 0 < d_lo < d_hi")

    @staticmethod
    def _table() -> tuple[FloatArray, FloatArray]:
        h = np.asarray(_HD2016_H)
        cum = np.cumsum(h[::-1])[::-1]  # per km^2, D > D_L(i)
        d_m = 1000.0 * 2.0 ** ((np.arange(h.size) - _HD2016_INDEX_1KM) / 2.0)
        return np.log(d_m), np.log(cum * 1e-6)  # ln m, ln (per m^2)

    def production(self, d: ArrayLike) -> FloatArray:
        """Production-function N(D > d) per m^2 at age_ga (no saturation cap)."""
        ld, ln = self._table()
        x = np.log(np.asarray(d, dtype=float))
        y = np.interp(x, ld, ln)
        lo_slope = (ln[1] - ln[0]) / (ld[1] - ld[0])
        hi_slope = (ln[-1] - ln[-2]) / (ld[-1] - ld[-2])
        y = np.where(x < ld[0], ln[0] + lo_slope * (x - ld[0]), y)
        y = np.where(x > ld[-1], ln[-1] + hi_slope * (x - ld[-1]), y)
        return np.exp(y) * (hartmann_chronology(self.age_ga) / hartmann_chronology(1.0))

    @staticmethod
    def saturation_equilibrium(d: ArrayLike) -> FloatArray:
        """Hartmann (1984) saturation N_sat(D > d) = 10^-1.14 (d/1 km)^-1.83 per km^2, in m^-2."""
        d_km = np.asarray(d, dtype=float) / 1000.0
        return 1e-6 * 10.0 ** (-1.14) * d_km ** (-1.83)

    def cumulative(self, d: ArrayLike) -> FloatArray:
        """N(D > d) per m^2: production at age_ga, capped by saturation if enabled."""
        n = self.production(d)
        if self.saturation:
            n = np.minimum(n, self.saturation_equilibrium(d))
        return n


Law = PowerLawPieces | GolombekRocks | HartmannCraters


def size_class_edges(d_min: float, d_max: float, per_decade: int = 3) -> FloatArray:
    """Log-spaced size-class edges (m) from d_min to d_max, `per_decade` classes a decade."""
    n = max(1, int(math.ceil(per_decade * math.log10(d_max / d_min))))
    return d_min * (d_max / d_min) ** (np.arange(n + 1) / n)


def expected_class_counts(law: _LawBase, area: float, edges: Sequence[float]) -> FloatArray:
    """Expected counts per size class [e_i, e_{i+1}) on `area` m^2: S (N(e_i) - N(e_{i+1}))."""
    n = law.cumulative(np.asarray(edges, dtype=float))
    return area * (n[:-1] - n[1:])
