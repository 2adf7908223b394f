"""Session 11 (lib11): the naming window told by channel, the joint-form polish, the whitener's
inverse (docs/diagnose.md, "Session 11: the library misses and the leg of a small gear change").
Synthetic inputs, no simulation."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from mars_lander_sim.core.extensions.plugins import Param
from mars_lander_sim.diagnose import acceptance, decide, zvector
from mars_lander_sim.diagnose.acceptance import JointWhitener
from mars_lander_sim.diagnose.locate import SignalMismatch


def _whitener(n: int, m: int, seed: int = 0) -> JointWhitener:
    rng = np.random.default_rng(seed)
    jw = JointWhitener.__new__(JointWhitener)
    V = rng.normal(size=(n, m)) * 3.0
    Q, S, _ = np.linalg.svd(V, full_matrices=False)
    jw.w = 1.0 + rng.uniform(0.0, 4.0, size=n)
    jw.Q, jw.f = Q, 1.0 / np.sqrt(1.0 + S ** 2) - 1.0
    return jw


def test_unwhite_inverts_white_for_vectors_and_jacobians() -> None:
    jw = _whitener(200, 7)
    rng = np.random.default_rng(1)
    z = rng.normal(size=200)
    J = rng.normal(size=(200, 3))
    assert np.allclose(jw.unwhite(jw.white(z)), z, atol=1e-10)
    assert np.allclose(jw.unwhite(jw.white(J)), J, atol=1e-10)
    assert not np.allclose(jw.white(z), z)  # the whitening is not the identity here


def _fake_d(mismatches: list[SignalMismatch]) -> SimpleNamespace:
    t = np.arange(0.0, 1.0, 0.01)
    chans = {"accel": ("f_x", "f_y", "f_z"), "pose": ("x", "y"), "strokes": ("stroke_1_1", "stroke_1_2")}
    rec = SimpleNamespace(channels={k: SimpleNamespace(t=t) for k in chans},
                          profile=SimpleNamespace(channels={k: SimpleNamespace(signals=v) for k, v in chans.items()}))
    return SimpleNamespace(recording_=rec, residuals_before_={k: None for k in chans},
                           alignment_=SimpleNamespace(t_touch_rec=0.2), mismatches_=mismatches)


def test_window_mask_keeps_scan_flagged_body_signals_that_carry_a_pad_leg() -> None:
    pose = SignalMismatch("pose", "x", 0.4, 0.9, 50.0, 0.0, 3, source="scan")  # leg from the pad template
    acc = SignalMismatch("accel", "f_y", 0.45, 0.9, 57.0, 0.0, 3, source="scan")
    stroke = SignalMismatch("strokes", "stroke_1_2", 0.3, 0.9, 60.0, 0.0, 1, source="scan")
    win = SignalMismatch("strokes", "stroke_1_1", 0.3, 0.5, 20.0, 3.0, 1, source="window")
    d = _fake_d([pose, acc, stroke, win])
    m = zvector.window_mask(d)
    t = np.arange(0.0, 1.0, 0.01)
    t = t[t >= 0.19]
    grid = {k: m_.reshape(len(t), -1) for k, m_ in zip(("accel", "pose", "strokes"), np.split(m, np.cumsum([3 * len(t), 2 * len(t)])))}
    assert grid["pose"][:, 0].sum() == ((t >= 0.4) & (t <= 0.9)).sum() > 0
    assert grid["accel"][:, 1].sum() == ((t >= 0.45) & (t <= 0.9)).sum()
    assert grid["strokes"][:, 1].sum() == 0  # a leg's strokes only the box scan flagged: out
    assert grid["strokes"][:, 0].sum() == ((t >= 0.3) & (t <= 0.5)).sum()
    # (the old rule, a leg on a scan-flagged signal, dropped the pose and accelerometer entirely)


def test_floor_hides_only_without_a_diagonal_excess() -> None:
    mask = np.zeros(100, dtype=bool)
    mask[10:60] = True
    d = SimpleNamespace(_z_nominal=np.full(100, 0.5))
    assert decide.floor_hides(d, mask)
    d._z_nominal = np.full(100, 1.5)
    assert not decide.floor_hides(d, mask)
    assert not decide.floor_hides(d, np.zeros(100, dtype=bool))  # no window: nothing to judge


class _Lin:
    name = "lin"
    params = (Param("a", "1", -10.0, 10.0, 1.0), Param("b", "1", -10.0, 10.0, 1.0))


def test_joint_refine_moves_a_fit_to_the_joint_optimum(monkeypatch: pytest.MonkeyPatch) -> None:
    """A linear residual z(theta) = y - H theta whose large part lies in the whitener's basis: the
    diagonal optimum and the joint (GLS) optimum differ; joint_refine must reach the latter."""
    n = 300
    jw = _whitener(n, 4, seed=3)
    rng = np.random.default_rng(4)
    H = rng.normal(size=(n, 2))
    theta_true = np.array([1.2, -0.7])
    y = H @ theta_true + jw.unwhite(rng.normal(size=n)) * 0.2
    y += 5.0 * (jw.Q @ np.array([3.0, -2.0, 1.0, 2.5])) / jw.w  # structure the joint form discounts

    def batch_z(rows: list[tuple[str, np.ndarray]]) -> list[np.ndarray]:
        return [y - H @ np.asarray(th, dtype=float) for _nm, th in rows]

    x_diag = np.linalg.lstsq(H, y, rcond=None)[0]
    Hw, yw = jw.white(H), jw.white(y)
    x_joint = np.linalg.lstsq(Hw, yw, rcond=None)[0]
    assert np.linalg.norm(x_diag - x_joint) > 0.05  # the two metrics disagree on this problem
    z_d = batch_z([("lin", x_diag)])[0]
    d = SimpleNamespace(
        ranking_=[{"name": "lin", "refined": True, "chi2": float(z_d @ z_d), "params": {"a": x_diag[0], "b": x_diag[1]}}],
        fit_state_={"lin": object()}, library_={"lin": _Lin}, n_resid_=n, _batch_z=batch_z,
        _z_nominal=np.zeros(n), _zblocks=lambda: np.repeat(np.arange(10), n // 10), _zbasis=lambda: np.zeros((n, 0)))
    monkeypatch.setattr(acceptance, "JointWhitener", lambda _d: jw)
    monkeypatch.setattr(zvector, "zgroups", lambda _d: np.repeat(np.arange(3), n // 3))
    mask = np.zeros(n, dtype=bool)
    mask[:50] = True
    assert decide.joint_refine(d, mask) == ["lin"]
    r = d.ranking_[0]
    got = np.array([r["params"]["a"], r["params"]["b"]])
    assert np.linalg.norm(got - x_joint) < 0.1 * np.linalg.norm(x_diag - x_joint)
    assert r["fit_metric"] == "joint" and r["chi2_joint"] <= float(jw.white(z_d) @ jw.white(z_d))
    assert np.isclose(r["chi2"], float(batch_z([("lin", got)])[0] @ batch_z([("lin", got)])[0]))
    assert np.all(np.isfinite(list(r["param_std"].values())))
    # where the diagonal form sees an excess the fits are left alone
    d._z_nominal = np.full(n, 3.0)
    assert decide.joint_refine(d, mask) == []


def test_channel_cv_profiles_the_touchdown_conditions() -> None:
    """A right linear model whose data carry a conditions error (a column of the basis U, shared by
    every channel): fitted on two channels without the conditions the parameters absorb it and the
    third channel is predicted badly; with them profiled in the training fit the parameters stay
    near the truth and the held-out channels are predicted about as the true parameters predict them."""
    rng = np.random.default_rng(7)
    n_c = 200
    chans = ["accel"] * n_c + ["pose"] * n_c + ["strokes"] * n_c
    n = len(chans)
    H = rng.normal(size=(n, 2))
    H[:n_c] *= 0.1  # the accelerometer hardly sees the term
    u = rng.normal(size=(n, 1))
    u[: 2 * n_c] += 3.0 * H[: 2 * n_c, :1]  # on two channels the conditions look like the term
    theta_true = np.array([0.8, -0.5])
    y = H @ theta_true + 4.0 * u[:, 0] + rng.normal(size=n)

    def batch_z(rows: list[tuple[str, np.ndarray]]) -> list[np.ndarray]:
        return [y - H @ np.asarray(th, dtype=float) for _nm, th in rows]

    x_fit = np.linalg.lstsq(H, y, rcond=None)[0]
    z = batch_z([("lin", x_fit)])[0]
    d = SimpleNamespace(_zsignals=lambda: [(c, "s") for c in chans], _zbasis=lambda: u, library_={"lin": _Lin},
                        _batch_z=batch_z)
    got = acceptance.channel_cv(d, [("lin", x_fit, -H, z)])[0]
    plain = 0.0
    for c in ("accel", "pose", "strokes"):
        keep = np.array(chans) != c
        th = x_fit + np.linalg.lstsq(H[keep], z[keep], rcond=None)[0]
        r = (y - H @ th)[~keep]
        plain += float(r @ r)
    oracle = float((y - H @ theta_true) @ (y - H @ theta_true))  # the true parameters on every channel
    assert got < 1.1 * oracle < plain  # profiled: about the truth's; without: the absorbed conditions' error


class _One:
    name = "one"
    params = (Param("a", "1", -10.0, 10.0, 1.0),)


def test_joint_order_moves_a_refined_term_over_an_unrefined_grid_point(monkeypatch: pytest.MonkeyPatch) -> None:
    """Where the floor hides the mismatch and the diagonal best was never refined, the refined term
    of lowest joint chi^2 leads only when it beats the grid point by more than 5 sqrt(2 n)."""
    n = 400
    rng = np.random.default_rng(9)
    ident = SimpleNamespace(white=lambda z: z)
    monkeypatch.setattr(decide, "JointWhitener", lambda _d: ident)
    monkeypatch.setattr(decide, "floor_hides", lambda _d, _m: True)
    monkeypatch.setattr(zvector, "window_mask", lambda _d: np.ones(n, dtype=bool))
    z_grid = rng.normal(size=n) * 3.0  # the unrefined grid point: chi^2 ~ 9 n
    for z_ref, moves in ((rng.normal(size=n), True), (0.99 * z_grid, False)):  # 9 n better / within the spread
        st = SimpleNamespace(z=z_ref, J=rng.normal(size=(n, 1)) * 1e-3, x=np.zeros(1))
        grid = {"name": "grid", "refined": False, "chi2": 1.0, "params": {"a": 0.5}}
        ref = {"name": "one", "refined": True, "chi2": 2.0, "params": {"a": 0.0}}
        d = SimpleNamespace(ranking_=[grid, ref], fit_state_={"one": st}, library_={"grid": _One, "one": _One},
                            _batch_z=lambda rows: [z_grid for _ in rows], _z_nominal=np.zeros(n), mismatches_=[object()])
        out = decide.joint_order(d)
        assert out is not None and out["moved"] is moves
        assert (d.ranking_[0]["name"] == "one") is moves
