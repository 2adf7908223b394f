"""Session 9 (issue 16, the library misses): the near rivals judged under the detector's joint
covariance D + U U^T (acceptance.JointWhitener, joint_chi2; decide.joint_order, explained_share; acceptance.separation).

Synthetic residual vectors only (no simulation): one channel of n samples, noise 1, a model floor
sigma_m on the late half, a one-column model-uncertainty basis on the early half."""
from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from mars_lander_sim.diagnose import acceptance as A
from mars_lander_sim.diagnose import decide as D

N = 400


class _Rec:
    def __init__(self, t: np.ndarray) -> None:
        self.channels = {"accel": SimpleNamespace(t=t)}


class FakeDiagnoser:
    """What JointWhitener and joint_order read of a fitted Diagnoser, for one 1-signal channel."""

    def __init__(self, sigma_m: np.ndarray, basis: np.ndarray, states: dict[str, tuple[np.ndarray, np.ndarray]],
                 z_nominal: np.ndarray) -> None:
        t = np.linspace(0.0, 1.0, N)
        self.recording_ = _Rec(t)
        self.alignment_ = SimpleNamespace(t_touch_rec=0.01, sigma={"accel": np.array([1.0])})
        self.residuals_before_ = {"accel": None}
        self.sigma_model_ = {"accel": sigma_m[:, None]}
        self._s = np.sqrt(1.0 + sigma_m ** 2)
        self._basis = basis  # (N, m) in the noise's units (sigma = 1)
        self._z_nominal = z_nominal
        self.fit_state_ = {k: SimpleNamespace(z=z, J=J) for k, (z, J) in states.items()}
        self.ranking_: list[dict[str, Any]] = sorted(({"name": k, "refined": True, "chi2": float(z @ z)} for k, (z, _J) in states.items()),
                               key=lambda r: r["chi2"])
        self._t = t

    def _zbasis(self) -> np.ndarray:
        return self._basis / self._s[:, None]

    def _zblocks(self) -> np.ndarray:
        return np.floor(self._t / 0.05)


def _case(late_floor: float, seed: int = 0) -> tuple[FakeDiagnoser, float, float]:
    """Candidate 'offset' leaves a late ramp (hidden by a large late floor in the diagonal form);
    candidate 'drift' leaves the early basis shape (what the conditions' response can make).
    Returns the fake and the two candidates' residuals' exact joint chi^2 (dense C, no GN step)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, N)
    early, late = t < 0.5, t >= 0.5
    sigma_m = np.where(late, late_floor, 0.0)
    shape = np.where(early, np.sin(2 * np.pi * t), 0.0)
    basis = 4.0 * shape[:, None]  # one 1-sigma column: 4 noise floors of a condition's response
    s = np.sqrt(1.0 + sigma_m ** 2)
    noise = rng.normal(0.0, 1.0, N)
    e_offset = noise + np.where(late, 10.0 * (t - 0.5) / 0.5, 0.0)  # residual over the noise alone
    e_drift = noise + 1.5 * shape
    J = (np.ones(N) / s)[:, None] * 1e-3  # a weak, flat parameter direction (z units)
    states = {"offset": (e_offset / s, J), "drift": (e_drift / s, J)}
    C = np.eye(N) + basis @ basis.T
    exact = [float(e @ np.linalg.solve(C, e)) for e in (e_offset, e_drift)]
    return FakeDiagnoser(sigma_m, basis, states, noise / s), exact[0], exact[1]


def test_whitened_square_sum_is_the_joint_chi2() -> None:
    d, c_offset, c_drift = _case(late_floor=6.0)
    jw = A.JointWhitener(d)
    for name, exact in (("offset", c_offset), ("drift", c_drift)):
        ew = jw.white(d.fit_state_[name].z)
        assert float(ew @ ew) == pytest.approx(exact, rel=1e-9)
    # the Jacobian is whitened column by column alike
    J = d.fit_state_["drift"].J
    assert np.allclose(jw.white(J)[:, 0], jw.white(J[:, 0]))


def test_joint_chi2_gauss_newton_step_is_the_gls_minimum() -> None:
    d, _c0, _c1 = _case(late_floor=6.0, seed=3)
    jw = A.JointWhitener(d)
    st = d.fit_state_["offset"]
    rng = np.random.default_rng(1)
    J = rng.normal(size=(N, 2))
    s = np.sqrt(1.0 + d.sigma_model_["accel"][:, 0] ** 2)
    e, Je = st.z * s, J * s[:, None]
    Ci = np.linalg.inv(np.eye(N) + d._basis @ d._basis.T)
    step = np.linalg.solve(Je.T @ Ci @ Je, Je.T @ Ci @ e)
    r = e - Je @ step
    assert A.joint_chi2(jw, st.z, J) == pytest.approx(float(r @ Ci @ r), rel=1e-9)
    assert A.joint_chi2(jw, st.z, J) < A.joint_chi2(jw, st.z, None)


def test_joint_order_moves_the_rival_the_joint_covariance_prefers() -> None:
    d, c_offset, c_drift = _case(late_floor=6.0)
    assert d.ranking_[0]["name"] == "offset"  # the diagonal form prefers the late residual
    assert c_drift < c_offset
    out = D.joint_order(d)
    assert out is not None and out["joint_best"] == "drift" and out["moved"]
    assert out["delta_cv"] > 2.0 * out["se"]
    assert d.ranking_[0]["name"] == "drift"


def test_joint_order_keeps_the_best_without_a_late_floor() -> None:
    # no model floor: the diagonal form weighs the late ramp at full noise and already ranks the
    # drift first, the offset far behind (not a near rival): nothing to re-order
    d, _c0, _c1 = _case(late_floor=0.0)
    assert d.ranking_[0]["name"] == "drift"
    out = D.joint_order(d)
    assert out is None or not out.get("moved", False)
    assert d.ranking_[0]["name"] == "drift"


def test_joint_order_needs_separation_to_move() -> None:
    # two candidates whose residuals differ by a hair: the joint form may rank them either way,
    # but the paired block difference is within its spread, so the diagonal best stays first
    d, _c0, _c1 = _case(late_floor=6.0)
    z = d.fit_state_["offset"].z
    rng = np.random.default_rng(7)
    d.fit_state_["drift"].z = z + 0.01 * rng.normal(size=z.size)
    d.ranking_[1]["chi2"] = float(d.fit_state_["drift"].z @ d.fit_state_["drift"].z)
    d.ranking_.sort(key=lambda r: r["chi2"])
    first = d.ranking_[0]["name"]
    out = D.joint_order(d)
    assert out is not None and not out.get("moved", False)
    assert d.ranking_[0]["name"] == first


def test_joint_order_compares_rivals_far_in_the_diagonal_form_too() -> None:
    d, _c0, _c1 = _case(late_floor=6.0)
    d.ranking_[1]["chi2"] = 10.0 * d.ranking_[0]["chi2"]  # far in the diagonal form: still compared
    out = D.joint_order(d)
    assert out is not None and out["moved"] and d.ranking_[0]["name"] == "drift"
    d.ranking_[1]["refined"] = False  # an unrefined candidate (no local fit) is never compared
    d.ranking_.reverse()
    assert D.joint_order(d) is None


def test_explained_share_falls_back_to_the_joint_form_only_when_the_diagonal_sees_nothing() -> None:
    d, _c0, _c1 = _case(late_floor=6.0)
    t = d._t
    late = t >= 0.5
    rng = np.random.default_rng(11)
    s = np.sqrt(1.0 + d.sigma_model_["accel"][:, 0] ** 2)
    ramp = np.where(late, 4.0 * (t - 0.5) / 0.5, 0.0)  # a late drift, 4 noise floors at the end
    d._z_nominal = (rng.normal(0.0, 1.0, N) + ramp) / s  # under the floor 6: no diagonal excess
    zb = rng.normal(0.0, 1.0, N) / s  # the term takes the ramp away
    mask = late
    nm = int(mask.sum())
    assert float(d._z_nominal[mask] @ d._z_nominal[mask]) - nm < 0
    share, joint = D.explained_share(d, zb, mask)
    assert joint is not None and share == joint and share < 0.35
    # a term that leaves the ramp is not explained in the joint form either
    share_bad, _ = D.explained_share(d, d._z_nominal * 1.0, mask)
    assert share_bad == pytest.approx(1.0)
    # with a visible diagonal excess the diagonal share is kept (no joint number)
    d2, _a, _b = _case(late_floor=0.0)
    d2._z_nominal = (rng.normal(0.0, 1.0, N) + ramp)
    share2, joint2 = D.explained_share(d2, rng.normal(0.0, 1.0, N), mask)
    assert joint2 is None and share2 < 0.35


def test_separation_in_the_joint_form_separates_what_the_diagonal_ties() -> None:
    d, _c0, _c1 = _case(late_floor=6.0)
    sep = A.separation(d, "drift", d.fit_state_["drift"].z, ["offset"])
    alt = sep["alternatives"][0]
    assert alt["delta"] <= 2.0 * alt["se"]  # the diagonal form alone would tie (or prefer the offset)
    assert alt["delta_joint"] > 2.0 * alt["se_joint"] and alt["separated"]
    assert sep["tied"] == []
    # the other way round the joint form does not separate the drift from the offset
    sep2 = A.separation(d, "offset", d.fit_state_["offset"].z, ["drift"])
    assert sep2["alternatives"][0]["delta_joint"] < 0
