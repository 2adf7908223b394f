"""Development effects of session 16 (issue 16, helper vert16): a VERTICAL body force, late or not.

Written outside the library through the plug-in API (truth.TruthEffect), as a user would: a
propellant slam on the tank top, a late vertical thrust blip, a vertical cable snatch. The force is
along world z (either sign), on the main body at its CoM (no moment; the contract's body_wrench,
docs/contracts.md; Newton, the paper's Eq. 7), F_W = (0, 0, sgn A g(tau)) N,
tau = t - t_td - t_s (s), t_td the lander's touchdown (the first instant any pad carries a normal
force > 1 N, sim clock), A 500-2500 N log-uniform, T 30-120 ms:

* ``VertSlamSine``: a half-sine g = sin(pi tau / T) on [0, T], t_s 80-400 ms (late);
* ``VertSlamBox``: a box g = clip(min(tau, T - tau) / 5 ms, 0, 1), t_s 80-400 ms (late);
* ``VertFromContact``: the half-sine from contact, t_s 0-10 ms (NOT late: inside the crush, where
  the library's mass and slosh terms act; a check of what the vertical scan does there).

None is a library term: the right answer is ``unexplained`` (or a proposal), never a library name;
no leg (leg_for None). A = 0 (null) is no effect. The key's onset is the truth's rule (5 % of the
peak: 0.016 T after the half-sine's start, 0.25 ms after the box's). Corpora of this helper (seeds
231-237 development, 238-240 held out, run once at the end):
``mars-lander corpus --n 12 --seed S --out DIR --truth-effect outside_dev_effects16:VertSlamSine
--truth-effect outside_dev_effects16:VertSlamBox --truth-effect outside_dev_effects16:VertFromContact``
(test/ on PYTHONPATH; kinds rotate clean, sine, box, from contact).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import Param
from mars_lander_sim.diagnose.truth import TruthEffect

#: Linear edges of the box, s.
EDGE_S = 0.005


def _loguniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


class _Vertical(TruthEffect):
    """F_W = (0, 0, A g(t - t_td - t_s; T)) N at the CoM (module doc); A signed, N."""

    answer = "unexplained"
    params = (Param("A", "N", -5000.0, 5000.0, 300.0), Param("t_s", "s", 0.0, 1.0, 0.05),
              Param("T", "s", 0.01, 0.3, 0.05))
    #: the draw's range of t_s, s
    TS_RANGE = (0.08, 0.40)

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        sign = 1.0 if rng.uniform() < 0.5 else -1.0
        return np.array([sign * _loguniform(rng, 500.0, 2500.0), rng.uniform(*cls.TS_RANGE), rng.uniform(0.03, 0.12)])

    @staticmethod
    def shape(tau: np.ndarray, T: np.ndarray) -> np.ndarray:
        """g(tau) in [0, 1] (1): the half-sine; tau, T (N,) s."""
        u = tau / T
        return np.where((u >= 0.0) & (u <= 1.0), np.sin(np.pi * np.clip(u, 0.0, 1.0)), 0.0)

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        fn = np.asarray(s["pad_force"], dtype=float) @ self.ctx.normal          # (N, 4) N
        td = self.__dict__.setdefault("_t_td", np.full(self.ctx.n_samples, np.inf))
        td[:] = np.where(np.isinf(td) & (fn > 1.0).any(axis=1), t, td)
        mag = self.p("A") * self.shape(t - td - self.p("t_s"), np.maximum(self.p("T"), 1e-3))  # (N,) N
        F = np.zeros((self.ctx.n_samples, 3))
        F[:, 2] = mag
        self.log(t, np.abs(mag))
        return F, np.zeros_like(F)


class VertSlamSine(_Vertical):
    """A late vertical half-sine (module doc)."""

    name = "vert_slam_sine"


class VertSlamBox(_Vertical):
    """A late vertical box with EDGE_S linear edges (module doc)."""

    name = "vert_slam_box"

    @staticmethod
    def shape(tau: np.ndarray, T: np.ndarray) -> np.ndarray:
        return np.clip(np.minimum(tau, T - tau) / EDGE_S, 0.0, 1.0)


class VertFromContact(_Vertical):
    """The vertical half-sine from contact, t_s 0-10 ms (module doc)."""

    name = "vert_from_contact"
    TS_RANGE = (0.0, 0.01)


NEW16 = (VertSlamSine, VertSlamBox, VertFromContact)
