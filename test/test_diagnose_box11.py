"""Session 11 (issue 16, box11): a late body force located on the accelerometer, and its force-box proposal.

Fast tests on synthetic residuals and the pure pieces; the measured figures on the development corpora
(test/outside_dev_effects11b.py) are in docs/diagnose.md, "Session 11: late body forces".
"""
from __future__ import annotations

import json
from types import SimpleNamespace as NS

import numpy as np
import pytest

from mars_lander_sim.diagnose.accelbox import accel_box, accel_box_glr
from mars_lander_sim.diagnose.boxpropose import (BodyForceBoxTerm, application_point, is_body_level, start_box,
                                                 with_box)
from mars_lander_sim.diagnose.detect import SignalSeries
from mars_lander_sim.diagnose.onset import body_level

DT = 0.001
SIG = 0.3  # the rig accelerometer's noise, m/s^2


def _acc(rng: np.random.Generator, box: tuple[float, float, np.ndarray] | None, U: np.ndarray | None = None,
         extra: np.ndarray | None = None, t_end: float = 0.6) -> list[SignalSeries]:
    """Three accelerometer axes of white noise (SIG) with an optional box (t0 s, t1 s, c (3,) m/s^2),
    an optional low-rank basis U (3, T, m) and an extra residual (3, T)."""
    t = np.arange(0.0, t_end, DT)
    m = 2 if U is None else U.shape[2]
    out = []
    for a in range(3):
        r = rng.normal(0.0, SIG, t.size)
        if box is not None:
            r += box[2][a] * ((t >= box[0]) & (t < box[1]))
        if extra is not None:
            r += extra[a]
        Ua = np.zeros((t.size, m)) if U is None else U[a]
        out.append(SignalSeries("accel", f"f_{'xyz'[a]}", t, r, np.full(t.size, SIG ** 2), Ua))
    return out


def _best(acc: list[SignalSeries], lo: float, hi: float, Lmax: float = 0.3) -> tuple[float, float, float]:
    grid = np.arange(lo, hi, DT)
    lengths = np.arange(0.02, Lmax + 1e-9, 0.002)
    _, z = accel_box_glr(acc, grid, lengths)
    i, j = np.unravel_index(int(np.argmax(z)), z.shape)
    return float(grid[i]), float(lengths[j]), float(z[i, j])


def _pulse_errors(F_n: float, n: int = 12) -> np.ndarray:
    """Start errors (s) of the accelerometer box for n pulses of F_n newtons on the 876 kg body for 100 ms
    (0.8 of F/m reaches the accelerometer during the crush), any horizontal direction, from 0.1-0.3 s."""
    out = []
    for seed in range(n):
        rng = np.random.default_rng(100 + seed)
        psi = rng.uniform(0, 2 * np.pi)
        c = 0.8 * F_n / 876.0 * np.array([np.cos(psi), np.sin(psi), 0.0])
        t0 = rng.uniform(0.1, 0.3)
        s, _, _ = _best(_acc(rng, (t0, t0 + 0.1, c)), t0 - 0.05, t0 + 0.02)
        out.append(s - t0)
    return np.abs(np.array(out))


def test_accel_box_places_pulses_at_the_white_noise_limit() -> None:
    """400 N (0.37 m/s^2, 1.2 noise sd per sample): 11 of 12 starts within 5 ms. 150 N (0.14 m/s^2, half
    a noise sd per sample): the median within 10 ms - a step of d in white noise s is placed to about
    (s / d)^2 = 5 samples, with a heavy tail (measured: median 4.5 ms, 7 of 12 within 10 ms, the worst 50)."""
    e400 = _pulse_errors(400.0)
    assert (e400 <= 0.0055).sum() >= 11, e400  # 5 ms and half a sample
    assert np.median(_pulse_errors(150.0)) <= 0.010


def test_accel_box_does_not_take_what_the_model_uncertainty_spans() -> None:
    """A large step at 0.15 s that the basis U spans (a condition error's response, prior sd 3 m/s^2) does
    not pull the box there: the real 0.4 m/s^2 box from 0.25 s is found; without U in Sigma the step wins
    (a 0.3 s box inside it, far stronger)."""
    rng = np.random.default_rng(5)
    t = np.arange(0.0, 0.6, DT)
    col = (t >= 0.15) * 3.0
    U = np.zeros((3, t.size, 1))
    U[0, :, 0] = col
    extra = np.zeros((3, t.size))
    extra[0] = 1.2 * (t >= 0.15)
    acc = _acc(rng, (0.25, 0.33, np.array([0.0, 0.4, 0.0])), U=U, extra=extra)
    s, _, z = _best(acc, 0.1, 0.3)
    assert abs(s - 0.25) <= 0.005
    no_u = [SignalSeries(a.channel, a.signal, a.t, a.r, a.var, np.zeros_like(a.U)) for a in acc]
    s2, L2, z2 = _best(no_u, 0.1, 0.3)
    assert abs(s2 - 0.25) > 0.02 and s2 >= 0.15 and z2 > 3 * z


def test_accel_box_needs_a_detected_force_scan() -> None:
    d = NS(force_scan_={"detected": False, "box_s": [0.1, 0.2]}, force_templates_=None,
           alignment_=NS(t_touch_rec=0.0), residuals_before_={"accel": None})
    assert accel_box(d) is None
    rng = np.random.default_rng(3)
    acc = _acc(rng, (0.2, 0.3, np.array([0.3, 0.0, 0.0])))
    d = NS(force_scan_={"detected": True, "box_s": [0.23, 0.31]}, force_templates_=(acc,),
           alignment_=NS(t_touch_rec=0.0), residuals_before_={"accel": None})
    ab = accel_box(d)
    assert ab is not None and abs(ab["t0_s"] - 0.2) <= 0.01 and ab["search_s"][0] == pytest.approx(0.18)
    assert ab["c"][0] == pytest.approx(0.3, abs=0.1)
    json.dumps(ab, allow_nan=False)


def _m(signal: str, channel: str = "strokes") -> NS:
    return NS(channel=channel, signal=signal)


def test_body_level_rule() -> None:
    one_leg = [_m("stroke_3_1"), _m("stroke_3_2"), _m("x", "pose")]
    two_legs = [_m("stroke_3_1"), _m("stroke_4_2"), _m("x", "pose")]
    assert body_level(two_legs)       # the strokes of two legs may answer a body force
    assert not body_level(one_leg)    # one leg's strokes: a leg's own change


def test_body_force_box_term_is_a_box_with_5ms_edges_and_absent_at_null() -> None:
    th = np.array([[100.0, -50.0, 20.0, 1.0, 2.0, 3.0, 0.2, 0.1],
                   [p.null for p in BodyForceBoxTerm.params]])
    term = BodyForceBoxTerm(th, NS(n_samples=2))
    for t, w in ((0.199, 0.0), (0.2025, 0.5), (0.25, 1.0), (0.2975, 0.5), (0.301, 0.0)):
        F, M = term.body_wrench(t, {})
        assert F[0] == pytest.approx(w * th[0, :3])
        assert M[0] == pytest.approx(w * th[0, 3:6])
        assert not F[1].any() and not M[1].any()


def test_application_point_of_a_force_off_the_com() -> None:
    r = np.array([0.3, -0.5, 1.0])
    F = np.array([100.0, 50.0, -20.0])
    rp, m_par = application_point(F, np.cross(r, F))
    u = F / np.linalg.norm(F)
    assert rp == pytest.approx(r - (r @ u) * u)
    assert m_par == pytest.approx(0.0, abs=1e-9)
    rp, m_par = application_point(F, np.cross(r, F) + 7.0 * u)  # a couple along the force: not a point force
    assert m_par == pytest.approx(7.0)
    assert application_point(np.zeros(3), np.ones(3))[1] == 0.0


def test_start_box_and_gate() -> None:
    d = NS(accel_box_={"detected": True, "t0_s": 1.2, "t1_s": 1.3}, force_scan_={"detected": True, "box_s": [1.1, 1.4]})
    assert start_box(d) == (1.2, 1.3)
    d = NS(accel_box_=None, force_scan_={"detected": True, "box_s": [1.1, 1.4], "onset_s": 1.15})
    assert start_box(d) == (1.15, 1.4)
    assert start_box(NS(accel_box_=None, force_scan_={"detected": False})) is None
    assert start_box(NS(accel_box_=None, force_scan_={"detected": False},
                        pad_scan_={"used": True, "box_s": [1.0, 1.1]})) == (1.0, 1.1)
    assert is_body_level(NS(onset_changepoint_={"signals": ["pose.x", "accel.f_x"]}, pad_scan_=None))
    assert not is_body_level(NS(onset_changepoint_={"signals": ["strokes.stroke_2_1"], "accel_box_s": None},
                                pad_scan_=None))
    assert is_body_level(NS(onset_changepoint_={"signals": ["strokes.stroke_2_1"], "accel_box_s": 1.2}, pad_scan_=None))
    assert not is_body_level(NS(onset_changepoint_={"signals": ["pose.x"]}, pad_scan_={"used": True, "leg": 2}))


def test_with_box_merges_by_out_of_sample_share(monkeypatch: pytest.MonkeyPatch) -> None:
    import mars_lander_sim.diagnose.boxpropose as bp

    sparse = {"status": "proposed", "family": "local forms", "share_out_of_sample": 0.6, "terms": [1], "also": []}
    monkeypatch.setattr(bp, "propose_box", lambda d: {"status": "proposed", "share_out_of_sample": 0.8, "terms": [2]})
    out = with_box(None, dict(sparse))
    assert out["family"] == "body force box" and out["terms"] == [2] and out["also"][0]["family"] == "local forms"
    monkeypatch.setattr(bp, "propose_box", lambda d: {"status": "proposed", "share_out_of_sample": 0.55, "terms": [2]})
    out = with_box(None, dict(sparse))
    assert out["family"] == "local forms" and out["also"][-1]["family"] == "body force box"
    monkeypatch.setattr(bp, "propose_box", lambda d: {"status": "nothing sensible found: 30 %",
                                                       "share_out_of_sample": 0.3, "terms": []})
    out = with_box(None, {"status": "nothing sensible found", "family": None, "share_out_of_sample": 0.1,
                          "terms": [], "also": []})
    assert out["family"] is None and out["also"][-1]["share_out_of_sample"] == 0.3
    json.dumps(out, allow_nan=False)
    monkeypatch.setattr(bp, "propose_box", lambda d: {"status": "proposed", "share_out_of_sample": 0.9, "terms": [3]})
    out = with_box(None, {"status": "nothing sensible found", "family": None, "share_out_of_sample": 0.1,
                          "terms": [], "also": [{"family": "sensor"}]})
    assert out["family"] == "body force box" and [a["family"] for a in out["also"]] == ["local forms", "sensor"]

    def boom(d: object) -> dict[str, object]:
        raise np.linalg.LinAlgError("singular")
    monkeypatch.setattr(bp, "propose_box", boom)
    out = with_box(None, dict(sparse))
    assert out["family"] == "local forms" and "failed" in out["also"][-1]["status"]
