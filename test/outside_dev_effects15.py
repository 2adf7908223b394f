"""Development effects of session 15 (issue 16, helper pad15): a late ground-tangent force at ONE footpad.

Written outside the library through the plug-in API (truth.TruthEffect), as a user would: a rock
under one pad shears off, or the pad catches a rock edge, t_l after THAT pad's own first contact
(not the lander's touchdown), and pushes the pad along the ground for T. Three variants, one leg each
(1-4, uniform), a ground-tangent direction u (world azimuth psi uniform, projected on the ground
plane, unit), a peak A 200-1200 N log-uniform and t_l 0.03-0.20 s:

* ``PadShearSine``: a half-sine A sin(pi tau / T), 0 <= tau <= T, T 0.04-0.10 s;
* ``PadShearBox``: a box of A, T 0.04-0.15 s, with 3 ms linear rise and fall (a rock that
  catches, holds and lets go);
* ``PadShearPress``: the half-sine, acting only while the pad presses (its normal force above
  50 N): a friction-like catch that vanishes when the pad lifts.

The force at the pad, F_W = A g(tau) u (N, world), tau = t - t_leg - t_l (s), enters the gear's
contact force like the pad's own ground force (the contract's pad_force, docs/contracts.md; the
paper's Eq. 7-8 take it to the body through the struts). The key's onset is the truth's rule (the
first instant |F| exceeds 5 % of its peak, truth.TruthEffect.onset): for the half-sine that is
asin(0.05) T / pi = 0.016 T after its start, for the box 0.15 ms. Corpora of this helper (seeds
216-225 development, 226-230 held out, run once at the end):
``mars-lander corpus --n 8 --seed S --out DIR --truth-effect outside_dev_effects15:PadShearSine
--truth-effect outside_dev_effects15:PadShearBox --truth-effect outside_dev_effects15:PadShearPress``
(test/ on PYTHONPATH; kinds rotate clean, sine, box, press).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import Param
from outside_dev_effects6 import _LegClock, _leg_onehot
from outside_dev_effects12 import _loguniform

#: Rise and fall of the box, s.
EDGE_S = 0.003
#: A pad presses above this normal force, N (PadShearPress).
PRESS_N = 50.0


class _PadShear(_LegClock):
    """A ground-tangent force A g(tau) u at pad ``leg``, tau = t - t_leg - t_l (module doc)."""

    answer = "unexplained"
    params = (Param("A", "N", 0.0, 3000.0, 300.0), Param("t_l", "s", 0.0, 1.0, 0.05), Param("T", "s", 0.005, 0.5, 0.05),
              Param("psi", "rad", -4.0, 4.0, 1.0), Param("leg", "1", 1.0, 4.0, 1.0))
    #: the draw's range of T, s
    T_RANGE = (0.04, 0.10)
    pressing_only = False

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([_loguniform(rng, 200.0, 1200.0), rng.uniform(0.03, 0.20), rng.uniform(*cls.T_RANGE),
                         rng.uniform(-np.pi, np.pi), float(rng.integers(1, 5))])

    def shape(self, tau: np.ndarray, T: np.ndarray) -> np.ndarray:
        """g(tau) in [0, 1] (1): the half-sine; tau (N, 4) s, T (N, 1) s."""
        u = tau / T
        return np.where((u >= 0.0) & (u <= 1.0), np.sin(np.pi * np.clip(u, 0.0, 1.0)), 0.0)

    def pad_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        n = np.asarray(self.ctx.normal, dtype=float)
        tl = self.leg_contact_time(t, s)                                            # (N, 4) s
        T = np.maximum(self.p("T"), 1e-3)[:, None]
        g = self.shape(t - tl - self.p("t_l")[:, None], T) * _leg_onehot(self.theta[:, 4])   # (N, 4)
        if self.pressing_only:
            g = g * ((np.asarray(s["pad_force"], dtype=float) @ n) > PRESS_N)
        psi = self.p("psi")
        u = np.column_stack([np.cos(psi), np.sin(psi), np.zeros_like(psi)])
        u = u - (u @ n)[:, None] * n
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        F = (self.p("A")[:, None] * g)[..., None] * u[:, None, :]                   # (N, 4, 3) N
        self.log(t, np.linalg.norm(F, axis=-1).max(axis=1))
        return F


class PadShearSine(_PadShear):
    """The half-sine A sin(pi tau / T) at one pad (N), whether or not it presses."""

    name = "pad_shear_sine"


class PadShearBox(_PadShear):
    """A box of A with EDGE_S linear edges at one pad (N), T 0.04-0.15 s."""

    name = "pad_shear_box"
    T_RANGE = (0.04, 0.15)

    def shape(self, tau: np.ndarray, T: np.ndarray) -> np.ndarray:
        return np.clip(np.minimum(tau, T - tau) / EDGE_S, 0.0, 1.0)


class PadShearPress(_PadShear):
    """The half-sine, only while the pad's normal force exceeds PRESS_N (N)."""

    name = "pad_shear_press"
    pressing_only = True


NEW15 = (PadShearSine, PadShearBox, PadShearPress)
