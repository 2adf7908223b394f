"""Statistics of the campaign: Wilson intervals, exact McNemar, paired power, bootstrap."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from mars_lander_sim.campaign.stats import (bootstrap_median, mcnemar_exact, mcnemar_power,
                                            mcnemar_sample_size, two_proportion_sample_size,
                                            wilson)
from mars_lander_sim.common.errors import CampaignError


@pytest.mark.parametrize("k,n,lo,hi", [(0, 10, 0.0, 0.2775), (5, 10, 0.2366, 0.7634)])
def test_wilson_known_values(k: int, n: int, lo: float, hi: float) -> None:
    r = wilson(k, n)
    assert r.p == pytest.approx(k / n)
    assert r.lo == pytest.approx(lo, abs=1e-4)
    assert r.hi == pytest.approx(hi, abs=1e-4)


def test_wilson_matches_scipy() -> None:
    for k, n in [(3, 40), (75, 1500), (1417, 1500)]:
        ci = stats.binomtest(k, n).proportion_ci(0.95, method="wilson")
        r = wilson(k, n)
        assert (r.lo, r.hi) == pytest.approx((ci.low, ci.high), abs=1e-12)


def test_wilson_rejects_bad_counts() -> None:
    with pytest.raises(CampaignError, match="0 <= k <= n"):
        wilson(11, 10)


def test_mcnemar_exact_counts_and_p() -> None:
    # 10 pairs stable only with thrusters on, 2 only off, 88 agree.
    on = np.array([True] * 10 + [False] * 2 + [True] * 80 + [False] * 8)
    off = np.array([False] * 10 + [True] * 2 + [True] * 80 + [False] * 8)
    m = mcnemar_exact(on, off)
    assert (m.n, m.b, m.c) == (100, 10, 2)
    assert m.p_value == pytest.approx(2 * (66 + 12 + 1) / 4096)  # 2 P(B >= 10), B ~ Bin(12, 1/2)
    assert m.diff == pytest.approx(0.08)
    assert m.diff_lo < 0.08 < m.diff_hi


def test_mcnemar_no_discordance_and_shape_error() -> None:
    a = np.ones(20, dtype=bool)
    assert mcnemar_exact(a, a).p_value == 1.0
    with pytest.raises(CampaignError, match="same, non-empty"):
        mcnemar_exact(a, a[:5])


def test_sample_size_formula_and_exact_power_agree() -> None:
    n = mcnemar_sample_size(0.05, 0.01)
    assert n == 292  # [1.96 sqrt(.06) + 0.8416 sqrt(.0584)]^2 / .04^2 = 291.97
    assert 0.72 < mcnemar_power(n, 0.05, 0.01) < 0.88
    assert mcnemar_power(4 * n, 0.05, 0.01) > 0.99
    assert mcnemar_power(n // 4, 0.05, 0.01) < 0.45
    with pytest.raises(CampaignError, match="do not differ"):
        mcnemar_sample_size(0.02, 0.02)


def test_unpaired_needs_more_than_paired_for_nested_failures() -> None:
    # stable 94.5 % vs 90.7 %, every on-failure also fails off: p10 = 3.8 %, p01 = 0.
    assert two_proportion_sample_size(0.945, 0.907) > mcnemar_sample_size(0.038, 0.0)


def test_bootstrap_median_covers_and_shrinks() -> None:
    rng = np.random.default_rng(1)
    small = bootstrap_median(rng.normal(10.0, 2.0, 100), rng, 1000)
    big = bootstrap_median(rng.normal(10.0, 2.0, 3000), rng, 1000)
    assert big.lo < 10.0 < big.hi
    assert small.lo < small.value < small.hi
    assert (big.hi - big.lo) < (small.hi - small.lo)
    assert np.isnan(bootstrap_median([np.nan], rng).value)
