"""The paper's attitude-control law: Eq. 3 torques and Eq. 4 thruster allocation (pure numpy).

Dong et al. 2022, Section 3.5. Inputs are the paper's attitude angles of the control frame
(theta_X, theta_Y, theta_Z) in rad (Z-X-Y sequence, paper X = symmetry axis = vertical, see
`mars_lander_sim.common.frames`) and the body rates projected on the control axes (omega_X, omega_Y,
omega_Z) in rad/s. Output: ten thrusts in N, order A1, A2, B1..B8, each in [0, F_M].

Eq. 3 (error torque, N m):
    T_X = a theta_X + k1 omega_X,   T_Y = b theta_Y + k2 omega_Y,   T_Z = b theta_Z + k2 omega_Z
Eq. 4 (one-way, saturated allocation, N):
    F_A1 = min(|T_X|/L1, F_M1) if T_X < 0        F_A2 = min(|T_X|/L1, F_M1) if T_X >= 0
    F_B1 = F_B2 = min(|T_Y|/2L2, F_M2) if T_Y >= 0   F_B5 = F_B6 = ... if T_Y < 0
    F_B3 = F_B4 = min(|T_Z|/2L2, F_M2) if T_Z < 0    F_B7 = F_B8 = ... if T_Z >= 0
    (every thruster not selected gives 0).

Sign convention (the contract with the dynamics' thruster layout): T is the error torque, and
the torque the thrusters apply to the lander is restoring, i.e. opposite to T. Each thruster
applies its torque about one control axis, with a unit direction (`torque_directions()`):
    A1: +X_c   A2: -X_c   B1, B2: -Y_c   B5, B6: +Y_c   B3, B4: +Z_c   B7, B8: -Z_c
and arm L1 (A) or L2 (B), so that below saturation the applied torque is exactly -T
(`applied_torque()`). The dynamics must place the thrusters so that r x F matches these
directions; `test_gnc_law.py` proves the law restoring on every axis and sign.

Table 2 prints the gains per degree ('N/(deg)' for a, b and 'Ns/(deg)' for k1, k2); T is a torque,
so we read them as N m/deg and N m s/deg: a = 17.45 N m/deg = 1000 N m/rad, b = 12.21 N m/deg
= 699.6 N m/rad, k1 = 26.18 N m s/deg = 1500 N m s/rad, k2 = 17.45 N m s/deg = 1000 N m s/rad.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike
from pydantic import BaseModel, ConfigDict, Field

from mars_lander_gnc._config import build_model, load_yaml_model
from mars_lander_gnc.errors import GncInputError
from mars_lander_sim.common import frames
from mars_lander_sim.common.frames import FloatArray

#: Thruster names in the order of every thrust array (N, 10).
THRUSTER_NAMES: tuple[str, ...] = ("A1", "A2", "B1", "B2", "B3", "B4", "B5", "B6", "B7", "B8")
N_THRUSTERS = 10

_DEG = math.pi / 180.0

#: Applied-torque unit directions (10, 3) on the paper's control axes (X_c, Y_c, Z_c).
_TORQUE_DIRECTIONS = np.array(
    [
        [+1.0, 0.0, 0.0],  # A1  (fires for T_X < 0)
        [-1.0, 0.0, 0.0],  # A2  (T_X >= 0)
        [0.0, -1.0, 0.0],  # B1  (T_Y >= 0)
        [0.0, -1.0, 0.0],  # B2
        [0.0, 0.0, +1.0],  # B3  (T_Z < 0)
        [0.0, 0.0, +1.0],  # B4
        [0.0, +1.0, 0.0],  # B5  (T_Y < 0)
        [0.0, +1.0, 0.0],  # B6
        [0.0, 0.0, -1.0],  # B7  (T_Z >= 0)
        [0.0, 0.0, -1.0],  # B8
    ]
)
_TORQUE_DIRECTIONS.setflags(write=False)


class PaperGains(BaseModel):
    """Table 2 parameters of Eq. 3-4, in the paper's per-degree units (names carry the unit).

    The `a`, `b`, `k1`, `k2` properties give the SI values per radian used in the formulas.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    a_nm_per_deg: float = Field(17.45, ge=0.0, le=1.0e4, description="Eq. 3 T_X attitude gain, N m/deg")
    b_nm_per_deg: float = Field(12.21, ge=0.0, le=1.0e4, description="Eq. 3 T_Y, T_Z attitude gain, N m/deg")
    k1_nms_per_deg: float = Field(26.18, ge=0.0, le=1.0e4, description="Eq. 3 T_X rate gain, N m s/deg")
    k2_nms_per_deg: float = Field(17.45, ge=0.0, le=1.0e4, description="Eq. 3 T_Y, T_Z rate gain, N m s/deg")
    f_m1_n: float = Field(20.0, gt=0.0, le=1.0e4, description="Eq. 4 maximum thrust of A1, A2, N")
    f_m2_n: float = Field(200.0, gt=0.0, le=1.0e4, description="Eq. 4 maximum thrust of B1..B8, N")
    l1_m: float = Field(1.21, gt=0.0, le=10.0, description="Eq. 4 force arm of A1, A2, m")
    l2_m: float = Field(1.15, gt=0.0, le=10.0, description="Eq. 4 force arm of each B thruster, m")
    window_s: float = Field(2.0, gt=0.0, le=60.0, description="thruster window after engine off, s")
    control_rate_hz: float = Field(100.0, gt=0.0, le=10000.0, description="control loop rate, Hz")

    @property
    def a(self) -> float:
        """Eq. 3 gain a, N m/rad."""
        return self.a_nm_per_deg / _DEG

    @property
    def b(self) -> float:
        """Eq. 3 gain b, N m/rad."""
        return self.b_nm_per_deg / _DEG

    @property
    def k1(self) -> float:
        """Eq. 3 gain k1, N m s/rad."""
        return self.k1_nms_per_deg / _DEG

    @property
    def k2(self) -> float:
        """Eq. 3 gain k2, N m s/rad."""
        return self.k2_nms_per_deg / _DEG

    @property
    def control_period_s(self) -> float:
        """Control period, s."""
        return 1.0 / self.control_rate_hz

    def thrust_limits(self) -> FloatArray:
        """Maximum thrust of each thruster (10,), N (F_M1 for A, F_M2 for B)."""
        return np.array([self.f_m1_n] * 2 + [self.f_m2_n] * 8)

    def torque_arms(self) -> FloatArray:
        """Force arm of each thruster about its control axis (10,), m (L1 for A, L2 for B)."""
        return np.array([self.l1_m] * 2 + [self.l2_m] * 8)


def load_gnc_config(path: str | Path | None = None) -> PaperGains:
    """Load config/gnc.yaml (or `path`) into PaperGains; GncConfigError names a bad field."""
    return load_yaml_model(PaperGains, path, "gnc.yaml")


def gains_from_mapping(values: dict[str, float], source: str = "parameters") -> PaperGains:
    """Build PaperGains from a mapping (e.g. node parameters); GncConfigError on a bad field."""
    return build_model(PaperGains, values, source)


def torque_directions() -> FloatArray:
    """Unit applied-torque directions (10, 3) of A1, A2, B1..B8 on the control axes (X_c, Y_c, Z_c).

    A1 +X_c, A2 -X_c, B1/B2 -Y_c, B3/B4 +Z_c, B5/B6 +Y_c, B7/B8 -Z_c (restoring: opposite to
    the Eq. 3 error torque T of the branch of Eq. 4 that fires the thruster).
    """
    return _TORQUE_DIRECTIONS.copy()


def applied_torque(thrusts: ArrayLike, gains: PaperGains) -> FloatArray:
    """Torque the thrusters apply to the lander (N, 3), N m on (X_c, Y_c, Z_c), from thrusts (N, 10) N."""
    f = np.asarray(thrusts, dtype=float)
    return f @ (gains.torque_arms()[:, None] * _TORQUE_DIRECTIONS)


def as_n3(x: ArrayLike, name: str) -> FloatArray:
    """`x` as a float array (N, 3) (a single (3,) row is accepted); GncInputError otherwise."""
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 1 and arr.shape == (3,):
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise GncInputError(f"{name} must have shape (N, 3), got {arr.shape}")
    return arr


def torques_eq3(attitude: ArrayLike, rates: ArrayLike, gains: PaperGains) -> FloatArray:
    """Eq. 3 error torques (N, 3) = (T_X, T_Y, T_Z), N m, from attitude (N, 3) rad and rates (N, 3) rad/s."""
    th = as_n3(attitude, "attitude")
    om = as_n3(rates, "rates")
    if th.shape != om.shape:
        raise GncInputError(f"attitude {th.shape} and rates {om.shape} differ in shape")
    p = np.array([gains.a, gains.b, gains.b])
    d = np.array([gains.k1, gains.k2, gains.k2])
    return th * p + om * d


def thrusts_eq4(torques: ArrayLike, gains: PaperGains) -> FloatArray:
    """Eq. 4 allocation: thrusts (N, 10) in N (A1, A2, B1..B8) from error torques (N, 3) N m."""
    T = as_n3(torques, "torques")
    tx, ty, tz = T[:, 0], T[:, 1], T[:, 2]
    fa = np.minimum(np.abs(tx) / gains.l1_m, gains.f_m1_n)
    fy = np.minimum(np.abs(ty) / (2.0 * gains.l2_m), gains.f_m2_n)
    fz = np.minimum(np.abs(tz) / (2.0 * gains.l2_m), gains.f_m2_n)
    zero = np.zeros_like(tx)
    out = np.empty((T.shape[0], N_THRUSTERS))
    out[:, 0] = np.where(tx < 0.0, fa, zero)  # A1
    out[:, 1] = np.where(tx >= 0.0, fa, zero)  # A2
    out[:, 2] = out[:, 3] = np.where(ty >= 0.0, fy, zero)  # B1, B2
    out[:, 6] = out[:, 7] = np.where(ty < 0.0, fy, zero)  # B5, B6
    out[:, 4] = out[:, 5] = np.where(tz < 0.0, fz, zero)  # B3, B4
    out[:, 8] = out[:, 9] = np.where(tz >= 0.0, fz, zero)  # B7, B8
    return out


def relative_angles(attitude: ArrayLike, reference: ArrayLike) -> FloatArray:
    """Attitude (N, 3) rad of the control frame relative to a reference control frame (N, 3) rad,
    both as (theta_X, theta_Y, theta_Z): the Z-X-Y angles of R_ref^T R (Section 3.1's angles with
    the reference frame in place of O-XYZ). Zero reference = the attitude itself."""
    th, ref = as_n3(attitude, "attitude"), as_n3(reference, "reference")
    R = frames.R_world_from_control(th[:, 2], th[:, 0], th[:, 1])
    R_ref = frames.R_world_from_control(ref[:, 2], ref[:, 0], ref[:, 1])
    R_rel = frames.matmul3(np.swapaxes(R_ref, -1, -2), R)
    return frames.control_angles_from_R(frames.matmul3(R_rel, frames.R_BODY_FROM_CONTROL.T))


def slope_reference(normals: ArrayLike) -> FloatArray:
    """Reference attitude (N, 3) rad (theta_X, theta_Y, theta_Z) of a control frame whose symmetry
    axis is the upward unit normal (N, 3) (world ENU) of the local slope, reached from the level
    frame by the smallest rotation (no yaw)."""
    n = np.asarray(normals, dtype=float).reshape(-1, 3)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    ez = np.array([0.0, 0.0, 1.0])
    axis = np.cross(ez, n)
    s = np.linalg.norm(axis, axis=1)
    ang = np.arctan2(s, n @ ez)
    rotvec = np.where(s[:, None] > 0.0, axis / np.maximum(s, 1e-300)[:, None] * ang[:, None], 0.0)
    from scipy.spatial.transform import Rotation  # here only: importing the law stays scipy-free (0.7-1.6 s)

    R_tilt = Rotation.from_rotvec(rotvec).as_matrix()
    R_wc = frames.matmul3(R_tilt, frames.R_world_from_control(0.0, 0.0, 0.0))
    return frames.control_angles_from_R(frames.matmul3(R_wc, frames.R_BODY_FROM_CONTROL.T))


#: attitude references of Eq. 3 (docs/fidelity.md): the text's ideal theta = 0 in O-XYZ
REFERENCES = ("world", "window_start")


class PaperAttitudeLaw:
    """The paper's law as a `Controller`: Eq. 3 then Eq. 4, zero thrust where not active.

    Call: `law(t, attitude (N,3) rad, rates (N,3) rad/s, active (N,) bool) -> thrusts (N,10) N`.
    `t` (s) is accepted for the protocol and not used.

    `reference` is what Eq. 3's theta is measured from: "world" (the text: the ideal theta = 0
    of the ground frame O-XYZ, stateless), "window_start" (the attitude each sample has at the
    first active call, i.e. at main-engine cut-off: the lander holds the attitude it landed in;
    latched per row, so use a fresh instance per run), or an array (N, 3) rad of reference
    attitudes, one per sample (e.g. `slope_reference` of the local slope).
    """

    def __init__(self, gains: PaperGains | None = None, reference: str | ArrayLike = "world") -> None:
        self.gains = gains if gains is not None else load_gnc_config()
        self._latched: FloatArray | None = None
        self._ref: FloatArray | None = None
        if isinstance(reference, str):
            if reference not in REFERENCES:
                raise GncInputError(f"reference must be one of {REFERENCES} or an (N, 3) array, got {reference!r}")
            self.reference = reference
        else:
            self._ref = as_n3(reference, "reference")
            self.reference = "array"

    def _error_attitude(self, th: FloatArray, act: FloatArray) -> FloatArray:
        if self.reference == "world":
            return th
        if self.reference == "array":
            assert self._ref is not None
            if self._ref.shape[0] != th.shape[0]:
                raise GncInputError(f"reference has {self._ref.shape[0]} samples, attitude has {th.shape[0]}")
            ref = self._ref
        else:
            if self._latched is None or self._latched.shape[0] != th.shape[0]:
                self._latched = np.full(th.shape, np.nan)
            new = act & np.isnan(self._latched[:, 0])
            self._latched[new] = th[new]
            ref = np.where(np.isnan(self._latched), th, self._latched)
        return relative_angles(th, ref)

    def __call__(self, t: float, attitude: ArrayLike, rates: ArrayLike, active: ArrayLike) -> FloatArray:
        th = as_n3(attitude, "attitude")
        om = as_n3(rates, "rates")
        act = np.asarray(active, dtype=bool).reshape(-1)
        if act.shape[0] != th.shape[0]:
            raise GncInputError(f"active has {act.shape[0]} samples, attitude has {th.shape[0]}")
        bad = act & ~(np.isfinite(th).all(axis=1) & np.isfinite(om).all(axis=1))
        if bad.any():
            raise GncInputError(f"non-finite attitude or rate in active sample {int(np.flatnonzero(bad)[0])}")
        out = np.zeros((th.shape[0], N_THRUSTERS))
        if act.any():
            err = self._error_attitude(th, act)
            out[act] = thrusts_eq4(torques_eq3(err[act], om[act], self.gains), self.gains)
        return out
