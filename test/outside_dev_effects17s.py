"""Development effects of session 17 (sens17): SHORT SENSOR-SIDE GLITCHES on one channel ("the lander
is right, the sensor is not"), written outside the library through the plug-in API (issue 16), plus
a physical negative control. Each glitch starts t_rel = 50-250 ms after touchdown (sim clock) and
changes one signal only; the lander's motion is untouched.

* ``AccelHold``: one accelerometer axis (f_x, f_y or f_z, body) holds its value at t0 for T
  (20-60 ms): f_read(t) = f(t0) on [t0, t0 + T) (a data hold of the DAQ).
* ``AccelSpike``: one accelerometer axis reads f + A on [t0, t0 + T), T 3-10 ms, |A| 3-12 m/s^2.
* ``StrokeHold``: one strut's transducer holds its value at t0 for T (20-60 ms).
* ``PoseHold``: one CoM position axis of the pose (world x, y or z) holds its value for T (10-40 ms),
  a tracking dropout on one axis.
* ``PhysKick``: physical: a force box on the main body, F (world x or y) 400-900 N for 20-60 ms,
  no moment (N). It shows on the accelerometer as F/m while it acts, on the pose as a growing
  displacement and on the strokes: it must NOT be called sensor-side.

Corpus: ``mars-lander corpus --n 6 --seed 260 --truth-effect outside_dev_effects17s:AccelHold
--truth-effect outside_dev_effects17s:StrokeHold ... --out DIR`` (test/ on PYTHONPATH; kinds rotate
over clean and the effects named).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import Param
from mars_lander_sim.diagnose.truth import TruthEffect, _SensorTruth


def _window(t: np.ndarray, t_touch: float, t_rel: float, T: float) -> tuple[np.ndarray, int]:
    """The samples of [t0, t0 + T), t0 = t_touch + t_rel (s), and the index of t0's sample."""
    t0 = t_touch + t_rel
    i0 = int(np.searchsorted(t, t0))
    return (t >= t[min(i0, len(t) - 1)]) & (t < t0 + T), i0


class _Hold(_SensorTruth):
    """A hold of one column of one raw array of one channel: x(t) = x(t0) on [t0, t0 + T)."""

    answer = "unexplained"
    channels: tuple[str, ...] = ()
    key = ""
    n_cols = 3
    T_RANGE = (0.02, 0.06)
    params = (Param("t_rel", "s", 0.0, 1.0, 0.1, null=-1.0), Param("T", "s", 0.0, 0.2, 0.02),
              Param("col", "1", 1.0, 8.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(0.05, 0.25), rng.uniform(*cls.T_RANGE), float(rng.integers(1, cls.n_cols + 1))])

    def sensor(self, channel: str, t: np.ndarray, raw: dict[str, np.ndarray], k: int, t_touch: float) -> dict[str, np.ndarray]:
        t_rel, T, col = float(self.theta[k, 0]), float(self.theta[k, 1]), int(self.theta[k, 2]) - 1
        if channel not in self.channels or t_rel < 0 or T <= 0:
            return raw
        on, i0 = _window(t, t_touch, t_rel, T)
        x = raw[self.key].copy()
        x[on, col] = x[min(i0, len(t) - 1), col]
        self.mark(k, t_touch + t_rel)
        return {**raw, self.key: x}


class AccelHold(_Hold):
    """One accelerometer axis (col 1-3: f_x, f_y, f_z body, m/s^2) holds f(t0) for T (s)."""

    name = "accel_hold"
    channels = ("accel", "imu")
    key = "f"


class StrokeHold(_Hold):
    """One strut's transducer (col 1-8, m) holds its reading at t0 for T (s)."""

    name = "stroke_hold"
    channels = ("strokes",)
    key = "stroke"
    n_cols = 8

    @classmethod
    def leg_for(cls, theta_row: np.ndarray) -> int:
        return (int(theta_row[2]) - 1) // 2 + 1


class PoseHold(_Hold):
    """One CoM position axis of the pose (col 1-3: world x, y, z, m) holds its value for T (s)."""

    name = "pose_hold"
    channels = ("pose",)
    key = "pos"
    T_RANGE = (0.01, 0.04)


class AccelSpike(_SensorTruth):
    """One accelerometer axis reads f + A on [t0, t0 + T) (A m/s^2, T s, axis 1-3 body)."""

    name = "accel_spike"
    answer = "unexplained"
    params = (Param("t_rel", "s", 0.0, 1.0, 0.1, null=-1.0), Param("T", "s", 0.0, 0.05, 0.005),
              Param("A", "m/s^2", -50.0, 50.0, 5.0), Param("axis", "1", 1.0, 3.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(0.05, 0.25), rng.uniform(0.003, 0.010),
                         rng.choice([-1.0, 1.0]) * rng.uniform(3.0, 12.0), float(rng.integers(1, 4))])

    def sensor(self, channel: str, t: np.ndarray, raw: dict[str, np.ndarray], k: int, t_touch: float) -> dict[str, np.ndarray]:
        t_rel, T, A, ax = (float(v) for v in self.theta[k])
        if channel not in ("accel", "imu") or t_rel < 0 or T <= 0:
            return raw
        on, _ = _window(t, t_touch, t_rel, T)
        f = raw["f"].copy()
        f[on, int(ax) - 1] += A
        self.mark(k, t_touch + t_rel)
        return {**raw, "f": f}


class PhysKick(TruthEffect):
    """Physical: F_W = F e_axis (world x or y, N) on the main body for t_touch + t_rel <= t <
    t_touch + t_rel + T (s), no moment (Newton: the CoM's acceleration changes by F/m)."""

    name = "phys_kick"
    answer = "unexplained"
    params = (Param("t_rel", "s", 0.0, 1.0, 0.1, null=-1.0), Param("T", "s", 0.0, 0.2, 0.02),
              Param("F", "N", -3000.0, 3000.0, 500.0, null=0.0), Param("axis", "1", 1.0, 2.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(0.05, 0.25), rng.uniform(0.02, 0.06),
                         rng.choice([-1.0, 1.0]) * rng.uniform(400.0, 900.0), float(rng.integers(1, 3))])

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        n = self.ctx.n_samples
        fn = np.asarray(s["pad_force"], dtype=float) @ self.ctx.normal          # (N, 4) N
        td = self.__dict__.setdefault("_t_td", np.full(n, np.inf))   # touchdown: a pad's normal force > 1 N
        td[:] = np.where(np.isinf(td) & (fn > 1.0).any(axis=1), t, td)
        t0 = td + self.theta[:, 0]
        on = (t >= t0) & (t < t0 + self.theta[:, 1]) & (self.theta[:, 0] >= 0)
        F = np.zeros((n, 3))
        ax = self.theta[:, 3].astype(int) - 1
        F[np.arange(n), ax] = np.where(on, self.theta[:, 2], 0.0)
        self.log(t, np.abs(F).max(axis=1))
        return F, np.zeros_like(F)
