"""Development effects of session 11 (issue 16, helper box11): a late, time-limited force on the body.

Written outside the library through the plug-in API (truth.TruthEffect): a tank vent, a plume
reflection, a cable snag on the body - a box of force of 150-800 N for 50-200 ms that starts
0.03-0.3 s after touchdown (the first instant any pad carries a normal force > 1 N, sim clock),
5 ms linear ramps at both ends, applied at a point r (body axes, m) off the CoM, so it also carries
the moment M = r x (R^T F) (body axes, N m; the contract's body_wrench, docs/contracts.md).

* ``BodyForceBox``: direction uniform on the sphere, amplitude 150-800 N, lever |r| 0-1.5 m in a
  random direction;
* ``BodyForceBoxH``: the same with a horizontal (world) direction;
* ``Pulse150``: the issue's own target, 150 N for 100 ms, horizontal, at the CoM, 0.03-0.3 s.

A = 0 (null) means no effect. Corpora for development: ``generate(12, S, effects=list(NEW11B))``,
S in 105-110 only (3 of each kind, 3 clean).
"""
from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from mars_lander_sim.core.extensions.plugins import Param
from mars_lander_sim.diagnose.truth import TruthEffect


def box_window(tau: np.ndarray, T: np.ndarray, edge: float = 0.005) -> np.ndarray:
    """1 on [edge, T - edge], linear 5 ms ramps, 0 outside [0, T] (tau, T in s)."""
    return np.clip(np.minimum(tau, T - tau) / edge, 0.0, 1.0)


class _BodyBox(TruthEffect):
    """F = A w(t - t_td - t_s; T) u (world, N) at r_b (body, m): M = r_b x (R^T F) (body, N m).
    u = (cos el cos az, cos el sin az, sin el)."""

    answer = "unexplained"
    params = (Param("A", "N", 0.0, 2000.0, 100.0), Param("t_s", "s", 0.0, 1.0, 0.05),
              Param("T", "s", 0.01, 0.5, 0.05), Param("az", "rad", -4.0, 4.0, 1.0),
              Param("el", "rad", -1.6, 1.6, 1.0), Param("r_x", "m", -2.0, 2.0, 0.5),
              Param("r_y", "m", -2.0, 2.0, 0.5), Param("r_z", "m", -2.0, 2.0, 0.5))

    @staticmethod
    def _lever(rng: np.random.Generator, rmax: float) -> np.ndarray:
        v = rng.normal(size=3)
        return rng.uniform(0.0, rmax) * v / np.linalg.norm(v)

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        fn = np.asarray(s["pad_force"], dtype=float) @ self.ctx.normal          # (N, 4)
        td = self.__dict__.setdefault("_t_td", np.full(self.ctx.n_samples, np.inf))
        td[:] = np.where(np.isinf(td) & (fn > 1.0).any(axis=1), t, td)
        mag = self.p("A") * box_window(t - td - self.p("t_s"), self.p("T"))    # (N,)
        az, el = self.p("az"), self.p("el")
        u = np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        F = mag[:, None] * u
        R = Rotation.from_quat(np.asarray(s["quat"], dtype=float)).as_matrix()  # body -> world
        Fb = np.einsum("nji,nj->ni", R, F)
        r = np.column_stack([self.p("r_x"), self.p("r_y"), self.p("r_z")])
        self.log(t, np.abs(mag))
        return F, np.cross(r, Fb)


class BodyForceBox(_BodyBox):
    name = "body_force_box"

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        az, z = rng.uniform(-np.pi, np.pi), rng.uniform(-1.0, 1.0)
        return np.array([rng.uniform(150.0, 800.0), rng.uniform(0.03, 0.30), rng.uniform(0.05, 0.20),
                         az, np.arcsin(z), *cls._lever(rng, 1.5)])


class BodyForceBoxH(_BodyBox):
    name = "body_force_box_h"

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(150.0, 800.0), rng.uniform(0.03, 0.30), rng.uniform(0.05, 0.20),
                         rng.uniform(-np.pi, np.pi), 0.0, *cls._lever(rng, 1.5)])


class Pulse150(_BodyBox):
    name = "pulse150"

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([150.0, rng.uniform(0.03, 0.30), 0.10, rng.uniform(-np.pi, np.pi), 0.0, 0.0, 0.0, 0.0])


NEW11B = (BodyForceBox, BodyForceBoxH, Pulse150)
