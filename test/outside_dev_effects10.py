"""Development effects of session 10 (issue 16): late, time-limited ground-tangent forces at ONE footpad
(the copy in the project of the helper's /work/scratch/snag10/snag_effects.py).

Written outside the project through the plug-in API (truth.TruthEffect). Each acts only while its pad
presses on the ground (normal force > 50 N), from t_s after touchdown (the first instant any pad carries
a normal force, sim clock) for T; parameter ``leg`` (1-4) is the pad (truth.TruthEffect.leg_for).

* ``PadDrag``: a fixed ground-tangent force of A newtons along the world-horizontal heading psi (projected
  on the ground plane), a window with 5 ms raised-cosine edges: a pad ploughing a rut of fixed direction.
* ``PadSnag``: a force of A hann((t - t_s) / T) opposing the pad's own ground-tangent velocity
  (regularised at 0.02 m/s): a rock edge catching a sliding pad.
* ``PadRut``: a drag -c v_t proportional to the pad's ground-tangent velocity over [t_s, t_s + T]
  (5 ms edges), capped at F_max: a pad ploughing into soft soil.

A = 0 / c = 0 (null) means no effect.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import Param
from mars_lander_sim.diagnose.truth import TruthEffect


def _onehot(leg: np.ndarray) -> np.ndarray:
    m = np.zeros((leg.shape[0], 4))
    m[np.arange(leg.shape[0]), np.clip(leg.astype(int), 1, 4) - 1] = 1.0
    return m


def _window(tau: np.ndarray, T: np.ndarray, edge: float = 0.005) -> np.ndarray:
    """1 on [edge, T - edge], raised-cosine edges, 0 outside [0, T]."""
    up = np.clip(tau / edge, 0.0, 1.0)
    dn = np.clip((T - tau) / edge, 0.0, 1.0)
    return 0.5 * (1 - np.cos(np.pi * up)) * 0.5 * (1 - np.cos(np.pi * dn)) * (tau >= 0) * (tau <= T)


class _Late(TruthEffect):
    answer = "unexplained"

    def _tau(self, t: float, s: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(tau (N,) s since touchdown + t_s, pressing (N, 4) bool, F_n (N, 4) N)."""
        n = self.ctx.normal
        fn = np.asarray(s["pad_force"], dtype=float) @ n
        td = self.__dict__.setdefault("_t_td", np.full(self.ctx.n_samples, np.inf))
        td[:] = np.where(np.isinf(td) & (fn > 1.0).any(axis=1), t, td)
        return t - td - self.p("t_s"), fn > 50.0, fn

    def _tangent(self, s: dict[str, Any]) -> np.ndarray:
        n = self.ctx.normal
        v = np.asarray(s["pad_vel"], dtype=float)
        return v - (v @ n)[..., None] * n


class PadDrag(_Late):
    """F = A w(t - t_td - t_s; T) u_psi at pad ``leg`` while it presses (N, world; u_psi the unit
    ground-tangent of world heading psi rad)."""

    name = "pad_drag"
    params = (Param("A", "N", 0.0, 3000.0, 100.0), Param("t_s", "s", 0.0, 1.0, 0.05), Param("T", "s", 0.01, 0.5, 0.05),
              Param("psi", "rad", -4.0, 4.0, 1.0), Param("leg", "1", 1.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(250.0, 600.0), rng.uniform(0.05, 0.30), rng.uniform(0.04, 0.15),
                         rng.uniform(-np.pi, np.pi), float(rng.integers(1, 5))])

    def pad_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        tau, press, _ = self._tau(t, s)
        n = self.ctx.normal
        psi = self.p("psi")
        u = np.column_stack([np.cos(psi), np.sin(psi), np.zeros_like(psi)])
        u = u - (u @ n)[:, None] * n
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        mag = self.p("A") * _window(tau, self.p("T"))
        on = _onehot(self.p("leg")) * press                                     # (N, 4)
        F = (mag[:, None] * on)[..., None] * u[:, None, :]
        self.log(t, np.abs(mag * on.max(axis=1)))
        return F


class PadSnag(_Late):
    """F = -A hann((t - t_td - t_s) / T) v_t / sqrt(|v_t|^2 + (0.02 m/s)^2) at pad ``leg`` while it
    presses (N, world; v_t the pad's ground-tangent velocity, m/s)."""

    name = "pad_snag"
    params = (Param("A", "N", 0.0, 3000.0, 100.0), Param("t_s", "s", 0.0, 1.0, 0.05), Param("T", "s", 0.01, 0.5, 0.05),
              Param("leg", "1", 1.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(300.0, 800.0), rng.uniform(0.05, 0.30), rng.uniform(0.04, 0.15),
                         float(rng.integers(1, 5))])

    def pad_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        tau, press, _ = self._tau(t, s)
        T = np.maximum(self.p("T"), 1e-3)
        hann = np.where((tau >= 0) & (tau <= T), 0.5 * (1 - np.cos(2 * np.pi * np.clip(tau / T, 0, 1))), 0.0)
        vt = self._tangent(s)
        dirn = vt / np.sqrt((vt ** 2).sum(-1, keepdims=True) + 0.02 ** 2)
        on = _onehot(self.p("leg")) * press
        mag = self.p("A") * hann
        F = -(mag[:, None] * on)[..., None] * dirn
        self.log(t, np.abs(F).sum(-1).max(axis=1) if F.size else mag)
        return F


class PadRut(_Late):
    """F = -c v_t w(t - t_td - t_s; T), |F| <= F_max, at pad ``leg`` while it presses (N, world;
    c N s/m, v_t the pad's ground-tangent velocity m/s)."""

    name = "pad_rut"
    params = (Param("c", "N s/m", 0.0, 2e4, 1000.0), Param("t_s", "s", 0.0, 1.0, 0.05), Param("T", "s", 0.01, 0.5, 0.05),
              Param("F_max", "N", 1.0, 5000.0, 100.0, null=800.0), Param("leg", "1", 1.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(2000.0, 6000.0), rng.uniform(0.05, 0.30), rng.uniform(0.06, 0.15),
                         800.0, float(rng.integers(1, 5))])

    def pad_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        tau, press, _ = self._tau(t, s)
        vt = self._tangent(s)
        on = _onehot(self.p("leg")) * press * _window(tau, self.p("T"))[:, None]
        F = -self.p("c")[:, None, None] * vt * on[..., None]
        mag = np.linalg.norm(F, axis=-1)
        cap = np.minimum(1.0, self.p("F_max")[:, None] / np.maximum(mag, 1e-9))
        F = F * cap[..., None]
        self.log(t, (mag * cap).max(axis=1))
        return F


SNAG10 = (PadDrag, PadSnag, PadRut)
