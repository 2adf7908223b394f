"""common/frames.py: the body-control rotation as scipy forms it, and no scipy at import."""
from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
from scipy.spatial.transform import Rotation

from mars_lander_sim.common import frames


def test_body_from_control_is_scipys_matrix_bit_for_bit() -> None:
    expected = Rotation.from_euler("z", frames.CONTROL_FRAME_ANGLE).as_matrix()
    assert np.array_equal(frames.R_BODY_FROM_CONTROL, expected)


def test_importing_frames_does_not_import_scipy() -> None:
    code = ("import sys, mars_lander_sim.common.frames as f; "
            "assert 'scipy' not in sys.modules, 'scipy imported'; "
            "f.quat_from_R(f.R_BODY_FROM_CONTROL); assert 'scipy.spatial' in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def _scipy_angles(q: np.ndarray) -> np.ndarray:
    """The former path: scipy's quaternion -> matrix, then control_angles_from_R (scipy's Euler)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scipy warns at the gimbal lock
        return frames.control_angles_from_R(Rotation.from_quat(q.reshape(-1, 4)).as_matrix())


def _angle_gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| on the circle, rad."""
    return np.abs((a - b + np.pi) % (2.0 * np.pi) - np.pi)


def test_control_angles_from_quat_equal_scipy_on_1e5_random_quaternions() -> None:
    q = np.random.default_rng(7).normal(size=(100_000, 4))  # any norm: both normalise
    new, ref = frames.control_angles_from_quat(q), _scipy_angles(q)
    gap = _angle_gap(new, ref)
    cos_x = np.cos(ref[:, 0])  # theta_Z and theta_Y are ill-conditioned as 1/cos(theta_X)
    assert gap[:, 0].max() < 4e-15
    assert (gap * cos_x[:, None]).max() < 1e-14
    assert gap[cos_x > 0.1].max() < 2e-14
    assert np.all(new >= -np.pi) and np.all(new < np.pi)  # scipy's wrap


def test_control_angles_from_quat_equal_scipy_near_and_at_the_gimbal_lock() -> None:
    rng = np.random.default_rng(3)
    for off in (1e-2, 1e-4, 1e-6, 2e-7, 5e-8, 1e-10, 0.0):
        for sign in (1.0, -1.0):
            tz, ty = rng.uniform(-np.pi, np.pi, 500), rng.uniform(-1.5, 1.5, 500)
            R = frames.R_world_from_body_zxy(tz, np.full(500, sign * (np.pi / 2 - off)), ty)
            q = frames.quat_from_R(R)
            new, ref = frames.control_angles_from_quat(q), _scipy_angles(q)
            gap = _angle_gap(new, ref)
            assert gap[:, 0].max() < 4e-15, off
            # 1/cos(theta_X) conditioning away from the lock; at it both put theta_Y = 0
            assert gap[:, 1:].max() < 1e-15 / max(off, 1e-7) * 20, (off, gap[:, 1:].max())
            if off < 1e-7:
                assert np.all(new[:, 1] == 0.0) and np.all(ref[:, 1] == 0.0)
            back = frames.R_world_from_body_zxy(new[:, 2], new[:, 0], new[:, 1])  # the same rotation
            assert np.abs(back - R).max() < 1e-15 / max(off, 1e-9) * 20 + 2 * off


def test_control_angles_from_quat_edge_cases() -> None:
    h = np.sqrt(0.5)
    edges = np.array([[0, 0, 0, 1], [0, 0, 0, -1], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0],
                      [h, 0, 0, h], [0, h, 0, h], [0, 0, h, h], [-h, 0, 0, h], [0, 0, -h, h],
                      [0.5, 0.5, 0.5, 0.5], [1e-9, -2e-9, 3e-9, 1.0], [0, 0, 0, 3.0],
                      [0.1, 0.2, 0.3, 0.4], [1e-150, 0, 0, 1e-150]], dtype=float)
    edges = np.concatenate([edges, -edges])  # q and -q are the same rotation
    new, ref = frames.control_angles_from_quat(edges), _scipy_angles(edges)
    assert _angle_gap(new, ref).max() < 1e-15 * 20
    s, c = np.sin(frames.CONTROL_FRAME_ANGLE / 2), np.cos(frames.CONTROL_FRAME_ANGLE / 2)
    level = frames.control_angles_from_quat([[0.0, 0.0, -s, c]])  # the control frame on O-XYZ
    assert np.array_equal(level, np.zeros((1, 3)))
    assert np.allclose(frames.control_angles_from_quat([0.0, 0.0, 0.0, 1.0]), [np.pi / 4, 0.0, 0.0], atol=1e-15)


def test_control_angles_one_sample_equals_the_same_sample_in_a_batch_and_keeps_shapes() -> None:
    """Bit for bit: a batch of one (the GNC node's call, a one-sample landing) gives the numbers
    of the same sample inside a batch (the in-process controller's call)."""
    q = np.random.default_rng(11).normal(size=(2000, 4))
    batch = frames.control_angles_from_quat(q)
    one = np.array([frames.control_angles_from_quat(qi) for qi in q])
    assert np.array_equal(one, batch)
    assert np.array_equal(np.concatenate([frames.control_angles_from_quat(q[i:i + 1]) for i in range(50)]), batch[:50])
    assert frames.control_angles_from_quat(q[0]).shape == (3,)
    assert frames.control_angles_from_quat(q[:1]).shape == (1, 3)
    assert frames.control_angles_from_quat(q[:10].reshape(2, 5, 4)).shape == (2, 5, 3)


def test_control_angles_from_quat_imports_no_scipy() -> None:
    code = ("import sys, numpy as np, mars_lander_sim.common.frames as f; "
            "f.control_angles_from_quat(np.ones((3, 4))); f.control_angles_from_quat([0, 0, 0, 1.0]); "
            "assert 'scipy' not in sys.modules, 'scipy imported'")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
