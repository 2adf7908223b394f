"""Size-frequency laws and samplers: D_cmax, goodness of fit against Eq. 8-9, Mars laws."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, stats

from mars_lander_terrain.errors import TerrainConfigError, TerrainSamplerError
from mars_lander_terrain.laws import GolombekRocks, HartmannCraters, PowerLawPieces, hartmann_chronology
from mars_lander_terrain.presets import load_preset, parse_preset, preset_names
from mars_lander_terrain.sampling import algorithm1, dispersion_test, exact, get_sampler, truncated_cdf

S = 2500.0
PAPER = load_preset("paper-lunar")
CRATERS = PAPER.craters.build()
ROCKS = PAPER.rocks.build()


def test_d_cmax_of_the_paper_defaults() -> None:
    assert CRATERS.d_for_one(S) == pytest.approx(math.sqrt(0.1 * 2500), rel=1e-12)  # 15.81 m
    assert CRATERS.d_for_one(S) == pytest.approx(15.811, abs=1e-3)
    # rocks: second branch of Eq. 9, 10^-2.62 D^-3.01 S = 1
    assert ROCKS.d_for_one(S) == pytest.approx((10 ** -2.62 * S) ** (1 / 3.01), rel=1e-12)


def test_eq9_branches_and_envelope() -> None:
    assert float(ROCKS.cumulative(0.3)) == pytest.approx(10 ** -2.52 * 0.3 ** -2.15, rel=1e-14)
    assert float(ROCKS.cumulative(1.5)) == pytest.approx(10 ** -2.62 * 1.5 ** -3.01, rel=1e-14)
    d = np.linspace(0.05, 2.0, 20001)
    assert np.all(np.diff(ROCKS.cumulative(d)) <= 0)  # non-increasing despite the printed jump
    n = ROCKS.cumulative(d)
    np.testing.assert_allclose(ROCKS.inverse(n[::97]), d[::97], rtol=1e-9)


def _pooled(sampler, law, d_min, seeds, d_max=None):
    sizes, counts = [], []
    for s in seeds:
        d = sampler(law, S, d_min, np.random.default_rng(s), d_max=d_max)
        sizes.append(d)
        counts.append(d.size)
    return np.concatenate(sizes), np.array(counts)


@pytest.mark.parametrize("which", ["craters", "rocks"])
def test_exact_sampler_fits_eq8_eq9(which: str) -> None:
    law, fs = (CRATERS, PAPER.craters) if which == "craters" else (ROCKS, PAPER.rocks)
    sizes, counts = _pooled(exact, law, fs.d_min, range(40), d_max=fs.d_max)
    ks = stats.kstest(sizes, truncated_cdf(law, fs.d_min, fs.d_max))
    assert ks.pvalue > 1e-3, ks
    _x, p = dispersion_test(counts, law.expected_count(S, fs.d_min, fs.d_max))
    assert p > 1e-3  # counts are Poisson with mean S (N(d_min) - N(d_max))
    # the test has power: a law with a 3 % steeper exponent is rejected on the same sample
    wrong = PowerLawPieces(tuple((c, b * 1.03, lo, hi) for c, b, lo, hi in law.pieces))
    assert stats.kstest(sizes, truncated_cdf(wrong, fs.d_min, fs.d_max)).pvalue < 1e-6


_ALG1_CACHE: dict[str, tuple[np.ndarray, np.ndarray, list[np.ndarray]]] = {}


def _alg1_runs(which: str):
    """Algorithm 1 on 12 seeds (cached for the module: ~0.15 s per run)."""
    if which not in _ALG1_CACHE:
        law, fs = (CRATERS, PAPER.craters) if which == "craters" else (ROCKS, PAPER.rocks)
        runs = [algorithm1(law, S, fs.d_min, np.random.default_rng(s)) for s in range(12)]
        _ALG1_CACHE[which] = (np.concatenate(runs), np.array([r.size for r in runs]), runs)
    return _ALG1_CACHE[which]


@pytest.mark.parametrize("which", ["craters", "rocks"])
def test_algorithm1_reproduces_mean_law_but_not_poisson_scatter(which: str) -> None:
    law, fs = (CRATERS, PAPER.craters) if which == "craters" else (ROCKS, PAPER.rocks)
    top = law.d_for_one(S)
    sizes, counts, _runs = _alg1_runs(which)
    assert sizes.max() <= top and sizes.min() >= fs.d_min
    mean = law.expected_count(S, fs.d_min, top)
    assert abs(counts.mean() / mean - 1) < 0.01  # mean count within 1 % of S (N(d_min) - N(D_max))
    ks = stats.kstest(sizes, truncated_cdf(law, fs.d_min, top))
    assert ks.statistic < 0.005  # pooled sizes follow the truncated law closely
    # ... but the counts are nearly deterministic: variance ~1 % of Poisson, rejected by the test
    assert counts.var(ddof=1) < 0.05 * mean
    assert dispersion_test(counts, mean)[1] < 1e-6


def test_algorithm1_overfills_the_largest_class_and_caps_at_dcmax() -> None:
    top = CRATERS.d_for_one(S)
    big = [np.sum(run > 10.0) for run in _alg1_runs("craters")[2]]
    assert max(run.max() for run in _alg1_runs("craters")[2]) <= top
    # Poisson expectation S (N(10) - N(D_cmax)) = 1.5 craters above 10 m; Algorithm 1 gives ~3
    assert CRATERS.expected_count(S, 10.0, top) == pytest.approx(1.5)
    assert np.mean(big) > 2.3


def test_samplers_by_name_and_errors() -> None:
    assert get_sampler("exact") is exact and get_sampler("algorithm1") is algorithm1
    with pytest.raises(TerrainSamplerError, match="unknown sampler 'nope'"):
        get_sampler("nope")
    with pytest.raises(TerrainSamplerError, match="area > 0"):
        exact(CRATERS, -1.0, 0.2, np.random.default_rng(0))
    with pytest.raises(TerrainSamplerError, match="must exceed"):
        exact(CRATERS, S, 0.2, np.random.default_rng(0), d_max=0.1)


@pytest.mark.parametrize("k", [0.03, 0.05, 0.10, 0.20])
def test_golombek_counts_are_consistent_with_fractional_area(k: float) -> None:
    law = GolombekRocks(k)
    assert law.q == pytest.approx(1.79 + 0.152 / k)
    n_diff = lambda d: 4 * k * law.q * math.exp(-law.q * d) / (math.pi * d * d)  # noqa: E731
    for d in (0.1, 0.5, 1.5):
        num, _ = integrate.quad(n_diff, d, 60.0, limit=200)
        assert float(law.cumulative(d)) == pytest.approx(num, rel=1e-7)
        # area covered by rocks > d from the counts gives back F_k(d) = k exp(-q d)
        area, _ = integrate.quad(lambda x: n_diff(x) * math.pi * x * x / 4, d, 60.0)
        assert area == pytest.approx(float(law.area_fraction(d)), rel=1e-7)
    d = np.geomspace(0.05, 3.0, 301)
    np.testing.assert_allclose(law.inverse(law.cumulative(d)), d, rtol=1e-12)  # bracketed bisection
    sizes, counts = _pooled(exact, law, 0.05, range(6), d_max=3.0)
    assert stats.kstest(sizes, truncated_cdf(law, 0.05, 3.0)).pvalue > 1e-3


def test_hartmann_craters_table_chronology_and_saturation() -> None:
    law = HartmannCraters(1.0, saturation=False)
    # the 1-Ga table integrates to the chronology's N(1 km) = 5.84e-4 km^-2 (within 2 %)
    assert float(law.production(1000.0)) * 1e6 == pytest.approx(hartmann_chronology(1.0), rel=0.02)
    young = HartmannCraters(0.1, saturation=False)
    assert float(young.production(5.0)) / float(law.production(5.0)) == pytest.approx(0.1, rel=1e-3)
    sat = HartmannCraters(1.0, saturation=True)
    d = np.geomspace(0.2, 40.0, 50)
    np.testing.assert_allclose(sat.cumulative(d), np.minimum(law.production(d), sat.saturation_equilibrium(d)))
    assert float(sat.saturation_equilibrium(1000.0)) * 1e6 == pytest.approx(10 ** -1.14)
    assert np.all(np.diff(sat.cumulative(d)) < 0)


def test_presets_load_and_bad_presets_raise_one_line() -> None:
    names = preset_names()
    assert {"paper-lunar", "mars-insight-k03", "mars-k05", "mars-k10", "mars-k20"} <= set(names)
    assert load_preset("mars-insight-k03").rocks.law.k == 0.03
    data = PAPER.model_dump(mode="json")
    with pytest.raises(TerrainConfigError, match="unknown terrain preset 'moon-x'"):
        load_preset("moon-x")
    bad = dict(data, rocks=dict(data["rocks"], d_min=-1.0))
    with pytest.raises(TerrainConfigError, match="field 'rocks.d_min'"):
        parse_preset(bad, "test")
    bad = dict(data, colour="red")
    with pytest.raises(TerrainConfigError, match="field 'colour'"):
        parse_preset(bad, "test")
    bad = dict(data, craters=dict(data["craters"], law={"model": "golombek", "k": 1.5}))
    with pytest.raises(TerrainConfigError, match="field 'craters.law.golombek.k'"):
        parse_preset(bad, "test")
    pieces = [dict(data["rocks"]["law"]["pieces"][0]), dict(data["rocks"]["law"]["pieces"][1], d_lo=0.8)]
    bad = dict(data, rocks=dict(data["rocks"], law={"model": "power_law", "pieces": pieces}))
    with pytest.raises(TerrainConfigError, match="does not continue"):
        parse_preset(bad, "test")
