"""The late-shape rule of the whitened box scan (detect.scan_flags, SHAPE_THRESHOLDS; session 8).

A change that starts well after touchdown and grows slowly (a pad's soil giving way, a late push,
an accelerometer bias drift) is absorbed by every signal's own slow-error step and ramp prior
(detect.with_drift, one noise floor each): boxes and steps read it in prior sigmas. Only the ramp
to the end, tested without the signal's own ramp prior, reads its full size; its clean maxima on
the pose and the accelerometer are far below the crush's box statistics that set the single
scan-alone threshold (49), so it has its own calibrated thresholds per class.
"""
from __future__ import annotations

import numpy as np

from mars_lander_sim.diagnose.detect import (DETECT_THRESHOLD, DRIFT_NOISE_UNITS, RAMP_MIN_S, SHAPE_THRESHOLDS,
                                             SignalSeries, merge_scan, scan, scan_flags, with_drift)


def _pose(rng: np.random.Generator, change: np.ndarray | None, signal: str = "x") -> list[SignalSeries]:
    """Pose-like signals at 500 Hz, 0.3 mm white noise, touchdown at 0 s, with every signal's own
    slow-error step and ramp from 50 ms (as series_of builds them); ``change`` (m) added to x."""
    t = np.arange(-0.05, 1.0, 2e-3)
    out = []
    for sig in ("x", "y", "h_m"):
        r = rng.normal(0.0, 3e-4, t.size) + (change if (change is not None and sig == signal) else 0.0)
        out.append(SignalSeries("pose", sig, t, r, np.full(t.size, 9e-8), np.zeros((t.size, 1))))
    return with_drift(out, 0.05, DRIFT_NOISE_UNITS)


def _creep(t: np.ndarray, t0: float, rate: float) -> np.ndarray:
    """A late creep: 0 before t0 (s), then ``rate`` (m/s) - the residual's form on the development
    recordings (a pad's soil settling from 200 ms: pose x 0.2 mm at 300 ms, 1.2 mm at 950 ms)."""
    return rate * np.clip(t - t0, 0.0, None)


def test_the_shape_thresholds_are_calibrated_below_the_single_threshold() -> None:
    assert {("accel", "ramp"), ("pose_pos", "ramp"), ("pose_att", "ramp")} <= set(SHAPE_THRESHOLDS)
    assert all(6.0 < v < DETECT_THRESHOLD for v in SHAPE_THRESHOLDS.values()), SHAPE_THRESHOLDS


def test_a_late_smooth_pose_change_is_flagged_by_its_ramp_not_by_the_single_threshold() -> None:
    """A creep of 2.5 mm/s from 300 ms (1.75 mm, 6 noise floors, at the end): the boxes and steps
    read it under the own slow-error prior (far under 49), the overall |Z| stays under 49, the ramp
    clears the pose threshold and the mismatch starts where the change does (within 60 ms); noise
    alone is not flagged."""
    rng = np.random.default_rng(5)
    t = np.arange(-0.05, 1.0, 2e-3)
    hits = scan(_pose(rng, _creep(t, 0.30, 2.5e-3)), -0.02, threshold=0.0)
    h = next(h for h in hits if h.signal == "x")
    assert h.z_shape is not None and max(h.z_shape["box"][0], h.z_shape["step"][0]) < 0.5 * DETECT_THRESHOLD, h.z_shape
    assert h.z < DETECT_THRESHOLD and h.z_shape["ramp"][0] > SHAPE_THRESHOLDS[("pose_pos", "ramp")], h.z_shape
    flag, t_late = scan_flags(h, DETECT_THRESHOLD)
    assert flag and t_late is not None and abs(t_late - 0.30) <= 0.06, t_late
    out = merge_scan([], hits, t_touch=0.0)
    assert [m.signal for m in out] == ["x"] and out[0].source == "scan" and abs(out[0].onset - 0.30) <= 0.06
    assert merge_scan([], hits, t_touch=0.0, shape_thresholds={}) == []          # the single threshold alone
    assert merge_scan([], hits, t_touch=0.0, detect_threshold=float("inf")) == []  # an uncalibrated profile
    for _ in range(5):
        assert merge_scan([], scan(_pose(rng, None), -0.02, threshold=0.0), t_touch=0.0) == []


def test_a_ramp_in_the_records_last_milliseconds_is_not_a_late_shape() -> None:
    """A ramp shorter than RAMP_MIN_S (a jump in the last 30 ms) is a short box without the own
    prior, not a drift: the ramp family ignores starts later than the record's end - RAMP_MIN_S."""
    rng = np.random.default_rng(8)
    t = np.arange(-0.05, 1.0, 2e-3)
    hits = scan(_pose(rng, 2e-3 * (t > t[-1] - 0.03)), -0.02, threshold=0.0)
    h = next(h for h in hits if h.signal == "x")
    assert h.z_shape is not None and h.z_shape["ramp"][1] <= t[-1] - RAMP_MIN_S + 1e-9
    assert h.z_shape["ramp"][0] < SHAPE_THRESHOLDS[("pose_pos", "ramp")], h.z_shape
