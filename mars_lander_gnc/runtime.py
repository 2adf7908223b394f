"""What a GNC node does per message, without rclpy: the thruster window and IMU-driven cores.

`ThrusterWindow` follows the landing sequence from PhaseEvents (docs/icd.md, GNC side):
the window opens at the ENGINE_OFF event's stamp t_off and is active for Imu stamps t with
    t_off <= t < t_off + window_s          (integer nanoseconds, so the edges are exact)
It closes early at THRUSTERS_WINDOW_OVER (for t >= its stamp) or ABORTED; a later ENGINE_OFF
(a new run) re-arms it. Before any ENGINE_OFF it is inactive.

`PaperImuCore` and `FlightImuCore` turn one Imu sample (body->world quaternion xyzw, body rates
rad/s, stamp) into the ten thrusts (N, order A1, A2, B1..B8), through the frames module.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from mars_lander_gnc.errors import GncInputError
from mars_lander_gnc.flight import FlightGnc
from mars_lander_gnc.law import PaperAttitudeLaw
from mars_lander_sim.common.frames import FloatArray, control_angles_from_quat, control_rates_from_body

#: PhaseEvent codes (mars_lander_msgs/msg/PhaseEvent; a ROS test checks they match).
FIRST_CONTACT, SHUTDOWN_COMMAND, ENGINE_OFF, THRUSTERS_WINDOW_OVER, AT_REST, ABORTED = 1, 2, 3, 4, 5, 6

NS_PER_S = 1_000_000_000


def stamp_ns(sec: int, nanosec: int) -> int:
    """A builtin_interfaces/Time as integer nanoseconds."""
    return int(sec) * NS_PER_S + int(nanosec)


class ThrusterWindow:
    """The attitude-thruster window after main-engine cut-off (Section 3.5: 2 s), on stamps in ns."""

    def __init__(self, window_s: float) -> None:
        self.window_ns = int(round(window_s * NS_PER_S))
        self.t_off_ns: int | None = None
        self.t_over_ns: int | None = None
        self.aborted = False

    def on_event(self, event: int, stamp: int) -> None:
        """Take a PhaseEvent code and its stamp (ns)."""
        if event == ENGINE_OFF:
            self.t_off_ns, self.t_over_ns, self.aborted = stamp, None, False
        elif event == THRUSTERS_WINDOW_OVER:
            self.t_over_ns = stamp
        elif event == ABORTED:
            self.aborted = True

    def active(self, t_ns: int) -> bool:
        """True if thrusters may fire at stamp t_ns (ns)."""
        if self.t_off_ns is None or self.aborted:
            return False
        if self.t_over_ns is not None and t_ns >= self.t_over_ns >= self.t_off_ns:
            return False
        return self.t_off_ns <= t_ns < self.t_off_ns + self.window_ns


def _imu_arrays(quat_xyzw: ArrayLike, omega_body: ArrayLike) -> tuple[FloatArray, FloatArray]:
    q = np.asarray(quat_xyzw, dtype=float).reshape(1, 4)
    w = np.asarray(omega_body, dtype=float).reshape(1, 3)
    if not (np.isfinite(q).all() and np.isfinite(w).all()):
        raise GncInputError("Imu orientation or angular velocity is not finite")
    n = float(np.linalg.norm(q))
    if abs(n - 1.0) > 1e-3:
        raise GncInputError(f"Imu orientation is not a unit quaternion (norm {n:.6g})")
    return q, w


class PaperImuCore:
    """Eq. 3-4 (`PaperAttitudeLaw`) from one Imu sample."""

    def __init__(self, law: PaperAttitudeLaw) -> None:
        self.law = law

    def compute(self, t: float, quat_xyzw: ArrayLike, omega_body: ArrayLike, active: bool) -> FloatArray:
        """Thrusts (10,) N at time t (s) from the body->world quaternion and body rates (rad/s)."""
        q, w = _imu_arrays(quat_xyzw, omega_body)
        if not active:  # the law's output and state for an inactive sample: zeros, nothing latched
            return np.zeros(10)
        att = control_angles_from_quat(q)
        return self.law(t, att, control_rates_from_body(w), np.array([active]))[0]


class FlightImuCore:
    """The flight-like GNC (`FlightGnc`, stateful fixed-rate loop) from one Imu sample."""

    def __init__(self, gnc: FlightGnc) -> None:
        self.gnc = gnc

    def compute(self, t: float, quat_xyzw: ArrayLike, omega_body: ArrayLike, active: bool) -> FloatArray:
        """Averaged thrusts (10,) N at time t (s) from the body->world quaternion and body rates."""
        q, w = _imu_arrays(quat_xyzw, omega_body)
        return self.gnc.step_quat(t, q, w, np.array([active]))[0]
