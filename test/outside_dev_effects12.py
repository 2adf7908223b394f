"""Development effects of session 12 (issue 16, helper late12): late body forces of three shapes.

Written outside the library through the plug-in API (truth.TruthEffect), as a user would. Each is a
force on the main body that starts t_s = 0.05-0.40 s after touchdown (the first instant any pad
carries a normal force > 1 N, sim clock), sizes log-uniform over about a decade, so some are at the
detection limit and some far above it:

* ``LateThrustPulse``: residual propellant burning in the main engine - a thrust along the nozzle
  axis (body +z, tilted by 0-5 deg at a random azimuth), applied at the nozzle r = (0, 0, -0.5) m
  (body): P (tau / 3 ms) for tau < 3 ms, then P exp(-(tau - 3 ms) / tau_d), cut at T
  (P 150-1500 N, tau_d 10-50 ms, T 40-120 ms). Mostly vertical: the force scan (world x, y only)
  cannot express it.
* ``LateRampForce``: a cable or hose tensioning on the body until it lets go - a force along a
  direction uniform on the sphere, A tau / T for 0 <= tau < T, released over 5 ms, at a point
  |r| 0-1 m from the CoM (A 150-1500 N, T 50-200 ms).
* ``LateOscForce``: a vibrating body-mounted machine or a fluttering panel - a horizontal force
  A sin(2 pi f tau) w(tau; T) (w: 1 with 5 ms linear edges), f 8-30 Hz, T 60-200 ms, at |r| 0-1 m
  (A 150-1500 N).

The moment about the CoM is M = r x F_B (body axes, N m; Newton-Euler, the paper's Eq. 7-8, the
contract's body_wrench, docs/contracts.md); the world force is F_W = R F_B. A magnitude of 0 (null)
means no effect. The onset in the key is the truth's rule (5 % of the peak |F|). Body-level: no leg
(leg_for None). Development corpora: ``generate(12, S, effects=list(NEW12))``, S in 141-160 only
(3 of each kind, 3 clean).
"""
from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from mars_lander_sim.core.extensions.plugins import Param
from mars_lander_sim.diagnose.truth import TruthEffect

#: Release / edge time of the ramp and the oscillation, s; rise of the thrust pulse, s.
EDGE_S = 0.005
RISE_S = 0.003


def _loguniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


class _LateBody(TruthEffect):
    """Shared: the touchdown instant per sample (s, sim clock) and the world/body split of a force."""

    answer = "unexplained"

    def _tau(self, t: float, s: dict[str, Any]) -> np.ndarray:
        """tau = t - t_touchdown - t_s (N,), s; -inf before touchdown."""
        fn = np.asarray(s["pad_force"], dtype=float) @ self.ctx.normal          # (N, 4) N
        td = self.__dict__.setdefault("_t_td", np.full(self.ctx.n_samples, np.inf))
        td[:] = np.where(np.isinf(td) & (fn > 1.0).any(axis=1), t, td)
        return t - td - self.p("t_s")

    @staticmethod
    def _R(s: dict[str, Any]) -> np.ndarray:
        return Rotation.from_quat(np.asarray(s["quat"], dtype=float)).as_matrix()  # (N, 3, 3) body -> world


class LateThrustPulse(_LateBody):
    """F_B = P g(tau) u_B (body, N) at r_B = (0, 0, -0.5) m, u_B = (sin d cos a, sin d sin a, cos d)."""

    name = "late_thrust_pulse"
    params = (Param("P", "N", 0.0, 3000.0, 300.0), Param("t_s", "s", 0.0, 1.0, 0.05),
              Param("tau_d", "s", 0.005, 0.2, 0.02), Param("T", "s", 0.01, 0.3, 0.05),
              Param("tilt", "rad", 0.0, 0.2, 0.05), Param("az", "rad", -4.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([_loguniform(rng, 150.0, 1500.0), rng.uniform(0.05, 0.40), rng.uniform(0.01, 0.05),
                         rng.uniform(0.04, 0.12), np.deg2rad(rng.uniform(0.0, 5.0)), rng.uniform(-np.pi, np.pi)])

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        tau = self._tau(t, s)
        g = np.where(tau < RISE_S, np.clip(tau / RISE_S, 0.0, 1.0),
                     np.exp(-np.clip(tau - RISE_S, 0.0, None) / np.maximum(self.p("tau_d"), 1e-6)))
        mag = self.p("P") * g * (tau >= 0.0) * (tau < self.p("T"))
        d, a = self.p("tilt"), self.p("az")
        u = np.column_stack([np.sin(d) * np.cos(a), np.sin(d) * np.sin(a), np.cos(d)])
        Fb = mag[:, None] * u
        M = np.cross(np.array([0.0, 0.0, -0.5]), Fb)
        self.log(t, np.abs(mag))
        return np.einsum("nij,nj->ni", self._R(s), Fb), M


class _Directed(_LateBody):
    """A world force along u = (cos el cos az, cos el sin az, sin el) at r_B (body, m)."""

    params = (Param("A", "N", 0.0, 3000.0, 300.0), Param("t_s", "s", 0.0, 1.0, 0.05),
              Param("T", "s", 0.01, 0.5, 0.05), Param("az", "rad", -4.0, 4.0, 1.0),
              Param("el", "rad", -1.6, 1.6, 1.0), Param("r_x", "m", -2.0, 2.0, 0.5),
              Param("r_y", "m", -2.0, 2.0, 0.5), Param("r_z", "m", -2.0, 2.0, 0.5),
              Param("f", "Hz", 0.0, 60.0, 10.0))

    def shape(self, tau: np.ndarray) -> np.ndarray:  # pragma: no cover - each kind has its own
        raise NotImplementedError

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        tau = self._tau(t, s)
        w = self.p("A") * self.shape(tau)                                           # (N,) N, signed
        az, el = self.p("az"), self.p("el")
        u = np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        F = w[:, None] * u
        Fb = np.einsum("nji,nj->ni", self._R(s), F)                                # R^T F
        r = np.column_stack([self.p("r_x"), self.p("r_y"), self.p("r_z")])
        self.log(t, np.abs(w))
        return F, np.cross(r, Fb)


class LateRampForce(_Directed):
    """A tau / T on [0, T), released linearly over EDGE_S (N)."""

    name = "late_ramp_force"

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        u, r = _unit(rng), rng.uniform(0.0, 1.0) * _unit(rng)
        return np.array([_loguniform(rng, 150.0, 1500.0), rng.uniform(0.05, 0.40), rng.uniform(0.05, 0.20),
                         np.arctan2(u[1], u[0]), np.arcsin(u[2]), *r, 0.0])

    def shape(self, tau: np.ndarray) -> np.ndarray:
        T = self.p("T")
        up = np.clip(tau / np.maximum(T, 1e-6), 0.0, 1.0) * (tau < T)
        down = np.clip(1.0 - (tau - T) / EDGE_S, 0.0, 1.0) * (tau >= T)
        return up + down


class LateOscForce(_Directed):
    """sin(2 pi f tau) w(tau; T), w 1 on [EDGE_S, T - EDGE_S] with linear edges, 0 outside [0, T]."""

    name = "late_osc_force"

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        r = rng.uniform(0.0, 1.0) * _unit(rng)
        return np.array([_loguniform(rng, 150.0, 1500.0), rng.uniform(0.05, 0.40), rng.uniform(0.06, 0.20),
                         rng.uniform(-np.pi, np.pi), 0.0, *r, rng.uniform(8.0, 30.0)])

    def shape(self, tau: np.ndarray) -> np.ndarray:
        w = np.clip(np.minimum(tau, self.p("T") - tau) / EDGE_S, 0.0, 1.0)
        return np.sin(2.0 * np.pi * self.p("f") * np.clip(tau, 0.0, None)) * w


NEW12 = (LateThrustPulse, LateRampForce, LateOscForce)
