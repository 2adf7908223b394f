"""Tests of the held body-force proposal (holdpropose.py, boxterm.BodyForceHoldTerm; issue 16, session 17):
the term's shape, the family's JSON and gates, the onset it reports, the choice of the proposal in
boxpropose.with_box (_better), and the development effects' shapes (test/outside_dev_effects17g.py)."""
from __future__ import annotations

import json
from types import SimpleNamespace as NS

import numpy as np
import pytest

from mars_lander_sim.diagnose import holdpropose as hp
from mars_lander_sim.diagnose.boxpropose import _better
from mars_lander_sim.diagnose.boxterm import EDGE_S, BodyForceHoldTerm


def test_hold_term_rises_linearly_then_holds_and_is_absent_at_null() -> None:
    th = np.array([[300.0, -100.0, 50.0, 1.0, 2.0, 3.0, 0.2, 0.1],
                   [p.null for p in BodyForceHoldTerm.params],
                   [200.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3, 0.0]])   # T below EDGE_S: a step of EDGE_S rise
    term = BodyForceHoldTerm(th, NS(n_samples=3))
    for t, w, w2 in ((0.199, 0.0, 0.0), (0.25, 0.5, 0.0), (0.3, 1.0, 0.0), (0.3 + 0.5 * EDGE_S, 1.0, 0.5),
                     (5.0, 1.0, 1.0)):
        F, M = term.body_wrench(t, {})
        assert F[0] == pytest.approx(w * th[0, :3])
        assert M[0] == pytest.approx(w * th[0, 3:6])
        assert not F[1].any() and not M[1].any()
        assert F[2, 0] == pytest.approx(w2 * 200.0)


def _x(t0_sim: float = 10.2, T: float = 0.04) -> np.ndarray:
    return np.array([250.0, -120.0, 10.0, 5.0, -3.0, 1.0, t0_sim, T])


def test_result_proposes_only_at_the_projects_share_and_is_strict_json() -> None:
    sd = np.full(8, 1.0)
    sd[2] = np.nan
    r = hp.result(_x(), sd, 0.72, 0.8, 900.0, 3000, {}, 0.5, t_td=110.0, off=100.0)
    assert r["status"] == "proposed" and r["terms"][0]["kind"] == "body_force_hold"
    assert r["params"]["t_0"] == pytest.approx(0.2)                       # 10.2 + 100 - 110 s after touchdown
    assert r["onset_after_touchdown_s"] == pytest.approx(0.2 + 0.05 * 0.04)  # the ramp's 5 % point
    assert r["param_std"]["F_z"] is None
    json.dumps(r, allow_nan=False)
    low = hp.result(_x(), np.ones(8), 0.49, 0.8, 900.0, 3000, {}, 0.5, t_td=110.0, off=100.0)
    assert low["terms"] == [] and low["status"].startswith("nothing sensible found: a held body force reproduces 49 %")
    quiet = hp.result(_x(), np.ones(8), None, None, 3.0, 3000, {}, 0.5, t_td=110.0, off=100.0)
    assert quiet["terms"] == [] and "within the noise's own spread" in quiet["status"]


def test_take_onset_sets_the_5pct_point_only_when_proposed_and_late() -> None:
    d = NS(onset_=110.03, onset_kind_="effect, located from the residual", alignment_=NS(t_touch_rec=110.0))
    r = hp.result(_x(), np.ones(8), 0.9, 0.9, 900.0, 3000, {}, 0.5, t_td=110.0, off=100.0)
    assert hp.take_onset(d, r)
    assert d.onset_ == pytest.approx(110.202) and d.onset_kind_ == hp.ONSET_KIND
    assert r["onset_before_s"] == 110.03
    d2 = NS(onset_=110.03, onset_kind_="k", alignment_=NS(t_touch_rec=110.0))
    early = hp.result(_x(t0_sim=10.005), np.ones(8), 0.9, 0.9, 900.0, 3000, {}, 0.5, t_td=110.0, off=100.0)
    assert not hp.take_onset(d2, early) and d2.onset_ == 110.03             # 5 % point 7 ms after touchdown
    low = hp.result(_x(), np.ones(8), 0.3, 0.9, 900.0, 3000, {}, 0.5, t_td=110.0, off=100.0)
    assert not hp.take_onset(d2, low) and d2.onset_kind_ == "k"


def test_better_takes_the_larger_out_of_sample_share_and_keeps_the_rest() -> None:
    sparse = {"status": "nothing sensible found", "share_out_of_sample": 0.0006, "terms": [], "also": [{"family": "sensor"}]}
    box = {"family": "body force box", "status": "nothing sensible found: 27 %", "share_out_of_sample": 0.27, "terms": []}
    hold = {"family": "held body force", "status": "proposed", "share_out_of_sample": 0.8, "terms": [{"kind": "x"}]}
    a = _better(_better(sparse, box), hold)
    assert a["family"] == "held body force" and a["terms"] == [{"kind": "x"}]
    assert [e["family"] for e in a["also"]] == ["local forms", "sensor", "body force box"]
    weaker = {**hold, "share_out_of_sample": 0.6}
    b = _better({**box, "status": "proposed", "share_out_of_sample": 0.7, "terms": [1]}, weaker)
    assert b["family"] == "body force box" and b["also"][-1]["family"] == "held body force"
    assert "terms" not in b["also"][-1]


def test_dev_effects_shapes() -> None:
    import outside_dev_effects17g as e

    rng = np.random.default_rng(3)
    tanh = e.LateGustTanh(np.array([e.LateGustTanh.draw(rng)]), NS(n_samples=1))
    T = float(tanh.p("T")[0])
    g = tanh.shape(np.array([0.0, 0.5 * T, T, 3.0 * T]))
    assert g[0] == pytest.approx(0.0, abs=1e-12) and g[1] == pytest.approx(0.5) and g[2] == pytest.approx(1.0)
    assert g[3] == 1.0                                                      # held
    two = e.LateGustTwoStage(np.array([[300.0, 0.1, 0.4, 0.02, 0.1, 0.02, 0.0]]), NS(n_samples=1))
    assert two.shape(np.array([0.05, 0.2, 2.0])) == pytest.approx([0.4, 1.0, 1.0])
    dec = e.LateGustBodyDecay(np.array([[300.0, 0.1, 0.05, 2.0, 0.0]]), NS(n_samples=1))
    assert dec.shape(np.array([0.025, 0.05, 2.05])) == pytest.approx([0.5, 1.0, np.exp(-1.0)])
    pulse = e.LatePulse(np.array([[300.0, 0.1, 0.1, 0.0]]), NS(n_samples=1))
    assert pulse.shape(np.array([0.005, 0.05, 0.095, 0.2])) == pytest.approx([0.5, 1.0, 0.5, 0.0])
    for cls in e.NEW17:
        th = cls.draw(np.random.default_rng(0))
        assert len(th) == len(cls.params) and 0.03 <= th[1] <= 0.40 and 150.0 <= th[0] <= 600.0


class _Quadratic:
    """A fake Diagnoser whose held-force response is quadratic in the force (like the pads' friction, a
    half-size gust removing far less than half the excess): z(a) = y - M (a |a| / 300), y = z(a_true) + 0."""

    def __init__(self, a_true: np.ndarray) -> None:
        rng = np.random.default_rng(5)
        self.M = rng.normal(size=(40, 2))
        self.y = self._g(a_true)

    def _g(self, a: np.ndarray) -> np.ndarray:
        return self.M @ (a * np.linalg.norm(a) / 300.0)

    def _batch_z(self, rows: list) -> list:
        return [self.y - self._g(np.asarray(th)[:2]) for _, th in rows]


def test_gauss_newton_follows_a_nonlinear_response_where_one_linear_step_does_not() -> None:
    a_true = np.array([180.0, -120.0])
    d = _Quadratic(a_true)
    W = object.__new__(hp._Gls)
    W.ratio, W.U, W.Minv = np.ones(40), np.zeros((40, 0)), np.zeros((0, 0))
    one = hp._gauss_newton(d, W, [(np.zeros(6), 10.0, 0.03)], (0, 1), 1)[0]
    many = hp._gauss_newton(d, W, [(np.zeros(6), 10.0, 0.03)], (0, 1), 8)[0]
    assert many[0] < 1e-3 * W.ss(d.y) and many[1][:2] == pytest.approx(a_true, rel=0.02)
    assert not np.allclose(one[1][:2], a_true, rtol=0.1)
    assert many[2] == 10.0 and many[3] == 0.03 and not many[1][2:].any()   # timing kept, other amplitudes 0
