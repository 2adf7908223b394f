"""Development effects of session 18 (issue 16, helper pad18): a late VERTICAL (ground-normal) force at ONE footpad.

Written outside the library through the plug-in API (truth.TruthEffect), as a user would: something
under one pad changes the ground's normal force on it t_l after THAT pad's own first contact (not the
lander's touchdown). The force acts along the ground normal n at pad ``leg`` (1-4, uniform), only while
the pad presses (its normal force above ``PRESS_N``: a stone cannot push, nor a pocket give, under a pad
in the air); it enters the gear's contact force like the pad's own ground force (the contract's
pad_force, docs/contracts.md; the paper's Eq. 7-8 take it to the body through the struts, so the body
feels a force along n and the moment (r_p - r_CoM) x F n, which tilts the lander about that pad):

* ``PadRockCrush``: a rock under the pad crushes: a give (downward, -n) half-sine A sin(pi tau / T),
  A 300-2000 N log-uniform, T 0.02-0.08 s, t_l 0.03-0.20 s;
* ``PadBuriedStone``: the pad lands on a buried stone: an upward push (+n), a box of A with 5 ms linear
  edges, A 500-2000 N, T 0.03-0.15 s, t_l 0.02-0.15 s;
* ``PadSoftPocket``: the pad sinks into a soft pocket late: a held reduction (-n) of A with a linear
  rise over T 0.01-0.05 s, held to the end, A 300-1500 N, t_l 0.05-0.25 s.

The key's onset is the truth's rule (the first instant |F| exceeds 5 % of its peak,
truth.TruthEffect.onset). Corpora of this helper (seeds 272-276 development, 277-279 held out, run once):
``mars-lander corpus --n 8 --seed S --out DIR --truth-effect outside_dev_effects18p:PadRockCrush
--truth-effect outside_dev_effects18p:PadBuriedStone --truth-effect outside_dev_effects18p:PadSoftPocket``
(test/ on PYTHONPATH; kinds rotate clean, crush, stone, pocket).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import Param
from outside_dev_effects6 import _LegClock, _leg_onehot
from outside_dev_effects12 import _loguniform

#: A pad presses above this normal force, N (every variant acts only then).
PRESS_N = 50.0
#: Linear edges of the stone's box, s.
EDGE_S = 0.005


class _PadNormal(_LegClock):
    """A ground-normal force sign A g(tau) n at pad ``leg`` while it presses, tau = t - t_leg - t_l (module doc)."""

    answer = "unexplained"
    params = (Param("A", "N", 0.0, 5000.0, 500.0), Param("t_l", "s", 0.0, 1.0, 0.05), Param("T", "s", 0.005, 0.5, 0.05),
              Param("leg", "1", 1.0, 4.0, 1.0))
    #: draw ranges: A (N), t_l (s), T (s); sign of the force along n (+1 a push up, -1 a give)
    A_RANGE = (300.0, 2000.0)
    TL_RANGE = (0.03, 0.20)
    T_RANGE = (0.02, 0.08)
    SIGN = -1.0

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([_loguniform(rng, *cls.A_RANGE), rng.uniform(*cls.TL_RANGE), rng.uniform(*cls.T_RANGE),
                         float(rng.integers(1, 5))])

    def shape(self, tau: np.ndarray, T: np.ndarray) -> np.ndarray:
        """g(tau) in [0, 1] (1): the half-sine; tau (N, 4) s, T (N, 1) s."""
        u = tau / T
        return np.where((u >= 0.0) & (u <= 1.0), np.sin(np.pi * np.clip(u, 0.0, 1.0)), 0.0)

    def pad_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        n = np.asarray(self.ctx.normal, dtype=float)
        tl = self.leg_contact_time(t, s)                                            # (N, 4) s
        T = np.maximum(self.p("T"), 1e-3)[:, None]
        g = self.shape(t - tl - self.p("t_l")[:, None], T) * _leg_onehot(self.theta[:, 3])   # (N, 4)
        g = g * ((np.asarray(s["pad_force"], dtype=float) @ n) > PRESS_N)
        F = (self.SIGN * self.p("A")[:, None] * g)[..., None] * n[None, None, :]    # (N, 4, 3) N
        self.log(t, np.abs(self.p("A")[:, None] * g).max(axis=1))
        return F


class PadRockCrush(_PadNormal):
    """A rock crushing under one pad: -A sin(pi tau / T) n (N), T 0.02-0.08 s."""

    name = "pad_rock_crush"


class PadBuriedStone(_PadNormal):
    """A buried stone under one pad: +A n (N), a box of T 0.03-0.15 s with EDGE_S linear edges."""

    name = "pad_buried_stone"
    A_RANGE = (500.0, 2000.0)
    TL_RANGE = (0.02, 0.15)
    T_RANGE = (0.03, 0.15)
    SIGN = 1.0

    def shape(self, tau: np.ndarray, T: np.ndarray) -> np.ndarray:
        return np.clip(np.minimum(tau, T - tau) / EDGE_S, 0.0, 1.0)


class PadSoftPocket(_PadNormal):
    """A soft pocket under one pad, late: -A min(tau / T, 1) n (N), held to the end; T 0.01-0.05 s."""

    name = "pad_soft_pocket"
    A_RANGE = (300.0, 1500.0)
    TL_RANGE = (0.05, 0.25)
    T_RANGE = (0.01, 0.05)

    def shape(self, tau: np.ndarray, T: np.ndarray) -> np.ndarray:
        return np.where(tau >= 0.0, np.clip(tau / T, 0.0, 1.0), 0.0)


NEW18P = (PadRockCrush, PadBuriedStone, PadSoftPocket)
