"""Development effects of session 8 (naming and proposals), written outside the library through the
plug-in API (issue 16; docs/diagnose.md "Session 8: naming and proposals").

Four kinds, two on one leg's struts whose force depends on the **stroke** (so a library friction
acting from touchdown is the wrong answer) and two on the **accelerometer** channel itself (the
lander is right, the sensor is not; none is a library sensor term):

* ``StrutBindPastStroke``: both struts of one leg bind once their stroke passes D_b (a burr in
  the bore): a friction-like force F_b tanh(v / v_e) switched on over 1 mm of stroke past D_b,
  zero below it;
* ``StrutCrushBump``: both struts of one leg carry a crush-force peak over a stroke range (a denser
  honeycomb layer): A exp(-((D - D_c) / w)^2 / 2) while compressing;
* ``AccelDelay``: the accelerometer's three axes read the specific force tau late (a filter or a
  buffering delay): f_read(t) = f(t - tau);
* ``AccelMisalign``: the accelerometer is mounted tilted by eps about one body axis (x or y):
  f_read = R_axis(eps) f, so part of the large vertical crush deceleration shows on a horizontal axis.

Each logs |effect| (the key's onset: truth.TruthEffect.onset) or marks it (sensor effects: from the
touchdown on, when the specific force starts to change) and gives its leg where it is local (its
``leg`` parameter). Corpus: ``generate(15, 80, effects=list(NEW8N))`` (test/ on PYTHONPATH): 3 of each
kind and 3 clean.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import Param
from mars_lander_sim.diagnose.truth import TruthEffect, _SensorTruth
from outside_dev_effects6 import _leg_onehot  # (N, 4) one-hot of leg numbers 1..4


class StrutBindPastStroke(TruthEffect):
    """Both struts of one leg bind once their stroke passes D_b (a burr in the bore):
        F = F_b tanh(v / 0.01) clip((D - D_b) / 0.001, 0, 1)    (N, + resists compression;
    D stroke m, v = dD/dt m/s, F_b N): a dry friction present only beyond D_b."""

    name = "strut_bind_past_stroke"
    answer = "unexplained"
    params = (Param("F_b", "N", 0.0, 5000.0, 1000.0), Param("D_b", "m", 0.0, 0.05, 0.005),
              Param("leg", "1", 1.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(800.0, 2000.0), rng.uniform(0.003, 0.008), float(rng.integers(1, 5))])

    def strut_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        D = np.asarray(s["stroke"], dtype=float)                               # (N, 4, 2) m
        v = self.rate("stroke", t, D)
        on = np.clip((D - self.p("D_b")[:, None, None]) / 0.001, 0.0, 1.0)
        F = self.p("F_b")[:, None, None] * np.tanh(v / 0.01) * on * _leg_onehot(self.theta[:, 2])[..., None]
        self.log(t, np.abs(F).max(axis=(1, 2)))
        return F


class StrutCrushBump(TruthEffect):
    """Both struts of one leg crush through a denser honeycomb layer centred at stroke D_c:
        F = A exp(-((D - D_c) / w)^2 / 2) tanh(max(v, 0) / 0.002)    (N, while compressing;
    A N, D_c m, w m): a force peak over a stroke range, nothing before or after it."""

    name = "strut_crush_bump"
    answer = "unexplained"
    params = (Param("A", "N", 0.0, 6000.0, 1000.0), Param("D_c", "m", 0.0, 0.05, 0.005),
              Param("w", "m", 0.0005, 0.01, 0.002, null=0.002), Param("leg", "1", 1.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(1500.0, 3000.0), rng.uniform(0.004, 0.012), rng.uniform(0.0015, 0.004),
                         float(rng.integers(1, 5))])

    def strut_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        D = np.asarray(s["stroke"], dtype=float)                               # (N, 4, 2) m
        v = self.rate("stroke", t, D)
        x = (D - self.p("D_c")[:, None, None]) / np.maximum(self.p("w"), 1e-4)[:, None, None]
        F = self.p("A")[:, None, None] * np.exp(-0.5 * x * x) * np.tanh(np.maximum(v, 0.0) / 0.002) \
            * _leg_onehot(self.theta[:, 3])[..., None]
        self.log(t, np.abs(F).max(axis=(1, 2)))
        return F


class AccelDelay(_SensorTruth):
    """The accelerometer reads the specific force tau late on all three axes (s):
        f_read(t) = f(t - tau)   (linear interpolation on the truth's output grid)."""

    name = "accel_delay"
    answer = "unexplained"
    params = (Param("tau", "s", 0.0, 0.02, 0.003),)

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(0.003, 0.008)])

    def sensor(self, channel: str, t: np.ndarray, raw: dict[str, np.ndarray], k: int, t_touch: float) -> dict[str, np.ndarray]:
        tau = float(self.theta[k, 0])
        if channel not in ("accel", "imu") or tau <= 0.0:
            return raw
        self.mark(k, t_touch)  # the reading departs when the specific force starts to change
        f = raw["f"]
        g = np.column_stack([np.interp(t - tau, t, f[:, j]) for j in range(f.shape[1])])
        return {**raw, "f": g}


class AccelMisalign(_SensorTruth):
    """The accelerometer is mounted tilted by eps (rad) about body axis x (axis 0) or y (axis 1):
        f_read = R_axis(eps) f   (a rotation of the specific force vector, body axes)."""

    name = "accel_misalign"
    answer = "unexplained"
    params = (Param("eps", "rad", -0.1, 0.1, 0.02), Param("axis", "1", 0.0, 1.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.choice([-1.0, 1.0]) * np.deg2rad(rng.uniform(1.5, 3.5)), float(rng.integers(0, 2))])

    def sensor(self, channel: str, t: np.ndarray, raw: dict[str, np.ndarray], k: int, t_touch: float) -> dict[str, np.ndarray]:
        eps = float(self.theta[k, 0])
        if channel not in ("accel", "imu") or eps == 0.0:
            return raw
        self.mark(k, t_touch)
        c, s = np.cos(eps), np.sin(eps)
        f = raw["f"].copy()
        if int(self.theta[k, 1]) == 0:   # about x: y and z mix
            f[:, 1], f[:, 2] = c * raw["f"][:, 1] - s * raw["f"][:, 2], s * raw["f"][:, 1] + c * raw["f"][:, 2]
        else:                            # about y: z and x mix
            f[:, 0], f[:, 2] = c * raw["f"][:, 0] + s * raw["f"][:, 2], -s * raw["f"][:, 0] + c * raw["f"][:, 2]
        return {**raw, "f": f}


NEW8N = (StrutBindPastStroke, StrutCrushBump, AccelDelay, AccelMisalign)
