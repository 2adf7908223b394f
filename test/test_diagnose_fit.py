"""Fast tests of the diagnosis' fitting numerics (issues 13 and 16): the stepping and the cached
extension hooks of the diagnosis' Stepper, the written-out rotation and cross product of the
candidates, the parameter covariance with the model's own uncertainty, the IMU velocity fusion
of the flight profile and the benchmark's coverage of the scored quantity."""
from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mars_lander_sim.core.conditions import ConditionsBatch, LandingConditions
from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.diagnose.benchmark import coverage_rows
from mars_lander_sim.diagnose.candidates import StrutFriction, _cross, _R
from mars_lander_sim.diagnose.fitting import Diagnoser
from mars_lander_sim.diagnose.flightvel import fused_velocity
from mars_lander_sim.diagnose.localfit import group_jackknife_cov, robust_cov, robust_std
from mars_lander_sim.diagnose.simchannels import _stepper_class, make_context, rig_config

ENV = {"environment": {"gravity": 9.81, "engine": False}}


def test_default_stepping_after_the_impact_and_one_step_on_request() -> None:
    cfg = load_lander_config()
    assert Diagnoser()._dt_after(cfg) == pytest.approx(5e-4)  # 1 ms shortened to the 0.5 ms output
    assert Diagnoser(dt_after=5e-5)._dt_after(cfg) == pytest.approx(5e-5)
    run_cfg = rig_config(cfg, ENV, 5e-5, 5e-4, 0.1, 5e-4)
    assert run_cfg.sim.dt_impact == pytest.approx(5e-5) and run_cfg.sim.dt == pytest.approx(5e-4)
    assert rig_config(cfg, ENV, 5e-5, 5e-4, 0.1).sim.dt == pytest.approx(5e-5)  # the corpus' truth


def test_diagnosis_stepper_with_a_term_matches_the_project_stepper() -> None:
    """Cached hooks and the once-per-control-period patch refresh: the same landing, every output."""
    from mars_lander_sim.core.stepper import Stepper
    from mars_lander_terrain.surface import PlaneSurface

    cfg = rig_config(load_lander_config(), ENV, 5e-5, 5e-4, 0.2, 5e-4)
    conds = ConditionsBatch.from_conditions([LandingConditions(v_x=3.0, v_h=1.0, beta_v_deg=30.0)] * 2)
    theta = np.array([[400.0, 2000.0], [0.0, 0.0]])
    trajs = []
    for cls in (Stepper, _stepper_class()):
        term = StrutFriction(theta, make_context(cfg, (0.0, 0.0), 2))
        st = cls(cfg, conds, PlaneSurface(0.0, 0.0), np.zeros((2, 2)), thrusters_on=False, extensions=[term],
                 t_end=cfg.sim.t_end)
        while not st.done:
            st.advance(np.zeros((2, 10)))
        trajs.append(st.trajectory())
    a, b = trajs
    for key in ("pos", "quat", "stroke", "accel"):
        np.testing.assert_allclose(getattr(b, key), getattr(a, key), rtol=0, atol=1e-9)
    assert np.max(np.abs(a.stroke[0] - a.stroke[1])) > 1e-4  # the term acted on sample 0


def test_candidate_rotation_and_cross_product_match_scipy_and_numpy() -> None:
    rng = np.random.default_rng(3)
    q = rng.normal(size=(6, 4)) * 2.0  # not normalised: scipy normalises, so must _R
    np.testing.assert_allclose(_R({"quat": q}), Rotation.from_quat(q).as_matrix(), atol=1e-14)
    a, b = rng.normal(size=(6, 3)), rng.normal(size=3)
    np.testing.assert_allclose(_cross(a, b), np.cross(a, b), atol=1e-14)


def test_covariance_adds_the_model_uncertainty_the_sandwich_cannot_see() -> None:
    rng = np.random.default_rng(1)
    n = 2000
    J = np.column_stack([np.ones(n), np.linspace(0, 1, n)])
    z = rng.standard_normal(n)
    z -= J @ np.linalg.lstsq(J, z, rcond=None)[0]  # at the optimum: J^T z = 0
    blocks = np.floor(np.arange(n) / 100.0)
    c0 = robust_cov(J, z, blocks)
    np.testing.assert_allclose(np.sqrt(np.diag(c0)), robust_std(J, z, blocks))
    u = np.ones((n, 1)) * 0.5  # a condition error that shifts every residual by 0.5 sigma
    c1 = robust_cov(J, z, blocks, u)
    # the intercept moves by -0.5 under that error: its variance grows by 0.25, the slope's not
    assert c1[0, 0] - c0[0, 0] == pytest.approx(0.25, rel=1e-6)
    assert c1[1, 1] - c0[1, 1] == pytest.approx(0.0, abs=1e-9)
    assert np.all(np.isnan(robust_cov(np.zeros((n, 2)), z, blocks)))  # singular: NaN, not an error


def test_imu_velocity_fused_with_the_log_sheet_by_inverse_variances() -> None:
    planned = {"v_x": 3.0, "v_h": 1.0, "beta_v_deg": 0.0}
    # an IMU measurement 0.06 m/s faster downwards with a 0.01 m/s sigma: mostly believed
    out, sd = fused_velocity(planned, planned, np.array([0.0, 0.0, -0.06]), np.array([0.01, 0.01, 0.01]))
    w = 0.06 ** 2 / (0.06 ** 2 + 0.01 ** 2)
    assert out["v_x"] == pytest.approx(3.0 + w * 0.06)
    assert out["v_h"] == pytest.approx(1.0) and out["beta_v_deg"] == pytest.approx(0.0, abs=1e-9)
    assert sd["v_x"] == pytest.approx(np.sqrt(0.06 ** 2 * 0.01 ** 2 / (0.06 ** 2 + 0.01 ** 2)))
    # a useless measurement (huge sigma) leaves the log sheet
    out2, _ = fused_velocity(planned, planned, np.array([0.5, 0.5, 0.5]), np.array([1e3, 1e3, 1e3]))
    assert out2["v_x"] == pytest.approx(3.0, abs=1e-5) and out2["v_h"] == pytest.approx(1.0, abs=1e-5)


def test_coverage_of_the_scored_quantity_uses_the_covariance() -> None:
    entry = {"answer_params": {"F_c": 1000.0, "c_v": 1000.0}}
    scored = {"F_at_1mps": {"F_c": 1.0, "c_v": 1.0}}
    # F_c and c_v each 300 off, in opposite directions, strongly anti-correlated: F(1 m/s) exact
    best = {"params": {"F_c": 1300.0, "c_v": 700.0}, "param_std": {"F_c": 100.0, "c_v": 100.0},
            "param_cov": [[1e4, -0.99e4], [-0.99e4, 1e4]]}
    out = coverage_rows(entry, best, scored)
    assert out["covered"] == [True] and out["z"] == [pytest.approx(0.0)]
    assert out["covered_params"] == [False, False]  # each parameter 3 sigma off
    best["params"] = {"F_c": 1030.0, "c_v": 1000.0}  # 30 N off against sigma_F = sqrt(200) = 14 N
    out = coverage_rows(entry, best, scored)
    assert out["covered"] == [False] and out["z"][0] == pytest.approx(30.0 / np.sqrt(200.0))


def test_group_jackknife_sees_groups_that_disagree() -> None:
    """Three signal groups fit one slope; when one group's data follow another slope (a model
    form the candidate cannot express), the jackknife spread is large, otherwise near noise."""
    rng = np.random.default_rng(5)
    x = np.tile(np.linspace(-1, 1, 300), 3)
    groups = np.repeat([0.0, 1.0, 2.0], 300)
    J = x[:, None]
    def z_at_opt(y: np.ndarray) -> np.ndarray:
        a = float(J[:, 0] @ y / (J[:, 0] @ J[:, 0]))
        return a * J[:, 0] - y  # z = model - data at the least-squares slope
    y_ok = 2.0 * x + rng.standard_normal(x.size)
    y_bad = y_ok + np.where(groups == 2, 1.5 * x, 0.0)
    c_ok, c_bad = group_jackknife_cov(J, z_at_opt(y_ok), groups), group_jackknife_cov(J, z_at_opt(y_bad), groups)
    assert c_ok is not None and c_bad is not None
    s_ok, s_bad = float(np.sqrt(c_ok[0, 0])), float(np.sqrt(c_bad[0, 0]))
    s_noise = float(np.sqrt(1.0 / (J[:, 0] @ J[:, 0])))
    assert s_ok < 3 * s_noise < s_bad
    assert s_bad == pytest.approx(1.5 / 3, rel=0.35)  # the groups' slopes 2, 2, 3.5: spread of the mean
    assert group_jackknife_cov(J, z_at_opt(y_ok), np.zeros(x.size)) is None  # one group: no replicate


def test_chunked_batch_gives_the_trajectories_of_one_batch() -> None:
    """run_terms' chunks (grouped by active term, packed, put back in order) change nothing."""
    from mars_lander_sim.diagnose.candidates import MassError
    from mars_lander_sim.diagnose.simchannels import run_terms

    cfg = rig_config(load_lander_config(), ENV, 5e-5, 5e-4, 0.15, 5e-4)
    cond = LandingConditions(v_x=3.0, v_h=1.0, beta_v_deg=30.0)
    th_f = np.array([[400.0, 2000.0], [0.0, 0.0], [900.0, 0.0], [0.0, 0.0], [0.0, 0.0], [300.0, 500.0], [0.0, 0.0]])
    th_m = np.array([[0.0], [30.0], [0.0], [-20.0], [0.0], [10.0], [0.0]])
    terms = [(StrutFriction, th_f), (MassError, th_m)]
    one = run_terms(cfg, cond, (0.0, 0.0), terms, 7, chunk=0)
    chunked = run_terms(cfg, cond, (0.0, 0.0), terms, 7, chunk=3)
    for key in ("pos", "quat", "stroke", "accel", "pad_force"):
        np.testing.assert_allclose(getattr(chunked.traj, key), getattr(one.traj, key), rtol=0, atol=1e-9)
    np.testing.assert_array_equal(chunked.t_touch, one.t_touch)
    assert [t.theta.shape[0] for t in chunked.terms] == [7, 7]  # the full batch's parameters
    assert np.max(np.abs(one.traj.stroke[0] - one.traj.stroke[4])) > 1e-4  # the terms acted


def test_chunks_group_samples_by_their_active_terms() -> None:
    from mars_lander_sim.diagnose.candidates import MassError
    from mars_lander_sim.diagnose.simchannels import _chunks

    th_f = np.zeros((10, 2))
    th_f[:6] = [500.0, 0.0]
    th_m = np.zeros((10, 1))
    th_m[6:9] = 20.0  # sample 9: every term absent
    out = _chunks([(StrutFriction, th_f), (MassError, th_m)], [th_f, th_m], 10, 4)
    assert sorted(int(i) for _, idx in out for i in idx) == list(range(10))
    assert all(len(idx) <= 4 for _, idx in out)
    on = {tuple(int(i) for i in idx): tuple(o) for o, idx in out}
    assert on[(0, 1, 2)] == (True, False) and on[(3, 4, 5)] == (True, False)  # 6 split evenly
    assert on[(6, 7, 8, 9)] == (False, True)  # the absent sample packed with the next group


def test_diagnosis_snapshot_is_the_stepper_snapshot() -> None:
    from mars_lander_sim.core.stepper import Stepper
    from mars_lander_terrain.surface import PlaneSurface

    cfg = rig_config(load_lander_config(), ENV, 5e-5, 5e-4, 0.2, 5e-4)
    conds = ConditionsBatch.from_conditions([LandingConditions(v_x=3.0, v_h=1.0)] * 2)
    term = StrutFriction(np.array([[400.0, 2000.0], [0.0, 0.0]]), make_context(cfg, (0.0, 0.0), 2))
    st = _stepper_class()(cfg, conds, PlaneSurface(0.0, 0.0), np.zeros((2, 2)), thrusters_on=False,
                          extensions=[term], t_end=cfg.sim.t_end)
    for _ in range(8):  # into the crush: rod angles and shifts non-zero
        st.advance(np.zeros((2, 10)))
    mine, theirs = st._base_snapshot(), Stepper.snapshot(st)
    assert set(mine) == set(theirs)
    for key in theirs:
        np.testing.assert_array_equal(mine[key], theirs[key])
    assert np.max(np.abs(theirs["shift_e"])) > 0.0


def test_local_stage_stops_when_the_gain_is_below_the_noise() -> None:
    """A start stops once two evaluations gained less than sqrt(2 n): its best point is the fit;
    without the rule least_squares goes on to the same optimum."""
    from mars_lander_sim.diagnose.localfit import Problem, run_problems

    rng = np.random.default_rng(2)
    t = np.linspace(0.0, 1.0, 2000)
    data = 3.0 * np.exp(-2.0 * t) + rng.standard_normal(t.size)

    def evaluate(rows: list[tuple[str, np.ndarray]]) -> list[np.ndarray]:
        return [x[0] * np.exp(-x[1] * t) - data for _, x in rows]

    def solve(stop: float | None) -> Problem:
        p = Problem("decay", np.array([1.0, 0.5]), np.array([0.0, 0.0]), np.array([10.0, 10.0]), np.array([1e-3, 1e-3]))
        run_problems([p], evaluate, {"decay": np.array([1.0, 1.0])}, max_nfev=20, stop_gain=stop)
        return p

    fast, full = solve(1.0), solve(None)
    assert fast.stopped and not full.stopped and fast.nfev < full.nfev
    assert fast.x is not None and full.x is not None and fast.z is not None
    assert fast.chi2 == pytest.approx(float(fast.z @ fast.z))
    assert fast.chi2 - full.chi2 < np.sqrt(2 * t.size)  # within the noise of the optimum
    assert fast.chi2 == min(fast.best)


def test_chunks_started_from_the_shared_prefix_give_the_full_runs() -> None:
    """prefix.py: a chunk started from the nominal's state where its terms start to act (a force
    box at 60 ms, friction at first contact) has the trajectory of the run from t = 0."""
    from mars_lander_sim.diagnose import simchannels as sc
    from mars_lander_sim.diagnose.forcescan import ForceBoxes

    cfg = rig_config(load_lander_config(), ENV, 5e-5, 5e-4, 0.15, 5e-4)
    cond = LandingConditions(v_x=3.0, v_h=1.0, beta_v_deg=30.0)
    boxes = np.array([[0.06, 400.0, 0.0], [0.08, 0.0, 400.0], [0.11, 400.0, 0.0], [0.0, 0.0, 0.0]])
    fric = np.array([[0.0, 0.0]] * 3 + [[500.0, 1000.0]])
    terms = [(ForceBoxes, boxes), (StrutFriction, fric)]
    from mars_lander_sim.diagnose import prefix

    full = sc.run_terms(cfg, cond, (0.0, 0.0), terms, 4, chunk=0)
    old, started = sc.PREFIX, []
    real = prefix.start_from

    def spy(nom: Any, st: Any, c: int) -> bool:
        ok = real(nom, st, c)
        started.append((c, ok))
        return ok
    try:
        sc.PREFIX, prefix.start_from = True, spy
        fast = sc.run_terms(cfg, cond, (0.0, 0.0), terms, 4, chunk=2)
        nom = sc._nominal(cfg, cond, (0.0, 0.0))
    finally:
        sc.PREFIX, prefix.start_from = old, real
    assert (120, True) in started  # boxes 1, 2 (60, 80 ms) from the nominal's state at 60 ms
    for key in ("pos", "quat", "vel", "omega", "stroke", "accel", "pad_force", "alpha_e"):
        np.testing.assert_array_equal(getattr(fast.traj, key), getattr(full.traj, key))
    ctx = make_context(cfg, (0.0, 0.0), 4)
    first = prefix.row_starts(nom, [ForceBoxes(boxes, ctx), StrutFriction(fric, ctx)], 4)
    assert list(first[:3]) == [120, 160, 220]  # the boxes' starts, 0.5 ms intervals
    assert 0 < first[3] < 120  # the friction from the first strut motion after contact
    assert prefix.period_start(nom, 130) == 120  # a control period is 20 intervals
    assert np.max(np.abs(full.traj.pos[0] - full.traj.pos[3])) > 1e-4  # the terms acted


def test_slosh_frequency_grid_resolves_the_phase_over_the_record() -> None:
    """grid.frequency_axis: neighbouring frequencies slip by at most PHASE_STEP_CYCLES over the
    mode's effective duration min(T, 1/(2 pi zeta f)); uniform at low f, geometric at high f;
    shape_points uses it for a Hz parameter given the record's duration, the old grid without."""
    from mars_lander_sim.diagnose.candidates import PropellantSlosh
    from mars_lander_sim.diagnose.grid import PHASE_STEP_CYCLES, frequency_axis, shape_points

    p = PropellantSlosh.params[1]
    f = frequency_axis(p, 0.95, 0.05)
    assert f[0] == pytest.approx(p.lo) and f[-1] == pytest.approx(p.hi) and np.all(np.diff(f) > 0)
    t_eff = np.minimum(0.95, 1.0 / (2 * np.pi * 0.05 * f[:-1]))
    assert np.all(np.diff(f) * t_eff <= PHASE_STEP_CYCLES + 1e-9)
    assert np.diff(f)[0] == pytest.approx(PHASE_STEP_CYCLES / 0.95)  # uniform at low frequency
    assert f[-2] / f[-3] == pytest.approx(1 + 2 * np.pi * 0.05 * PHASE_STEP_CYCLES)  # geometric above
    assert len(frequency_axis(p, 2 * 0.95, 0.05)) > len(f)  # a longer record needs a finer grid
    pts, amp = shape_points(PropellantSlosh, 0.95)
    assert amp == [0] and np.allclose([x[1] for x in pts], f)
    assert len(shape_points(PropellantSlosh)[0]) == 16  # without a duration: Param.grid values


def test_strut_friction_is_scored_at_its_work_weighted_crush_speed() -> None:
    """benchmark.crush_scored: F(1 m/s) replaced by F_c + c_v v_w, v_w = sum v^2 / sum |v| of the
    named model's predicted strokes of the answer's leg after touchdown; other keys unchanged."""
    from types import SimpleNamespace

    from mars_lander_sim.diagnose.benchmark import crush_scored, crush_speed, score_one

    t = np.arange(0.0, 1.0, 5e-4)
    S = np.zeros((len(t), 8))
    # leg 2's struts: 0.4 m/s for 50 ms after touchdown (t = 0.1), then 0.1 m/s for 100 ms, then rest
    v = np.where((t >= 0.1) & (t < 0.15), 0.4, np.where((t >= 0.15) & (t < 0.25), 0.1, 0.0))
    S[:, 2] = S[:, 3] = np.cumsum(v) * 5e-4
    S[:, 0] = np.cumsum(np.where((t >= 0.1) & (t < 0.2), 2.0, 0.0)) * 5e-4  # leg 1 crushes fast
    d = SimpleNamespace(best_pred_={"strokes": (t, S)}, alignment_=SimpleNamespace(t_touch_rec=100.1, offset=100.0))
    expect = (0.4 ** 2 * 0.05 + 0.1 ** 2 * 0.1) / (0.4 * 0.05 + 0.1 * 0.1)  # 0.3 m/s
    assert crush_speed(d, [2]) == pytest.approx(expect, rel=0.05)
    assert crush_speed(d, [1, 2]) > 1.0  # leg 1's fast crush dominates the pooled work
    key = {"F_at_1mps": {"F_c": 1.0, "c_v": 1.0}}
    out = crush_scored({"leg": 2}, d, key)
    assert set(out) == {"F_at_crush"} and out["F_at_crush"]["c_v"] == pytest.approx(expect, rel=0.05)
    other = {"d_x": {"d_x": 1.0}}
    assert crush_scored({"leg": 2}, d, other) is other
    assert crush_scored({"leg": 2}, SimpleNamespace(best_pred_=None), key) is key
    # a fit that trades F_c for c_v along F_c + c_v v_w = const: exact at the crush, 50 % off at 1 m/s
    entry = {"bag": "b", "answer": "strut_friction_leg2", "answer_params": {"F_c": 1000.0, "c_v": 2000.0},
             "scored": key, "leg": 2}
    c_v = 2000.0 + 0.5 * 3000.0 / (1.0 - expect)
    fit = {"name": "strut_friction_leg2", "params": {"F_c": 1600.0 - c_v * expect, "c_v": c_v},
           "param_std": {"F_c": 1.0, "c_v": 1.0}, "param_cov": [[1.0, 0.0], [0.0, 1.0]]}
    d2 = SimpleNamespace(**vars(d), ranking_=[fit], verdict_="named", best_=fit, alternatives_=[], ambiguous_=[],
                         residual_reduction=lambda: 0.5, onset_=None, mismatches_=[], sparse_=None)
    row = score_one(entry, d2, None, 1.0)  # type: ignore[arg-type]
    assert row["param_error"] == pytest.approx(0.0, abs=0.02) and row["param_error_key"] == pytest.approx(0.5, rel=0.05)


def test_the_key_s_own_crush_speed_is_preferred_to_the_model_s() -> None:
    """A key written by the corpus holds the truth's own v_w (``crush_speed_mps``, from its
    noiseless strokes): the scoring uses it, not the named model's prediction."""
    from types import SimpleNamespace

    from mars_lander_sim.diagnose.benchmark import crush_scored
    from mars_lander_sim.diagnose.corpus import work_weighted_speed

    t = np.arange(0.0, 1.0, 1e-3)
    S = np.zeros((len(t), 8))
    S[:, 6] = S[:, 7] = np.cumsum(np.where((t >= 0.2) & (t < 0.3), 0.5, 0.0)) * 1e-3  # leg 4 at 0.5 m/s
    assert work_weighted_speed(t, S, 0.2, [4]) == pytest.approx(0.5, rel=0.05)
    assert work_weighted_speed(t, S, 0.2, [1]) is None  # no travel
    key = {"F_at_1mps": {"F_c": 1.0, "c_v": 1.0}}
    d = SimpleNamespace(best_pred_={"strokes": (t, 2.0 * S)}, alignment_=SimpleNamespace(t_touch_rec=0.2, offset=0.0))
    assert crush_scored({"leg": 4, "crush_speed_mps": 0.5}, d, key)["F_at_crush"]["c_v"] == 0.5
    assert crush_scored({"leg": 4}, d, key)["F_at_crush"]["c_v"] == pytest.approx(1.0, rel=0.05)  # older key


def test_second_start_is_taken_in_another_basin_of_the_projection_profile() -> None:
    """grid.profile_minima / other_basin: local minima lowest first; the second start skips the
    first start's own basin (its grid point and neighbours) and takes the best other minimum."""
    from mars_lander_sim.diagnose.grid import other_basin, profile_minima

    chis = [9.0, 7.0, 8.0, 6.5, 3.0, 4.0, 5.0, 2.0, 2.5, 9.0]
    assert profile_minima(chis) == [7, 4, 1]
    prof = [(c, np.array([10.0, f])) for c, f in zip(chis, np.linspace(1.0, 10.0, 10))]
    assert other_basin(prof, 1, np.array([10.0, 8.1]))[1] == pytest.approx(5.0)  # not 7 or 8 (same basin)
    assert other_basin(prof, 1, np.array([10.0, 5.0]))[1] == pytest.approx(8.0)
    assert other_basin(prof[:2], 1, np.array([10.0, 1.0])) is None
    assert other_basin([(c, np.array([f])) for c, f in [(3.0, 1.0), (2.0, 2.0), (1.0, 3.0)]], 0, np.array([3.0])) is None


def test_the_fit_takes_the_record_after_touchdown_for_the_slosh_grid() -> None:
    """Diagnoser._record_after_touchdown: the latest channel sample minus the recording's touchdown (s),
    the T of grid.frequency_axis."""
    from types import SimpleNamespace

    rec = SimpleNamespace(channels={"pose": SimpleNamespace(t=np.array([10.0, 10.5, 11.2])),
                                    "accel": SimpleNamespace(t=np.array([10.0, 11.4]))})
    d = SimpleNamespace(recording_=rec, alignment_=SimpleNamespace(t_touch_rec=10.45))
    assert Diagnoser._record_after_touchdown(d) == pytest.approx(0.95)  # type: ignore[arg-type]
