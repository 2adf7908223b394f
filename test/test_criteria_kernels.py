"""The compiled reductions of the observations equal the numpy expressions they replace, bit
for bit (core/criteria_kernels.py), on random histories, strided views and NaN."""

from __future__ import annotations

import numpy as np
import pytest

from mars_lander_sim.common.frames import R_from_quat
from mars_lander_sim.core import criteria as C
from mars_lander_sim.core import criteria_kernels as CK
from mars_lander_sim.core.trajectory import Trajectory


def _history(n: int = 7, t: int = 301, seed: int = 3) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    pad0 = np.array([[1.5, 0.1, 0.0], [-0.1, 1.5, 0.0], [-1.5, -0.1, 0.0], [0.1, -1.5, 0.0]])
    pos = rng.normal(size=(n, t, 3)) * np.array([0.3, 0.3, 0.2]) + np.array([10.0, 20.0, 1.0])
    pad = pos[:, :, None, :] + pad0 + rng.normal(size=(n, t, 4, 3)) * 0.05
    q = rng.normal(size=(n, t, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return {"pos": pos, "pad_pos": pad, "quat": q, "accel": rng.normal(size=(n, t, 3)) * 30.0,
            "vel": rng.normal(size=(n, t, 3)) * 0.02, "omega": rng.normal(size=(n, t, 3)) * 0.02,
            "alpha_e": rng.uniform(0, 0.3, size=(n, t, 4)), "stroke": rng.uniform(0, 0.05, size=(n, t, 4, 2))}


def _numpy_l_min(pos: np.ndarray, pad: np.ndarray, mb: float, mp: float) -> np.ndarray:
    """The numpy L_min of criteria.overturning_distance (before the compiled one)."""
    c = ((mb * pos + mp * pad.sum(axis=2)) / (mb + 4 * mp))[..., :2]
    p = pad[..., :2]
    edge = np.roll(p, -1, axis=2) - p
    rel = c[:, :, None, :] - p
    cross = edge[..., 0] * rel[..., 1] - edge[..., 1] * rel[..., 0]
    return np.asarray((cross / np.linalg.norm(edge, axis=-1)).min(axis=2).min(axis=1))


def test_l_min_equals_numpy_and_overturning_distance() -> None:
    h = _history()
    ref = _numpy_l_min(h["pos"], h["pad_pos"], 902.0, 4.0)
    got = CK.l_min(h["pos"], h["pad_pos"], 902.0, 4.0)
    assert np.array_equal(got, ref)
    # a strided view (a trajectory read up to an early stop) gives the same numbers
    view = CK.l_min(h["pos"][:, :150], h["pad_pos"][:, :150], 902.0, 4.0)
    assert np.array_equal(view, _numpy_l_min(h["pos"][:, :150], h["pad_pos"][:, :150], 902.0, 4.0))


def test_norms_and_maxima_equal_numpy() -> None:
    h = _history()
    a = h["accel"]
    assert np.array_equal(CK.norm3_max(a, 0.0), np.linalg.norm(a, axis=-1).max(axis=1))
    g = 3.7114
    assert np.array_equal(CK.norm3_max(a, g), np.linalg.norm(a + np.array([0.0, 0.0, g]), axis=-1).max(axis=1))
    ae, st = h["alpha_e"], h["stroke"]
    assert np.array_equal(CK.max_last_axes(ae), ae.max(axis=(1, 2)))
    assert np.array_equal(CK.max_last_axes(st.reshape(st.shape[0], st.shape[1], -1)), st.max(axis=(1, 2, 3)))


def test_nan_propagates_as_in_numpy() -> None:
    h = _history(n=3)
    a = h["accel"].copy()
    a[1, 17, 2] = np.nan
    got = CK.norm3_max(a, 0.0)
    ref = np.linalg.norm(a, axis=-1).max(axis=1)
    assert np.isnan(got[1]) and np.isnan(ref[1]) and np.array_equal(got[[0, 2]], ref[[0, 2]])
    pad = h["pad_pos"].copy()
    pad[2, 5, 1, 0] = np.nan
    assert np.isnan(CK.l_min(h["pos"], pad, 902.0, 4.0)[2])
    assert np.isnan(_numpy_l_min(h["pos"], pad, 902.0, 4.0)[2])


def test_rigid_points_match_einsum_to_one_ulp() -> None:
    h = _history()
    pts_b = np.random.default_rng(5).normal(size=(9, 3))
    R = R_from_quat(h["quat"])
    ref = h["pos"][:, :, None, :] + np.einsum("nkij,pj->nkpi", R, pts_b)
    got = CK.rigid_points(h["pos"], R, pts_b)
    assert np.allclose(got, ref, rtol=0, atol=4 * np.finfo(float).eps * np.abs(ref).max())
    # one fixed order: a sample's points do not depend on the batch it is in
    one = CK.rigid_points(h["pos"][3:4], R[3:4], pts_b)
    assert np.array_equal(one[0], got[3])


def test_first_rest_equals_the_python_loop() -> None:
    h = _history(n=5, t=400, seed=9)
    vel, om = h["vel"], h["omega"]
    vel[2, 100:] *= 0.1
    om[2, 100:] *= 0.1
    ph = np.full((5, 400), 4, dtype=np.uint8)
    ph[:, :50] = 0
    rest, need = 0.02, 30
    slow = (np.linalg.norm(vel, axis=-1) < rest) & (np.linalg.norm(om, axis=-1) < rest)
    ref = np.full(5, -1)
    for n in range(5):
        run = 0
        for k in range(400):
            run = run + 1 if slow[n, k] else 0
            if run >= need and ph[n, k] >= 4:
                ref[n] = k
                break
    got = CK.first_rest(vel, om, ph, rest, need, 4)
    assert np.array_equal(got, ref) and got[2] >= 0


def test_observation_helpers_refuse_unknown_readings() -> None:
    h = _history(n=2, t=20)
    t = np.arange(20) * 1e-3
    z = np.zeros
    traj = Trajectory(t=t, pos=h["pos"][:, :20], quat=h["quat"][:, :20], vel=h["vel"][:, :20], omega=h["omega"][:, :20],
                      accel=h["accel"][:, :20], stroke=h["stroke"][:, :20], alpha_e=h["alpha_e"][:, :20],
                      shift_e=z((2, 20, 4)), pad_pos=h["pad_pos"][:, :20], pad_force=z((2, 20, 4, 3)),
                      engine=z((2, 20)), thrust=z((2, 20, 10)), phase=z((2, 20), dtype=np.uint8),
                      t_contact=np.full(2, np.inf), status=z(2, dtype=np.int64), sites=z((2, 2)))
    with pytest.raises(ValueError, match="unknown A_max kind 'jerk'"):
        C.peak_acceleration(traj, 3.7, "jerk")
    assert np.array_equal(C.l_min(traj), C.overturning_distance(traj).min(axis=1))
    assert np.array_equal(traj.system_com_at(-1), traj.system_com()[:, -1])
