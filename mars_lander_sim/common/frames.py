"""Frames and attitude conventions: the one home of the paper <-> REP-103 mapping.

World W is ENU with z up (REP-103). The paper's ground frame O-XYZ has X up and Z north
(Section 2, Fig. 2), so with Y completing a right-handed triad (Y = Z x X = east):

    paper (X, Y, Z) = ENU (z, x, y)        v_enu = P @ v_paper

The same cyclic permutation maps the paper's body frame O_m-X_mY_mZ_m (X_m on the symmetry
axis, Y_m parallel to the nozzle of thruster A1) onto our body frame B (z_B on the symmetry
axis, x_B = Y_m, y_B = Z_m). The control frame C shares the origin and the symmetry axis and is
rotated +45 deg about it from B (the angle between O_cZ_c and O_mZ_m, Fig. 2).

Attitude (Section 3.1): rotating O-XYZ onto O_c-X_cY_cZ_c by the Z-X-Y sequence gives
theta_Z, theta_X, theta_Y (intrinsic rotations about the paper's Z, then the new X, then the new
Y). theta_X is therefore the rotation about the vertical (yaw-like) and theta_Z, theta_Y are
tilts; the sequence is singular at theta_X = +-90 deg. The rates omega_X, omega_Y, omega_Z are
the body angular velocity projected on X_c, Y_c, Z_c.

All angles in rad, all arrays with the component axis last. Quaternions are scipy's (x, y, z, w).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: v_enu = P @ v_paper  (paper X up, Y east, Z north -> ENU x east, y north, z up)
P_PAPER_TO_ENU: FloatArray = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])

#: Angle from the body frame to the control frame about the symmetry axis, rad (Fig. 2).
CONTROL_FRAME_ANGLE = np.deg2rad(45.0)

#: R_BC: columns are the control-frame axes (x_C, y_C, z_C) expressed in the body frame.
#: Written from the half-angle quaternion, as scipy's Rotation.from_euler("z", angle).as_matrix()
#: forms it (bit for bit: test_frames), so importing this module does not import scipy (0.9 s).
_c, _s = np.cos(CONTROL_FRAME_ANGLE / 2), np.sin(CONTROL_FRAME_ANGLE / 2)
R_BODY_FROM_CONTROL: FloatArray = np.array([[1.0 - 2.0 * _s * _s, -2.0 * _s * _c, 0.0],
                                            [2.0 * _s * _c, 1.0 - 2.0 * _s * _s, 0.0],
                                            [0.0, 0.0, 1.0]])
del _c, _s


def _rotation() -> Any:
    """scipy's Rotation class, imported on first use (it costs 0.9 s of start-up)."""
    from scipy.spatial.transform import Rotation

    return Rotation


def apply(M: ArrayLike, v: ArrayLike) -> FloatArray:
    """M @ v for vectors (..., 3) and a matrix (3, 3) or matrices (..., 3, 3).

    Written with einsum rather than `@`: a BLAS matrix product picks its kernel by the number of
    rows, so the same vector inside a batch of N and alone could differ in the last bit, and a
    landing must give identical numbers whatever batch it is stepped in.
    """
    out: FloatArray = np.einsum("...ij,...j->...i", np.asarray(M, dtype=float), np.asarray(v, dtype=float))
    return out


def matmul3(A: ArrayLike, B: ArrayLike) -> FloatArray:
    """A @ B for (..., 3, 3) matrices, batch-independent (see `apply`)."""
    out: FloatArray = np.einsum("...ij,...jk->...ik", np.asarray(A, dtype=float), np.asarray(B, dtype=float))
    return out


def paper_to_enu(v: ArrayLike) -> FloatArray:
    """Map vectors (..., 3) from paper axes (X up, Y east, Z north) to ENU (x, y, z)."""
    return apply(P_PAPER_TO_ENU, v)


def enu_to_paper(v: ArrayLike) -> FloatArray:
    """Map vectors (..., 3) from ENU (x, y, z) to paper axes (X up, Y east, Z north)."""
    return apply(P_PAPER_TO_ENU.T, v)


def azimuth_unit(beta: ArrayLike) -> FloatArray:
    """Horizontal unit vector (..., 3) at azimuth beta (rad) from ENU +x towards +y."""
    b = np.asarray(beta, dtype=float)
    return np.stack([np.cos(b), np.sin(b), np.zeros_like(b)], axis=-1)


def R_world_from_control(theta_z: ArrayLike, theta_x: ArrayLike, theta_y: ArrayLike) -> FloatArray:
    """Rotation matrices R_WC (..., 3, 3) from the paper's Z-X-Y angles (rad, Section 3.1)."""
    tz, tx, ty = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (theta_z, theta_x, theta_y)))
    angles = np.stack([tz, tx, ty], axis=-1).reshape(-1, 3)
    R_paper = _rotation().from_euler("ZXY", angles).as_matrix()  # control(paper) -> ground(paper)
    R_wc = matmul3(matmul3(P_PAPER_TO_ENU, R_paper), P_PAPER_TO_ENU.T)
    return R_wc.reshape(tz.shape + (3, 3))


def R_world_from_body_zxy(theta_z: ArrayLike, theta_x: ArrayLike, theta_y: ArrayLike) -> FloatArray:
    """Body-to-world rotation matrices R_WB (..., 3, 3) from the paper's attitude angles (rad)."""
    return matmul3(R_world_from_control(theta_z, theta_x, theta_y), R_BODY_FROM_CONTROL.T)


def control_angles_from_R(R_wb: ArrayLike) -> FloatArray:
    """Paper attitude (theta_X, theta_Y, theta_Z) in rad, shape (..., 3), from R_WB (..., 3, 3).

    The order is the controller's (X, Y, Z), not the rotation sequence's.
    """
    R = np.asarray(R_wb, dtype=float)
    shape = R.shape[:-2]
    R_wc = matmul3(R.reshape(-1, 3, 3), R_BODY_FROM_CONTROL)
    R_paper = matmul3(matmul3(P_PAPER_TO_ENU.T, R_wc), P_PAPER_TO_ENU)
    tz, tx, ty = _rotation().from_matrix(R_paper).as_euler("ZXY").T
    return np.stack([tx, ty, tz], axis=-1).reshape(shape + (3,))


#: sin and cos of half the control-frame angle: q_BC = (0, 0, sin, cos), R_BODY_FROM_CONTROL's quaternion
_QBC_S, _QBC_C = float(np.sin(CONTROL_FRAME_ANGLE / 2)), float(np.cos(CONTROL_FRAME_ANGLE / 2))

#: |theta_X| above which the Z-X-Y sequence is taken as locked, rad: scipy's test (its half-angle
#: form's second angle within 1e-7 rad of 0 or pi), so both put the whole yaw-tilt in theta_Z there
_GIMBAL_X = np.pi / 2 - 1e-7


def control_angles_from_quat(quat_xyzw: ArrayLike) -> FloatArray:
    """Paper attitude (theta_X, theta_Y, theta_Z) in rad, shape (..., 3), from body->world
    quaternions (x, y, z, w) (..., 4), any norm > 0 (zero gives NaN): Section 3.1's Z-X-Y angles.

    No scipy on this path (it is the GNC's per-call sensing, and the stepper's every period):
      1. q_WC = q_WB (x) q_BC, the Hamilton product with q_BC = (0, 0, sin 22.5 deg, cos 22.5 deg)
         (R_WC = R_WB R_BC, the control frame +45 deg about the symmetry axis, Fig. 2);
      2. in paper axes the vector part permutes, (X, Y, Z) = (z, x, y) (R_paper = P^T R_WC P, P a
         proper rotation), the scalar part stays;
      3. with R_paper = R_Z(theta_Z) R_X(theta_X) R_Y(theta_Y) (intrinsic Z-X-Y) and its entries
         from the unit quaternion (x, y, z, w):
           theta_X = atan2(R_21, hypot(R_20, R_22))    R_21 = 2 (y z + w x)
           theta_Z = atan2(-R_01, R_11)                R_01 = 2 (x y - w z), R_11 = 1 - 2 (x^2 + z^2)
           theta_Y = atan2(-R_20, R_22)                R_20 = 2 (x z - w y), R_22 = 1 - 2 (x^2 + y^2)
         (theta_X from atan2, not asin, keeps full precision near +-90 deg). Within 1e-7 rad of
         the lock (|theta_X| >= pi/2 - 1e-7) theta_Y = 0 and theta_Z = atan2(R_10, R_00), as scipy
         does; every angle wrapped to [-pi, pi) as scipy wraps it.
    The same numbers as scipy's Rotation chain (`control_angles_from_R`) to rounding: test_frames
    compares 1e5 random and edge-case quaternions.
    """
    q = np.asarray(quat_xyzw, dtype=float)
    # one path for any number of samples (numpy's ufuncs): a Python-float path for one sample
    # (math.atan2, libm) differed from numpy's by an ulp, so a batch of one was not bit-identical
    # to the same sample inside a batch, nor a GNC node's call to the in-process controller's
    qx, qy, qz, qw = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    n = np.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    qx, qy, qz, qw = qx / n, qy / n, qz / n, qw / n
    s, c = _QBC_S, _QBC_C  # q_WC = q_WB (x) (0, 0, s, c), in ENU components
    ex, ey, ez, ew = qx * c + qy * s, qy * c - qx * s, qz * c + qw * s, qw * c - qz * s
    x, y, z, w = ez, ex, ey, ew  # paper axes: X = z_ENU, Y = x_ENU, Z = y_ENU
    r20, r22 = 2.0 * (x * z - w * y), 1.0 - 2.0 * (x * x + y * y)
    th_x = np.arctan2(2.0 * (y * z + w * x), np.hypot(r20, r22))
    th_z = np.arctan2(-2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z))
    th_y = np.arctan2(-r20, r22)
    locked = np.abs(th_x) >= _GIMBAL_X
    if np.any(locked):
        th_z = np.where(locked, np.arctan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z)), th_z)
        th_y = np.where(locked, 0.0, th_y)
    out = np.stack([th_x, th_y, th_z], axis=-1)
    wrapped: FloatArray = (out + np.pi) % (2.0 * np.pi) - np.pi
    return wrapped


def control_rates_from_body(omega_body: ArrayLike) -> FloatArray:
    """(omega_X, omega_Y, omega_Z) in rad/s: body rates (..., 3) projected on X_c, Y_c, Z_c."""
    return enu_to_paper(apply(R_BODY_FROM_CONTROL.T, omega_body))  # R_CB @ w_B


def body_from_control_vectors(v_paper_control: ArrayLike) -> FloatArray:
    """Map vectors given on the paper's control axes (X_c, Y_c, Z_c) into body-frame (x, y, z)."""
    return apply(R_BODY_FROM_CONTROL, paper_to_enu(v_paper_control))


def quat_from_R(R: ArrayLike) -> FloatArray:
    """Quaternions (x, y, z, w), shape (..., 4), from rotation matrices (..., 3, 3)."""
    R = np.asarray(R, dtype=float)
    out: FloatArray = _rotation().from_matrix(R.reshape(-1, 3, 3)).as_quat().reshape(R.shape[:-2] + (4,))
    return out


def R_from_quat(q: ArrayLike) -> FloatArray:
    """Rotation matrices (..., 3, 3) from quaternions (x, y, z, w), shape (..., 4)."""
    q = np.asarray(q, dtype=float)
    out: FloatArray = _rotation().from_quat(q.reshape(-1, 4)).as_matrix().reshape(q.shape[:-1] + (3, 3))
    return out
