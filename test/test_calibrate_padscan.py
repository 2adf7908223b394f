"""scripts/calibrate_padscan.py: the threshold protocol's statistics on samples whose law is known.

The Frechet fit (a Gumbel on log M by moments) recovers its law's quantile from a large sample; the
bootstrap upper bound lies above the point estimate and covers the true quantile in about 95 % of
small samples; the threshold is the larger of margin x max and that bound; the Clopper-Pearson bound
is the textbook one (1 - 0.05^(1/n) with no event).
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

import calibrate_padscan as C  # noqa: E402


def _frechet(rng: np.random.Generator, mu: float, beta: float, n: int) -> np.ndarray:
    return np.exp(mu - beta * np.log(-np.log(rng.uniform(size=n))))


def test_frechet_fit_recovers_the_quantile_of_its_own_law() -> None:
    mu, beta = math.log(3.0), 0.25
    M = _frechet(np.random.default_rng(1), mu, beta, 20000)
    m, b = C.frechet_fit(M)
    assert m == pytest.approx(mu, abs=0.01) and b == pytest.approx(beta, rel=0.03)
    q_true = math.exp(mu - beta * math.log(-math.log(0.99)))
    assert C.frechet_quantile(m, b, 0.99) == pytest.approx(q_true, rel=0.02)
    assert C.frechet_sf(m, b, C.frechet_quantile(m, b, 0.99)) == pytest.approx(0.01, rel=1e-9)


def test_the_bootstrap_bound_covers_the_true_quantile_about_95_percent_of_the_time() -> None:
    mu, beta, n = math.log(3.0), 0.25, 20
    q_true = math.exp(mu - beta * math.log(-math.log(0.99)))
    rng = np.random.default_rng(2)
    cover = []
    for _ in range(200):
        M = _frechet(rng, mu, beta, n)
        ub = C.quantile_upper(M, 0.99, n_boot=400, seed=int(rng.integers(1 << 30)))
        assert ub > C.frechet_quantile(*C.frechet_fit(M), 0.99)
        cover.append(ub >= q_true)
    assert 0.88 <= np.mean(cover) <= 0.99          # 200 trials: 95 % +- 3 % (binomial sd 1.5 %)


def test_threshold_is_the_larger_of_margin_times_max_and_the_bound() -> None:
    M = _frechet(np.random.default_rng(3), math.log(3.0), 0.25, 30)
    T, parts = C.threshold(M, 0.01, 1.1)
    assert T == max(1.1 * M.max(), parts["q_upper95"]) and T >= 1.1 * M.max()
    M2 = np.append(M, 100.0)                                   # one huge maximum: margin x max rules
    assert C.threshold(M2, 0.01, 1.1)[0] == pytest.approx(110.0)


def test_clopper_pearson_upper_bound() -> None:
    assert C.cp_upper(0, 40) == pytest.approx(1.0 - 0.05 ** (1.0 / 40))
    assert C.cp_upper(1, 40) > C.cp_upper(0, 40) and C.cp_upper(40, 40) == 1.0
