"""Session 6's development effects outside the library (test/outside_dev_effects6.py), and the
detection pieces they exposed: the unsaturated Z of a joint group, the time-binned scan floor, the
jointly fitted change point.

The slow test diagnoses recordings of ``generate(n, 53, effects=NEW6)`` and asserts what issue 16
asks of an outside effect: answered "unexplained" (never a library name), the right leg first
where the effect is local, and the located onset within 10 ms of the effect's own start (the key's
5 %-of-peak instant). What stays open is a strict xfail with its measured reason.
"""
from __future__ import annotations

import numpy as np
import pytest

import outside_dev_effects6 as dev6
from outside_check import check_outside_case
from mars_lander_sim.core.extensions.plugins import SimContext
from mars_lander_sim.diagnose.detect import (
    DETECT_THRESHOLD, SignalSeries, _z_equivalent, group_class, merge_scan, scan, scan_profile,
)
from mars_lander_sim.diagnose.onset import glr_curve


def _ctx(n: int = 2) -> SimContext:
    return SimContext(g=3.71, mass=876.0, normal=np.array([0.0, 0.0, 1.0]), n_samples=n)


def test_session6_effects_are_absent_at_null_and_act_where_they_say() -> None:
    ctx = _ctx()
    pad = np.tile([0.0, 0.0, 5000.0], (2, 4, 1))
    s = {"stroke": np.full((2, 4, 2), 0.01), "pad_force": pad, "t_contact": np.zeros(2),
         "quat": np.tile([0.0, 0.0, 0.0, 1.0], (2, 1))}
    rod = dev6.BufferRodStick(np.array([[2000.0, 0.02, 2.0], [0.0, 0.02, 2.0]]), ctx)
    rod.strut_force(0.0, s)
    F = rod.strut_force(1e-3, {**s, "stroke": s["stroke"] + 1e-3})          # compressing at 1 m/s, stuck
    assert np.allclose(F[0, 1], 2000.0) and np.all(F[0, [0, 2, 3]] == 0) and np.all(F[1] == 0)
    F = rod.strut_force(0.03, {**s, "stroke": s["stroke"] + 2e-3})          # after t_r: released
    assert np.all(F == 0)
    crust = dev6.CrustPocket(np.array([[0.4, 0.03, 3.0], [0.0, 0.03, 3.0]]), ctx)
    assert np.all(crust.pad_force(0.0, s) == 0)                            # lands at t = 0: crust holds
    dF = crust.pad_force(0.04, s)                                          # 10 ms after the break
    assert dF[0, 2, 2] == pytest.approx(-2000.0) and np.count_nonzero(dF) == 1
    jet = dev6.LateSideJet(np.array([[300.0, 0.0, 0.1, 0.05, 1.0], [0.0, 0.0, 0.1, 0.05, 1.0]]), ctx)
    F, M = jet.body_wrench(0.13, s)
    assert F[0, 0] == pytest.approx(300.0, rel=1e-3) and M[0, 1] == pytest.approx(300.0, rel=1e-3)  # r x F, r = (0, 0, 1)
    assert np.all(F[1] == 0) and np.all(jet.body_wrench(0.05, s)[0] == 0)
    assert np.abs(jet.body_wrench(0.2, s)[0]).max() < 1e-3                  # closed again (3 ms decay)
    brk = dev6.StrutBreak(np.array([[2000.0, 0.01, 4.0, 1.0], [0.0, 0.01, 4.0, 1.0]]), ctx)
    brk.strut_force(0.0, s)
    F = brk.strut_force(0.02, {**s, "stroke": s["stroke"] + 0.02})        # compressing, after the break
    assert F[0, 3, 1] == pytest.approx(-2000.0) and np.count_nonzero(F) == 1
    t = np.arange(0.0, 0.2, 1e-3)
    D = np.zeros((t.size, 8))
    D[:, 2:4] = np.clip(t - 0.1, 0, None)[:, None]
    lag = dev6.StrokeLag(np.array([[0.005, 2.0], [0.0, 2.0]]), ctx)
    out = lag.sensor("strokes", t, {"stroke": D}, 0, 0.1)["stroke"]
    assert np.all(out[:, [0, 1, 4, 5, 6, 7]] == 0) and out[-1, 2] == pytest.approx(D[-1, 2] - 0.005, abs=1e-3)
    assert lag.sensor("strokes", t, {"stroke": D}, 1, 0.1)["stroke"] is not None
    assert np.allclose(lag.sensor("strokes", t, {"stroke": D}, 1, 0.1)["stroke"], D)


def test_z_equivalent_does_not_saturate() -> None:
    """A joint group's Z kept growing past 37.1 (the 1e-300 clip before session 6), monotone."""
    q = np.array([100.0, 1400.0, 2000.0, 1e4])
    for dof in (2, 3):
        z = _z_equivalent(q, dof)
        assert np.all(np.diff(z) > 0) and z[-1] > 90.0
        assert z[0] == pytest.approx(float(__import__("scipy").stats.norm.isf(
            __import__("scipy").stats.chi2.sf(100.0, dof) / 2)), rel=1e-6)


def _series(r: np.ndarray, t: np.ndarray, sig: str) -> SignalSeries:
    return SignalSeries("strokes", sig, t, r, np.full(t.size, 1.0), np.zeros((t.size, 1)))


def test_a_legs_joint_scan_reaches_the_calibrated_threshold() -> None:
    """A leg's two strokes (a joint group of 2 degrees of freedom) with a box of Z ~ 60: flagged on
    its own over DETECT_THRESHOLD (49; before session 6 such a group read 37.1 at most, never over
    the 40 then in force), and its time profile peaks where the box starts."""
    rng = np.random.default_rng(3)
    t = np.arange(-0.05, 0.8, 1e-3)
    box = ((t >= 0.10) & (t < 0.20)).astype(float)
    ser = [_series(rng.normal(size=t.size) + 4.3 * box, t, "stroke_4_1"),
           _series(rng.normal(size=t.size) + 4.3 * box, t, "stroke_4_2")]
    hits = scan(ser, -0.02, threshold=6.0)
    assert len(hits) == 2 and hits[0].z > DETECT_THRESHOLD and hits[0].group == "strokes.leg4"
    out = merge_scan([], hits, t_touch=0.0)
    assert [m.leg for m in out] == [4, 4] and abs(out[0].onset - 0.10) <= 0.005
    assert merge_scan([], [h for h in scan([_series(rng.normal(size=t.size) + 2.0 * box, t, "stroke_4_1")], -0.02)],
                      t_touch=0.0) == []                                   # Z ~ 20 alone: not flagged
    tp, zp = scan_profile(ser, -0.02)["strokes.leg4"]
    assert abs(tp[int(np.argmax(zp))] - 0.10) <= 0.005
    assert group_class("strokes.leg3") == "strokes" and group_class("pose.theta_x") == "pose_att" and group_class("imu.f") == "imu"


def test_joint_change_point_nests_the_single_shapes_and_finds_a_step() -> None:
    """The joint fit of step, ramp and parabola (onset.glr_curve) contains each single shape, so its
    GLR is at least theirs at every t0 (the session-5 rule took the best single shape); under a
    model-uncertainty column a step at 60 ms is found within 1 ms."""
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 0.2, 1e-3)
    U = (0.5 * t / 0.2)[:, None]                                            # a slow drift the basis spans
    r = 3.0 * (t >= 0.060) + rng.normal(size=t.size) + 2.0 * U[:, 0]
    grid = np.arange(0.02, 0.085, 5e-4)
    g = glr_curve(t, r, np.ones(t.size), U, grid, 0.13)
    for p in (0, 1, 2):
        assert np.all(g >= glr_curve(t, r, np.ones(t.size), U, grid, 0.13, powers=(p,)) - 1e-6)
    assert abs(grid[int(np.argmax(g))] - 0.060) <= 0.001


# ------------------------------------------------------------------------------------------ slow
#: recording index of generate(12, 53, effects=NEW6) -> (kind, reason it stays open or None)
_SLOW_CASES: dict[int, tuple[str, str | None]] = {
    1: ("buffer_rod_stick", None),  # named strut_friction_leg2 until session 7's time hold-out (timeholdout.py)
    2: ("crust_pocket", None),
    3: ("late_side_jet", "not detected (measured at 4bf8158): the accelerometer's box |Z| 15-16 and the pose's 17-21 are "
                         "within what clean recordings reach in the settling (up to 41), the force scan's Z 5.3 < 5.82"),
    4: ("strut_break", None),
    5: ("stroke_lag", None),  # 76.6 ms early in session 8 (a late shape's start from 23 ms); onset.effect_onset, session 9
}


@pytest.mark.slow
@pytest.mark.timeout(1200)
@pytest.mark.parametrize("k", sorted(_SLOW_CASES), ids=[f"rec{k:03d}_{_SLOW_CASES[k][0]}" for k in sorted(_SLOW_CASES)])
def test_session6_outside_effect_unexplained_right_leg_onset(k: int, tmp_path, request) -> None:
    kind, reason = _SLOW_CASES[k]
    check_outside_case(k, 53, list(dev6.NEW6), kind, reason, tmp_path, request)


def test_a_lone_weak_alarm_far_ahead_is_not_the_onset() -> None:
    from types import SimpleNamespace as NS

    from mars_lander_sim.diagnose.onset import _first_corroborated

    m = [NS(channel="pose", signal="theta_z"), NS(channel="pose", signal="y"), NS(channel="accel", signal="f_x")]
    alarm = {("pose", "theta_z"): 0.05, ("pose", "y"): 0.31, ("accel", "f_x"): 0.30}
    peak = {("pose", "theta_z"): 7.6, ("pose", "y"): 8.4, ("accel", "f_x"): 9.0}
    assert _first_corroborated(m, alarm, peak, [], 14.0) == pytest.approx(0.30)   # y and f_x within 30 ms
    peak[("pose", "theta_z")] = 15.0                                                # strong on its own
    assert _first_corroborated(m, alarm, peak, [], 14.0) == pytest.approx(0.05)
    assert _first_corroborated(m[:1], {("pose", "theta_z"): 0.05}, {("pose", "theta_z"): 7.6}, [], 14.0) is None
    assert _first_corroborated(m[:1], {("pose", "theta_z"): 0.05}, {("pose", "theta_z"): 7.6}, [0.06], 14.0) == 0.05
