"""Tests of the flight-like GNC (mars_lander_gnc.flight): error, PWM, MIB, loop, states, closed loop."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mars_lander_gnc.errors import GncConfigError, GncInputError
from mars_lander_gnc.flight import (
    FlightGnc,
    FlightGncConfig,
    LoopState,
    attitude_error,
    flight_config_from_mapping,
    load_flight_config,
    pwm_on_times,
    quantise_on_time,
)
from mars_lander_gnc.law import torque_directions
from mars_lander_sim.common import frames

DEG = math.pi / 180.0


@pytest.fixture()
def cfg() -> FlightGncConfig:
    return load_flight_config()


def applied(thrusts: np.ndarray, cfg: FlightGncConfig) -> np.ndarray:
    """Applied torque (N, 3) N m on (X_c, Y_c, Z_c) of thrusts (N, 10) N."""
    return np.asarray(thrusts) @ (cfg.arms()[:, None] * torque_directions())


def test_config_defaults_and_period(cfg: FlightGncConfig) -> None:
    assert cfg.control_rate_hz == 50.0 and cfg.control_period_s == pytest.approx(0.02)
    assert cfg.min_on_time_s == 0.002 and cfg.kp_nm_per_rad == (1000.0, 700.0, 700.0)


@pytest.mark.parametrize(
    ("values", "match"),
    [
        ({"pwm_resolution_s": 0.003}, "whole number of pwm_resolution_s"),
        ({"min_on_time_s": 0.05}, "exceeds the control period"),
        ({"kp_nm_per_rad": [1.0, -2.0, 3.0]}, r"kp_nm_per_rad must be in \[0, 1e5\]"),
        ({"kd_nms_per_rad": [1.0, 2.0]}, "field 'kd_nms_per_rad"),
        ({"control_rate_hz": 0.0}, "field 'control_rate_hz': Input should be greater than 0"),
        ({"bogus": 1}, "field 'bogus': Extra inputs are not permitted"),
    ],
)
def test_config_errors(values: dict[str, object], match: str) -> None:
    with pytest.raises(GncConfigError, match=match):
        flight_config_from_mapping(values)


def test_config_file_error_names_file(tmp_path: Path) -> None:
    p = tmp_path / "f.yaml"
    p.write_text("yaw_reference_deg: 400\n")
    with pytest.raises(GncConfigError, match=r"f.yaml: field 'yaw_reference_deg'"):
        load_flight_config(p)


def test_attitude_error_small_angles_equal_paper_angles() -> None:
    th = np.array([[0.01, -0.02, 0.015]])  # theta_X, theta_Y, theta_Z rad
    R = frames.R_world_from_control(th[:, 2], th[:, 0], th[:, 1])
    np.testing.assert_allclose(attitude_error(R, 0.0), th, atol=5e-4)  # second order


def test_attitude_error_exact_rotation_vector_and_yaw_reference() -> None:
    # a pure 30 deg tilt about Y_c: error (0, 30 deg, 0) exactly
    R = frames.R_world_from_control(0.0, 0.0, 30 * DEG)
    np.testing.assert_allclose(attitude_error(R[None], 0.0)[0], [0, 30 * DEG, 0], atol=1e-12)
    # 170 deg about the vertical against a -170 deg reference: shortest way is -20 deg
    R = frames.R_world_from_control(0.0, 170 * DEG, 0.0)
    np.testing.assert_allclose(attitude_error(R[None], -170 * DEG)[0], [-20 * DEG, 0, 0], atol=1e-12)
    R = frames.R_world_from_control(0.0, 45 * DEG, 0.0)
    np.testing.assert_allclose(attitude_error(R[None], 45 * DEG)[0], 0.0, atol=1e-12)


def test_quantise_on_time_minimum_impulse_bit(cfg: FlightGncConfig) -> None:
    raw = np.array([0.0, 0.0009, 0.001, 0.0015, 0.0019, 0.0021, 0.00304, 0.0199, 0.05])
    np.testing.assert_allclose(quantise_on_time(raw, cfg), [0, 0, 0.002, 0.002, 0.002, 0.002, 0.003, 0.02, 0.02])


def test_pwm_known_numbers(cfg: FlightGncConfig) -> None:
    # tau_Y = -70 N m: B1, B2 (applied -Y_c), tau_max = 2 x 200 x 1.15 = 460 N m,
    # duty 0.1522, raw 3.04 ms -> 3 ms; tau_X = +12.1 N m: A1, duty 0.5, 10 ms
    on = pwm_on_times(np.array([[12.1, -70.0, 0.0]]), cfg)[0]
    expect = np.zeros(10)
    expect[0] = 0.010
    expect[2] = expect[3] = 0.003
    np.testing.assert_allclose(on, expect, atol=1e-15)


def test_averaged_thrust_known_numbers_and_limits(cfg: FlightGncConfig) -> None:
    gnc = FlightGnc(cfg)
    th = np.array([[0.0, 0.1, 0.0]])  # tilt 0.1 rad about Y_c, no rate
    R = frames.R_world_from_control(th[:, 2], th[:, 0], th[:, 1])
    e = attitude_error(R, 0.0)[0, 1]
    f = gnc(0.0, th, np.zeros((1, 3)), [True])[0]
    t_on = quantise_on_time(np.array([700.0 * e / 460.0 * 0.02]), cfg)[0]
    assert t_on == pytest.approx(0.003)
    np.testing.assert_allclose(f[[2, 3]], 200.0 * t_on / 0.02)  # 30 N average each
    assert np.count_nonzero(f) == 2
    big = gnc.__class__(cfg)(0.0, [[1.0, -1.0, 1.0]], [[1.0, 1.0, 1.0]], [True])[0]
    assert (big >= 0).all() and (big <= cfg.levels()).all() and big.max() == 200.0


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("sign", [-1.0, 1.0])
def test_restoring_for_every_axis_and_sign(cfg: FlightGncConfig, axis: int, sign: float) -> None:
    e = np.zeros((1, 3))
    e[0, axis] = sign * 5.0 * DEG
    for att, rate in [(e, np.zeros((1, 3))), (np.zeros((1, 3)), e)]:
        tau = applied(FlightGnc(cfg)(0.0, att, rate, [True]), cfg)[0]
        assert tau[axis] * sign < 0.0, f"axis {axis} sign {sign}: {tau}"


def test_fixed_rate_loop_holds_between_ticks(cfg: FlightGncConfig) -> None:
    gnc = FlightGnc(cfg)  # 50 Hz loop called at 100 Hz
    outs = []
    for k in range(6):
        att = np.array([[0.0, 0.05 * (k + 1), 0.0]])
        outs.append(gnc(0.01 * k, att, np.zeros((1, 3)), [True])[0])
    np.testing.assert_array_equal(outs[0], outs[1])
    np.testing.assert_array_equal(outs[2], outs[3])
    assert not np.array_equal(outs[1], outs[2])
    assert gnc.tick_time == pytest.approx(0.04)


def test_state_machine_idle_active_done(cfg: FlightGncConfig) -> None:
    gnc = FlightGnc(cfg)
    att = np.array([[0.0, 0.1, 0.0]])
    z = np.zeros((1, 3))
    assert not gnc(0.0, att, z, [False]).any()
    assert gnc.state is not None and gnc.state[0] == LoopState.IDLE
    assert gnc(0.02, att, z, [True]).any() and gnc.state[0] == LoopState.ACTIVE
    assert not gnc(0.04, att, z, [False]).any() and gnc.state[0] == LoopState.DONE
    assert not gnc(0.06, att, z, [True]).any() and gnc.state[0] == LoopState.DONE  # no re-arm
    assert gnc(0.0, att, z, [True]).any()  # time went back: a new run


def test_impulse_of_average_equals_valve_impulse(cfg: FlightGncConfig) -> None:
    gnc = FlightGnc(cfg)
    f_avg = gnc(0.0, [[0.02, -0.2, 0.3]], [[0.0, 0.01, -0.02]], [True])[0]
    dt = cfg.pwm_resolution_s
    steps = [gnc.instantaneous_thrust(0.0 + (i + 0.5) * dt)[0] for i in range(round(0.02 / dt))]
    np.testing.assert_allclose(np.sum(steps, axis=0) * dt, f_avg * 0.02, atol=1e-12)
    assert set(np.unique(steps)) <= {0.0, 20.0, 200.0}  # on/off valves


def test_step_quat_equals_angles_call(cfg: FlightGncConfig) -> None:
    th = np.array([[0.3, -0.05, 0.08], [-0.2, 0.1, -0.02]])
    rates_c = np.array([[0.01, -0.02, 0.03], [0.0, 0.05, -0.01]])
    R_wb = frames.R_world_from_body_zxy(th[:, 2], th[:, 0], th[:, 1])
    q = frames.quat_from_R(R_wb)
    w_body = frames.body_from_control_vectors(rates_c)
    a = FlightGnc(cfg)(0.0, th, rates_c, [True, True])
    b = FlightGnc(cfg).step_quat(0.0, q, w_body, [True, True])
    np.testing.assert_allclose(a, b, atol=1e-9)
    assert a.any()


def test_input_errors(cfg: FlightGncConfig) -> None:
    gnc = FlightGnc(cfg)
    with pytest.raises(GncInputError, match="quaternion is not finite"):
        gnc.step_quat(0.0, [[0, 0, 0, 0]], [[0, 0, 0]], [True])
    with pytest.raises(GncInputError, match="active has 2 samples"):
        gnc(0.0, [[0, 0, 0]], [[0, 0, 0]], [True, True])
    with pytest.raises(GncInputError, match="non-finite attitude or rate"):
        FlightGnc(cfg)(0.0, [[0, 0, 0]], [[np.nan, 0, 0]], [True])
    with pytest.raises(GncInputError, match="before the first step"):
        FlightGnc(cfg).instantaneous_thrust(0.0)


def _closed_loop(cfg: FlightGncConfig, th0_deg: list[float], control: bool, averaged: bool) -> np.ndarray:
    """Free rigid body (no gravity), J = diag(600, 500, 500) kg m^2 on X_c, Y_c, Z_c; 2 s."""
    J = np.array([600.0, 500.0, 500.0])
    R = Rotation.from_euler("ZXY", [th0_deg[2], th0_deg[0], th0_deg[1]], degrees=True)  # paper axes
    w = np.zeros(3)
    gnc = FlightGnc(cfg)
    dt = cfg.pwm_resolution_s
    for i in range(int(round(2.0 / dt))):
        t = i * dt
        R_wb = frames.P_PAPER_TO_ENU @ R.as_matrix() @ frames.P_PAPER_TO_ENU.T @ frames.R_BODY_FROM_CONTROL.T
        f = gnc.step_quat(t, frames.quat_from_R(R_wb)[None], frames.body_from_control_vectors(w)[None], [control])
        if not averaged:
            f = gnc.instantaneous_thrust(t + 0.5 * dt)
        tau = applied(f, cfg)[0]
        w = w + dt * (tau - np.cross(w, J * w)) / J  # Euler's equations, body (control) axes
        R = R * Rotation.from_rotvec(w * dt)
    return np.abs(attitude_error(frames.P_PAPER_TO_ENU @ R.as_matrix()[None] @ frames.P_PAPER_TO_ENU.T, 0.0)[0])


@pytest.mark.parametrize("averaged", [True, False])
def test_closed_loop_reduces_attitude_error(cfg: FlightGncConfig, averaged: bool) -> None:
    th0 = [3.0, -5.0, 4.0]
    free = _closed_loop(cfg, th0, control=False, averaged=averaged)
    ctl = _closed_loop(cfg, th0, control=True, averaged=averaged)
    R0 = frames.R_world_from_control(th0[2] * DEG, th0[0] * DEG, th0[1] * DEG)
    np.testing.assert_allclose(free, np.abs(attitude_error(R0[None], 0.0)[0]), rtol=1e-9)  # no drift
    assert (free > 2.5 * DEG).all()
    assert (ctl < 0.5 * free).all(), f"error after 2 s {np.rad2deg(ctl)} deg from {th0}"


def test_window_end_cuts_held_command_between_ticks(cfg: FlightGncConfig) -> None:
    gnc = FlightGnc(cfg)  # 50 Hz loop, called at 100 Hz; window ends at an off-tick call
    att, z = np.array([[0.0, 0.1, 0.0]]), np.zeros((1, 3))
    assert gnc(0.00, att, z, [True]).any()
    assert not gnc(0.01, att, z, [False]).any()  # held pulse dropped at once
    assert gnc.on_times is not None and not gnc.on_times.any()
    # and a window opening between ticks waits for the next tick
    gnc2 = FlightGnc(cfg)
    assert not gnc2(0.00, att, z, [False]).any()
    assert not gnc2(0.01, att, z, [True]).any()
    assert gnc2(0.02, att, z, [True]).any()


def test_called_only_inside_the_window_equals_called_always(cfg: FlightGncConfig) -> None:
    # simulate() calls the controller only while the window is open; the ROS node sees every Imu
    rng = np.random.default_rng(5)
    ts = np.arange(0, 60) * 0.01
    att = rng.normal(scale=0.05, size=(60, 1, 3))
    act = (ts >= 0.13) & (ts < 0.47)  # window opens between two 50 Hz ticks
    always, sparse = FlightGnc(cfg), FlightGnc(cfg)
    for k, t in enumerate(ts):
        a = always(t, att[k], np.zeros((1, 3)), [act[k]])
        if act[k]:
            np.testing.assert_array_equal(sparse(t, att[k], np.zeros((1, 3)), [True]), a)
        else:
            assert not a.any()
    assert not FlightGnc(cfg)(0.13, att[13], np.zeros((1, 3)), [True]).any()  # waits for the 0.14 tick
