"""A flight-like attitude GNC (pure): fixed-rate loop, quaternion error, PD, on/off valves with PWM.

Unlike the paper's law (`law.py`, proportional thrust), this controller drives on/off valves:
each thruster is either closed or open at its fixed level (F_M1 for A1, A2; F_M2 for B1..B8).

One loop tick (at the sim times k / control_rate_hz, k = 0, 1, ..., whoever calls and when, so the
in-process run and the ROS node tick at the same instants):
1. Attitude error, quaternion form: q_e = q_ref^-1 (x) q_WC, with q_WC the control frame's
   attitude and q_ref the reference (level: X_c vertical, rotated `yaw_reference_deg` about the
   vertical). Error vector e = rotation vector of q_e on the control axes (X_c, Y_c, Z_c), rad,
   shortest way (sign of the scalar part). For small angles e = (theta_X, theta_Y, theta_Z).
2. PD torque command (the torque to apply, N m, restoring):
       tau = -(K_p e + K_d omega)          (omega on X_c, Y_c, Z_c, rad/s)
3. Valve selection per axis j: the thrusters whose applied-torque direction
   (`law.torque_directions()`, the same layout contract as Eq. 4) is sign(tau_j) on axis j
   (A1 or A2 for X_c, B5+B6 or B1+B2 for Y_c, B3+B4 or B7+B8 for Z_c).
4. Pulse-width modulation over the control period T_c: duty d_j = min(|tau_j| / tau_max_j, 1)
   with tau_max_j = (number of selected valves) x level x arm; raw on-time t = d_j T_c.
   Minimum impulse bit (minimum on-time t_min): t < t_min/2 -> 0 (pulse dropped),
   t_min/2 <= t < t_min -> t_min; otherwise t is rounded to the PWM resolution. Valves open at
   the tick and close after their on-time.
5. Output: the duty-cycle-averaged thrust over the period, level x t_on / T_c (N), held until the
   next tick. We choose the averaged command because the dynamics steps the thrusters once per
   control period (zero-order hold): the averaged thrust gives the same impulse per period as the
   valve would. `instantaneous_thrust()` gives the valve-level thrust for a dynamics stepped at
   the PWM resolution.

State machine per sample: IDLE (before the window) -> ACTIVE (inside the 2 s window) -> DONE.
IDLE -> ACTIVE happens at the first loop tick at or after the first active sample (so a run that
calls the controller only inside the window ticks exactly as one that calls it always, as the ROS
node does: in-process and graph runs agree); ACTIVE -> DONE at the first call outside the window, which
closes every valve at once (no held pulse leaks past the window). Outside ACTIVE valves are closed. If the controller is called faster than its loop rate it
holds the last command (a whole number of calls per tick is not required, but its loop rate
must not exceed the rate at which it is called, or the hold would stretch the impulse).
"""

from __future__ import annotations

import math
from enum import IntEnum
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike
from pydantic import BaseModel, ConfigDict, Field, model_validator

from mars_lander_gnc._config import build_model, load_yaml_model
from mars_lander_gnc.errors import GncInputError
from mars_lander_gnc.law import N_THRUSTERS, as_n3, torque_directions
from mars_lander_sim.common.frames import (
    R_BODY_FROM_CONTROL,
    FloatArray,
    R_from_quat,
    matmul3,
    R_world_from_control,
    control_rates_from_body,
    enu_to_paper,
)

Vec3 = tuple[float, float, float]


class LoopState(IntEnum):
    """Per-sample state of the flight GNC."""

    IDLE = 0  # waiting for the thruster window (main engine not yet off)
    ACTIVE = 1  # inside the window: valves commanded
    DONE = 2  # window over: valves closed for good


class FlightGncConfig(BaseModel):
    """config/flight_gnc.yaml: the flight-like GNC's loop, gains and valves (units in the names)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    control_rate_hz: float = Field(50.0, gt=0.0, le=1000.0, description="fixed loop rate, Hz")
    pwm_resolution_s: float = Field(0.001, gt=0.0, le=0.1, description="valve timing quantum, s")
    min_on_time_s: float = Field(0.002, ge=0.0, le=0.1, description="minimum impulse bit as on-time, s")
    kp_nm_per_rad: Vec3 = Field((1000.0, 700.0, 700.0), description="PD attitude gains on X_c, Y_c, Z_c, N m/rad")
    kd_nms_per_rad: Vec3 = Field((1500.0, 1000.0, 1000.0), description="PD rate gains on X_c, Y_c, Z_c, N m s/rad")
    f_m1_n: float = Field(20.0, gt=0.0, le=1.0e4, description="thrust of A1, A2 when open, N")
    f_m2_n: float = Field(200.0, gt=0.0, le=1.0e4, description="thrust of B1..B8 when open, N")
    l1_m: float = Field(1.21, gt=0.0, le=10.0, description="arm of A1, A2 about X_c, m")
    l2_m: float = Field(1.15, gt=0.0, le=10.0, description="arm of each B thruster about Y_c / Z_c, m")
    yaw_reference_deg: float = Field(0.0, ge=-180.0, le=180.0, description="reference rotation about the vertical, deg")
    window_s: float = Field(2.0, gt=0.0, le=60.0, description="thruster window after engine off, s")

    @model_validator(mode="after")
    def _timing(self) -> FlightGncConfig:
        period = 1.0 / self.control_rate_hz
        for name in ("kp_nm_per_rad", "kd_nms_per_rad"):
            if any(g < 0.0 or g > 1.0e5 for g in getattr(self, name)):
                raise ValueError(f"{name} must be in [0, 1e5]")
        steps = period / self.pwm_resolution_s
        if abs(steps - round(steps)) > 1e-6 * steps or round(steps) < 1:
            raise ValueError(f"the control period {period} s must be a whole number of pwm_resolution_s")
        if self.min_on_time_s > period:
            raise ValueError(f"min_on_time_s {self.min_on_time_s} exceeds the control period {period} s")
        return self

    @property
    def control_period_s(self) -> float:
        """Loop period T_c, s."""
        return 1.0 / self.control_rate_hz

    def levels(self) -> FloatArray:
        """Thrust of each valve when open (10,), N."""
        return np.array([self.f_m1_n] * 2 + [self.f_m2_n] * 8)

    def arms(self) -> FloatArray:
        """Arm of each thruster about its control axis (10,), m."""
        return np.array([self.l1_m] * 2 + [self.l2_m] * 8)


def load_flight_config(path: str | Path | None = None) -> FlightGncConfig:
    """Load config/flight_gnc.yaml (or `path`); GncConfigError names a bad field."""
    return load_yaml_model(FlightGncConfig, path, "flight_gnc.yaml")


def flight_config_from_mapping(values: dict[str, object], source: str = "parameters") -> FlightGncConfig:
    """Build FlightGncConfig from a mapping (e.g. node parameters); GncConfigError on a bad field."""
    return build_model(FlightGncConfig, values, source)


def attitude_error(R_wc: ArrayLike, yaw_reference: float) -> FloatArray:
    """Quaternion attitude error e (N, 3) in rad on (X_c, Y_c, Z_c) of R_WC (N, 3, 3) to the reference.

    q_e = q_ref^-1 (x) q_WC with q_ref level and rotated `yaw_reference` (rad) about the vertical;
    e = 2 atan2(|v|, |w|) sign(w) v / |v| with q_e = (v, w), i.e. the shortest rotation vector.
    """
    from scipy.spatial.transform import Rotation  # here only: importing the GNC stays scipy-free

    R = np.asarray(R_wc, dtype=float).reshape(-1, 3, 3)
    q_ref = Rotation.from_matrix(R_world_from_control(0.0, yaw_reference, 0.0))
    q_e = (q_ref.inv() * Rotation.from_matrix(R)).as_quat()  # (x, y, z, w), body-side error
    v, w = q_e[:, :3], q_e[:, 3:]
    v = np.where(w < 0.0, -v, v)
    norm = np.linalg.norm(v, axis=1, keepdims=True)
    angle = 2.0 * np.arctan2(norm, np.abs(w))
    with np.errstate(invalid="ignore", divide="ignore"):
        e_c = np.where(norm > 1e-12, v * (angle / np.where(norm > 0, norm, 1.0)), 2.0 * v)
    return enu_to_paper(e_c)  # control-frame components (x_C, y_C, z_C) -> (X_c, Y_c, Z_c)


def pwm_on_times(tau: ArrayLike, cfg: FlightGncConfig) -> FloatArray:
    """Valve on-times (N, 10) in s within one period, from commanded applied torques (N, 3) N m."""
    tq = np.asarray(tau, dtype=float).reshape(-1, 3)
    dirs = torque_directions()
    level_torque = cfg.levels() * cfg.arms()  # N m of one open valve
    period = cfg.control_period_s
    on = np.zeros((tq.shape[0], N_THRUSTERS))
    for j in range(3):
        for sgn in (1.0, -1.0):
            group = dirs[:, j] == sgn
            rows = tq[:, j] * sgn > 0.0
            if not rows.any():
                continue
            tau_max = level_torque[group].sum()
            t_raw = np.minimum(np.abs(tq[rows, j]) / tau_max, 1.0) * period
            on[np.ix_(rows, group)] = quantise_on_time(t_raw, cfg)[:, None]
    return on


def quantise_on_time(t_raw: ArrayLike, cfg: FlightGncConfig) -> FloatArray:
    """Apply the minimum impulse bit and the PWM resolution to raw on-times (s)."""
    t = np.asarray(t_raw, dtype=float)
    res, t_min = cfg.pwm_resolution_s, cfg.min_on_time_s
    q = np.minimum(np.round(t / res) * res, cfg.control_period_s)
    q = np.where(t < t_min, t_min, q)
    return np.where(t < 0.5 * t_min, 0.0, q)


class FlightGnc:
    """The flight-like GNC as a `Controller` (stateful: one loop state per sample).

    `gnc(t, attitude (N,3) rad, rates (N,3) rad/s, active (N,))` -> averaged thrusts (N,10) N;
    `gnc.step_quat(t, quat_body_world (N,4) xyzw, omega_body (N,3) rad/s, active)` is the same
    from an IMU's quaternion and body rates (no Euler-angle round trip).
    """

    def __init__(self, cfg: FlightGncConfig | None = None) -> None:
        self.cfg = cfg if cfg is not None else load_flight_config()
        self._yaw_ref = math.radians(self.cfg.yaw_reference_deg)
        self._kp = np.array(self.cfg.kp_nm_per_rad)
        self._kd = np.array(self.cfg.kd_nms_per_rad)
        self.reset()

    def reset(self) -> None:
        """Forget the loop's time base, states and held command (a new run)."""
        self._last_tick = -1
        self._last_t = -math.inf
        self.tick_time = math.nan
        self.state: np.ndarray | None = None
        self.on_times: FloatArray | None = None  # (N, 10) s, valve on-time of the current period
        self._held: FloatArray | None = None
        self._t_active = np.zeros(0)

    def __call__(self, t: float, attitude: ArrayLike, rates: ArrayLike, active: ArrayLike) -> FloatArray:
        th = as_n3(attitude, "attitude")
        R_wc = R_world_from_control(th[:, 2], th[:, 0], th[:, 1])
        return self._step(t, R_wc, as_n3(rates, "rates"), active)

    def step_quat(self, t: float, quat_body_world: ArrayLike, omega_body: ArrayLike, active: ArrayLike) -> FloatArray:
        """One call from an IMU sample: body->world quaternions (N, 4) xyzw, body rates (N, 3) rad/s."""
        q = np.asarray(quat_body_world, dtype=float).reshape(-1, 4)
        if not np.isfinite(q).all() or (np.linalg.norm(q, axis=1) < 1e-6).any():
            raise GncInputError("quaternion is not finite or has zero norm")
        R_wc = matmul3(R_from_quat(q), R_BODY_FROM_CONTROL)
        return self._step(t, R_wc, control_rates_from_body(as_n3(omega_body, "omega_body")), active)

    def _step(self, t: float, R_wc: FloatArray, rates: FloatArray, active: ArrayLike) -> FloatArray:
        n = R_wc.shape[0]
        act = np.asarray(active, dtype=bool).reshape(-1)
        if act.shape[0] != n or rates.shape[0] != n:
            raise GncInputError(f"active has {act.shape[0]} samples, rates {rates.shape[0]}, attitude {n}")
        if not math.isfinite(t):
            raise GncInputError(f"time {t} is not finite")
        if self.state is None or self.state.shape[0] != n or t < self._last_t:
            self.reset()
            self.state = np.full(n, LoopState.IDLE, dtype=np.uint8)
            self._held = np.zeros((n, N_THRUSTERS))
            self.on_times = np.zeros((n, N_THRUSTERS))
            self._t_active = np.full(n, math.inf)
        assert self.state is not None and self._held is not None and self.on_times is not None
        self._last_t = t
        st = self.state
        st[~act & (st == LoopState.ACTIVE)] = LoopState.DONE  # window over: valves shut at once
        self._t_active[act & np.isinf(self._t_active)] = t  # first sample seen inside the window
        k = math.floor(t / self.cfg.control_period_s + 1e-6)
        if k > self._last_tick:
            self._last_tick = k
            self.tick_time = k * self.cfg.control_period_s
            # the loop sees the window open at the first tick at or after its first active sample
            # (a tick executed late, by the first call after it, does not look back)
            opened = act & (st == LoopState.IDLE) & (self._t_active <= self.tick_time + 1e-9)
            st[opened] = LoopState.ACTIVE
            self._tick(R_wc, rates)
        off = st != LoopState.ACTIVE
        self._held[off] = 0.0
        self.on_times[off] = 0.0
        return self._held.copy()

    def _tick(self, R_wc: FloatArray, rates: FloatArray) -> None:
        assert self.state is not None
        st = self.state
        on = np.zeros((st.shape[0], N_THRUSTERS))
        live = st == LoopState.ACTIVE
        if live.any():
            if not (np.isfinite(R_wc[live]).all() and np.isfinite(rates[live]).all()):
                raise GncInputError("non-finite attitude or rate in an active sample")
            e = attitude_error(R_wc[live], self._yaw_ref)
            tau = -(self._kp * e + self._kd * rates[live])
            on[live] = pwm_on_times(tau, self.cfg)
        self.on_times = on
        self._held = self.cfg.levels() * on / self.cfg.control_period_s

    def instantaneous_thrust(self, t: float) -> FloatArray:
        """Valve-level thrust (N, 10) N at time t (s) within the current period (open: level, else 0)."""
        if self.on_times is None:
            raise GncInputError("instantaneous_thrust called before the first step")
        dt = t - self.tick_time
        return np.where((dt >= 0.0) & (dt < self.on_times - 1e-12), self.cfg.levels(), 0.0)

