"""Statistics beyond the paper: Wilson intervals, exact McNemar, paired power, bootstrap.

All rates are fractions in [0, 1]; intervals are two-sided at `conf` (default 95 %).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats

from mars_lander_sim.common.errors import CampaignError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Rate:
    """k successes of n: the estimate k/n and its Wilson score interval [lo, hi]."""

    k: int
    n: int
    p: float
    lo: float
    hi: float

    def pct(self, digits: int = 1) -> str:
        """'94.5 % [93.2, 95.6]' (percent)."""
        return (f"{100 * self.p:.{digits}f} % [{100 * self.lo:.{digits}f}, "
                f"{100 * self.hi:.{digits}f}]")


def wilson(k: int, n: int, conf: float = 0.95) -> Rate:
    """Wilson score interval of a binomial proportion (Wilson 1927).

    p_hat = k/n, z = Phi^-1(1 - (1-conf)/2),
    centre = (p_hat + z^2/(2n)) / (1 + z^2/n),
    half = z / (1 + z^2/n) * sqrt(p_hat (1-p_hat)/n + z^2/(4 n^2)).
    """
    if n <= 0 or not 0 <= k <= n:
        raise CampaignError(f"wilson: need 0 <= k <= n and n > 0, got k={k}, n={n}")
    z = float(stats.norm.ppf(0.5 + conf / 2))
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z / den * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return Rate(k=k, n=n, p=p, lo=max(0.0, centre - half), hi=min(1.0, centre + half))


@dataclass(frozen=True)
class McNemar:
    """Paired comparison of two verdicts on the same samples.

    b: stable with thrusters on, unstable off; c: unstable on, stable off; n: pairs.
    p_value: exact two-sided binomial test of b ~ Bin(b + c, 1/2) (scipy.stats.binomtest).
    """

    n: int
    b: int
    c: int
    p_value: float
    diff: float
    diff_lo: float
    diff_hi: float


def mcnemar_exact(on_ok: ArrayLike, off_ok: ArrayLike, conf: float = 0.95) -> McNemar:
    """Exact McNemar test on paired boolean verdicts (True = stable), with the difference of
    stable rates (on - off) = (b - c)/n and its Wald interval with continuity correction
    (Fleiss, Levin & Paik 2003, Sec. 13.1)."""
    a_on = np.asarray(on_ok, dtype=bool)
    a_off = np.asarray(off_ok, dtype=bool)
    if a_on.shape != a_off.shape or a_on.size == 0:
        raise CampaignError("mcnemar: the two arms must hold the same, non-empty set of samples")
    n = int(a_on.size)
    b = int(np.sum(a_on & ~a_off))
    c = int(np.sum(~a_on & a_off))
    p_value = 1.0 if b + c == 0 else float(stats.binomtest(b, b + c, 0.5).pvalue)
    diff = (b - c) / n
    z = float(stats.norm.ppf(0.5 + conf / 2))
    se = np.sqrt(max((b + c) / n - diff * diff, 0.0) / n)
    half = z * se + 1.0 / n
    return McNemar(n=n, b=b, c=c, p_value=p_value, diff=diff,
                   diff_lo=max(-1.0, diff - half), diff_hi=min(1.0, diff + half))


def mcnemar_sample_size(p10: float, p01: float, power: float = 0.8,
                        alpha: float = 0.05) -> int:
    """Pairs needed for a two-sided McNemar test at `alpha` to detect discordant proportions
    p10 (stable on / unstable off) and p01 (the reverse) with `power` (Connor 1987):

    n = [z_{1-alpha/2} sqrt(psi) + z_{power} sqrt(psi - delta^2)]^2 / delta^2,
    psi = p10 + p01, delta = p10 - p01.
    """
    psi, delta = p10 + p01, p10 - p01
    if delta == 0 or psi <= 0:
        raise CampaignError("sample size: the two arms do not differ (p10 == p01)")
    za, zb = stats.norm.ppf(1 - alpha / 2), stats.norm.ppf(power)
    n = (za * np.sqrt(psi) + zb * np.sqrt(max(psi - delta * delta, 0.0))) ** 2 / delta ** 2
    return int(np.ceil(n))


def mcnemar_power(n: int, p10: float, p01: float, alpha: float = 0.05) -> float:
    """Exact power of the two-sided exact McNemar test with n pairs: the number of discordant
    pairs d ~ Bin(n, p10 + p01); given d, b ~ Bin(d, p10/(p10+p01)); reject when the exact
    conditional p-value 2 min(P(B <= b), P(B >= b)) under Bin(d, 1/2) is <= alpha."""
    psi = p10 + p01
    if psi <= 0:
        return 0.0
    q = p10 / psi
    d = np.arange(n + 1)
    pd = stats.binom.pmf(d, n, psi)
    power = 0.0
    for dd in d[pd > 1e-12]:
        b = np.arange(dd + 1)
        pval = np.minimum(1.0, 2 * np.minimum(stats.binom.cdf(b, dd, 0.5),
                                               stats.binom.sf(b - 1, dd, 0.5)))
        power += pd[dd] * float(np.sum(stats.binom.pmf(b[pval <= alpha], dd, q)))
    return float(power)


def two_proportion_sample_size(p1: float, p2: float, power: float = 0.8,
                               alpha: float = 0.05) -> int:
    """Samples per arm to tell two independent proportions apart (normal approximation,
    Fleiss 1981): the unpaired design, for comparison with the paired one."""
    if p1 == p2:
        raise CampaignError("sample size: the two proportions are equal")
    za, zb = stats.norm.ppf(1 - alpha / 2), stats.norm.ppf(power)
    pbar = (p1 + p2) / 2
    n = (za * np.sqrt(2 * pbar * (1 - pbar)) + zb * np.sqrt(p1 * (1 - p1) + p2 * (1 - p2))
         ) ** 2 / (p1 - p2) ** 2
    return int(np.ceil(n))


@dataclass(frozen=True)
class Median:
    """Median of a sample and its percentile-bootstrap interval (same unit as the data)."""

    value: float
    lo: float
    hi: float


def bootstrap_median(x: ArrayLike, rng: np.random.Generator, n_boot: int = 2000,
                     conf: float = 0.95) -> Median:
    """Median with a percentile bootstrap interval (Efron & Tibshirani 1993, Ch. 13)."""
    a = np.asarray(x, dtype=float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return Median(float("nan"), float("nan"), float("nan"))
    idx = rng.integers(0, a.size, size=(n_boot, a.size))
    meds = np.median(a[idx], axis=1)
    lo, hi = np.quantile(meds, [(1 - conf) / 2, (1 + conf) / 2])
    return Median(value=float(np.median(a)), lo=float(lo), hi=float(hi))
