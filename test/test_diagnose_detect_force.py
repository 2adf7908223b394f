"""Fast tests of the matched body-force filter (forcescan.py), its calibrated floor, the rival
local forms and their blocked cross-validation (acceptance.py), issue 16."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from mars_lander_sim.common.errors import ConfigError
from mars_lander_sim.core.extensions.plugins import SimContext
from mars_lander_sim.diagnose import forcescan as fs
from mars_lander_sim.diagnose.acceptance import cv_chi2
from mars_lander_sim.diagnose.detect import SignalSeries
from mars_lander_sim.diagnose.sensors import GEAR_SPRING_LEG, LEG_RIVALS, PAD_SOIL_LEG

MASS = 800.0  # kg
DT = 1e-3  # s, accelerometer and pose sampling


def _rig(rng: np.random.Generator, force: tuple[float, float, float, float] | None = None, floor: float = 0.0):
    """A toy rig: accelerometer f_x, f_y (white noise 0.3 m/s^2) reads F/m while a world force
    acts; a pose x, y (noise 0.3 mm) integrates it twice. Elementary responses per newton for
    boxes of ELEM_S from t = 0; ``force`` = (F_x, F_y, t_start, length) injected exactly (at the
    sample rate, not on the element grid); ``floor``: an unmodelled random force (N per axis)
    on random 30 ms boxes, the clean floor's stand-in."""
    t = np.arange(-0.05, 0.6, DT)
    E = int(round((fs.SPAN_S + fs.ELEM_S) / fs.ELEM_S))
    t_elem = np.arange(E) * fs.ELEM_S - fs.ELEM_S

    def response(Fx: np.ndarray, Fy: np.ndarray) -> dict[str, np.ndarray]:
        a = np.column_stack([Fx, Fy]) / MASS
        v = np.cumsum(a, axis=0) * DT
        x = np.cumsum(v, axis=0) * DT
        return {"accel": a, "pose": x}

    H = []
    for axis in (0, 1):
        for t0 in t_elem:
            on = ((t >= t0) & (t < t0 + fs.ELEM_S)).astype(float)
            H.append(response(on if axis == 0 else 0 * on, on if axis == 1 else 0 * on))
    Fx, Fy = np.zeros_like(t), np.zeros_like(t)
    if force is not None:
        on = (t >= force[2]) & (t < force[2] + force[3])
        Fx, Fy = Fx + force[0] * on, Fy + force[1] * on
    if floor:
        for _ in range(3):
            t0 = rng.uniform(0.0, 0.4)
            on = (t >= t0) & (t < t0 + 0.03)
            Fx, Fy = Fx + rng.normal(0, floor) * on, Fy + rng.normal(0, floor) * on
    eff = response(Fx, Fy)
    noise = {"accel": 0.3, "pose": 3e-4}
    series, times, names = [], {}, {}
    for ch, sig in (("accel", ("f_x", "f_y")), ("pose", ("x", "y"))):
        times[ch], names[ch] = t, sig
        for j, sg in enumerate(sig):
            r = eff[ch][:, j] + rng.normal(0.0, noise[ch], t.size)
            series.append(SignalSeries(ch, sg, t, r, np.full(t.size, noise[ch] ** 2), np.zeros((t.size, 1))))
    return series, H, times, names, t_elem


def _null(s2: float = 0.0, threshold: float = 5.0) -> fs.NullTable:
    E = int(round((fs.SPAN_S + fs.ELEM_S) / fs.ELEM_S))
    lo, hi = int(round(fs.MIN_BOX_S / fs.ELEM_S)), int(round(fs.MAX_BOX_S / fs.ELEM_S))
    return fs.null_from(np.full((E, hi + 1), s2), threshold, lo, hi, "test")


def test_matched_filter_finds_a_force_box_and_its_onset_at_the_sample_rate() -> None:
    errs = []
    for seed in range(8):  # starts off the 10 ms grid: refined on the accelerometer
        rng = np.random.default_rng(seed)
        t0 = rng.uniform(0.05, 0.3)
        ser, H, times, names, t_elem = _rig(rng, force=(150.0, -60.0, t0, 0.1))
        hit = fs.scan_force(ser, H, times, names, t_elem, _null())
        assert hit.z > 10.0
        assert hit.force_n[0] == pytest.approx(150.0, rel=0.3) and hit.force_n[1] == pytest.approx(-60.0, abs=45.0)
        assert abs(hit.t1 - (t0 + 0.1)) <= 0.021
        errs.append(abs(hit.onset - t0))
    assert np.median(errs) <= 0.003 and sum(e <= 0.010 for e in errs) >= 7, errs


def test_clean_floor_lowers_the_statistic_and_is_estimated_from_clean_recordings() -> None:
    rng = np.random.default_rng(5)
    lo, hi = int(round(fs.MIN_BOX_S / fs.ELEM_S)), int(round(fs.MAX_BOX_S / fs.ELEM_S))
    clean = []
    for _ in range(12):
        ser, H, times, names, _t = _rig(rng, floor=200.0)
        clean.append(fs.box_estimates(*fs.element_stats(ser, H, times, names), lo, hi))
    s2 = fs.floor_variance(clean)
    assert np.nanmax(s2[:, 3]) > 500.0  # the unmodelled 200 N bursts are in the floor (N^2 per axis)
    z_white = [fs.best_box(F, V, 0 * s2)[2] for F, V in clean]
    z_floor = [fs.best_box(F, V, s2)[2] for F, V in clean]
    assert min(z_white) > 6.0 and max(z_floor) < 0.6 * min(z_white)


def test_null_table_round_trip_and_bad_file(tmp_path) -> None:
    nt = _null(100.0, 4.5)
    p = tmp_path / "null.yaml"
    p.write_text(yaml.safe_dump(nt.model_dump()))
    back = fs.load_null(p)
    assert back.threshold == 4.5 and np.nanmax(back.table()) == pytest.approx(100.0)
    assert np.isnan(back.table()[-1, -1])  # no box runs past the last element
    data = nt.model_dump()
    data["threshold"] = -1.0
    p.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match="field 'threshold'"):
        fs.load_null(p)


def test_shipped_null_table_loads() -> None:
    nt = fs.load_null()
    assert nt.elem_s == fs.ELEM_S and nt.threshold > 0 and "clean" in nt.calibration


def test_blocked_cv_prefers_the_right_form() -> None:
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 1.0, 2000)
    blocks = np.floor(t / 0.05)
    stroke = np.minimum(t / 0.3, 1.0)            # a stroke that stops
    vel = np.gradient(stroke, t)
    truth = 4.0 * stroke                          # a spring: force ~ D
    z0 = truth + rng.normal(0, 1, t.size)         # nominal residual (noise units)
    J_spring = -stroke[:, None]
    J_fric = -np.tanh(vel / 0.1)[:, None]

    def fitted(J):
        th = -np.linalg.lstsq(J, z0, rcond=None)[0]
        return z0 + J @ th

    c_s = cv_chi2(J_spring, fitted(J_spring), blocks)
    c_f = cv_chi2(J_fric, fitted(J_fric), blocks)
    assert c_s < 1.2 * t.size < c_f


def test_rival_forms_are_leg_local() -> None:
    ctx = SimContext(g=9.81, mass=876.0, normal=np.array([0.0, 0.0, 1.0]), n_samples=1)
    s = {"stroke": np.full((1, 4, 2), 0.01), "pad_force": np.tile([0.0, 0.0, 5000.0], (1, 4, 1))}
    F = GEAR_SPRING_LEG[1](np.array([[2e5]]), ctx).strut_force(0.0, s)
    assert np.all(F[0, 1] == pytest.approx(2e3)) and np.all(F[0, [0, 2, 3]] == 0)
    P = PAD_SOIL_LEG[3](np.array([[-0.5]]), ctx).pad_force(0.0, s)
    assert P[0, 3, 2] == pytest.approx(-2500.0) and np.all(P[0, :3] == 0)
    assert [c.name for c in LEG_RIVALS[2]] == ["gear_spring_leg2", "soil_stiffness_leg2", "strut_bind_past_leg2"]


def _fake_diagnoser(rng: np.random.Generator, force_n: float, t0_idx: int, n_el: int):
    """A stand-in for a fitted Diagnoser with the force scan's stored responses only: a residual
    vector of 3 signals x 600 samples (noise units) holding the response to a force box."""
    from types import SimpleNamespace

    t = np.arange(600) * 1e-3
    E = 41
    t_elem = np.arange(E) * 0.01 - 0.01
    base = np.zeros(3 * t.size)
    zk = []
    for axis in (0, 1):
        for e in range(E):
            on = ((t >= t_elem[e]) & (t < t_elem[e] + 0.01)).astype(float)
            resp = np.concatenate([on * (axis == 0), on * (axis == 1), np.cumsum(on) * 1e-2 * (1 + axis)])
            zk.append(base - 400.0 * resp * 0.02)      # the model with +400 N: residual moves by -response
    H = [(z - base) / -400.0 for z in zk]
    z0 = force_n * sum(H[e] for e in range(t0_idx, t0_idx + n_el)) + rng.normal(0, 1, base.size)
    zk = [z0 + (z - base) for z in zk]
    blocks = np.tile(np.floor(t / 0.05), 3)
    labels = [("accel", "f_x")] * t.size + [("accel", "f_y")] * t.size + [("pose", "x")] * t.size
    return SimpleNamespace(mismatches_=[], force_templates_z_=(zk, t_elem, 400.0), _z_nominal=z0,
                           _zblocks=lambda: blocks, _zsignals=lambda: labels,
                           alignment_=SimpleNamespace(t_touch_rec=0.0), library_={})


def test_proposal_finds_a_force_window_out_of_sample_and_nothing_in_noise() -> None:
    from mars_lander_sim.diagnose.propose import propose

    rng = np.random.default_rng(1)
    out = propose(_fake_diagnoser(rng, 150.0, 5, 10))   # 150 N on [40, 140] ms after touchdown
    assert out["status"] == "proposed" and out["share_out_of_sample"] > 0.5, out
    win = sorted((t for t in out["terms"] if t["kind"] == "window"), key=lambda t: -abs(t["weight"]))
    main = win[0]
    assert main["axis"] == "x" and main["weight"] == pytest.approx(150.0, rel=0.3)
    assert main["t0_after_touchdown_s"] == pytest.approx(0.04, abs=0.011)
    assert main["t1_after_touchdown_s"] == pytest.approx(0.14, abs=0.011)
    assert all(abs(t["weight"]) < 0.2 * main["weight"] for t in win[1:])
    none = propose(_fake_diagnoser(rng, 0.0, 5, 10))
    assert none["status"] != "proposed" and none["terms"] == []


def test_sparser_lasso_keeps_fewer_terms_for_little_loss() -> None:
    from mars_lander_sim.diagnose.lasso import blocked_lasso

    rng = np.random.default_rng(4)
    X = rng.normal(size=(800, 30))
    X[:, 1] = X[:, 0] + 0.3 * rng.normal(size=800)      # a correlated near-copy
    y = 2.0 * X[:, 0] + 0.2 * X[:, 5] + rng.normal(size=800)
    blocks = np.arange(800) // 50
    w0, y0, _ = blocked_lasso(X, y, blocks)
    excess = float(y @ y) - 800
    w1, y1, _ = blocked_lasso(X, y, blocks, tol=0.02 * excess)
    assert np.count_nonzero(w1) < np.count_nonzero(w0)
    assert float(((y - y1) ** 2).sum()) <= float(((y - y0) ** 2).sum()) + 0.02 * excess + 1e-9


def test_onset_refinement_reaches_back_from_a_late_part_of_a_long_force() -> None:
    """The located box can be the tail of a longer force (a 155 ms pulse found as [220, 260] ms on
    a benchmark recording): with ``before_s`` the template's start is searched further back (off
    by default: on recordings the early crush's floor pulls it, forcescan.refine_onset)."""
    errs = []
    for seed in range(6):
        rng = np.random.default_rng(50 + seed)
        t0 = rng.uniform(0.1, 0.2)
        ser, H, times, names, t_elem = _rig(rng, force=(300.0, 100.0, t0, 0.15))
        a = int(np.searchsorted(t_elem, t0 + 0.09))  # a 40 ms box well inside the force
        acc = [s for s in ser if s.channel == "accel"]
        F = np.array([300.0, 100.0])
        on_near, _ = fs.refine_onset(acc, H, times, names, t_elem, a, 4, F, "accel")  # the default: one element
        on, z = fs.refine_onset(acc, H, times, names, t_elem, a, 4, F, "accel", before_s=0.12)
        assert on_near >= t0 + 0.07 and z > 5.0  # within one element of the box: far too late
        errs.append(abs(on - t0))
    assert np.median(errs) <= 0.004 and max(errs) <= 0.010, errs


def test_accelerometer_branch_detects_what_the_all_channel_floor_hides(tmp_path) -> None:
    """A floor that swamps the all-channel boxes (the pose and strokes' non-additive contact
    response) leaves the accelerometer branch, with its own floor and threshold, to detect."""
    E = int(round((fs.SPAN_S + fs.ELEM_S) / fs.ELEM_S))
    lo, hi = int(round(fs.MIN_BOX_S / fs.ELEM_S)), int(round(fs.MAX_BOX_S / fs.ELEM_S))
    big, small = np.full((E, hi + 1), 1e8), np.full((E, hi + 1), 10.0)
    both = fs.null_from(big, 5.0, lo, hi, "test", s2_accel=small, threshold_accel=5.0)
    assert not both.accel_branch  # off unless asked for
    p = tmp_path / "null.yaml"
    p.write_text(yaml.safe_dump({**both.model_dump(), "accel_branch": True}))
    both = fs.load_null(p)
    assert both.threshold_accel == 5.0 and np.nanmax(both.table(accel=True)) == pytest.approx(10.0)
    alone = fs.null_from(big, 5.0, lo, hi, "test")
    rng = np.random.default_rng(11)
    ser, H, times, names, t_elem = _rig(rng, force=(300.0, 0.0, 0.12, 0.1))
    hit = fs.scan_force(ser, H, times, names, t_elem, both)
    assert hit.detected and hit.branch == "accel" and hit.z < 5.0 < hit.z_acc_floor
    assert abs(hit.onset - 0.12) <= 0.010
    miss = fs.scan_force(ser, H, times, names, t_elem, alone)
    assert not miss.detected and np.isnan(miss.z_acc_floor)

