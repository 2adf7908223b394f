"""Fast tests of the whitened detector, the batched least_squares stage, the robust covariance,
the acceptance bookkeeping, the sensor hook and the strict-JSON verdict (issue 16)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from mars_lander_sim.core.extensions.plugins import SimContext, is_sensor_only
from mars_lander_sim.diagnose.acceptance import per_signal_chi2
from mars_lander_sim.diagnose.detect import SignalSeries, merge_scan, scan
from mars_lander_sim.diagnose.fitting import strict_json
from mars_lander_sim.diagnose.localfit import Problem, robust_std, run_problems
from mars_lander_sim.diagnose.locate import SignalMismatch
from mars_lander_sim.diagnose.sensors import AccelBiasDrift, AccelMount, AccelScale, STRUT_FRICTION_LEG
from mars_lander_sim.diagnose.truth import mount_filter


def _series(rng: np.random.Generator, effect: np.ndarray | None = None, corr_amp: float = 5.0):
    """Three accelerometer-like signals, 1 kHz, white noise 0.3 plus a large smooth model error
    along two known directions (the basis U), optionally an effect on f_x."""
    t = np.arange(0.0, 1.0, 1e-3)
    u1 = np.exp(-((t - 0.1) / 0.03) ** 2)  # a crush-like bump
    u2 = np.sin(2 * np.pi * 3 * t) * (t > 0.05)
    out = []
    c = rng.standard_normal(2)  # one draw of the model error, seen by every signal
    for j, sig in enumerate(("f_x", "f_y", "f_z")):
        U = corr_amp * np.column_stack([u1, u2]) * (1.0 + 0.3 * j)
        r = rng.normal(0.0, 0.3, t.size) + U @ c
        if effect is not None and sig == "f_x":
            r = r + effect
        out.append(SignalSeries("accel", sig, t, r, np.full(t.size, 0.09), U))
    return t, out


def test_scan_ignores_correlated_model_error_and_finds_a_short_pulse() -> None:
    rng = np.random.default_rng(7)
    zmax = []
    for _ in range(20):  # the model's own (large, correlated) error alone: no detection
        _, ser = _series(rng)
        hits = scan(ser, 0.0, threshold=0.0)
        zmax.append(max(h.z for h in hits))
    assert max(zmax) < 6.0, zmax
    t, ser = _series(rng, effect=0.2 * ((np.arange(1000) >= 330) & (np.arange(1000) < 430)))
    hits = scan(ser, 0.0, threshold=6.0)
    assert hits, "a 0.2 m/s^2, 100 ms box on 0.3 m/s^2 white noise is ~6.7 sigma"
    assert abs(hits[0].t0 - 0.330) <= 0.010 and abs(hits[0].t1 - 0.429) <= 0.015


def test_merge_scan_takes_the_earlier_onset_and_the_later_end() -> None:
    from mars_lander_sim.diagnose.detect import BoxHit

    m = SignalMismatch("accel", "f_x", onset=0.06, end=0.10, peak_score=9.0, rms_over_noise=2.0, leg=None)
    hits = [BoxHit("accel", "f_x", 0.031, 0.13, 8.0, 0.2, 0.14), BoxHit("pose", "x", 0.2, 0.9, 7.0, 1e-3, 0.9)]
    out = merge_scan([m], hits, t_touch=0.0, detect_threshold=40.0)
    assert len(out) == 1 and out[0].onset == pytest.approx(0.031) and out[0].end == pytest.approx(0.14)
    out = merge_scan([], hits, t_touch=0.0, detect_threshold=7.5)
    assert [x.signal for x in out] == ["f_x"]


def test_batched_least_squares_solves_every_start_with_one_evaluation_per_round() -> None:
    target = {"a": np.array([1.5, -0.5]), "b": np.array([0.3])}
    calls = []

    def evaluate(rows):
        calls.append(len(rows))
        return [np.concatenate([10 * (x - target[n]), [(x[0] - target[n][0]) ** 2]]) for n, x in rows]

    probs = [Problem("a", np.array([0.0, 0.0]), np.array([-5.0, -5.0]), np.array([5.0, 5.0]), np.array([1e-4, 1e-4])),
             Problem("a", np.array([4.0, 4.0]), np.array([-5.0, -5.0]), np.array([5.0, 5.0]), np.array([1e-4, 1e-4])),
             Problem("b", np.array([2.0]), np.array([0.0]), np.array([3.0]), np.array([1e-4]))]
    # stop_gain=None: to convergence (the default gain rule of localfit stops a toy this small early)
    run_problems(probs, evaluate, {"a": np.ones(2), "b": np.ones(1)}, max_nfev=20, stop_gain=None)
    for p in probs:
        np.testing.assert_allclose(p.x, target[p.name], atol=1e-3)
    assert max(calls) > 3  # the problems' requests were batched together


def test_robust_std_grows_with_correlated_residuals() -> None:
    rng = np.random.default_rng(2)
    n = 2000
    J = np.column_stack([np.ones(n), np.linspace(-1, 1, n)])
    blocks = np.arange(n) // 50
    white = rng.standard_normal(n)
    s_white = robust_std(J, white, blocks)
    np.testing.assert_allclose(s_white, np.sqrt(np.diag(np.linalg.inv(J.T @ J))), rtol=0.35)
    corr = np.repeat(rng.standard_normal(n // 50), 50)  # fully correlated within blocks
    assert robust_std(J, corr, blocks)[0] > 4 * s_white[0]


def test_per_signal_chi2_bookkeeping() -> None:
    z = np.array([1.0, 2.0, 3.0, 4.0])
    labels = [("a", "x"), ("a", "y"), ("a", "x"), ("a", "y")]
    assert per_signal_chi2(z, labels) == {("a", "x"): (10.0, 2), ("a", "y"): (20.0, 2)}


def test_sensor_terms_act_on_one_channel_only_and_are_sensor_only() -> None:
    ctx = SimContext(g=9.81, mass=876.0, normal=np.array([0.0, 0.0, 1.0]), n_samples=2)
    t = np.arange(0.0, 1.0, 5e-4)
    raw = {"f": np.tile([0.1, 0.2, 10.0], (t.size, 1))}
    sc = AccelScale(np.array([[0.0, 0.0, 0.05], [0.0, 0.0, 0.0]]), ctx)
    assert sc.sensor("accel", t, raw, 0, 0.1)["f"][0, 2] == pytest.approx(10.5)
    assert sc.sensor("accel", t, raw, 1, 0.1)["f"][0, 2] == pytest.approx(10.0)
    assert sc.sensor("strokes", t, {"stroke": np.zeros((t.size, 8))}, 0, 0.1)["stroke"].sum() == 0.0
    dr = AccelBiasDrift(np.array([[1.0, 0.0, 0.0, 0.3]] * 2), ctx)
    f = dr.sensor("accel", t, raw, 0, 0.1)["f"]
    assert f[np.searchsorted(t, 0.4), 0] == pytest.approx(0.1) and f[-1, 0] == pytest.approx(0.1 + (t[-1] - 0.4))
    assert all(is_sensor_only(c) for c in (AccelScale, AccelMount, AccelBiasDrift))
    assert not is_sensor_only(STRUT_FRICTION_LEG[0])


def test_mount_filter_passes_dc_and_rings_at_its_frequency() -> None:
    t = np.arange(0.0, 0.5, 2.5e-4)
    step = np.column_stack([(t > 0.1).astype(float)] * 2)
    y = mount_filter(t, step, 80.0, 0.05)
    assert y[-1, 0] == pytest.approx(1.0, abs=0.02)
    assert y[:, 0].max() > 1.7  # light damping: ~85 % overshoot
    tail = y[t > 0.1, 0] - 1.0
    crossings = np.flatnonzero(np.diff(np.sign(tail)) != 0)
    period = 2 * np.median(np.diff(crossings)) * 2.5e-4
    assert 1 / period == pytest.approx(80.0 * np.sqrt(1 - 0.05 ** 2), rel=0.03)


def test_leg_candidate_acts_on_its_leg_only() -> None:
    ctx = SimContext(g=9.81, mass=876.0, normal=np.array([0.0, 0.0, 1.0]), n_samples=1)
    term = STRUT_FRICTION_LEG[2](np.array([[800.0, 0.0]]), ctx)
    term.strut_force(0.0, {"stroke": np.zeros((1, 4, 2))})
    F = term.strut_force(1e-3, {"stroke": np.full((1, 4, 2), 1e-3)})
    assert np.all(F[0, 2] > 700.0) and np.all(F[0, [0, 1, 3]] == 0.0)
    assert term.name == "strut_friction_leg3" and term.config_equivalent is None


def test_strict_json_has_no_nan() -> None:
    out = strict_json({"a": float("nan"), "b": [np.float64(np.inf), np.float32(1.5)], "c": {"d": np.int64(3)},
                       "e": np.array([1.0, np.nan])})
    text = json.dumps(out, allow_nan=False)
    assert json.loads(text) == {"a": None, "b": [None, 1.5], "c": {"d": 3}, "e": [1.0, None]}


def test_blocked_lasso_finds_a_sparse_law_and_scores_it_out_of_sample() -> None:
    from mars_lander_sim.diagnose.sparse import blocked_lasso

    rng = np.random.default_rng(0)
    X = rng.normal(size=(600, 40))
    y = 3.0 * X[:, 2] + rng.normal(size=600)
    w, y_cv, _ = blocked_lasso(X, y, np.arange(600) // 50)
    assert w[2] == pytest.approx(3.0, abs=0.2) and np.abs(np.delete(w, 2)).max() < 0.2
    r2_cv = 1 - ((y - y_cv) ** 2).sum() / ((y - y.mean()) ** 2).sum()
    assert 0.8 < r2_cv < 0.95  # the noise (variance 1 of 10) is not reproduced out of sample
    noise = rng.normal(size=600)
    _, y0, _ = blocked_lasso(X, noise, np.arange(600) // 50)
    assert 1 - ((noise - y0) ** 2).sum() / ((noise - noise.mean()) ** 2).sum() < 0.05  # noise: nothing reproduced


def _onset_series(rng: np.random.Generator, t0: float, p: int, amp: float, corr_amp: float = 5.0):
    """One 1 kHz signal: white noise 0.3, a large smooth model error along a known basis U, and an
    effect amp ((t - t0)_+ / 0.05)^p from t0 (s)."""
    t = np.arange(-0.05, 0.5, 1e-3)
    U = corr_amp * np.column_stack([np.exp(-((t - 0.1) / 0.03) ** 2), np.sin(2 * np.pi * 3 * t) * (t > 0.0)])
    r = rng.normal(0.0, 0.3, t.size) + U @ rng.standard_normal(2)
    r = r + amp * np.where(t >= t0, np.clip(t - t0, 0.0, None) / 0.05, 0.0) ** p * (t >= t0)
    return SignalSeries("accel", "f_x", t, r, np.full(t.size, 0.09), U)


def test_changepoint_finds_the_start_of_a_step_a_ramp_and_a_parabola_not_the_threshold_crossing() -> None:
    from mars_lander_sim.diagnose.onset import changepoint

    for p, amp in ((0, 0.6), (1, 1.0), (2, 2.0)):
        errs, lags = [], []
        for seed in range(6):
            rng = np.random.default_rng(100 * p + seed)
            t0 = rng.uniform(0.05, 0.25)
            s = _onset_series(rng, t0, p, amp)
            # the alarm: where a 20 ms mean of the effect alone first exceeds 3 noise floors of it
            grow = amp * (np.arange(0, 0.2, 1e-3) / 0.05) ** p
            lag = 0.01 + float(np.argmax(np.convolve(grow, np.ones(20) / 20, "valid") > 3 * 0.3 / np.sqrt(20))) * 1e-3
            est, _, _ = changepoint([s], -0.02, [t0 + lag])
            errs.append(abs(est - t0))
            lags.append(lag)
        assert np.median(errs) <= 0.004 and max(errs) <= 0.012, (p, errs)
        assert np.median(errs) < np.median(lags), (p, errs, lags)  # earlier than the crossing


def test_changepoint_on_several_signals_shares_one_onset() -> None:
    from mars_lander_sim.diagnose.onset import changepoint

    rng = np.random.default_rng(3)
    errs = []
    for _ in range(5):
        t0 = rng.uniform(0.05, 0.2)
        ser = [_onset_series(rng, t0, p, 0.5) for p in (0, 1)]  # each alone is weak
        est, grid, total = changepoint(ser, -0.02, [t0 + 0.02, t0 + 0.03])
        errs.append(abs(est - t0))
        assert grid.size == total.size and est <= t0 + 0.02 + 0.005
    assert np.median(errs) <= 0.005, errs


def test_effect_onset_from_window_and_scan_alarms_and_the_force_scans_own() -> None:
    """effect_onset: a change point over the earliest-alarmed signals, a scan-only signal's box start
    as its alarm only without window-score alarms, a force-scan-added signal's template start kept."""
    from types import SimpleNamespace as NS

    from mars_lander_sim.diagnose.locate import SignalMismatch, locate
    from mars_lander_sim.diagnose.onset import effect_onset

    rng = np.random.default_rng(5)
    t = np.arange(-0.1, 0.6, 1e-3)
    t0 = 0.18
    r = np.column_stack([rng.normal(0, 0.3, t.size) + 0.6 * ((t - t0).clip(0) / 0.05) * (t >= t0),
                         rng.normal(0, 0.3, t.size)])
    res, times, sigma, names = {"accel": r}, {"accel": t}, {"accel": np.array([0.3, 0.3])}, {"accel": ("f_x", "f_y")}
    d = NS(recording_=NS(channels={"accel": NS(t=t)}, profile=NS(channels={"accel": NS(signals=names["accel"])})),
           residuals_before_=res, alignment_=NS(t_touch_rec=0.0, sigma=sigma),
           basis_={"accel": np.zeros((t.size, 2, 1))}, interp_var_={"accel": np.zeros((t.size, 2))}, force_scan_=None)
    d._locate = lambda rr: locate(rr, times, sigma, names, threshold=7.0, t_from=-0.02)
    found = d._locate(res)
    assert found and found[0].signal == "f_x" and found[0].onset > t0 + 0.015  # the crossing lags
    on = effect_onset(d, found)
    assert abs(on - t0) <= 0.008 and on < found[0].onset - 0.01 and d.onset_changepoint_["signals"] == ["accel.f_x"]
    scan_only = SignalMismatch("accel", "f_y", onset=0.1, end=0.5, peak_score=45.0, rms_over_noise=0.0, leg=None, scan_z=45.0)
    # with a window-score alarm the box start is no alarm (a box often starts at the earliest instant
    # allowed); alone, it is, and the change point is searched up to it
    assert abs(effect_onset(d, found + [scan_only]) - on) <= 1e-9
    assert effect_onset(d, [scan_only]) <= 0.1 + 0.005
    d.force_scan_ = {"added": True}
    forced = SignalMismatch("accel", "f_y", onset=0.05, end=0.2, peak_score=6.0, rms_over_noise=0.0, leg=None, scan_z=6.0)
    assert effect_onset(d, found + [forced]) == pytest.approx(0.05)  # the force scan's template start kept
    assert effect_onset(d, []) is None


def test_the_scan_alone_threshold_is_the_profiles() -> None:
    """A box the scan alone finds flags the signal on the drop rig (threshold 49) but not on the
    flight profile, whose clean IMU residual reaches |Z| 381 (profiles.FLIGHT: scan alone off)."""
    import math

    from mars_lander_sim.diagnose.detect import DETECT_THRESHOLD, BoxHit
    from mars_lander_sim.diagnose.profiles import DROP_RIG, FLIGHT

    assert DROP_RIG.scan_threshold == DETECT_THRESHOLD and math.isinf(FLIGHT.scan_threshold)
    hit = BoxHit(channel="accel", signal="f_x", t0=0.05, t1=0.15, z=194.0, amplitude=1.0, end=0.2, group="accel.f")
    assert [m.signal for m in merge_scan([], [hit], t_touch=0.0, detect_threshold=DROP_RIG.scan_threshold)] == ["f_x"]
    assert merge_scan([], [hit], t_touch=0.0, detect_threshold=FLIGHT.scan_threshold) == []


def test_scan_flags_a_late_accelerometer_drift_the_slow_error_prior_hides_from_boxes() -> None:
    """A bias drift of 2.5 m/s^3 on f_y from 0.30 s (truth.true_accel_drift's form) on 0.3 m/s^2
    white noise at 1 kHz, with every signal's own slow-error step and ramp in the basis
    (detect.with_drift, as series_of builds it): the ramp to the end, tested without the signal's
    own ramp prior, flags it above the drop rig's calibrated scan-alone threshold at its start;
    the boxes and the step alone stay below it (the session-6 miss); noise alone flags nothing."""
    from mars_lander_sim.diagnose.detect import (DETECT_THRESHOLD, DRIFT_NOISE_UNITS, SCALES_S, _group_boxes,
                                                 _prepare, with_drift)

    t = np.arange(0.0, 1.0, 1e-3)
    rng = np.random.default_rng(11)

    def make(drift: float) -> list[SignalSeries]:
        out = []
        for sig in ("f_x", "f_y", "f_z"):
            r = rng.normal(0.0, 0.3, t.size) + (drift * np.clip(t - 0.30, 0.0, None) if sig == "f_y" else 0.0)
            out.append(SignalSeries("accel", sig, t, r, np.full(t.size, 0.09), np.zeros((t.size, 1))))
        return with_drift(out, 0.05, DRIFT_NOISE_UNITS)

    ser = make(2.5)
    hits = scan(ser, 0.0, threshold=DETECT_THRESHOLD)
    assert hits and {h.signal for h in hits} == {"f_x", "f_y", "f_z"}, [(h.signal, h.z) for h in hits]
    fy = next(h for h in hits if h.signal == "f_y")
    assert abs(fy.t0 - 0.30) <= 0.05 and fy.amplitude == pytest.approx(2.5, rel=0.3)
    prepared, groups, pre = _prepare(ser)
    boxes = list(_group_boxes(prepared, groups["accel.f"], pre, 0.0, SCALES_S))[:-1]  # all but the ramp
    assert max(float(z.max()) for _, _, z, _ in boxes) < DETECT_THRESHOLD
    for _ in range(5):
        assert max(h.z for h in scan(make(0.0), 0.0, threshold=0.0)) < 6.0


def test_conditions_batch_runs_at_the_corrected_nominals_own_step() -> None:
    """The model-uncertainty batch (uncertainty.conditions_batch) is simulated at half the
    physics steps, where the diagnosis' step-corrected nominal coarse + (fine - coarse) lives:
    its nominal equals that prediction to rounding and its +-1 sigma pair differs from it (the
    coarse-step batch's own step error made its directions partly numerical noise, session 7)."""
    from types import SimpleNamespace

    from mars_lander_sim.core.conditions import LandingConditions
    from mars_lander_sim.core.config import load_lander_config
    from mars_lander_sim.diagnose.profiles import DROP_RIG
    from mars_lander_sim.diagnose.simchannels import predicted_signals, rig_config, run_terms
    from mars_lander_sim.diagnose.uncertainty import conditions_batch, fine_step_config

    cfg = rig_config(load_lander_config(), {"environment": {"gravity": 9.81, "engine": False}}, 5e-5, 5e-4, 0.08, 5e-4)
    fine_cfg = fine_step_config(cfg)
    assert (fine_cfg.sim.dt, fine_cfg.sim.dt_impact) == pytest.approx((2.5e-4, 2.5e-5))
    cond, plane = LandingConditions(v_x=3.0, v_h=0.8), (0.0, 0.0)
    d = SimpleNamespace(cond_=cond, conditions_std_={"v_x": 0.01, "v_h": 0.0}, ensemble=0, cfg_run_=cfg,
                        plane_=plane, recording_=SimpleNamespace(profile=DROP_RIG), pre_s_=DROP_RIG.pre_s + 0.05)
    preds, n_fields = conditions_batch(d)
    assert n_fields == 1 and len(preds) == 3
    coarse = predicted_signals(run_terms(cfg, cond, plane, [], 1), 0, DROP_RIG, plane, d.pre_s_)
    fine = predicted_signals(run_terms(fine_cfg, cond, plane, [], 1), 0, DROP_RIG, plane, d.pre_s_)
    for n in ("strokes", "accel"):
        corrected = coarse[n][1] + (fine[n][1] - coarse[n][1])
        np.testing.assert_allclose(preds[0][n][1], corrected, rtol=0, atol=1e-9 * np.abs(corrected).max())
    assert np.abs(coarse["accel"][1] - fine["accel"][1]).max() > 1e-6  # the steps do differ
    assert np.abs(preds[1]["strokes"][1] - preds[0]["strokes"][1]).max() > 1e-6  # +1 sigma of v_x acts


def test_step_batch_must_match_the_conditions_batch() -> None:
    from mars_lander_sim.common.errors import DiagnoseError
    from mars_lander_sim.diagnose.uncertainty import uncertainty_basis

    with pytest.raises(DiagnoseError, match="step_batch has 2 predictions, the conditions batch 3"):
        uncertainty_basis(None, 0.0, 0.0, {}, [{}, {}, {}], 1, 0, None, step_batch=[{}, {}])
