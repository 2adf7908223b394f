"""Fast tests of the rival forms' library limit (acceptance.rival_at_library_limit, session 15): a
rival fitted at the edge of its range where it becomes the library's own form refuses nothing.
No simulation: the classes, their fitted values and a verdict's acceptance record."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from mars_lander_sim.diagnose.acceptance import rival_at_library_limit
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


def test_reason_lists_only_rivals_outside_the_library() -> None:
    """decide.reason names a rival that held out as well only when it is not at its library limit."""
    from mars_lander_sim.diagnose.decide import reason

    at_lim = {"name": "strut_bind_past_leg3", "as_good_or_better": True, "at_library_limit": "D_b"}
    away = {"name": "strut_bind_past_leg3", "as_good_or_better": True, "at_library_limit": None}
    assert "holds out" not in reason(_d([at_lim]), "strut_friction_leg3", 0.03, 1.0, 30.0)
    assert "(strut_bind_past_leg3) holds out as well" in reason(_d([away]), "strut_friction_leg3", 0.03, 1.0, 30.0)
    old = {"name": "gear_spring_leg3", "as_good_or_better": True}  # a verdict written before the key
    assert "(gear_spring_leg3) holds out" in reason(_d([old]), "strut_friction_leg3", 0.03, 1.0, 30.0)
