"""Tests of mars_lander_gnc.runtime: the thruster window rule and the Imu-driven cores."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mars_lander_gnc.errors import GncInputError
from mars_lander_gnc.flight import FlightGnc, load_flight_config
from mars_lander_gnc.law import PaperAttitudeLaw, load_gnc_config
from mars_lander_gnc.runtime import (
    ABORTED,
    ENGINE_OFF,
    FIRST_CONTACT,
    THRUSTERS_WINDOW_OVER,
    FlightImuCore,
    PaperImuCore,
    ThrusterWindow,
    stamp_ns,
)
from mars_lander_sim.common import frames

S = 1_000_000_000


def test_stamp_ns() -> None:
    assert stamp_ns(3, 250) == 3 * S + 250


def test_window_edges_are_exact_in_nanoseconds() -> None:
    w = ThrusterWindow(2.0)
    t_off = 1_234_000_000
    assert not w.active(t_off)  # nothing before ENGINE_OFF
    w.on_event(FIRST_CONTACT, 1_000_000_000)
    assert not w.active(t_off)
    w.on_event(ENGINE_OFF, t_off)
    assert not w.active(t_off - 1)
    assert w.active(t_off)
    assert w.active(t_off + 2 * S - 1)
    assert not w.active(t_off + 2 * S)


def test_window_over_event_and_abort_and_rearm() -> None:
    w = ThrusterWindow(2.0)
    w.on_event(ENGINE_OFF, S)
    w.on_event(THRUSTERS_WINDOW_OVER, S + S // 2)
    assert w.active(S + S // 2 - 1) and not w.active(S + S // 2)
    w.on_event(ENGINE_OFF, 5 * S)  # a new run re-arms
    assert w.active(5 * S + 1)
    w.on_event(ABORTED, 5 * S + 10)
    assert not w.active(5 * S + 20)


def _imu(att_rad: np.ndarray, rates_c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    R = frames.R_world_from_body_zxy(att_rad[2], att_rad[0], att_rad[1])
    return frames.quat_from_R(R), frames.body_from_control_vectors(rates_c)


def test_paper_core_matches_the_law_through_frames() -> None:
    gains = load_gnc_config()
    law = PaperAttitudeLaw(gains)
    att = np.array([0.01, -0.02, 0.03])
    rates = np.array([0.002, 0.004, -0.001])
    q, w = _imu(att, rates)
    got = PaperImuCore(law).compute(0.5, q, w, True)
    want = law(0.5, att[None], rates[None], [True])[0]
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)
    assert got.any()
    assert not PaperImuCore(law).compute(0.5, q, w, False).any()


def test_flight_core_and_input_errors() -> None:
    core = FlightImuCore(FlightGnc(load_flight_config()))
    q, w = _imu(np.array([0.0, 0.1, 0.0]), np.zeros(3))
    assert core.compute(0.0, q, w, True)[[2, 3]].min() > 0  # B1, B2 against +theta_Y
    with pytest.raises(GncInputError, match="not finite"):
        core.compute(0.0, [math.nan, 0, 0, 1], w, True)
    with pytest.raises(GncInputError, match=r"not a unit quaternion \(norm 2"):
        core.compute(0.0, [0, 0, 0, 2.0], w, True)
