"""Development effects of session 8, written outside the library through the plug-in API (issue 16).

Three kinds that all start *well after touchdown* (0.1-0.5 s after the first pad lands) and move
the pose by millimetres, the class the detector missed in session 7 (docs/diagnose.md, "Session 8:
late changes"):

* ``LateSoilShear``: the soil under one pad gives way sideways t_s after first contact: the pad is
  pushed along a fixed horizontal direction by a fraction s of its own normal load (the bearing
  surface tilts by atan(s)), ramped in over 20 ms;
* ``LateBodyPush``: a horizontal force on the body (a snagged umbilical pulled taut, a gust on a
  panel) of F_p newtons along a fixed direction from t_p after first contact, ramped in over 20 ms
  and held;
* ``LatePadSettle``: the soil under one pad settles t_s after first contact: the pad's normal force
  is scaled by (1 - s) from then on (ramped over 40 ms), so the pad sinks and the lander tilts
  towards it.

Each logs |effect| (the key's onset: the first instant the effect exceeds 5 % of its peak) and
has a ``leg`` parameter where it is local to one leg (truth.TruthEffect.leg_for). Corpus for
development: ``generate(12, S, effects=list(NEW8))`` with S in 80-99 (test/ on PYTHONPATH): 3 of
each kind and 3 clean.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import Param
from mars_lander_sim.diagnose.truth import TrueAccelDrift, TruthEffect
from outside_dev_effects6 import _leg_onehot  # (N, 4) one-hot of leg numbers 1..4


def _since_contact(t: float, s: dict[str, Any]) -> np.ndarray:
    """(N,) time since the first pad's contact, s (-inf before it)."""
    tc = np.asarray(s["t_contact"], dtype=float)
    return np.where(np.isfinite(tc), t - tc, -np.inf)


def _ramp(x: np.ndarray, width: float) -> np.ndarray:
    """0 before x = 0, linear to 1 at x = width (s), 1 after."""
    return np.clip(x / width, 0.0, 1.0)


class LateSoilShear(TruthEffect):
    """The soil under one pad gives way sideways t_s after first contact:
        dF = s ramp_20ms(t - t_c - t_s) F_n (cos phi, sin phi, 0)   (N, world; F_n the pad's normal
    force N), the bearing surface tilted by atan(s) towards phi."""

    name = "late_soil_shear"
    answer = "unexplained"
    params = (Param("s", "1", 0.0, 1.0, 0.1), Param("t_s", "s", 0.0, 1.0, 0.2),
              Param("phi", "rad", -np.pi, np.pi, 1.0), Param("leg", "1", 1.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(0.15, 0.30), rng.uniform(0.1, 0.5), rng.uniform(-np.pi, np.pi),
                         float(rng.integers(1, 5))])

    def pad_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        n = self.ctx.normal
        F = np.asarray(s["pad_force"], dtype=float)                            # (N, 4, 3)
        fn = np.clip(F @ n, 0.0, None)                                         # (N, 4)
        ramp = _ramp(_since_contact(t, s) - self.p("t_s"), 0.02)               # (N,)
        phi = self.p("phi")
        d = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1)  # (N, 3)
        mag = self.p("s")[:, None] * ramp[:, None] * fn * _leg_onehot(self.theta[:, 3])  # (N, 4)
        self.log(t, mag.max(axis=1))
        return mag[..., None] * d[:, None, :]


class LateBodyPush(TruthEffect):
    """A horizontal force on the body from t_p after first contact, ramped in over 20 ms and held:
        F = F_p ramp_20ms(t - t_c - t_p) (cos phi, sin phi, 0)   (N, world), no moment."""

    name = "late_body_push"
    answer = "unexplained"
    params = (Param("F_p", "N", 0.0, 2000.0, 200.0), Param("t_p", "s", 0.0, 1.0, 0.2),
              Param("phi", "rad", -np.pi, np.pi, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(250.0, 500.0), rng.uniform(0.1, 0.5), rng.uniform(-np.pi, np.pi)])

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        ramp = _ramp(_since_contact(t, s) - self.p("t_p"), 0.02)
        phi = self.p("phi")
        F = (self.p("F_p") * ramp)[:, None] * np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1)
        self.log(t, np.abs(self.p("F_p") * ramp))
        return F, np.zeros_like(F)


class LatePadSettle(TruthEffect):
    """The soil under one pad settles t_s after first contact: its normal force is scaled by
    (1 - s ramp_40ms(t - t_c - t_s)),
        dF = -s ramp (F . n) n   (N, world),
    so the pad sinks until the softer soil carries its share again."""

    name = "late_pad_settle"
    answer = "unexplained"
    params = (Param("s", "1", 0.0, 1.0, 0.2), Param("t_s", "s", 0.0, 1.0, 0.2), Param("leg", "1", 1.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(0.3, 0.6), rng.uniform(0.1, 0.5), float(rng.integers(1, 5))])

    def pad_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        n = self.ctx.normal
        F = np.asarray(s["pad_force"], dtype=float)
        fn = np.clip(F @ n, 0.0, None)
        ramp = _ramp(_since_contact(t, s) - self.p("t_s"), 0.04)
        mag = self.p("s")[:, None] * ramp[:, None] * fn * _leg_onehot(self.theta[:, 2])
        self.log(t, mag.max(axis=1))
        return -mag[..., None] * n


NEW8 = (LateSoilShear, LateBodyPush, LatePadSettle)


class WeakLateDrift(TrueAccelDrift):
    """The library's late accelerometer drift (truth.TrueAccelDrift) at the weak corner of its drawing
    range: 2.0-2.5 m/s^3 on a horizontal axis (x or y) from 0.30-0.35 s after touchdown - the case the
    single scan-alone threshold missed (its ramp |Z| under 49) and the window score does not always
    catch (a development stand-in for the blind misses of the session-7 benchmark seeds; same answer,
    accel_bias_drift)."""

    name = "weak_late_drift"

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.choice([-1.0, 1.0]) * rng.uniform(2.0, 2.5), float(rng.integers(0, 2)),
                         rng.uniform(0.30, 0.35)])
