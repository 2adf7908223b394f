"""Development effects of session 9 (sensor-side mismatches on the strokes), written outside the
library through the plug-in API (issue 16; docs/diagnose.md "Session 9: sensor-side proposals for
the strokes").

Three kinds on ONE stroke transducer (the lander is right, the sensor is not) and one physical
negative control on ONE strut (the lander is wrong, the sensor is right):

* ``StrokeGainStrut``: one strut's transducer reads (1 + g) D about the stroke zero (a gain error,
  |g| 6-15 %);
* ``StrokeLagStrut``: one strut's transducer reads through a first-order lag tau (a signal
  conditioner, tau 2-6 ms): tau dy/dt + y = D;
* ``StrokeOffsetStep``: one strut's reading steps by b (0.3-1.0 mm, either sign) t_s = 20-200 ms
  after touchdown (the transducer's zero slips at a shock) and stays;
* ``StrutSeizeOne``: one secondary strut's bushing drags (physical): an extra dry friction
  F = F_c tanh(v / 0.005) on that strut alone (F_c 0.8-2 kN; N, + resists compression, Eq. (1)'s
  crush force plus this). Its stroke is shorter, as if a gain error read it short, but the lander
  moves differently too: it must not be proposed as a sensor.

Struts are numbered 1-8 leg-major (leg i's struts are 2i - 1 and 2i; the stroke channel's column
strut - 1); ``leg_for`` gives the strut's leg. Sensor effects mark their onset (the first sample
where the reading departs by > 5 % of its largest departure); the physical one logs |F|. Corpus:
``generate(10, 88, effects=list(NEW9S))`` (test/ on PYTHONPATH): 2 of each kind and 2 clean; seed 89
with larger offset steps and a stronger seize (``NEW9S_89``: seed 88's were not detected).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import Param
from mars_lander_sim.diagnose.truth import TruthEffect, _SensorTruth


class _OneStrut:
    """Mixin: the effect's parameter ``strut`` (1-8, leg-major) gives the key's leg."""

    params: tuple[Param, ...]

    @classmethod
    def leg_for(cls, theta_row: np.ndarray) -> int | None:
        names = [p.name for p in cls.params]
        return (int(theta_row[names.index("strut")]) - 1) // 2 + 1


def _mark_departure(eff: _SensorTruth, k: int, t: np.ndarray, before: np.ndarray, after: np.ndarray,
                    t_touch: float) -> None:
    dev = np.abs(after - before)
    on = np.flatnonzero(dev > 0.05 * dev.max()) if dev.max() > 0 else np.array([], dtype=int)
    eff.mark(k, float(t[on[0]]) if on.size else t_touch)


class StrokeGainStrut(_OneStrut, _SensorTruth):
    """One strut's stroke transducer reads (1 + g) D (g dimensionless, D m, about the stroke zero)."""

    name = "stroke_gain_strut"
    answer = "unexplained"
    params = (Param("g", "1", -0.3, 0.3, 0.05), Param("strut", "1", 1.0, 8.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.choice([-1.0, 1.0]) * rng.uniform(0.06, 0.15), float(rng.integers(1, 9))])

    def sensor(self, channel: str, t: np.ndarray, raw: dict[str, np.ndarray], k: int, t_touch: float) -> dict[str, np.ndarray]:
        g = float(self.theta[k, 0])
        if channel != "strokes" or g == 0.0:
            return raw
        j = int(self.theta[k, 1]) - 1
        D = raw["stroke"].copy()  # (T, 8) m
        D[:, j] = (1.0 + g) * raw["stroke"][:, j]
        _mark_departure(self, k, t, raw["stroke"][:, j], D[:, j], t_touch)
        return {**raw, "stroke": D}


class StrokeLagStrut(_OneStrut, _SensorTruth):
    """One strut's transducer reads through a first-order lag tau (s): tau dy/dt + y = D (m), exact
    for a sample-held input."""

    name = "stroke_lag_strut"
    answer = "unexplained"
    params = (Param("tau", "s", 0.0, 0.02, 0.003), Param("strut", "1", 1.0, 8.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(0.002, 0.006), float(rng.integers(1, 9))])

    def sensor(self, channel: str, t: np.ndarray, raw: dict[str, np.ndarray], k: int, t_touch: float) -> dict[str, np.ndarray]:
        tau = float(self.theta[k, 0])
        if channel != "strokes" or tau <= 0.0:
            return raw
        j = int(self.theta[k, 1]) - 1
        x = raw["stroke"][:, j]
        y = np.empty_like(x)
        y[0] = x[0]
        e = np.exp(-np.diff(t) / tau)
        for i in range(1, len(t)):
            y[i] = e[i - 1] * y[i - 1] + (1.0 - e[i - 1]) * x[i - 1]
        D = raw["stroke"].copy()
        D[:, j] = y
        _mark_departure(self, k, t, x, y, t_touch)
        return {**raw, "stroke": D}


class StrokeOffsetStep(_OneStrut, _SensorTruth):
    """One strut's reading steps by b (m) at t_s (s) after touchdown and stays: y = D + b H(t - t_touch - t_s)."""

    name = "stroke_offset_step"
    answer = "unexplained"
    params = (Param("b", "m", -0.005, 0.005, 0.0005), Param("t_s", "s", 0.0, 0.5, 0.05),
              Param("strut", "1", 1.0, 8.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.choice([-1.0, 1.0]) * rng.uniform(0.0003, 0.001), rng.uniform(0.02, 0.2),
                         float(rng.integers(1, 9))])

    def sensor(self, channel: str, t: np.ndarray, raw: dict[str, np.ndarray], k: int, t_touch: float) -> dict[str, np.ndarray]:
        b = float(self.theta[k, 0])
        if channel != "strokes" or b == 0.0:
            return raw
        j = int(self.theta[k, 2]) - 1
        t0 = t_touch + float(self.theta[k, 1])
        D = raw["stroke"].copy()
        D[:, j] = raw["stroke"][:, j] + b * (t >= t0)
        self.mark(k, t0)
        return {**raw, "stroke": D}


class StrutSeizeOne(_OneStrut, TruthEffect):
    """One secondary strut's bushing drags (physical): F = F_c tanh(v / 0.005) on that strut alone
    (N, + resists compression; v = dD/dt m/s, F_c N)."""

    name = "strut_seize_one"
    answer = "unexplained"
    params = (Param("F_c", "N", 0.0, 5000.0, 1000.0), Param("strut", "1", 1.0, 8.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(800.0, 2000.0), float(rng.integers(1, 9))])

    def strut_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        D = np.asarray(s["stroke"], dtype=float)                               # (N, 4, 2) m
        v = self.rate("stroke", t, D)
        mask = np.zeros(D.shape)
        j = np.clip(self.theta[:, 1].astype(int), 1, 8) - 1
        mask[np.arange(D.shape[0]), j // 2, j % 2] = 1.0
        F = self.p("F_c")[:, None, None] * np.tanh(v / 0.005) * mask
        self.log(t, np.abs(F).max(axis=(1, 2)))
        return F


class StrokeOffsetStepLarge(StrokeOffsetStep):
    """:class:`StrokeOffsetStep` with b 0.6-1.5 mm (seed 88's 0.34-0.37 mm steps were not detected)."""

    name = "stroke_offset_step_large"

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.choice([-1.0, 1.0]) * rng.uniform(0.0006, 0.0015), rng.uniform(0.02, 0.2),
                         float(rng.integers(1, 9))])


class StrutSeizeOneStrong(StrutSeizeOne):
    """:class:`StrutSeizeOne` with F_c 2-4 kN (seed 88's 1.1-1.2 kN were not detected)."""

    name = "strut_seize_one_strong"

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(2000.0, 4000.0), float(rng.integers(1, 9))])


NEW9S = (StrokeGainStrut, StrokeLagStrut, StrokeOffsetStep, StrutSeizeOne)
#: Seed 89's corpus: ``generate(10, 89, effects=list(NEW9S_89))``, 2 of each and 2 clean.
NEW9S_89 = (StrokeOffsetStepLarge, StrutSeizeOneStrong, StrokeGainStrut, StrokeLagStrut)
