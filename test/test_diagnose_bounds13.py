"""Fast tests of check 8 (bounds.py, session 13): a fit held at the edge of a parameter's range is
not named. Synthetic fit results (no simulation): a linear least-squares problem whose
constrained optimum sits on a bound, so the unconstrained optimum is known exactly."""
from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from mars_lander_sim.diagnose.bounds import BOUND_TOL, bound_check, near_bound, unconstrained_step
from mars_lander_sim.diagnose.candidates import PropellantSlosh, StrutFriction


def _linear_fit(lo: np.ndarray, hi: np.ndarray, x_free: np.ndarray, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A linear model z(x) = A (x - x_free) + e (its unconstrained optimum near x_free), fitted
    within [lo, hi] by clipping the one coordinate that leaves the box and refitting the rest;
    returns (x_c, J = A, z(x_c))."""
    rng = np.random.default_rng(seed)
    k = len(lo)
    A = rng.normal(size=(200, k))
    e = 1e-3 * rng.normal(size=200)
    x = np.array(x_free, dtype=float)
    out = (x < lo) | (x > hi)
    x[out] = np.clip(x, lo, hi)[out]
    free = ~out
    if free.any():  # the other coordinates refitted with the clipped ones held
        rhs = -(A[:, out] @ (x[out] - x_free[out])) - e
        x[free] = x_free[free] + np.linalg.lstsq(A[:, free], rhs, rcond=None)[0]
    return x, A, A @ (x - x_free) + e


def _best(cls: Any, x: np.ndarray, sd: np.ndarray) -> dict[str, Any]:
    return {"name": cls.name, "params": {p.name: float(v) for p, v in zip(cls.params, x)},
            "param_std": {p.name: float(s) for p, s in zip(cls.params, sd)}}


def test_unconstrained_step_recovers_the_free_optimum() -> None:
    """-(J^T J)^+ J^T z from a point held on a bound is the linear problem's free optimum."""
    lo, hi = np.array([0.0, 0.5]), np.array([250.0, 12.0])
    x_c, J, z = _linear_fit(lo, hi, np.array([7.0, 0.2]))
    assert x_c[1] == 0.5
    assert x_c + unconstrained_step(J, z) == pytest.approx([7.0, 0.2], abs=1e-3)


def test_slosh_frequency_pulled_below_its_bound_is_refused() -> None:
    """Seed 141 rec_003's pattern: f_s at the 0.5 Hz lower bound, m_s 7.4 kg, sd 0.002 Hz; the
    data's own optimum at 0.2 Hz is 150 sd past the bound: check 8 fails."""
    cls = PropellantSlosh
    lo, hi = np.array([p.lo for p in cls.params]), np.array([p.hi for p in cls.params])
    x_c, J, z = _linear_fit(lo, hi, np.array([7.4, 0.2, 0.05, 0.2]))
    res = bound_check(None, _best(cls, x_c, np.array([1.0, 0.002, 0.001, 0.002])), cls, lin=(J, z))
    assert not res["ok"]
    (row,) = res["at_bound"]
    assert row["param"] == "f_s" and row["bound"] == 0.5 and row["pulled_out"]
    assert row["unconstrained"] == pytest.approx(0.2, abs=1e-3) and row["z_past"] > 100


def test_slosh_determined_at_its_bound_is_refused_without_a_pull() -> None:
    """The measured seed 141 rec_003 case: the linearised optimum on the bound itself (the step
    0.0016 Hz past it, z_past 0.1), sd 0.016 Hz: not pulled out, but |0.5 - 3.0| Hz is 150 sd -
    determined at the bound, refused."""
    cls = PropellantSlosh
    lo, hi = np.array([p.lo for p in cls.params]), np.array([p.hi for p in cls.params])
    x_c, J, z = _linear_fit(lo, hi, np.array([7.4, 0.4984, 0.049, 0.207]))
    res = bound_check(None, _best(cls, x_c, np.array([1.2, 0.016, 0.0004, 0.0027])), cls, lin=(J, z))
    (row,) = res["at_bound"]
    assert not row["pulled_out"] and row["z_past"] == pytest.approx(0.1, abs=0.02)
    assert row["determined"] and row["z_null"] == pytest.approx(2.5 / 0.016) and not res["ok"]


def test_an_undetermined_parameter_resting_on_a_bound_does_not_fail() -> None:
    """A slosh height the data hardly see (h_s at its 0.6 m bound, sd 0.4 m: |0.6 - 0.2| < 2 sd),
    not pulled out: a flat direction that ended on the bound, check 8 passes."""
    cls = PropellantSlosh
    lo, hi = np.array([p.lo for p in cls.params]), np.array([p.hi for p in cls.params])
    x_c, J, z = _linear_fit(lo, hi, np.array([100.0, 3.8, 0.08, 0.61]))
    res = bound_check(None, _best(cls, x_c, np.array([5.0, 0.05, 0.01, 0.4])), cls, lin=(J, z))
    (row,) = res["at_bound"]
    assert row["param"] == "h_s" and not row["determined"] and not row["pulled_out"] and res["ok"]


def test_null_bounds_interior_fits_and_no_jacobian() -> None:
    """A parameter at a bound that is its null (c_v = 0: a pure Coulomb friction) is not at a
    bound here (check 6 judges absence); an interior fit has nothing at a bound; a fit without
    its Jacobian at the point fails when it sits on a bound (F_c at 2995 of 3000 N)."""
    cls = StrutFriction
    d = SimpleNamespace(fit_state_={})
    assert near_bound(cls.params[1], 0.0) is None
    assert bound_check(d, _best(cls, np.array([900.0, 0.0]), np.array([30.0, 100.0])), cls)["ok"]
    assert bound_check(d, _best(cls, np.array([1200.0, 500.0]), np.array([30.0, 100.0])), cls)["at_bound"] == []
    res = bound_check(d, _best(cls, np.array([2995.0, 500.0]), np.array([30.0, 100.0])), cls)
    assert not res["ok"] and not res["linearised"] and res["at_bound"][0]["bound"] == 3000.0
    nan = bound_check(d, _best(cls, np.array([2995.0, 500.0]), np.array([np.nan, 100.0])), cls)
    assert nan["at_bound"][0]["determined"] and not nan["ok"]  # no sd: never a name on a bound unmeasured


def test_the_tolerance_is_in_the_grid_metric() -> None:
    """f_s (0.5-12 Hz, geometric): 0.51 Hz is at the bound (1 % of log 24 is 3.2 %), 0.6 Hz is
    not; F_c (linear, 0-3000 N): within 30 N of 3000."""
    f_s, F_c = PropellantSlosh.params[1], StrutFriction.params[0]
    assert near_bound(f_s, 0.51) == 0.5 and near_bound(f_s, 0.6) is None and near_bound(f_s, 11.8) == 12.0
    assert near_bound(F_c, 3000.0 - 0.9 * BOUND_TOL * 3000.0) == 3000.0
    assert near_bound(F_c, 3000.0 - 1.1 * BOUND_TOL * 3000.0) is None


def test_fit_state_is_used_only_at_the_fitted_point() -> None:
    """bound_check linearises with d.fit_state_[name] (J, z) only where its x is the fitted theta."""
    cls = PropellantSlosh
    lo, hi = np.array([p.lo for p in cls.params]), np.array([p.hi for p in cls.params])
    x_c, J, z = _linear_fit(lo, hi, np.array([7.4, 0.2, 0.05, 0.2]))
    best = _best(cls, x_c, np.array([1.0, 0.002, 0.001, 0.002]))
    at = SimpleNamespace(fit_state_={cls.name: SimpleNamespace(x=x_c.copy(), J=J, z=z)})
    assert bound_check(at, best, cls)["linearised"]
    off = SimpleNamespace(fit_state_={cls.name: SimpleNamespace(x=x_c + 0.1, J=J, z=z)})
    assert not bound_check(off, best, cls)["linearised"]


def test_reason_names_the_parameter_and_its_bound() -> None:
    """decide.reason says which parameter is held at which bound."""
    from mars_lander_sim.diagnose.decide import reason

    d = SimpleNamespace(verdict_="unexplained", explain_ratio=0.35, residual_threshold=2.0, threshold=7.0,
                        acceptance_={"bounds": {"at_bound": [{"param": "f_s", "value": 0.5, "bound": 0.5, "sd": 0.016,
                                                              "held": True}]}})
    why = reason(d, "propellant_slosh", 0.03, 5.0, 30.0)
    assert "f_s (0.5 +- 0.016 at 0.5)" in why and "cannot express" in why


def test_an_attainable_edge_is_an_answer_not_a_refusal() -> None:
    """accel_mount's a = 1 (the whole reading through the mount, truth.TrueAccelMount) and
    soil_no_rebound's kappa = 1 (a wholly plastic soil) are values the physics takes exactly
    (Param.attainable): a fit held there passes check 8; the other edge of the same parameter is
    still checked, and a term without the declaration is still refused at that value."""
    from dataclasses import replace

    from mars_lander_sim.diagnose.candidates import SoilNoRebound
    from mars_lander_sim.diagnose.sensors import AccelMount

    cls = AccelMount
    a = cls.params[0]
    assert a.attainable == (1.0,) and near_bound(a, 0.999) is None
    lo, hi = np.array([p.lo for p in cls.params]), np.array([p.hi for p in cls.params])
    x_c, J, z = _linear_fit(lo, hi, np.array([1.3, 120.0, 0.05]))  # the data want a past 1
    assert x_c[0] == 1.0
    res = bound_check(None, _best(cls, x_c, np.array([0.004, 2.0, 0.01])), cls, lin=(J, z))
    assert res["ok"] and not res["at_bound"]
    undeclared = SimpleNamespace(name=cls.name, params=(replace(a, attainable=()),) + cls.params[1:])
    res = bound_check(None, _best(undeclared, x_c, np.array([0.004, 2.0, 0.01])), undeclared, lin=(J, z))
    assert not res["ok"] and res["at_bound"][0]["param"] == "a"
    k = SoilNoRebound.params[0]
    assert near_bound(k, 1.0) is None and near_bound(k, 0.0) is None  # 1 attainable, 0 its null
    assert near_bound(replace(k, attainable=()), 1.0) == 1.0
