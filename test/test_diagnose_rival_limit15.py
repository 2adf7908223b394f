"""Fast tests of the rival forms' fits and library limit (session 15): rivalfit.rival_starts (a
binding deeper than the strokes reached is found from the further starts) and
rivalfit.rival_at_library_limit (a rival fitted where it becomes the library's own form is
reported and said in the reason; it still refuses). No simulation: the classes, synthetic
residuals and a verdict's acceptance record."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from mars_lander_sim.diagnose.rivalfit import rival_at_library_limit
from mars_lander_sim.diagnose.bounds import BOUND_TOL, within_range_tol
from mars_lander_sim.diagnose.sensors import GEAR_SPRING_LEG, LEG_RIVALS, PAD_SOIL_LEG, STRUT_BIND_LEG


def test_a_binding_from_the_lowest_stroke_is_the_library_friction() -> None:
    """strut_bind_past at D_b = 2 mm (its lower bound, and within BOUND_TOL of the range above it,
    in D_b's logarithmic grid metric: 2-40 mm) is at its library limit; a binding from 3 mm or more
    (the outside bindings: 3-8 mm) is not."""
    cls = STRUT_BIND_LEG[2]
    p = cls.params[1]
    span = np.log(p.hi / p.lo)
    assert rival_at_library_limit(cls, np.array([1295.5, 0.002])) == "D_b"
    assert rival_at_library_limit(cls, np.array([2814.1, 0.00203])) == "D_b"
    assert rival_at_library_limit(cls, np.array([2814.1, p.lo * np.exp(0.99 * BOUND_TOL * span)])) == "D_b"
    assert rival_at_library_limit(cls, np.array([2814.1, p.lo * np.exp(1.01 * BOUND_TOL * span)])) is None
    assert rival_at_library_limit(cls, np.array([2814.1, 0.003])) is None
    assert rival_at_library_limit(cls, np.array([3941.6, 0.00742])) is None
    assert rival_at_library_limit(cls, np.array([0.0, 0.04])) is None  # the other edge is not the library's


@pytest.mark.parametrize("leg", [1, 2, 3, 4])
def test_only_the_binding_declares_a_library_limit(leg: int) -> None:
    """A gear spring (k D) and a pad's soil scale never become a friction: no limit declared, so
    they refuse at any fitted value, their null included."""
    assert rival_at_library_limit(GEAR_SPRING_LEG[leg - 1], np.array([0.0])) is None
    assert rival_at_library_limit(PAD_SOIL_LEG[leg - 1], np.array([0.0])) is None
    assert [r.name for r in LEG_RIVALS[leg] if getattr(r, "library_limit", None)] == [f"strut_bind_past_leg{leg}"]


def test_within_range_tol_measures_in_the_grid_metric() -> None:
    """Linear for a parameter whose range spans less than 5x, logarithmic for a wider positive one."""
    wide = SimpleNamespace(lo=0.002, hi=0.04)  # hi / lo = 20 > 5: logarithmic
    assert within_range_tol(wide, 0.002 * np.exp(0.009 * np.log(20.0)), 0.002)
    assert not within_range_tol(wide, 0.002 * np.exp(0.011 * np.log(20.0)), 0.002)
    assert within_range_tol(wide, 0.04 * np.exp(-0.009 * np.log(20.0)), 0.04)
    narrow = SimpleNamespace(lo=1.0, hi=3.0)
    assert within_range_tol(narrow, 1.019, 1.0) and not within_range_tol(narrow, 1.021, 1.0)
    assert not within_range_tol(SimpleNamespace(lo=0.0, hi=float("inf")), 0.0, 0.0)


def _d(rivals: list[dict]) -> SimpleNamespace:
    return SimpleNamespace(verdict_="unexplained", explain_ratio=0.35, residual_threshold=2.0, threshold=7.0,
                           acceptance_={"rival_forms": {"rivals": rivals}})


def test_reason_says_when_a_refusing_rival_sits_at_its_library_limit() -> None:
    """decide.reason names every rival that held out as well, and adds, for one at its library
    limit, that the data cannot tell it from the library's form; a rival that did not hold out as
    well is not named."""
    from mars_lander_sim.diagnose.decide import reason

    at_lim = {"name": "strut_bind_past_leg3", "as_good_or_better": True, "at_library_limit": "D_b"}
    away = {"name": "strut_bind_past_leg3", "as_good_or_better": True, "at_library_limit": None}
    worse = {"name": "gear_spring_leg3", "as_good_or_better": False, "at_library_limit": None}
    why = reason(_d([at_lim, worse]), "strut_friction_leg3", 0.03, 1.0, 30.0)
    assert "(strut_bind_past_leg3) holds out as well" in why and "library limit of its D_b" in why
    assert "gear_spring" not in why
    why = reason(_d([away]), "strut_friction_leg3", 0.03, 1.0, 30.0)
    assert "(strut_bind_past_leg3) holds out as well" in why and "library limit" not in why
    old = {"name": "gear_spring_leg3", "as_good_or_better": True}  # a verdict written before the key
    assert "(gear_spring_leg3) holds out" in reason(_d([old]), "strut_friction_leg3", 0.03, 1.0, 30.0)


def test_a_binding_the_data_do_not_place_away_from_the_limit_is_at_it() -> None:
    """With the rival's Jacobian: D_b = 2.27 mm (4 % of its logarithmic range from the limit) is at
    the limit when its sd is 0.2 mm (1.35 sd away), not when it is 0.05 mm (5.4 sd): the white-noise
    sd of (J^T J)^-1, one column per parameter."""
    from mars_lander_sim.diagnose.rivalfit import library_limit_z

    cls = STRUT_BIND_LEG[3]
    th = np.array([3750.0, 0.00227])
    rng = np.random.default_rng(3)
    A = np.linalg.qr(rng.normal(size=(400, 2)))[0]          # orthonormal columns: sd_j = 1 / |J_j|
    for sd_db, expect in ((2e-4, "D_b"), (5e-5, None)):
        J = A * np.array([1.0 / 30.0, 1.0 / sd_db])
        assert library_limit_z(cls, th, J)["D_b"] == pytest.approx(0.00027 / sd_db, rel=1e-9)
        assert rival_at_library_limit(cls, th, J) == expect
    assert library_limit_z(cls, th, None) == {} and library_limit_z(GEAR_SPRING_LEG[0], np.array([1.0]), A[:, :1]) == {}
    assert rival_at_library_limit(cls, th, np.full((400, 2), np.nan)) is None  # no usable J: the range test alone


def test_a_binding_deeper_than_the_strokes_is_found_from_the_further_starts() -> None:
    """fit_rivals on a synthetic residual: a leg's stroke ramps to 4.4 mm, the recording carries a
    binding F_b = 1800 N past 3.5 mm (seed 80 rec_001's case). From absent at D_b = 6 mm alone the
    force and its Jacobian are zero and Gauss-Newton never moves; with the further starts (3 and
    12 mm) the fit finds the binding."""
    from mars_lander_sim.diagnose.rivalfit import fit_rivals, rival_starts

    cls = STRUT_BIND_LEG[2]
    t = np.linspace(0.0, 0.03, 300)
    D = 0.0044 * np.clip(t / 0.02, 0.0, 1.0)

    def force(th: np.ndarray) -> np.ndarray:
        return th[0] * np.clip((D - th[1]) / 0.001, 0.0, 1.0)

    z0 = -force(np.array([1800.0, 0.0035])) / 50.0            # the recording's excess, 50 N noise units
    d = SimpleNamespace(_z_nominal=z0, _batch_z=lambda rows: [z0 + force(np.asarray(th)) / 50.0 for _, th in rows])
    assert [list(s) for s in rival_starts(cls)] == [[0.0, 0.006], [0.0, 0.003], [0.0, 0.012]]
    (th, z, _J), = fit_rivals(d, [cls], iters=4)
    assert th[1] == pytest.approx(0.0035, abs=3e-4) and float(z @ z) < 0.05 * float(z0 @ z0)
    bare = type("Bare", (cls,), {"starts": {}})
    (th_b, z_b, _J), = fit_rivals(d, [bare], iters=4)
    assert list(th_b) == [0.0, 0.006] and float(z_b @ z_b) == float(z0 @ z0)


def test_the_limit_level_is_the_checks_significance_level() -> None:
    """rivalfit.LIMIT_Z is bounds.SIGNIFICANCE_Z (kept apart only to avoid an import cycle)."""
    from mars_lander_sim.diagnose.bounds import SIGNIFICANCE_Z
    from mars_lander_sim.diagnose.rivalfit import LIMIT_Z

    assert LIMIT_Z == SIGNIFICANCE_Z
