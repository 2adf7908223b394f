"""Development effects of session 10 (the sensor-law helper): NON-LINEAR sensor laws on one channel, written
outside the library through the plug-in API (issue 16), plus a physical negative control.

* AccelSat: the accelerometer's f_z clips at +-c, c = frac x that sample's own peak |f_z| after
  touchdown (frac 0.55-0.85; null frac = 1: clip at the peak itself = no effect).
* AccelDeadband: f_z reads sign(f) max(|f| - b, 0) (b 1.5-4 m/s^2; null b = 0: no effect).
* AccelCubic: f_z reads f + k3 f^3 / (50 m/s^2)^2 (k3 -0.12..-0.05 or +0.05..+0.12; null 0).
* StrokeSat: one strut's transducer reads min(D, c), c = frac x that strut's peak stroke
  (frac 0.5-0.85; null frac = 1: no effect).
* PhysCrushCap: physical: every strut's crush force is lower by dF once its stroke passes D0
  (dF 1.5-4 kN, D0 2-6 mm): F = -dF tanh(v / 0.005) clip((D - D0) / 1 mm, 0, 1) (N, + resists
  compression). The peak deceleration is capped as if the accelerometer saturated, but the lander
  moves differently: it must never be proposed as a sensor law.

Absolute levels (m/s^2, m) are appended to $SAT10_LEVEL_LOG (json lines: effect, theta, level) when set
(the clip's level depends on the sample's own peak, which the answer key does not hold). The same file
as /work/scratch/sat10/sat_effects.py, the development corpora's (docs/diagnose.md, "Session 10:
sensor-law proposals"): ``mars-lander corpus --seed 102 --truth-effect sat_effects:AccelSat ...``.
"""
from __future__ import annotations

import json
import os
from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import Param
from mars_lander_sim.diagnose.truth import TruthEffect, _SensorTruth


def _log(name: str, theta: np.ndarray, level: float) -> None:
    p = os.environ.get("SAT10_LEVEL_LOG")
    if p:
        with open(p, "a") as fh:
            fh.write(json.dumps({"effect": name, "theta": [float(x) for x in theta], "level": level}) + "\n")


def _mark(eff: _SensorTruth, k: int, t: np.ndarray, before: np.ndarray, after: np.ndarray, t_touch: float) -> None:
    dev = np.abs(after - before)
    on = np.flatnonzero(dev > 0.05 * dev.max()) if dev.max() > 0 else np.array([], dtype=int)
    eff.mark(k, float(t[on[0]]) if on.size else t_touch)


class _AccelZLaw(_SensorTruth):
    """A law on the accelerometer's f_z: ``law(f_z, p, t, t_touch)`` with p this sample's one
    parameter; no effect where ``off(p)``; the level logged when ``level`` is set."""

    def off(self, p: float) -> bool:
        raise NotImplementedError

    def law(self, fz: np.ndarray, p: float, t: np.ndarray, t_touch: float) -> tuple[np.ndarray, float | None]:
        """(the reading, the absolute level to log or None)."""
        raise NotImplementedError

    def sensor(self, channel: str, t: np.ndarray, raw: dict[str, np.ndarray], k: int, t_touch: float) -> dict[str, np.ndarray]:
        p = float(self.theta[k, 0])
        if channel not in ("accel", "imu") or self.off(p):
            return raw
        f = raw["f"].copy()
        f[:, 2], level = self.law(f[:, 2], p, t, t_touch)
        _mark(self, k, t, raw["f"][:, 2], f[:, 2], t_touch)
        if level is not None:
            _log(self.name, self.theta[k], level)
        return {**raw, "f": f}


class AccelSat(_AccelZLaw):
    """f_z clipped at +-c, c = frac * max |f_z| after touchdown (m/s^2)."""

    name = "accel_sat"
    answer = "unexplained"
    params = (Param("frac", "1", 0.3, 1.0, 0.1, null=1.0),)

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(0.55, 0.85)])

    def off(self, p: float) -> bool:
        return p >= 1.0

    def law(self, fz: np.ndarray, p: float, t: np.ndarray, t_touch: float) -> tuple[np.ndarray, float | None]:
        c = p * float(np.abs(fz[t >= t_touch]).max())
        return np.clip(fz, -c, c), c


class AccelDeadband(_AccelZLaw):
    """f_z reads sign(f) max(|f| - b, 0) (b m/s^2)."""

    name = "accel_deadband"
    answer = "unexplained"
    params = (Param("b", "m/s^2", 0.0, 10.0, 1.0, null=0.0),)

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(1.5, 4.0)])

    def off(self, p: float) -> bool:
        return p <= 0.0

    def law(self, fz: np.ndarray, p: float, t: np.ndarray, t_touch: float) -> tuple[np.ndarray, float | None]:
        return np.sign(fz) * np.maximum(np.abs(fz) - p, 0.0), p


class AccelCubic(_AccelZLaw):
    """f_z reads f + k3 f^3 / F_REF^2, F_REF = 50 m/s^2 (k3 dimensionless)."""

    name = "accel_cubic"
    answer = "unexplained"
    F_REF = 50.0
    params = (Param("k3", "1", -0.3, 0.3, 0.05, null=0.0),)

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.choice([-1.0, 1.0]) * rng.uniform(0.05, 0.12)])

    def off(self, p: float) -> bool:
        return p == 0.0

    def law(self, fz: np.ndarray, p: float, t: np.ndarray, t_touch: float) -> tuple[np.ndarray, float | None]:
        return fz + p * fz ** 3 / self.F_REF ** 2, None


class StrokeSat(_SensorTruth):
    """One strut's transducer reads min(D, c), c = frac * that strut's peak stroke (m)."""

    name = "stroke_sat"
    answer = "unexplained"
    params = (Param("frac", "1", 0.3, 1.0, 0.1, null=1.0), Param("strut", "1", 1.0, 8.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(0.5, 0.85), float(rng.integers(1, 9))])

    @classmethod
    def leg_for(cls, theta_row: np.ndarray) -> int:
        return (int(theta_row[1]) - 1) // 2 + 1

    def sensor(self, channel: str, t: np.ndarray, raw: dict[str, np.ndarray], k: int, t_touch: float) -> dict[str, np.ndarray]:
        frac = float(self.theta[k, 0])
        if channel != "strokes" or frac >= 1.0:
            return raw
        j = int(self.theta[k, 1]) - 1
        D = raw["stroke"].copy()
        c = frac * float(D[:, j].max())
        D[:, j] = np.minimum(D[:, j], c)
        _mark(self, k, t, raw["stroke"][:, j], D[:, j], t_touch)
        _log(self.name, self.theta[k], c)
        return {**raw, "stroke": D}


class PhysCrushCap(TruthEffect):
    """Physical: every strut's crush force lower by dF past a stroke D0 (N, m)."""

    name = "phys_crush_cap"
    answer = "unexplained"
    params = (Param("dF", "N", 0.0, 8000.0, 1000.0, null=0.0), Param("D0", "m", 0.0, 0.05, 0.002, null=0.004))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(1500.0, 4000.0), rng.uniform(0.002, 0.006)])

    def strut_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        D = np.asarray(s["stroke"], dtype=float)                               # (N, 4, 2) m
        v = self.rate("stroke", t, D)
        on = np.clip((D - self.p("D0")[:, None, None]) / 0.001, 0.0, 1.0)
        F = -self.p("dF")[:, None, None] * np.tanh(v / 0.005) * on
        self.log(t, np.abs(F).max(axis=(1, 2)))
        return F
