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
    def leg_for(cls, theta_row: FloatArray) -> int | None:
        """The leg (1-4) a one-leg effect acts on: its parameter ``leg``; None without one."""
        names = [p.name for p in cls.params]
        return int(theta_row[names.index("leg")]) if "leg" in names else None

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
    """The main body's centre of mass is off the symmetry axis: config mass.com_offset += (d_x, d_y, 0) m."""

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
        c = [float(v) for v in cfg.mass.com_offset]
        return cfg.with_updates(**{"mass.com_offset": [c[0] + float(theta_row[0]), c[1] + float(theta_row[1]), c[2]]})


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


def mount_filter(t: FloatArray, f: FloatArray, f_n: float, zeta: float) -> FloatArray:
    """A second-order mount between body and accelerometer, f (T, c) on a uniform grid t (s):
        y'' + 2 zeta w y' + w^2 y = w^2 f,   w = 2 pi f_n (Hz),
    discretised exactly for an input held over each step (zero-order hold, matrix exponential);
    starts at rest at f[0]."""
    from scipy.linalg import expm

    dt = float(np.median(np.diff(t)))
    w = 2.0 * np.pi * f_n
    A = np.array([[0.0, 1.0], [-w * w, -2.0 * zeta * w]])
    E = expm(np.block([[A, np.array([[0.0], [w * w]])], [np.zeros((1, 3))]]) * dt)
    Ad, Bd = E[:2, :2], E[:2, 2]
    x = np.stack([f[0], np.zeros(f.shape[1])])            # (2, c): y, y'
    y = np.empty_like(f)
    for i in range(f.shape[0]):
        y[i] = x[0]
        x = Ad @ x + Bd[:, None] * f[i][None, :]
    return y



# ---------------------------------------------------------------------- truth effects
class _SensorTruth(TruthEffect):
    """A truth effect on a sensor: its onset per sample is where its sensor hook starts to act."""

    def mark(self, k: int, t0: float) -> None:
        """Remember that sample k's effect starts at t0 (s, sim clock)."""
        self.__dict__.setdefault("_onsets", {})[k] = float(t0)

    def onset(self, k: int, fraction: float = 0.05) -> float | None:
        return self.__dict__.get("_onsets", {}).get(k)


class TrueAccelScale(_SensorTruth):
    """The accelerometer's vertical axis is miscalibrated: f_read,z = (1 + s_z) f_z."""

    name = "true_accel_scale"
    answer = "accel_scale"
    primary = ("s_z",)
    params = (Param("s_z", "1", -0.2, 0.2, 0.05),)

    @classmethod
    def draw(cls, rng: np.random.Generator) -> FloatArray:
        # near the detection threshold: standing, f_z ~ g, so s_z = 0.08 is ~0.8 m/s^2 over the
        # last ~0.5 s, a window score ~12 on the one signal (one alone must reach 14: locate.py)
        return np.array([rng.choice([-1.0, 1.0]) * rng.uniform(0.10, 0.18)])

    @classmethod
    def answer_params(cls, theta_row: FloatArray) -> dict[str, float]:
        return {"s_x": 0.0, "s_y": 0.0, "s_z": float(theta_row[0])}

    def sensor(self, channel: str, t: FloatArray, raw: dict[str, FloatArray], k: int, t_touch: float) -> dict[str, FloatArray]:
        if channel not in ("accel", "imu"):
            return raw
        self.mark(k, t_touch)  # a scale factor shows from the first load on
        f = raw["f"].copy()
        f[:, 2] *= 1.0 + self.theta[k, 0]
        return {**raw, "f": f}


class TrueAccelMount(_SensorTruth):
    """The accelerometer sits on a resonant bracket (f_n 60-160 Hz, zeta 0.03-0.10)."""

    name = "true_accel_mount"
    answer = "accel_mount"
    primary = ("f_n",)
    params = (Param("f_n", "Hz", 60.0, 160.0, 100.0), Param("zeta", "1", 0.03, 0.10, 0.05))

    @classmethod
    def answer_params(cls, theta_row: FloatArray) -> dict[str, float]:
        return {"a": 1.0, "f_n": float(theta_row[0]), "zeta": float(theta_row[1])}

    def sensor(self, channel: str, t: FloatArray, raw: dict[str, FloatArray], k: int, t_touch: float) -> dict[str, FloatArray]:
        if channel not in ("accel", "imu") or self.theta[k, 0] <= 0.0:  # null (0 Hz): no mount
            return raw
        self.mark(k, t_touch)
        return {**raw, "f": mount_filter(t, raw["f"], float(self.theta[k, 0]), float(self.theta[k, 1]))}


class TrueAccelDrift(_SensorTruth):
    """The accelerometer's bias drifts from 0.20-0.35 s after touchdown on one axis (well after it),
    at 2-4 m/s^3 (a single-signal effect must reach a window score of 14: 1 m/s^2 within the
    record, which ends ~1 s after touchdown; measured, 1.1 m/s^3 from 0.33 s scored 11)."""

    name = "true_accel_drift"
    answer = "accel_bias_drift"
    primary = ("rate",)
    params = (Param("rate", "m/s^3", -4.0, 4.0, 1.0), Param("axis", "1", 0.0, 2.0, 1.0),
              Param("t_d", "s", 0.2, 0.35, 0.3))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> FloatArray:
        return np.array([rng.choice([-1.0, 1.0]) * rng.uniform(2.0, 4.0), float(rng.integers(0, 3)),
                         rng.uniform(0.2, 0.35)])

    @classmethod
    def answer_params(cls, theta_row: FloatArray) -> dict[str, float]:
        r = [0.0, 0.0, 0.0]
        r[int(theta_row[1])] = float(theta_row[0])
        return {"r_x": r[0], "r_y": r[1], "r_z": r[2], "t_d": float(theta_row[2])}

    @classmethod
    def scored_for(cls, theta_row: FloatArray) -> dict[str, dict[str, float]]:
        """The drifting axis' rate (m/s^3)."""
        return {"rate": {("r_x", "r_y", "r_z")[int(theta_row[1])]: 1.0}}

    def sensor(self, channel: str, t: FloatArray, raw: dict[str, FloatArray], k: int, t_touch: float) -> dict[str, FloatArray]:
        if channel not in ("accel", "imu"):
            return raw
        t0 = t_touch + float(self.theta[k, 2])
        self.mark(k, t0)
        f = raw["f"].copy()
        f[:, int(self.theta[k, 1])] += float(self.theta[k, 0]) * np.maximum(t - t0, 0.0)
        return {**raw, "f": f}


class OneLegStribeck(TruthEffect):
    """Stribeck strut friction on one leg only (a damaged or dry strut), legs 1-4 drawn."""

    name = "one_leg_stribeck"
    answer = "strut_friction_leg"
    primary = ("F_c",)
    scored = {"F_at_1mps": {"F_c": 1.0, "c_v": 1.0}}
    params = (Param("F_c", "N", 400.0, 1500.0, 500.0), Param("c_v", "N s/m", 0.0, 4000.0, 1000.0),
              Param("leg", "1", 1.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> FloatArray:
        return np.array([rng.uniform(600.0, 1500.0), rng.uniform(500.0, 4000.0), float(rng.integers(1, 5))])

    @classmethod
    def answer_for(cls, theta_row: FloatArray) -> str:
        return f"strut_friction_leg{int(theta_row[2])}"

    @classmethod
    def answer_params(cls, theta_row: FloatArray) -> dict[str, float]:
        return {"F_c": float(theta_row[0]), "c_v": float(theta_row[1])}

    def strut_force(self, t: float, s: dict[str, Any]) -> FloatArray:
        F = StribeckStrutFriction.strut_force(self, t, s)  # type: ignore[arg-type]  # the same state layout
        leg = self.theta[:, 2].astype(int)
        mask = np.zeros(F.shape[:2])
        mask[np.arange(F.shape[0]), leg - 1] = 1.0
        F = F * mask[..., None]
        self.force_log[-1] = (t, np.abs(F).max(axis=(1, 2)))  # the key's onset: that leg's friction
        return F


#: The corpus' default rotation. PlasticSoil and TrueSoilStiffness are in the library
#: (``--truth-effect NAME``) but not in the rotation: see docs/diagnose.md (the pads hardly
#: withdraw after the plastic crush, and with Table 1's K the K delta^eps term is ~1 N at the
#: 5-7 mm sinkage of this model, so a change of K is invisible).
BUILTIN_TRUTH: tuple[type[TruthEffect], ...] = (
    StribeckStrutFriction, PendulumSlosh, TrueComOffset, TrueMassError, TrueSoilFriction,
    OneLegStribeck, TrueAccelScale, TrueAccelDrift,
)
#: TrueAccelMount is not in the rotation: a 60-160 Hz ringing averages out of the 20 ms window
#: score and the box scan (both test mean shifts), so it is not detected (docs/diagnose.md).
ALL_TRUTH: tuple[type[TruthEffect], ...] = BUILTIN_TRUTH + (PlasticSoil, TrueSoilStiffness, TrueAccelMount)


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


def truth_effects(specs: list[str]) -> list[type[Term]]:
    """The truth effect classes ``specs`` name, in order: a library name (:func:`truth_library`) or a
    plug-in PKG.MOD:CLASS (loaded); DiagnoseError naming an unknown name and the library. The one
    reading of ``--truth-effect`` (mars-lander corpus, diagnose-benchmark, scripts/effect_visibility.py)."""
    lib = truth_library()
    out: list[type[Term]] = []
    for spec in specs:
        if ":" in spec:
            out.append(load_term(spec))
        elif spec in lib:
            out.append(lib[spec])
        else:
            raise DiagnoseError(f"--truth-effect {spec!r}: no such truth effect (library: {', '.join(sorted(lib))})")
    return out
