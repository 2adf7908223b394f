"""Fast tests of the force scan's vertical axis (forcevert.py, issue 16, session 16): the vertical
template's shape, the k-direction box sums, the calibrated vertical floor in config, the vertical
rival, and the development effects' force (test/outside_dev_effects16.py)."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from mars_lander_sim.core.extensions.plugins import SimContext
from mars_lander_sim.diagnose import forcescan as fs
from mars_lander_sim.diagnose import forcevert as fv
from mars_lander_sim.diagnose.boxpropose import EDGE_S, BodyForceBoxTerm


def _wrench(rows: np.ndarray, t: float) -> np.ndarray:
    """World force (N, 3) of BodyForceBoxTerm rows at time t (s)."""
    term = BodyForceBoxTerm(rows, SimContext(g=3.71, mass=800.0, normal=np.array([0.0, 0.0, 1.0]), n_samples=len(rows)))
    return term.body_wrench(t, {})[0]


def test_vertical_elements_sum_to_a_box_with_the_horizontal_impulse() -> None:
    from mars_lander_sim.diagnose import fastlaws

    assert fv.EDGE_S == EDGE_S == fastlaws._EDGE_S and fv.VerticalBoxes.fast_law == "body_box"
    assert [p.name for p in fv.VerticalBoxes.params] == [p.name for p in BodyForceBoxTerm.params]
    rows = fv.template_rows_z(0.007)
    ctx = SimContext(g=3.71, mass=800.0, normal=np.array([0.0, 0.0, 1.0]), n_samples=len(rows))
    assert np.array_equal(fv.VerticalBoxes(rows, ctx).body_wrench(0.05, {})[0], _wrench(rows, 0.05))
    starts = fv.element_starts(rows)
    assert rows.shape == (int(round((fv.SPAN_Z_S + fs.ELEM_S) / fs.ELEM_S)), 8)
    assert np.allclose(np.diff(starts), fs.ELEM_S) and np.isclose(starts[0], 0.007 - fs.ELEM_S)
    t = np.arange(starts[3] - 0.01, starts[9] + 0.02, 2.5e-4)
    F = np.array([_wrench(rows[3:8], tt) for tt in t])                       # (T, 5, 3): elements 3..7
    assert np.all(F[..., :2] == 0.0)                                          # vertical only
    total = F[..., 2].sum(axis=1)
    inner = (t >= starts[3] + 0.0025) & (t <= starts[8] - 0.0025)
    assert np.allclose(total[inner], fs.ELEM_N)                               # consecutive trapezoids: flat
    impulse = F[..., 2].sum(axis=0) * 2.5e-4                                  # per element, N s
    assert np.allclose(impulse, fs.ELEM_N * fs.ELEM_S, rtol=2e-2)             # the horizontal element's impulse


@pytest.mark.parametrize("k", [1, 2, 3])
def test_box_estimates_are_the_least_squares_force_of_the_summed_elements(k: int) -> None:
    rng = np.random.default_rng(k)
    E, n = 12, 80
    Hs = rng.normal(size=(n, E, k))                                           # whitened responses (Sigma = I)
    r = rng.normal(size=n)
    b = np.einsum("nek,n->ek", Hs, r)
    G = np.einsum("nek,nfl->ekfl", Hs, Hs)
    F, V = fs.box_estimates(b, G, 2, 5)
    for a, L in ((0, 2), (3, 5), (7, 4)):
        X = Hs[:, a:a + L, :].sum(axis=1)                                     # (n, k)
        Fls = np.linalg.lstsq(X, r, rcond=None)[0]
        assert np.allclose(F[a, L], Fls)
        assert np.allclose(V[a, L], np.linalg.inv(X.T @ X))
    assert np.all(np.isnan(F[:, 1])) and np.all(np.isnan(F[E - 1, 2]))       # too short; past the end
    q = fs.box_q(F, V, np.full(F.shape[:2], 0.5))
    Fa, Va = F[3, 5], V[3, 5]
    assert np.isclose(q[3, 5], Fa @ np.linalg.solve(Va + 0.5 * np.eye(k), Fa))


def test_element_stats_of_one_axis_match_the_direct_sums() -> None:
    rng = np.random.default_rng(3)
    from mars_lander_sim.diagnose.detect import SignalSeries

    t = np.arange(0.0, 0.2, 1e-3)
    ser = [SignalSeries("accel", "f_z", t, rng.normal(size=t.size), np.full(t.size, 0.09), np.zeros((t.size, 1)))]
    H = [{"accel": rng.normal(size=(t.size, 1))} for _ in range(6)]
    b, G = fs.element_stats(ser, H, {"accel": t}, {"accel": ("f_z",)}, axes=1)
    Hs = np.column_stack([h["accel"][:, 0] for h in H])
    assert b.shape == (6, 1) and G.shape == (6, 1, 6, 1)
    assert np.allclose(b[:, 0], Hs.T @ ser[0].r / 0.09)
    assert np.allclose(G[:, 0, :, 0], Hs.T @ Hs / 0.09)


def test_floor_variance_is_per_axis_for_any_number_of_axes() -> None:
    rng = np.random.default_rng(5)
    for k in (1, 2):
        est = [(rng.normal(0.0, 30.0, size=(4, 3, k)), np.zeros((4, 3, k, k))) for _ in range(400)]
        s2 = fs.floor_variance(est, smooth=0)
        assert np.allclose(s2, 900.0, rtol=0.15)


def test_the_shipped_floor_has_a_calibrated_vertical_branch() -> None:
    null = fs.load_null()
    assert null.threshold_z is not None and null.threshold_z > 0
    assert null.span_z_s == pytest.approx(fv.SPAN_Z_S)
    assert len(null.s2_z) == len(fv.template_rows_z(0.0))
    s2z, s2 = null.table(vertical=True), null.table()
    assert s2z.shape[1] == s2.shape[1] and np.all(np.isfinite(s2z[:, null.min_len][:-1]))
    assert "calibrate_forcescan.py fit-z" in null.calibration_z
    assert np.nanmin(s2z) >= 0.0 and null.threshold_z > 3.0  # a floor of variances; above a 3-sigma Z


def test_vertical_rival_only_for_the_vertical_branch() -> None:
    rng = np.random.default_rng(7)
    n, E = 50, 8
    z0 = rng.normal(size=n)
    zk = [z0 + rng.normal(size=n) for _ in range(E)]
    t_el = 10.0 + fs.ELEM_S * np.arange(E)
    d = SimpleNamespace(_z_nominal=z0, force_templates_zv_=(zk, t_el, fs.ELEM_N),
                        force_scan_={"branch": "all", "detected": True, "box_s": [t_el[2], t_el[5]]})
    assert fv.box_rival(d) is None
    d.force_scan_["branch"] = "vertical"
    F, z, J = fv.box_rival(d)  # type: ignore[misc]
    col = sum(zk[e] - z0 for e in (2, 3, 4)) / fs.ELEM_N
    assert np.allclose(J[:, 0], col)
    assert np.isclose(F[0], -(col @ z0) / (col @ col))
    assert np.allclose(z, z0 + col * F[0])
    from mars_lander_sim.diagnose.acceptance import box_rival
    assert box_rival(d) is not None  # the acceptance's rival is the vertical one for that branch


def test_development_effects_push_along_world_z_only() -> None:
    from outside_dev_effects16 import VertFromContact, VertSlamBox, VertSlamSine

    ctx = SimContext(g=3.71, mass=800.0, normal=np.array([0.0, 0.0, 1.0]), n_samples=2)
    for cls in (VertSlamSine, VertSlamBox, VertFromContact):
        th = np.array([[-1200.0, 0.1, 0.05], [0.0, 0.1, 0.05]])
        eff = cls(th, ctx)
        touch = {"pad_force": np.tile([0.0, 0.0, 100.0], (2, 4, 1)), "quat": np.tile([0, 0, 0, 1.0], (2, 1))}
        F0, _ = eff.body_wrench(1.0, touch)                                   # touchdown at 1.0 s
        assert np.all(F0 == 0.0)
        F, M = eff.body_wrench(1.125, touch)                                  # mid-effect
        assert np.all(M == 0.0) and np.all(F[:, :2] == 0.0)
        assert F[0, 2] == pytest.approx(-1200.0) and F[1, 2] == 0.0
        assert np.all(eff.body_wrench(1.2, touch)[0] == 0.0)                  # over after T
    rng = np.random.default_rng(0)
    draws = np.array([VertSlamSine.draw(rng) for _ in range(200)])
    assert np.all((np.abs(draws[:, 0]) >= 500) & (np.abs(draws[:, 0]) <= 2500)) and (draws[:, 0] < 0).any()
    assert np.all((draws[:, 1] >= 0.08) & (draws[:, 1] <= 0.40)) and np.all((draws[:, 2] >= 0.03) & (draws[:, 2] <= 0.12))
    assert np.all(np.array([VertFromContact.draw(rng) for _ in range(50)])[:, 1] <= 0.01)
