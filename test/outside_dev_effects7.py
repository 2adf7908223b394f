"""Development effects of session 7, written outside the library through the plug-in API (issue 16).

Four kinds, physically different from the earlier development sets (outside_dev_effects.py,
outside_dev_effects6.py, test_diagnose_outside.py) and chosen to *start after touchdown* or to be
local to one leg, one pad or one sensor, so that a library term acting from touchdown is the wrong
answer:

* ``TaperedBore``: one leg's strut bores narrow beyond a depth D_b (a galled, tapering cylinder):
  both struts of that leg carry an extra resisting force growing with the stroke past D_b, only
  while they compress - it starts when the stroke passes D_b, not at touchdown;
* ``PadIcePatch``: one footpad slides onto a low-friction patch t_b after it lands: the tangential
  part of its contact force drops by a fraction s from then on (a late, one-pad, tangential change);
* ``SafetyLineTaut``: the drop rig's vertical safety line, with slack h_l at first contact, goes
  taut once the body has dropped h_l: an upward spring force on the body from then on (a late
  body force, no leg);
* ``StrokeCableSlip``: one strut's stroke transducer cable slips on its pulley t_j after touchdown:
  its reading steps by -delta (over 2 ms) and stays (a late sensor step on one signal).

Each logs |effect| (the key's onset: the first instant the effect exceeds 5 % of its peak,
truth.TruthEffect.onset) and gives its leg (``leg_for``, from its ``leg`` parameter) where it is local. Corpus:
``generate(9, 55, effects=list(NEW7))`` (test/ on PYTHONPATH): 2 of each kind and 1 clean.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import Param
from mars_lander_sim.diagnose.truth import TruthEffect, _SensorTruth
from outside_dev_effects6 import _leg_onehot  # (N, 4) one-hot of leg numbers 1..4


class TaperedBore(TruthEffect):
    """One leg's strut bores taper beyond a depth D_b: while a strut of that leg compresses past
    D_b it carries an extra resisting force growing with the depth,
        F = k_b (D - D_b)_+ tanh(max(v, 0) / 0.002)     (N; D stroke m, v = dD/dt m/s),
    zero while the stroke is short of D_b (so it starts 5-40 ms after that leg lands)."""

    name = "tapered_bore"
    answer = "unexplained"
    params = (Param("k_b", "N/m", 0.0, 4e5, 1e5), Param("D_b", "m", 0.0, 0.05, 0.01), Param("leg", "1", 1.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(1.0e5, 2.0e5), rng.uniform(0.005, 0.012), float(rng.integers(1, 5))])

    def strut_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        D = np.asarray(s["stroke"], dtype=float)                               # (N, 4, 2) m
        v = self.rate("stroke", t, D)
        over = np.clip(D - self.p("D_b")[:, None, None], 0.0, None)
        F = self.p("k_b")[:, None, None] * over * np.tanh(np.maximum(v, 0.0) / 0.002) * _leg_onehot(self.theta[:, 2])[..., None]
        self.log(t, np.abs(F).max(axis=(1, 2)))
        return F


class PadIcePatch(TruthEffect):
    """One footpad slides onto a low-friction patch t_b after it lands: from then on the tangential
    part of its contact force is scaled by (1 - s ramp), ramp 0 -> 1 over 5 ms (N, world):
        dF = -s ramp(t - t_leg - t_b) (F - (F . n) n)."""

    name = "pad_ice_patch"
    answer = "unexplained"
    params = (Param("s", "1", 0.0, 1.0, 0.3), Param("t_b", "s", 0.0, 0.2, 0.05), Param("leg", "1", 1.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(0.5, 0.8), rng.uniform(0.02, 0.06), float(rng.integers(1, 5))])

    def pad_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        n = self.ctx.normal
        F = np.asarray(s["pad_force"], dtype=float)                            # (N, 4, 3)
        fn = F @ n
        tl = self.__dict__.setdefault("_t_leg", np.full((self.ctx.n_samples, 4), np.inf))
        tl[:] = np.where(np.isinf(tl) & (fn > 1.0), t, tl)
        ramp = np.clip((t - tl - self.p("t_b")[:, None]) / 0.005, 0.0, 1.0) * _leg_onehot(self.theta[:, 2])
        Ft = F - fn[..., None] * n
        dF = -(self.p("s")[:, None] * ramp)[..., None] * Ft
        self.log(t, np.linalg.norm(dF, axis=-1).max(axis=1))
        return dF


class SafetyLineTaut(TruthEffect):
    """The rig's vertical safety line has slack h_l when the lander first touches; once the body
    has dropped more than h_l below its height at first contact the line pulls it up as a spring,
        F = (0, 0, k_l (z_c - z - h_l)_+)   (N, world; z body height m, z_c at first contact),
    no moment (the line is attached above the CoM)."""

    name = "safety_line_taut"
    answer = "unexplained"
    params = (Param("k_l", "N/m", 0.0, 1e5, 1e4), Param("h_l", "m", 0.0, 0.4, 0.1))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(4.0e3, 8.0e3), rng.uniform(0.05, 0.08)])

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        z = np.asarray(s["pos"], dtype=float)[:, 2]
        touched = np.isfinite(np.asarray(s["t_contact"], dtype=float))
        zc = self.__dict__.setdefault("_z_c", np.full(self.ctx.n_samples, np.nan))
        zc[:] = np.where(np.isnan(zc) & touched, z, zc)
        drop = np.where(np.isnan(zc), 0.0, np.nan_to_num(zc) - z)
        F = np.zeros((self.ctx.n_samples, 3))
        F[:, 2] = self.p("k_l") * np.clip(drop - self.p("h_l"), 0.0, None)
        self.log(t, np.abs(F[:, 2]))
        return F, np.zeros_like(F)


class StrokeCableSlip(_SensorTruth):
    """One strut's stroke transducer cable slips on its pulley t_j after touchdown: its reading
    steps by -delta over 2 ms and stays there (m; the lander itself is right):
        y = D - delta clip((t - t_touch - t_j) / 0.002, 0, 1)."""

    name = "stroke_cable_slip"
    answer = "unexplained"
    params = (Param("delta", "m", 0.0, 0.005, 0.001), Param("t_j", "s", 0.0, 0.5, 0.1),
              Param("leg", "1", 1.0, 4.0, 1.0), Param("strut", "1", 0.0, 1.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(0.0004, 0.0010), rng.uniform(0.08, 0.35), float(rng.integers(1, 5)),
                         float(rng.integers(0, 2))])

    def sensor(self, channel: str, t: np.ndarray, raw: dict[str, np.ndarray], k: int, t_touch: float) -> dict[str, np.ndarray]:
        delta, t_j = float(self.theta[k, 0]), float(self.theta[k, 1])
        if channel != "strokes" or delta <= 0.0:
            return raw
        col = 2 * (int(self.theta[k, 2]) - 1) + int(self.theta[k, 3])
        step = delta * np.clip((t - t_touch - t_j) / 0.002, 0.0, 1.0)
        D = raw["stroke"].copy()                                               # (T, 8) m
        D[:, col] = D[:, col] - step
        on = np.flatnonzero(step > 0.05 * delta)
        self.mark(k, float(t[on[0]]) if on.size else t_touch)
        return {**raw, "stroke": D}


NEW7 = (TaperedBore, PadIcePatch, SafetyLineTaut, StrokeCableSlip)
