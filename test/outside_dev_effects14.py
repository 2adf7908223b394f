"""Development effects of session 14 (issue 16, helper onset14): changes that start well after touchdown.

Written outside the library through the plug-in API (truth.TruthEffect), as a user would, to measure the
located onset of a change that starts after contact (docs/diagnose.md, "Late onsets, session 14"):

* ``LateGustRamp``: a horizontal body force (world azimuth uniform) ramping linearly from 0 to A over
  T_r, from t_s after touchdown, then holding (a gust building up; a tether tensioning), applied at a
  point r (body, |r| 0-0.8 m) off the CoM; A 200-700 N log-uniform, T_r 0.05-0.35 s (several ramp
  rates), t_s 0.04-0.28 s.
* ``LateGustStep``: the same force as a step with a 5 ms rise, then holding; A 200-700 N, t_s 0.04-0.28 s.
* ``LatePadSag``: one pad's normal force loses a fraction r (0.3-0.7) during T (25-90 ms) as a sin^2
  bump, from t_l = 0.015-0.14 s after that pad's own first contact (a soil pocket giving way), leg 1-4.

The moment of a body force about the CoM is M = r x F_B (body axes, N m; Newton-Euler, the paper's
Eq. 7-8; the contract's body_wrench, docs/contracts.md), F_W = R F_B. The key's onset is the truth's
rule (the first instant |effect| exceeds 5 % of its peak, truth.TruthEffect.onset): for a ramp of T_r
that is 0.05 T_r after its start, which is what the located onset is scored against. Development corpora
of this helper: seeds 191-200 (development), 201-205 (held out, run once at the end):
``mars-lander corpus --n 12 --seed S --out DIR --truth-effect outside_dev_effects14:LateGustRamp
--truth-effect outside_dev_effects14:LateGustStep --truth-effect outside_dev_effects14:LatePadSag``
(test/ on PYTHONPATH).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import Param
from outside_dev_effects6 import _LegClock, _leg_onehot
from outside_dev_effects12 import _LateBody, _loguniform

#: Rise time of the step, s.
RISE_S = 0.005


class _Gust(_LateBody):
    """A horizontal world force A g(tau) (cos az, sin az, 0) at r_B (body, m); g the shape in [0, 1]."""

    params = (Param("A", "N", 0.0, 3000.0, 300.0), Param("t_s", "s", 0.0, 1.0, 0.05),
              Param("T_r", "s", 0.001, 1.0, 0.1), Param("az", "rad", -4.0, 4.0, 1.0),
              Param("r_x", "m", -2.0, 2.0, 0.5), Param("r_y", "m", -2.0, 2.0, 0.5), Param("r_z", "m", -2.0, 2.0, 0.5))

    def shape(self, tau: np.ndarray) -> np.ndarray:
        """g(tau) in [0, 1] (1), tau the time since the start (s)."""
        T = np.maximum(self.p("T_r"), 1e-6)
        return np.clip(tau / T, 0.0, 1.0)

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        w = self.p("A") * self.shape(self._tau(t, s))                               # (N,) N
        az = self.p("az")
        F = w[:, None] * np.column_stack([np.cos(az), np.sin(az), np.zeros_like(az)])
        Fb = np.einsum("nji,nj->ni", self._R(s), F)                                 # R^T F
        r = np.column_stack([self.p("r_x"), self.p("r_y"), self.p("r_z")])
        self.log(t, np.abs(w))
        return F, np.cross(r, Fb)

    @staticmethod
    def _r(rng: np.random.Generator) -> np.ndarray:
        v = rng.normal(size=3)
        return rng.uniform(0.0, 0.8) * v / np.linalg.norm(v)


class LateGustRamp(_Gust):
    """A ramp A min(1, tau / T_r) for tau >= 0 (N), then holding."""

    name = "late_gust_ramp"

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([_loguniform(rng, 200.0, 700.0), rng.uniform(0.04, 0.28), rng.uniform(0.05, 0.35),
                         rng.uniform(-np.pi, np.pi), *cls._r(rng)])


class LateGustStep(_Gust):
    """A step A min(1, tau / RISE_S) (N), then holding (T_r is the rise, fixed at RISE_S by draw)."""

    name = "late_gust_step"

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([_loguniform(rng, 200.0, 700.0), rng.uniform(0.04, 0.28), RISE_S,
                         rng.uniform(-np.pi, np.pi), *cls._r(rng)])


class LatePadSag(_LegClock):
    """One pad's normal force loses r sin^2(pi (t - t_leg - t_l) / T) during [t_leg + t_l, t_leg + t_l + T]:
        dF = -r sin^2(.) (F . n) n   (N, world; F the pad's contact force, n the ground normal)."""

    name = "late_pad_sag"
    answer = "unexplained"
    params = (Param("r", "1", 0.0, 0.9, 0.2), Param("t_l", "s", 0.0, 1.0, 0.05), Param("T", "s", 0.005, 0.5, 0.05),
              Param("leg", "1", 1.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(0.3, 0.7), rng.uniform(0.015, 0.14), rng.uniform(0.025, 0.09),
                         float(rng.integers(1, 5))])

    def pad_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        n = self.ctx.normal
        tl = self.leg_contact_time(t, s)                                            # (N, 4) s
        fn = np.maximum(np.asarray(s["pad_force"], dtype=float) @ n, 0.0)          # (N, 4) N
        T = np.maximum(self.p("T"), 1e-3)[:, None]
        u = (t - tl - self.p("t_l")[:, None]) / T
        bump = np.where((u >= 0.0) & (u <= 1.0), np.sin(np.pi * np.clip(u, 0.0, 1.0)) ** 2, 0.0)
        dF = (-self.p("r")[:, None] * bump * _leg_onehot(self.theta[:, 3]) * fn)[..., None] * n
        self.log(t, np.abs(dF).max(axis=(1, 2)))
        return dF


NEW14 = (LateGustRamp, LateGustStep, LatePadSag)
