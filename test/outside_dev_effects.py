"""Development effects written outside the library through the plug-in API (issue 16, session 5):
four kinds the diagnosis was developed with (docs/diagnose.md); the held-out set is test_diagnose_outside.py.
Corpus: ``mars-lander diagnose-benchmark --n 10 --seed 51 --truth-effect outside_dev_effects:HingeStiction ...``
(test/ on PYTHONPATH); ``NoEffect`` makes clean corpora (``generate(12, 61, effects=[NoEffect])``)."""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import Param
from mars_lander_sim.diagnose.truth import TruthEffect, _SensorTruth
from mars_lander_sim.diagnose.truth import mount_filter


def _leg_mask(theta_leg: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    m = np.zeros(shape)
    m[np.arange(shape[0]), np.maximum(theta_leg.astype(int), 1) - 1] = 1.0
    return m


class HingeStiction(TruthEffect):
    """One leg's struts stick at low stroke speed (a dry hinge): a break-away force only near rest,
        F = F_s tanh(v / 0.002) exp(-(v / 0.05)^2)  along both struts of that leg (N, v = dD/dt m/s)."""

    name = "hinge_stiction"
    answer = "unexplained"
    params = (Param("F_s", "N", 0.0, 5000.0, 1000.0), Param("leg", "1", 1.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(2000.0, 4000.0), float(rng.integers(1, 5))])

    def strut_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        v = self.rate("stroke", t, np.asarray(s["stroke"], dtype=float))
        F = self.p("F_s")[:, None, None] * np.tanh(v / 0.002) * np.exp(-((v / 0.05) ** 2))
        F = F * _leg_mask(self.theta[:, 1], F.shape[:2])[..., None]
        self.log(t, np.abs(F).max(axis=(1, 2)))
        return F


class RockFacePad(TruthEffect):
    """One footpad lands on a rock face tilted by phi: its contact force gains a fixed lateral
    component F_n tan(phi) along the horizontal direction psi (world), F_n its normal force (N)."""

    name = "rock_face_pad"
    answer = "unexplained"
    params = (Param("tan_phi", "1", 0.0, 0.5, 0.2), Param("psi", "rad", 0.0, 6.3, 1.0), Param("leg", "1", 1.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([np.tan(np.radians(rng.uniform(8.0, 16.0))), rng.uniform(0, 2 * np.pi), float(rng.integers(1, 5))])

    def pad_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        n = self.ctx.normal
        fn = np.maximum(np.asarray(s["pad_force"], dtype=float) @ n, 0.0) * _leg_mask(self.theta[:, 2], (self.ctx.n_samples, 4))
        u = np.zeros((self.ctx.n_samples, 3))
        u[:, 0], u[:, 1] = np.cos(self.p("psi")), np.sin(self.p("psi"))
        u = u - (u @ n)[:, None] * n
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        dF = (self.p("tan_phi")[:, None] * fn)[..., None] * u[:, None, :]
        self.log(t, np.abs(dF).max(axis=(1, 2)))
        return dF


class LateGust(TruthEffect):
    """A lateral gust well after touchdown: a horizontal body force (world, N) of smooth shape
        F = P (cos psi, sin psi, 0) (1 - cos(2 pi tau / D)) / 2,   0 <= tau = t - t_c - t_s <= D."""

    name = "late_gust"
    answer = "unexplained"
    params = (Param("P", "N", 0.0, 1000.0, 300.0), Param("psi", "rad", 0.0, 6.3, 1.0),
              Param("t_s", "s", 0.0, 0.5, 0.1), Param("D", "s", 0.05, 0.4, 0.1))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(300.0, 600.0), rng.uniform(0, 2 * np.pi), rng.uniform(0.15, 0.35), rng.uniform(0.1, 0.25)])

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        tau = t - np.asarray(s["t_contact"], dtype=float) - self.p("t_s")
        D = np.maximum(self.p("D"), 1e-3)
        on = (tau >= 0) & (tau <= D) & (self.p("P") != 0)
        mag = np.where(on, self.p("P") * 0.5 * (1 - np.cos(2 * np.pi * np.clip(tau, 0, None) / D)), 0.0)
        F = np.zeros((self.ctx.n_samples, 3))
        F[:, 0], F[:, 1] = mag * np.cos(self.p("psi")), mag * np.sin(self.p("psi"))
        self.log(t, mag)
        return F, np.zeros_like(F)


class AccelCrossMount(_SensorTruth):
    """The accelerometer's mount rings and couples the vertical axis into a horizontal one:
        f_read,j = f_j + c (H(f_z) - f_z),  H: y'' + 2 zeta w y' + w^2 y = w^2 f_z (w = 2 pi f_n), j = axis."""

    name = "accel_cross_mount"
    answer = "unexplained"
    params = (Param("c", "1", 0.0, 0.3, 0.05), Param("f_n", "Hz", 30.0, 120.0, 50.0),
              Param("zeta", "1", 0.02, 0.2, 0.05), Param("axis", "1", 0.0, 1.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(0.05, 0.15), rng.uniform(40.0, 90.0), rng.uniform(0.03, 0.08), float(rng.integers(0, 2))])

    def sensor(self, channel: str, t: np.ndarray, raw: dict[str, np.ndarray], k: int, t_touch: float) -> dict[str, np.ndarray]:
        if channel not in ("accel", "imu"):
            return raw
        self.mark(k, t_touch)
        f = raw["f"].copy()
        fz = f[:, 2:3] - f[:1, 2:3]  # the ringing is excited by the change from free flight
        f[:, int(self.theta[k, 3])] += float(self.theta[k, 0]) * (mount_filter(t, fz, float(self.theta[k, 1]), float(self.theta[k, 2]))[:, 0] - fz[:, 0])
        return {**raw, "f": f}


NEW = (HingeStiction, RockFacePad, LateGust, AccelCrossMount)


class NoEffect(TruthEffect):
    """Nothing (every parameter at its null): a clean recording under another label, for clean
    corpora (the corpus rotation is [clean, *effects])."""

    name = "no_effect"
    answer = "none"
    params = (Param("z", "1", 0.0, 1.0, 1.0),)

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.zeros(1)

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        F = np.zeros((self.ctx.n_samples, 3))
        return F, F.copy()
