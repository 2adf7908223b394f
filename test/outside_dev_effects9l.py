"""Development effects of session 9 (late pad-local changes), written outside the library (issue 16).

Three changes confined to one footpad's soil that start *after the crush* (0.1-0.4 s after that
pad lands), when the leg's strokes no longer move, so the leg must be told from the body's
response (pose, attitude, accelerometer), not from the strokes (docs/diagnose.md, "Session 9:
late changes, their leg and onset"):

* ``PadBearingDrop``: the soil under one pad loses part of its bearing t_l after that pad lands
  (a buried void collapsing): its normal force is scaled by (1 - r ramp_10ms) from then on;
* ``PadHardPan``: one pad reaches a hard layer once it has sunk d_h below where it first touched:
  an extra normal force k_h (depth - d_h)_+ (a stiff spring under the soft top layer);
* ``PadCreepLoss``: the soil under one pad creeps: its normal force is scaled by
  (1 - r min(1, (t - t_leg - t_c) / T_c)), a slow loss over T_c = 0.1-0.2 s.

Each gives its leg (``leg`` parameter, truth.TruthEffect.leg_for) and logs |effect| so the key's
onset is the first instant the effect exceeds 5 % of its peak. Development corpora only with
seeds 85-87: ``generate(12, S, effects=list(NEW9L))`` (test/ on PYTHONPATH), 3 of each, 3 clean.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import Param
from outside_dev_effects6 import _LegClock, _leg_onehot


class PadBearingDrop(_LegClock):
    """One pad's soil loses a fraction r of its bearing t_l after that pad lands:
        dF = -r ramp_10ms(t - t_leg - t_l) (F . n) n   (N, world; F the pad's contact force)."""

    name = "pad_bearing_drop"
    answer = "unexplained"
    params = (Param("r", "1", 0.0, 0.9, 0.2), Param("t_l", "s", 0.0, 1.0, 0.1), Param("leg", "1", 1.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(0.25, 0.5), rng.uniform(0.12, 0.35), float(rng.integers(1, 5))])

    def pad_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        n = self.ctx.normal
        tl = self.leg_contact_time(t, s)
        fn = np.maximum(np.asarray(s["pad_force"], dtype=float) @ n, 0.0)
        ramp = np.clip((t - tl - self.p("t_l")[:, None]) / 0.01, 0.0, 1.0) * _leg_onehot(self.theta[:, 2])
        dF = (-self.p("r")[:, None] * ramp * fn)[..., None] * n
        self.log(t, np.abs(dF).max(axis=(1, 2)))
        return dF


class PadHardPan(_LegClock):
    """One pad reaches a hard layer d_h below where it first touched:
        dF = k_h (depth - d_h)_+ n,   depth = (p_contact - p) . n   (N, world; m)."""

    name = "pad_hard_pan"
    answer = "unexplained"
    params = (Param("k_h", "N/m", 0.0, 1e8, 1e6), Param("d_h", "m", 0.0, 0.05, 0.002),
              Param("leg", "1", 1.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(2e6, 6e6), rng.uniform(0.005, 0.008), float(rng.integers(1, 5))])

    def pad_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        n = self.ctx.normal
        tl = self.leg_contact_time(t, s)
        p = np.asarray(s["pad_pos"], dtype=float)                              # (N, 4, 3)
        p0 = self.__dict__.setdefault("_p_contact", np.full(p.shape, np.nan))
        new = np.isfinite(tl) & np.isnan(p0[..., 0])
        p0[new] = p[new]
        depth = np.where(np.isfinite(p0[..., 0]), (np.nan_to_num(p0) - p) @ n, 0.0)   # (N, 4) m
        mag = self.p("k_h")[:, None] * np.maximum(depth - self.p("d_h")[:, None], 0.0) * _leg_onehot(self.theta[:, 2])
        self.log(t, mag.max(axis=1))
        return mag[..., None] * n


class PadCreepLoss(_LegClock):
    """One pad's soil creeps from t_c after that pad lands, losing a fraction r of its bearing over T_c:
        dF = -r min(1, (t - t_leg - t_c)_+ / T_c) (F . n) n   (N, world)."""

    name = "pad_creep_loss"
    answer = "unexplained"
    params = (Param("r", "1", 0.0, 0.9, 0.2), Param("t_c", "s", 0.0, 1.0, 0.1), Param("T_c", "s", 0.01, 1.0, 0.1),
              Param("leg", "1", 1.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(0.3, 0.6), rng.uniform(0.1, 0.4), rng.uniform(0.1, 0.2), float(rng.integers(1, 5))])

    def pad_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        n = self.ctx.normal
        tl = self.leg_contact_time(t, s)
        fn = np.maximum(np.asarray(s["pad_force"], dtype=float) @ n, 0.0)
        ramp = np.clip((t - tl - self.p("t_c")[:, None]) / np.maximum(self.p("T_c"), 1e-3)[:, None], 0.0, 1.0) * _leg_onehot(self.theta[:, 3])
        dF = (-self.p("r")[:, None] * ramp * fn)[..., None] * n
        self.log(t, np.abs(dF).max(axis=(1, 2)))
        return dF


NEW9L = (PadBearingDrop, PadHardPan, PadCreepLoss)
