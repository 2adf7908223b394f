"""Hidden effects of the concealed-effect corpus ("truth"), kept apart from the candidates.

These are the physics the 'real' recordings contain and the diagnosis must find. They are
written independently of ``candidates.py`` and differ from the hypotheses in form (a Stribeck
curve where the library has Coulomb plus viscous, a smooth withdrawal law where it has a switch,
a damped pendulum where it has a linear mode with another damping and lever, true config changes
where it has extension approximations), and the truth is simulated at a finer step.

Each effect is a :class:`~mars_lander_sim.core.extensions.plugins.Term` with, in addition:

* ``answer``: the library candidate that names it (what the answer key expects);
* ``draw(rng) -> theta row``: a magnitude near what the drop-rig channels can detect;
* ``answer_params(theta_row) -> dict``: the candidate parameters it corresponds to, and
  ``primary`` the names scored (relative error of that vector);
* ``config_update(cfg, theta_row) -> cfg`` for effects that are plain config changes, or hooks
  that log ``self.force_log`` (t, |effect| per sample) so the key can hold the onset.

Add your own with an entry point in group ``mars_lander.truth_effects`` or a dotted path.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from mars_lander_sim.core.extensions.plugins import (
    TRUTH_GROUP, FloatArray, Param, SimContext, Term, entry_point_terms, load_term,
)
from mars_lander_sim.common.errors import DiagnoseError


class TruthEffect(Term):
    """Base of truth effects: force logging for the onset and the answer-key helpers."""

    answer: str = "unexplained"
    primary: tuple[str, ...] = ()

    def __init__(self, theta: Any, ctx: SimContext) -> None:
        super().__init__(theta, ctx)
        self.force_log: list[tuple[float, FloatArray]] = []

    def log(self, t: float, magnitude: FloatArray) -> None:
        """Remember |effect| (N,) at time t (s), once per time instant."""
        if not self.force_log or self.force_log[-1][0] < t:
            self.force_log.append((t, np.asarray(magnitude, dtype=float).copy()))

    def onset(self, k: int, fraction: float = 0.05) -> float | None:
        """First time (s, sim clock) |effect| of sample k exceeds ``fraction`` of its peak."""
        if not self.force_log:
            return None
        t = np.array([e[0] for e in self.force_log])
        m = np.array([e[1][k] for e in self.force_log])
        if m.max() <= 0:
            return None
        return float(t[np.argmax(m > fraction * m.max())])

    @classmethod
    def draw(cls, rng: np.random.Generator) -> FloatArray:
        """Parameters near the detection threshold (default: uniform within the bounds)."""
        return np.array([rng.uniform(p.lo, p.hi) for p in cls.params])

    @classmethod
    def answer_params(cls, theta_row: FloatArray) -> dict[str, float]:
        """The candidate parameters this effect corresponds to (default: same names)."""
        return {p.name: float(v) for p, v in zip(cls.params, theta_row)}

    #: Scored quantities as linear combinations of the answer's parameters (default: ``primary``).
    scored: dict[str, dict[str, float]] = {}


class StribeckStrutFriction(TruthEffect):
    """Strut friction with a Stribeck curve (break-away above Coulomb at low speed) plus viscous:
        F = tanh(v / 0.002) [F_c + (1.6 F_c - F_c) exp(-(v / 0.03)^2)] + c_v v,   v = dD_S/dt (m/s).
    """

    name = "stribeck_friction"
    answer = "strut_friction"
    primary = ("F_c",)
    #: the forms differ, so the friction force at a typical crush speed (1 m/s) is what is scored
    scored = {"F_at_1mps": {"F_c": 1.0, "c_v": 1.0}}
    params = (Param("F_c", "N", 200.0, 1500.0, 500.0), Param("c_v", "N s/m", 0.0, 4000.0, 1000.0))

    def strut_force(self, t: float, s: dict[str, Any]) -> FloatArray:
        v = self.rate("stroke", t, np.asarray(s["stroke"], dtype=float))
        fc = self.p("F_c")[:, None, None]
        F = np.tanh(v / 0.002) * (fc + 0.6 * fc * np.exp(-((v / 0.03) ** 2))) + self.p("c_v")[:, None, None] * v
        self.log(t, np.abs(F).max(axis=(1, 2)))
        return F


class PlasticSoil(TruthEffect):
    """Plastic soil: on withdrawal the normal force fades smoothly with the withdrawal speed,
        dF = -kappa * F_n * tanh(h_dot / 0.01) * n    for h_dot > 0 (pad height rate, m/s).
    """

    name = "plastic_soil"
    answer = "soil_no_rebound"
    primary = ("kappa",)
    params = (Param("kappa", "1", 0.3, 0.9, 0.5),)

    def pad_force(self, t: float, s: dict[str, Any]) -> FloatArray:
        n = self.ctx.normal
        F = np.asarray(s["pad_force"], dtype=float)
        hdot = self.rate("h", t, np.asarray(s["pad_pos"], dtype=float) @ n)
        fn = np.maximum(F @ n, 0.0)
        mag = self.p("kappa")[:, None] * fn * np.tanh(np.maximum(hdot, 0.0) / 0.01)
        self.log(t, mag.max(axis=1))
        return -mag[..., None] * n


class PendulumSlosh(TruthEffect):
    """Propellant slosh as a pendulum pair (phi_x, phi_y) of mass m_s on an arm L = 0.3 m:
        phi'' = -(w^2) sin(phi) - 2 * 0.08 * w * phi' - (R^T f)_xy / L,    w = 2 pi f_s,
    hinge 0.25 m above the CoM; the reaction on the body is F_B = -m_s L phi'' (x, y), M_B = r x F_B.
    """

    name = "pendulum_slosh"
    answer = "propellant_slosh"
    primary = ("m_s",)
    params = (Param("m_s", "kg", 70.0, 160.0, 60.0), Param("f_s", "Hz", 1.5, 5.0, 3.0, null=3.0))

    def __init__(self, theta: Any, ctx: SimContext) -> None:
        super().__init__(theta, ctx)
        self.phi = np.zeros((ctx.n_samples, 2))
        self.phid = np.zeros((ctx.n_samples, 2))

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[FloatArray, FloatArray]:
        R = Rotation.from_quat(np.asarray(s["quat"], dtype=float)).as_matrix()
        dt = self.step_dt("p", t)
        w = 2.0 * np.pi * self.p("f_s")[:, None]
        L = 0.3
        drive = -np.einsum("nji,nj->ni", R, np.asarray(s["accel"], dtype=float))[:, :2] / L
        acc = -w * w * np.sin(self.phi) - 2.0 * 0.08 * w * self.phid + drive
        if dt > 0.0:
            self.phid = self.phid + acc * dt
            self.phi = self.phi + self.phid * dt
        F_b = np.zeros((self.ctx.n_samples, 3))
        F_b[:, :2] = -self.p("m_s")[:, None] * L * acc
        self.log(t, np.linalg.norm(F_b, axis=1))
        return np.einsum("nij,nj->ni", R, F_b), np.cross(np.array([0.0, 0.0, 0.25]), F_b)


class TrueComOffset(TruthEffect):
    """The main body's centre of mass is off the symmetry axis: config mass.com_offset = (d_x, d_y, 0) m."""

    name = "true_com_offset"
    answer = "com_offset"
    primary = ("d_x", "d_y")
    params = (Param("d_x", "m", -0.04, 0.04, 0.01), Param("d_y", "m", -0.04, 0.04, 0.01))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> FloatArray:
        r, a = rng.uniform(0.015, 0.04), rng.uniform(0, 2 * np.pi)
        return np.array([r * np.cos(a), r * np.sin(a)])

    @classmethod
    def config_update(cls, cfg: Any, theta_row: FloatArray) -> Any:
        return cfg.with_updates(**{"mass.com_offset": [float(theta_row[0]), float(theta_row[1]), 0.0]})


class TrueMassError(TruthEffect):
    """The lander is heavier or lighter than its log sheet: config mass.main_body += dm (kg)."""

    name = "true_mass_error"
    answer = "mass_error"
    primary = ("dm",)
    params = (Param("dm", "kg", -90.0, 90.0, 30.0),)

    @classmethod
    def draw(cls, rng: np.random.Generator) -> FloatArray:
        return np.array([rng.choice([-1.0, 1.0]) * rng.uniform(30.0, 90.0)])

    @classmethod
    def config_update(cls, cfg: Any, theta_row: FloatArray) -> Any:
        return cfg.with_updates(**{"mass.main_body": float(cfg.mass.main_body + theta_row[0])})


class TrueSoilStiffness(TruthEffect):
    """The test bed soil is stiffer or softer: config contact.K *= (1 + s_K) (C_n unchanged)."""

    name = "true_soil_stiffness"
    answer = "soil_stiffness"
    primary = ("s_K",)
    params = (Param("s_K", "1", -0.7, 2.0, 0.3),)

    @classmethod
    def draw(cls, rng: np.random.Generator) -> FloatArray:
        return np.array([rng.uniform(-0.7, -0.5) if rng.random() < 0.5 else rng.uniform(1.0, 2.0)])

    @classmethod
    def config_update(cls, cfg: Any, theta_row: FloatArray) -> Any:
        return cfg.with_updates(**{"contact.K": float(cfg.contact.K * (1.0 + theta_row[0]))})


class TrueSoilFriction(TruthEffect):
    """The test bed's soil friction differs from Table 1: config contact.mu = 0.41 + d_mu.

    In the kernel this is the smoothed Coulomb law of Eq. (2) plus its depth damping; the
    candidate pad_friction adds an extension force computed from the lagged pad force instead.
    """

    name = "true_soil_friction"
    answer = "pad_friction"
    primary = ("d_mu",)
    params = (Param("d_mu", "1", -0.1, 0.1, 0.03),)

    @classmethod
    def draw(cls, rng: np.random.Generator) -> FloatArray:
        return np.array([rng.choice([-1.0, 1.0]) * rng.uniform(0.02, 0.05)])

    @classmethod
    def config_update(cls, cfg: Any, theta_row: FloatArray) -> Any:
        return cfg.with_updates(**{"contact.mu": float(cfg.contact.mu + theta_row[0])})


#: The corpus' default rotation. PlasticSoil and TrueSoilStiffness are in the library
#: (``--truth-effect NAME``) but not in the rotation: see docs/diagnose.md (the pads hardly
#: withdraw after the plastic crush, and with Table 1's K the K delta^eps term is ~1 N at the
#: 5-7 mm sinkage of this model, so a change of K is invisible).
BUILTIN_TRUTH: tuple[type[TruthEffect], ...] = (
    StribeckStrutFriction, PendulumSlosh, TrueComOffset, TrueMassError, TrueSoilFriction,
)
ALL_TRUTH: tuple[type[TruthEffect], ...] = BUILTIN_TRUTH + (PlasticSoil, TrueSoilStiffness)


def truth_library(extra: list[str] | None = None, *, entry_points: bool = True) -> dict[str, type[Term]]:
    """Name -> truth effect class: built-ins, entry points, then dotted paths ``extra``."""
    lib: dict[str, type[Term]] = {c.name: c for c in ALL_TRUTH}
    if entry_points:
        lib.update(entry_point_terms(TRUTH_GROUP))
    for spec in extra or []:
        cls = load_term(spec)
        lib[cls.name] = cls
    if not lib:
        raise DiagnoseError("the truth-effect library is empty")
    return lib
