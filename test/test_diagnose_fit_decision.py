"""Fast tests of the decision (decide.py, acceptance.py) on toy residual vectors (issue 16, session 6):
a signal made worse in sample is judged with the touchdown conditions re-estimated within their
uncertainty, and the rivals' channel hold-out is re-simulated, not linearised."""
from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import Param
from mars_lander_sim.diagnose.acceptance import channel_cv, conditions_adjusted, worse_signals


class _Quad:
    """A one-parameter toy candidate."""

    name = "quad"
    params = (Param("a", "1", -10.0, 10.0, 1.0),)


def _fake(z0: np.ndarray, labels: list[tuple[str, str]], U: np.ndarray, simulate: Any = None) -> Any:
    """The attributes the decision reads, over a toy 'simulator' simulate(theta) -> z."""
    return SimpleNamespace(_zsignals=lambda: labels, _z_nominal=z0, _zbasis=lambda: U, library_={"quad": _Quad},
                           _batch_z=lambda rows: [simulate(np.asarray(th, dtype=float)) for _n, th in rows])


def test_conditions_adjusted_residual_is_the_woodbury_split() -> None:
    """z^T (I + U U^T)^-1 z = r^T r + eta^T eta with r = z - U eta; a residual the basis spans
    (a 1-sigma condition error, 10 times over) is removed but for the prior's shrinkage."""
    rng = np.random.default_rng(1)
    n, m = 600, 4
    U = rng.normal(size=(n, m)) * 0.2
    z = rng.normal(size=n) + U @ np.array([10.0, -5.0, 0.0, 3.0])
    r = conditions_adjusted(z, U)
    eta = np.linalg.solve(np.eye(m) + U.T @ U, U.T @ z)
    assert np.allclose(r, z - U @ eta)
    assert np.isclose(z @ np.linalg.solve(np.eye(n) + U @ U.T, z), r @ r + eta @ eta)
    assert r @ r < 0.5 * (z @ z) and abs(r @ r - n) < 5 * np.sqrt(2 * n)
    assert np.array_equal(conditions_adjusted(z, np.zeros((n, 0))), z)


def test_a_signal_made_worse_is_rejected_unless_the_conditions_account_for_it() -> None:
    """Check 1 (acceptance.worse_signals), the session-5 regression: a term that makes a signal
    worse than the nominal in sample by less than 3 noise floors of RMS was passed. Now the rise is
    judged again with the conditions re-estimated within their uncertainty (the basis U): a rise the
    conditions' error explains (a true CoM offset makes the pose worse until the attitude is
    re-estimated: benchmark seed 4 rec_003) passes; one they cannot explain (the tether snag's
    strokes, named com_offset) is rejected, though its RMS rises by only 2 floors."""
    rng = np.random.default_rng(7)
    n = 800
    labels = [("pose", "h_m")] * n + [("strokes", "stroke_1_1")] * n
    t = np.linspace(0.0, 1.0, n)
    u = np.concatenate([np.sin(3.0 * t), np.zeros(n)])       # a condition's 1-sigma response: the pose only
    U = u[:, None]
    noise = rng.normal(size=2 * n)
    z0 = noise.copy()
    # (1) the term's residual on the pose = noise + 2 units of the condition's response: an
    # RMS rise of ~1.4 floors, a chi^2 rise of ~1600 (> 5 sqrt(2 n) = 200), spanned by U
    z_cond = noise + 2.0 * u
    assert (z_cond[:n] @ z_cond[:n]) - (z0[:n] @ z0[:n]) > 5 * np.sqrt(2 * n)
    assert worse_signals(_fake(z0, labels, U), z_cond) == []
    # (2) the same rise in a shape no condition makes (a step): rejected, by the adjusted rule
    z_form = noise + 2.0 * np.concatenate([(t > 0.5) * 1.4, np.zeros(n)])
    w = worse_signals(_fake(z0, labels, U), z_form)
    assert [x["signal"] for x in w] == ["h_m"] and w[0]["rule"] == "conditions re-estimated"
    assert np.sqrt(w[0]["chi2_term"] / n) - np.sqrt(w[0]["chi2_nominal"] / n) < 3.0  # below the old RMS rule
    # (3) a signal the term improves is never "worse", whatever the adjustment does
    z_better = noise * 0.9
    assert worse_signals(_fake(z0, labels, U), z_better) == []


def test_channel_hold_out_is_resimulated_where_the_linearisation_fails() -> None:
    """acceptance.channel_cv: the step fitted without a channel is re-simulated (and clipped to the
    bounds). A toy with a saturating channel s (z = tanh(0.5) - tanh(a)) and a biased linear one l
    (its own optimum a = 3): at the joint fit a = 2.9 the saturating channel alone asks for a huge
    step, whose linearised prediction of l has nothing to do with the model's own."""
    rng = np.random.default_rng(3)
    n = 400
    labels = [("l", "x")] * n + [("s", "x")] * n
    nl, ns = rng.normal(size=n) * 0.1, rng.normal(size=n) * 0.1

    def simulate(th: np.ndarray) -> np.ndarray:
        a = float(th[0])
        return np.concatenate([3.0 + nl - a, np.tanh(0.5) + ns - np.tanh(a)])

    th = np.array([2.9])
    z = simulate(th)
    h = 1e-5
    J = ((simulate(th + h) - z) / h)[:, None]
    d = _fake(simulate(np.zeros(1)), labels, np.zeros((2 * n, 0)), simulate)
    (cv,) = channel_cv(d, [("quad", th, J, z)])
    chan = np.array([c for c, _ in labels])
    expect = lin = 0.0
    for c in ("l", "s"):
        keep = chan != c
        step = -np.linalg.lstsq(J[keep], z[keep], rcond=None)[0]
        zh = simulate(np.clip(th + step, -10.0, 10.0))
        expect += float(zh[~keep] @ zh[~keep])
        zl = z[~keep] + J[~keep] @ step
        lin += float(zl @ zl)
    assert np.isclose(cv, expect)
    assert abs(lin - cv) > 0.5 * cv  # the linearised hold-out is far off: it is not what is used


# ---------------------------------------------------------------- session 8: the state hold-out, the bases
class _Strut:
    """A toy strut term: a constant force F along every strut (N), + resists compression."""

    name = "toy_strut"
    params = (Param("F", "N", 0.0, 5000.0, 500.0),)

    def __init__(self, theta: np.ndarray, ctx: Any = None) -> None:
        self.theta = np.atleast_2d(np.asarray(theta, dtype=float))

    def strut_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        return self.theta[:, 0][:, None, None] * np.ones_like(np.asarray(s["stroke"], dtype=float))


def _toy_state_diag(a_low: float, a_high: float, seed: int = 3) -> tuple[Any, np.ndarray, Any]:
    """A fake Diagnoser whose residual is linear in the strut force's parts over the stroke bins of
    stateholdout (edges -1, SPLITS_M, 1 m): the recording holds a_low of each part below the third
    split (6 mm) and a_high of each part above it, the term all of them. Returns (d, z_term, run)."""
    from mars_lander_sim.diagnose.stateholdout import SPLITS_M

    rng = np.random.default_rng(seed)
    n = 3000
    t = np.arange(n) * 1e-3
    edges = [-1.0, *SPLITS_M, 1.0]
    g = [8.0 * np.sin(2 * np.pi * (t - 0.07 * k) * (1.5 + k)) * np.exp(-t / (0.3 + 0.1 * k)) for k in range(len(edges) - 1)]
    a = [a_low if k < 3 else a_high for k in range(len(g))]
    z0 = -sum(ak * gk for ak, gk in zip(a, g)) + rng.normal(size=n)  # recording minus the nominal model
    z_term = z0 + sum(g)

    def batch(rows: list[tuple[str, np.ndarray]]) -> list[np.ndarray]:
        return [z_term - g[edges.index(float(th[-2]))] for _name, th in rows]  # the term without one bin

    d = SimpleNamespace(library_={"toy_strut": _Strut}, _batch_z=batch, _zbasis=lambda: np.zeros((n, 0)),
                        _zblocks=lambda: np.floor(t / 0.05))
    run = SimpleNamespace(traj=SimpleNamespace(stroke=[np.full((10, 4, 2), 0.03)]))
    return d, z_term, run


def test_state_holdout_rejects_a_force_absent_below_a_stroke_and_keeps_a_right_one() -> None:
    """Check 5 (stateholdout.stroke_holdout): a term whose force the recording holds only above a
    stroke (a binding: a_low = 0) fails on the split where the low part is measured; the same term
    held by the recording over the whole stroke (a_low = a_high = 1) passes, and so does a right
    term of the wrong size over part of the range (a_low = 0.7: a Stribeck friction's low-speed
    rise against a Coulomb fit, measured 0.65-1.29 on the library's recordings)."""
    from mars_lander_sim.diagnose.stateholdout import SPLITS_M, stroke_holdout

    d, zt, run = _toy_state_diag(0.0, 1.0)
    out = stroke_holdout(d, "toy_strut", np.array([1000.0]), zt, run)
    assert not out["ok"] and "below" in out["why"]
    sp = {s["D_s_m"]: s for s in out["splits"]}[SPLITS_M[2]]
    assert sp["failed"] == ["below"] and abs(sp["a"][0]) < 0.1 and abs(sp["a"][1] - 1.0) < 0.1
    assert all(abs(s["a"][0]) < 0.1 for s in out["splits"][:3])  # every split under the binding
    for a_low in (1.0, 0.7):
        d, zt, run = _toy_state_diag(a_low, 1.0)
        out = stroke_holdout(d, "toy_strut", np.array([1000.0]), zt, run)
        assert out["ok"], out
    # a term that never reaches the splits cannot be judged in stroke
    d, zt, run = _toy_state_diag(0.0, 1.0)
    run.traj.stroke = [np.full((10, 4, 2), 0.001)]
    assert stroke_holdout(d, "toy_strut", np.array([1000.0]), zt, run)["ok"]


def test_state_holdout_bin_removes_the_force_over_its_stroke_range_only() -> None:
    """stateholdout.bin_class: the term without its force over [D_lo, D_hi) (0.5 mm ramps), per
    strut by its own stroke; elsewhere the term's own force."""
    from mars_lander_sim.diagnose.stateholdout import bin_class

    bc = bin_class(_Strut)  # type: ignore[arg-type]
    D = np.linspace(0.0, 0.0155, 32).reshape(1, 4, 8)[:, :, :2]
    F = bc(np.array([[800.0, 0.004, 0.008]])).strut_force(0.0, {"stroke": D})
    inside = (D >= 0.00425) & (D <= 0.00775)
    outside = (D <= 0.00375) | (D >= 0.00825)
    assert np.all(F[inside] == 0.0) and np.allclose(F[outside], 800.0)


def test_stroke_window_force_acts_in_its_window_on_its_leg_only() -> None:
    """sensors.StrokeWindowForce: F_w tanh(v / v_e) inside [D_lo, D_hi] (0.5 mm edges), zero outside
    it and on the other legs; its sign follows the strut's motion."""
    from mars_lander_sim.diagnose.sensors import StrokeWindowForce

    term = StrokeWindowForce(np.array([[1000.0, 0.004, 0.007, 2.0]]), SimpleNamespace(n_samples=1))  # type: ignore[arg-type]
    D1 = np.array([0.002, 0.0055, 0.009, 0.0055, 0.0055, 0.0055, 0.0055, 0.0055]).reshape(1, 4, 2)
    term.strut_force(0.0, {"stroke": D1 - 1e-3})
    F = term.strut_force(0.01, {"stroke": D1})  # compressing at 0.1 m/s: tanh(20) = 1
    assert np.allclose(F[0, 1], [0.0, 1000.0])  # leg 2: 9 mm is outside, 5.5 mm inside the window
    assert np.allclose(F[0, 0], 0.0) and np.allclose(F[0, 2:], 0.0)  # the other legs, also at 5.5 mm
    F = term.strut_force(0.02, {"stroke": D1 - 1e-3})  # extending: the force turns
    assert F[0, 1, 1] < -900.0


def test_accel_delay_and_cross_axis_bases() -> None:
    """sensors.AccelDelay reads f(t - tau) (on a ramp: f - tau slope); AccelCrossAxis adds m_ij f_j;
    neither touches another channel."""
    from mars_lander_sim.diagnose.sensors import AccelCrossAxis, AccelDelay

    t = np.arange(0.0, 0.1, 5e-4)
    f = np.column_stack([2.0 * t, -3.0 * t, 9.0 + 100.0 * t])
    out = AccelDelay(np.array([[0.004]]), SimpleNamespace(n_samples=1)).sensor("accel", t, {"f": f}, 0, 0.0)["f"]  # type: ignore[arg-type]
    assert np.allclose(out[20:], f[20:] - 0.004 * np.array([2.0, -3.0, 100.0]))
    th = np.zeros((1, 6))
    th[0, 1] = 0.03  # m_xz: f_x reads + 0.03 f_z
    g = AccelCrossAxis(th, SimpleNamespace(n_samples=1)).sensor("accel", t, {"f": f}, 0, 0.0)["f"]  # type: ignore[arg-type]
    assert np.allclose(g[:, 0], f[:, 0] + 0.03 * f[:, 2]) and np.allclose(g[:, 1:], f[:, 1:])
    raw = {"stroke": np.zeros((3, 8))}
    assert AccelDelay(np.array([[0.004]]), SimpleNamespace(n_samples=1)).sensor("strokes", t[:3], raw, 0, 0.0) is raw  # type: ignore[arg-type]


def _sensor_diag(z0: np.ndarray, cols: dict[str, np.ndarray], labels: list[tuple[str, str]]) -> Any:
    """A fake Diagnoser for propose.propose_sensor: the sensor bases' residuals given per class name
    (the response at each basis' scale = the column), every other one zero."""
    def batch(rows: list[tuple[str, np.ndarray]]) -> list[np.ndarray]:
        out = []
        for name, th in rows:
            key = f"{name}:{int(np.flatnonzero(np.asarray(th))[0])}" if np.any(th) else name
            out.append(z0 + cols.get(key, np.zeros_like(z0)))
        return out
    t = np.repeat(np.arange(len(z0) // 3) * 1e-3, 3)
    return SimpleNamespace(_zsignals=lambda: labels, _z_nominal=z0, library_={}, _batch_z=batch,
                           _zblocks=lambda: np.floor(t / 0.05))


def test_sensor_proposal_finds_a_delay_and_not_noise() -> None:
    """propose.propose_sensor: an accelerometer residual that is a delay's response (-tau df/dt, here
    a given column) plus noise is proposed as a delay of the right size, scored by held-out time
    blocks; pure noise is not proposed ("nothing sensible found")."""
    from mars_lander_sim.diagnose.propose import propose_sensor

    rng = np.random.default_rng(5)
    T = 1500
    labels = [("accel", a) for _ in range(T) for a in ("f_x", "f_y", "f_z")]
    tt = np.arange(T) * 1e-3
    dfdt = np.column_stack([np.sin(2 * np.pi * 7 * tt), np.cos(2 * np.pi * 5 * tt), np.sin(2 * np.pi * 3 * tt + 1)]) * np.exp(-tt / 0.3)[:, None]
    col = (20.0 * dfdt).ravel()           # the response of a 2 ms delay, in noise units
    z0 = -2.0 * col + rng.normal(size=3 * T)   # the recording reads 4 ms late: twice the basis' scale
    out = propose_sensor(_sensor_diag(z0, {"accel_delay_basis:0": col}, labels))
    assert out["status"] == "proposed" and out["share_out_of_sample"] > 0.9
    assert out["terms"][0]["class"] == "accel_delay_basis" and abs(out["terms"][0]["weight"] - 0.004) < 0.0005
    noise = propose_sensor(_sensor_diag(rng.normal(size=3 * T) * 1.2, {"accel_delay_basis:0": col}, labels))
    assert noise["status"] != "proposed"


def test_check6_a_term_within_2_sigma_of_absent_on_every_parameter_is_not_significant() -> None:
    """significance(): the largest |theta - null| / std over the amplitude parameters; 1.36 (the
    hard-pan recording named com_offset) is below the 2-sigma level; a slosh whose frequency is 2.5
    sigma from its 3 Hz placeholder but whose mass is 0.5 sigma from 0 is not significant (session
    16: the frequency is a shape parameter, ``grid``; seed 69 rec_003's slam was named so), while a
    term without shape parameters is judged on all of them; no finite std gives None (not judged)."""
    from types import SimpleNamespace as NS

    import pytest

    from mars_lander_sim.diagnose.decide import SIGNIFICANCE_Z, significance

    cls = NS(params=(NS(name="d_x", null=0.0), NS(name="d_y", null=0.0)))
    best = {"params": {"d_x": -0.0063764, "d_y": 0.0048580}, "param_std": {"d_x": 0.0056950, "d_y": 0.0035614}}
    assert significance(best, cls) == pytest.approx(1.364, abs=1e-3) and significance(best, cls) < SIGNIFICANCE_Z
    slosh = NS(params=(NS(name="m_s", null=0.0, grid=0), NS(name="f_s", null=3.0, grid=16)))
    b2 = {"params": {"m_s": 10.0, "f_s": 3.5}, "param_std": {"m_s": 20.0, "f_s": 0.2}}
    assert significance(b2, slosh) == pytest.approx(0.5)
    b3 = {"params": {"m_s": 60.0, "f_s": 3.5}, "param_std": {"m_s": 20.0, "f_s": 0.2}}
    assert significance(b3, slosh) == pytest.approx(3.0)
    no_shape = NS(params=(NS(name="a", null=0.0), NS(name="b", null=3.0)))
    assert significance(b2 | {"params": {"a": 10.0, "b": 3.5}, "param_std": {"a": 20.0, "b": 0.2}}, no_shape) == pytest.approx(2.5)
    assert significance({"params": {"d_x": 1.0, "d_y": 1.0}, "param_std": {"d_x": float("nan"), "d_y": 0.0}}, cls) is None
