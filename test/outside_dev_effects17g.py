"""Development effects of session 17 (issue 16, helper late17): a late body force that holds (a gust).

Written outside the library through the plug-in API (truth.TruthEffect), as a user would, in forms other
than session 14's (test/outside_dev_effects14.py: a linear ramp or a 5 ms step, world axes, held):

* ``LateGustTanh``: a horizontal world force (azimuth uniform) A g(tau) with a smooth tanh rise
  g = clip((tanh(4 tau / T - 2) + tanh 2) / (2 tanh 2), 0, 1) over T 10-300 ms (log-uniform), held to the
  end of the record; applied at r_B (body, |r| <= 0.6 m) off the CoM (M = r_B x F_B, Newton-Euler, the
  paper's Eq. 7-8; the contract's body_wrench, docs/contracts.md).
* ``LateGustTwoStage``: a two-stage gust: a fraction f (0.3-0.7) of A with a 10-40 ms linear rise from
  t_s, the rest with another 10-40 ms rise 60-200 ms later, held; horizontal world, at the CoM.
* ``LateGustBodyDecay``: a force fixed in **body** axes (horizontal in body x-y, azimuth uniform; it turns
  with the body), linear rise over 10-300 ms, then decaying slowly, exp(-(tau - T) / tau_d), tau_d 1-3 s.
* ``LateHeldVertical``: a vertical world force (up or down) A, linear rise over 10-300 ms, held.
* ``LatePulse``: a finite horizontal pulse of 50-200 ms (10 ms linear edges), world axes, at the CoM.

All: A 150-600 N log-uniform, the start t_s 30-400 ms after touchdown (touchdown: the first instant any
pad bears > 1 N, outside_dev_effects12._LateBody). The key's onset is the truth's rule (the first instant
|effect| exceeds 5 % of its peak, truth.TruthEffect.onset). Corpora of this helper: seeds 252-257
(development), 258-259 (held out, run once):
``mars-lander corpus --n 10 --seed S --out DIR --truth-effect outside_dev_effects17g:LateGustTanh
--truth-effect outside_dev_effects17g:LateGustTwoStage --truth-effect outside_dev_effects17g:LateGustBodyDecay
--truth-effect outside_dev_effects17g:LateHeldVertical --truth-effect outside_dev_effects17g:LatePulse``
(test/ on PYTHONPATH).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import Param
from outside_dev_effects12 import _LateBody, _loguniform

#: Start after touchdown (s) and amplitude (N) ranges of every variant.
T_S = (0.03, 0.40)
A_N = (150.0, 600.0)
#: Rise (s) of the ramps and the tanh, log-uniform.
RISE = (0.01, 0.30)


def _ramp(tau: np.ndarray, T: np.ndarray) -> np.ndarray:
    """A linear rise 0 -> 1 over T (s) from tau = 0, held (1)."""
    return np.clip(tau / np.maximum(T, 1e-6), 0.0, 1.0)


def _horizontal(az: np.ndarray) -> np.ndarray:
    """Unit horizontal directions (N, 3) of azimuths az (rad)."""
    return np.column_stack([np.cos(az), np.sin(az), np.zeros_like(az)])


class _Held(_LateBody):
    """A force A g(tau) u (N) and its moment r_B x F_B (N m, body); g in [0, 1] (``shape``), u (N, 3) the
    world direction (``direction``)."""

    at_com = True

    def shape(self, tau: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def direction(self, s: dict[str, Any]) -> np.ndarray:
        return _horizontal(self.p("az"))

    def arm(self) -> np.ndarray:
        return np.zeros((self.ctx.n_samples, 3))

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        tau = self._tau(t, s)
        w = self.p("A") * np.where(tau >= 0.0, self.shape(np.maximum(tau, 0.0)), 0.0)     # (N,) N
        F = w[:, None] * self.direction(s)
        Fb = np.einsum("nji,nj->ni", self._R(s), F)                                      # R^T F
        self.log(t, np.abs(w))
        return F, np.cross(self.arm(), Fb)


class LateGustTanh(_Held):
    """A g_tanh(tau; T) (cos az, sin az, 0) (N, world), held, at r_B (m, body)."""

    name = "late_gust_tanh"
    params = (Param("A", "N", 0.0, 3000.0, 300.0), Param("t_s", "s", 0.0, 1.0, 0.05),
              Param("T", "s", 0.001, 1.0, 0.1), Param("az", "rad", -4.0, 4.0, 1.0),
              Param("r_x", "m", -2.0, 2.0, 0.5), Param("r_y", "m", -2.0, 2.0, 0.5), Param("r_z", "m", -2.0, 2.0, 0.5))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        v = rng.normal(size=3)
        r = rng.uniform(0.0, 0.6) * v / np.linalg.norm(v)
        return np.array([_loguniform(rng, *A_N), rng.uniform(*T_S), _loguniform(rng, *RISE),
                         rng.uniform(-np.pi, np.pi), *r])

    def shape(self, tau: np.ndarray) -> np.ndarray:
        x = 4.0 * tau / np.maximum(self.p("T"), 1e-6) - 2.0
        return np.clip((np.tanh(x) + np.tanh(2.0)) / (2.0 * np.tanh(2.0)), 0.0, 1.0)

    def arm(self) -> np.ndarray:
        return np.column_stack([self.p("r_x"), self.p("r_y"), self.p("r_z")])


class LateGustTwoStage(_Held):
    """A (f ramp(tau; T1) + (1 - f) ramp(tau - dt; T2)) (cos az, sin az, 0) (N, world), held, at the CoM."""

    name = "late_gust_two_stage"
    params = (Param("A", "N", 0.0, 3000.0, 300.0), Param("t_s", "s", 0.0, 1.0, 0.05),
              Param("f", "1", 0.0, 1.0, 0.2), Param("T1", "s", 0.001, 1.0, 0.02), Param("dt", "s", 0.0, 1.0, 0.1),
              Param("T2", "s", 0.001, 1.0, 0.02), Param("az", "rad", -4.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([_loguniform(rng, *A_N), rng.uniform(*T_S), rng.uniform(0.3, 0.7), rng.uniform(0.01, 0.04),
                         rng.uniform(0.06, 0.2), rng.uniform(0.01, 0.04), rng.uniform(-np.pi, np.pi)])

    def shape(self, tau: np.ndarray) -> np.ndarray:
        f = self.p("f")
        return f * _ramp(tau, self.p("T1")) + (1.0 - f) * _ramp(tau - self.p("dt"), self.p("T2"))


class LateGustBodyDecay(_Held):
    """A ramp(tau; T) exp(-(tau - T)_+ / tau_d) along the body's (cos az, sin az, 0) (N), at the CoM."""

    name = "late_gust_body_decay"
    params = (Param("A", "N", 0.0, 3000.0, 300.0), Param("t_s", "s", 0.0, 1.0, 0.05),
              Param("T", "s", 0.001, 1.0, 0.1), Param("tau_d", "s", 0.1, 10.0, 1.0), Param("az", "rad", -4.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([_loguniform(rng, *A_N), rng.uniform(*T_S), _loguniform(rng, *RISE), rng.uniform(1.0, 3.0),
                         rng.uniform(-np.pi, np.pi)])

    def shape(self, tau: np.ndarray) -> np.ndarray:
        T = self.p("T")
        return _ramp(tau, T) * np.exp(-np.clip(tau - T, 0.0, None) / np.maximum(self.p("tau_d"), 1e-3))

    def direction(self, s: dict[str, Any]) -> np.ndarray:
        return np.einsum("nij,nj->ni", self._R(s), _horizontal(self.p("az")))            # R u_B: world


class LateHeldVertical(_Held):
    """A ramp(tau; T) (0, 0, sign) (N, world), held, at the CoM; sign +1 up, -1 down."""

    name = "late_held_vertical"
    params = (Param("A", "N", 0.0, 3000.0, 300.0), Param("t_s", "s", 0.0, 1.0, 0.05),
              Param("T", "s", 0.001, 1.0, 0.1), Param("sign", "1", -1.0, 1.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([_loguniform(rng, *A_N), rng.uniform(*T_S), _loguniform(rng, *RISE),
                         float(rng.choice([-1.0, 1.0]))])

    def shape(self, tau: np.ndarray) -> np.ndarray:
        return _ramp(tau, self.p("T"))

    def direction(self, s: dict[str, Any]) -> np.ndarray:
        return np.column_stack([np.zeros(self.ctx.n_samples), np.zeros(self.ctx.n_samples), self.p("sign")])


class LatePulse(_Held):
    """A pulse of length L (10 ms linear edges) (cos az, sin az, 0) (N, world), at the CoM."""

    name = "late_pulse_box"
    params = (Param("A", "N", 0.0, 3000.0, 300.0), Param("t_s", "s", 0.0, 1.0, 0.05),
              Param("L", "s", 0.02, 1.0, 0.1), Param("az", "rad", -4.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([_loguniform(rng, *A_N), rng.uniform(*T_S), rng.uniform(0.05, 0.2), rng.uniform(-np.pi, np.pi)])

    def shape(self, tau: np.ndarray) -> np.ndarray:
        return np.clip(np.minimum(tau, self.p("L") - tau) / 0.01, 0.0, 1.0)


NEW17 = (LateGustTanh, LateGustTwoStage, LateGustBodyDecay, LateHeldVertical, LatePulse)
