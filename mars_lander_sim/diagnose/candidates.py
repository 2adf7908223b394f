"""The library of candidate physics terms the nominal model may have left out.

Each class is a parameterised model extension (docs/contracts.md "Model extensions"), vectorised
over N samples with one parameter row per sample, so a whole candidate grid is one batch. A term
that stands for a plain change of the lander config (a mass, a CoM offset, a friction
coefficient) also has ``config_equivalent(cfg, params) -> cfg``: the improved model is then
written as that config (diagnose/report.py), not as an extension. Every
term has its equation in its docstring and is absent when its parameters are zero. The terms are
the hypotheses of the diagnosis; the corpus' hidden effects live apart, in ``truth.py``, in forms
that differ in detail from these.

State keys used (current values, shape (N, ...)): pos, quat (body->world xyzw), vel, omega,
accel (world, gravity excluded: the specific force f = a - g_vec an ideal accelerometer at the
CoM reads, rotated to world, m/s^2), stroke (N,4,2), alpha_e (N,4), pad_pos (N,4,3),
pad_force (N,4,3), pad_vel (N,4,3), engine (N,).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import (
    CANDIDATE_GROUP, FloatArray, Param, SimContext, Term, entry_point_terms, load_term,
)
from mars_lander_sim.common.errors import DiagnoseError


def _R(s: dict[str, Any]) -> FloatArray:
    """Body->world rotation matrices (N,3,3) from the state quaternions (x, y, z, w), normalised
    (as scipy's Rotation.from_quat; written out: it is called every output interval)."""
    q = np.asarray(s["quat"], dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """a x b over the last axis (..., 3), broadcast (np.cross written out: it is called every
    output interval)."""
    a, b = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    out = np.empty(a.shape)
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


class StrutFriction(Term):
    """Sliding friction in the secondary struts, Coulomb plus viscous.

    Added to the crush force of Eq. (1) along each strut (+ = resisting compression):
        F_f = F_c * tanh(v / v_e) + c_v * v,      v = dD_S/dt (m/s), v_e = 0.005 m/s,
    F_c in N, c_v in N s/m.
    """

    name = "strut_friction"
    fast_law = "strut_friction"  # its compiled law (fastlaws.py; this class only, not a subclass)
    params = (Param("F_c", "N", 0.0, 3000.0, 500.0), Param("c_v", "N s/m", 0.0, 3.0e4, 3000.0))

    def strut_force(self, t: float, s: dict[str, Any]) -> FloatArray:
        v = self.rate("stroke", t, np.asarray(s["stroke"], dtype=float))
        return self.p("F_c")[:, None, None] * np.tanh(v / 0.005) + self.p("c_v")[:, None, None] * v


class SoilNoRebound(Term):
    """Soil unloading without rebound: the normal force collapses while the pad withdraws.

    Eq. (2) is elastic on unloading; a plastic soil gives back only (1 - kappa) of it:
        dF = -kappa * max(F . n, 0) * n     while d(delta)/dt < 0 (pad leaving the soil),
    F the contact force on the pad (N), n the plane normal, kappa in [0, 1].
    """

    name = "soil_no_rebound"
    fast_law = "soil_no_rebound"  # its compiled law (fastlaws.py; this class only, not a subclass)
    params = (Param("kappa", "1", 0.0, 1.0, 0.3, attainable=(1.0,)),)  # 1: a wholly plastic soil, a value not an edge

    def pad_force(self, t: float, s: dict[str, Any]) -> FloatArray:
        n = self.ctx.normal
        F = np.asarray(s["pad_force"], dtype=float)
        withdrawing = (np.asarray(s["pad_vel"], dtype=float) @ n) > 1e-4  # delta decreasing
        fn = np.maximum(F @ n, 0.0)
        k = self.p("kappa")[:, None]
        return -(k * fn * withdrawing)[..., None] * n


class PropellantSlosh(Term):
    """Propellant slosh: one linear spring-mass mode per horizontal body axis.

    A mass m_s (kg) at height h_s (m) above the CoM moves relative to the tank with
        xi'' = -w^2 xi - 2 zeta w xi' - (R^T f)_xy,     w = 2 pi f_s,
    (f the specific force of the body CoM, world; R^T f in body axes) and pushes the body with
        F_B = -m_s xi''  (body x, y),  M_B = r_s x F_B,  r_s = (0, 0, h_s).
    The damping ratio zeta (1) and h_s are fitted too: baffles make zeta anything from ~1 % to
    ~20 %, and the mode's height depends on the fill level (held at 0.05 and 0.2 m in the coarse
    search, refined by the local fit);
    f_s is a shape parameter: the residual is oscillatory in it (the slosh phase), so the coarse
    search scans it on a fine geometric grid with m_s solved linearly at each frequency.
    """

    name = "propellant_slosh"
    fast_law = "slosh"  # its compiled law (fastlaws.py; this class only, not a subclass)
    params = (Param("m_s", "kg", 0.0, 250.0, 60.0), Param("f_s", "Hz", 0.5, 12.0, 3.0, null=3.0, grid=16),
              Param("zeta", "1", 0.01, 0.25, 0.05, null=0.05, grid=1),
              Param("h_s", "m", -0.3, 0.6, 0.2, null=0.2, grid=1))

    def __init__(self, theta: Any, ctx: SimContext) -> None:
        super().__init__(theta, ctx)
        self.xi = np.zeros((ctx.n_samples, 2))
        self.xid = np.zeros((ctx.n_samples, 2))

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[FloatArray, FloatArray]:
        R = _R(s)
        dt = self.step_dt("slosh", t)
        drive = -np.einsum("nji,nj->ni", R, np.asarray(s["accel"], dtype=float))[:, :2]
        w = 2.0 * np.pi * np.maximum(self.p("f_s"), 1e-3)[:, None]
        acc = -w * w * self.xi - 2.0 * self.p("zeta")[:, None] * w * self.xid + drive
        if dt > 0.0:
            self.xid = self.xid + acc * dt
            self.xi = self.xi + self.xid * dt
        F_b = np.zeros((self.ctx.n_samples, 3))
        F_b[:, :2] = -self.p("m_s")[:, None] * acc
        M_b = _cross(np.column_stack([np.zeros((self.ctx.n_samples, 2)), self.p("h_s")]), F_b)
        return np.einsum("nij,nj->ni", R, F_b), M_b


class ThrustTailoff(Term):
    """Engine thrust tail-off: the thrust decays exponentially instead of as modelled.

    From the instant t_c the modelled thrust starts to fall (below 98 % of its last steady
    value T_c):   T(t) = max(T_nom(t), T_c * exp(-(t - t_c) / tau)),   tau in s.
    """

    name = "thrust_tailoff"
    params = (Param("tau", "s", 0.0, 0.5, 0.05),)

    def __init__(self, theta: Any, ctx: SimContext) -> None:
        super().__init__(theta, ctx)
        self.t_steady = np.zeros(ctx.n_samples)
        self.t_c = np.full(ctx.n_samples, np.nan)

    def engine_thrust(self, t: float, s: dict[str, Any], nominal: FloatArray) -> FloatArray:
        nom = np.asarray(nominal, dtype=float)
        falling = np.isnan(self.t_c) & (nom < 0.98 * self.t_steady) & (self.t_steady > 0)
        self.t_c = np.where(falling, t, self.t_c)
        self.t_steady = np.where(np.isnan(self.t_c), np.maximum(self.t_steady, nom), self.t_steady)
        tau = np.maximum(self.p("tau"), 1e-9)
        tail = np.where(np.isnan(self.t_c), 0.0, self.t_steady * np.exp(-np.maximum(t - np.nan_to_num(self.t_c), 0.0) / tau))
        tail = np.where(self.p("tau") > 0, tail, 0.0)
        return np.maximum(nom, tail)


class ComOffset(Term):
    """Centre-of-mass offset: the loads act about a CoM shifted by r = (d_x, d_y, 0) (body, m).

    The model's body point p (where the legs attach as designed) is no longer the CoM c = p + R r.
    Newton-Euler about the true CoM, written for the model's state (p, R):
        dM_B = -r x R^T (sum_i F_pad,i + T_engine)                 (moment about c, Eq. 7)
        dF_W = -m_b d^2(R r)/dt^2 = -m_b R (alpha_B x r + omega_B x (omega_B x r))
    (m_b the main-body mass, omega_B, alpha_B the body rate and its backward-difference rate),
    so that m_b c'' = sum F. R the body->world rotation, F_pad the footpad contact forces (N).
    The pose channel tracks the CoM (O_m), and the accelerometer sits at it: their predictions
    are p + R r and p'' + d^2(R r)/dt^2 (``tracked_point``; simchannels.raw_channels). As the
    body tilts on touchdown, R r moves, e.g. H_M by n . (R - R_0) r, about 3 mm for 0.02 m on 8 deg.
    """

    name = "com_offset"
    fast_law = "com"  # its compiled law (fastlaws.py; this class only, not a subclass)

    def tracked_point(self) -> FloatArray:
        """Body-frame position (N, 3) m of the CoM relative to the model's reference point."""
        return np.column_stack([self.p("d_x"), self.p("d_y"), np.zeros(self.ctx.n_samples)])
    params = (Param("d_x", "m", -0.08, 0.08, 0.01), Param("d_y", "m", -0.08, 0.08, 0.01))

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[FloatArray, FloatArray]:
        R = _R(s)
        F_w = np.asarray(s["pad_force"], dtype=float).sum(axis=1)
        F_w = F_w + np.asarray(s["engine"], dtype=float)[:, None] * R[:, :, 2]
        F_b = np.einsum("nji,nj->ni", R, F_w)
        r = self.tracked_point()
        w = np.asarray(s["omega"], dtype=float)
        alpha = self.rate("omega", t, w)
        acc_b = _cross(alpha, r) + _cross(w, _cross(w, r))
        F = -self.ctx.mass * np.einsum("nij,nj->ni", R, acc_b)
        return F, -_cross(r, F_b)

    @classmethod
    def config_equivalent(cls, cfg: Any, params: dict[str, float]) -> Any:
        """The lander config this term stands for: mass.com_offset += (d_x, d_y, 0) m (body)."""
        c = [float(v) for v in cfg.mass.com_offset]
        return cfg.with_updates(**{"mass.com_offset": [c[0] + params["d_x"], c[1] + params["d_y"], c[2]]})


class ThrusterMisalignment(Term):
    """Main-engine misalignment: the thrust axis is tilted by small angles (g_x, g_y) rad.

    Extra thrust components in body axes and their moment about the CoM (nozzle at r_e):
        dF_B = T (g_x, g_y, 0),   dM_B = r_e x dF_B,   r_e = (0, 0, -0.45) m.
    """

    name = "thruster_misalignment"
    fast_law = "misalignment"  # its compiled law (fastlaws.py; this class only, not a subclass)
    params = (Param("g_x", "rad", -0.05, 0.05, 0.005), Param("g_y", "rad", -0.05, 0.05, 0.005))

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[FloatArray, FloatArray]:
        R = _R(s)
        T = np.asarray(s["engine"], dtype=float)
        F_b = np.column_stack([T * self.p("g_x"), T * self.p("g_y"), np.zeros_like(T)])
        M_b = _cross(np.array([0.0, 0.0, -0.45]), F_b)
        return np.einsum("nij,nj->ni", R, F_b), M_b


class BufferRodSpringback(Term):
    """Buffer-rod elastic spring-back: an elastic torsion spring in parallel with the plastic hinge.

    The pseudo-rigid-body rod (Section 3.3, Fig. 5) gains M_el = k_E * alpha_E (N m), which
    reaches the ground through the footpad as a force along the plane normal n while the pad is
    loaded:   dF_pad = (k_E * alpha_E / L_2) * n,   L_2 = 0.45 m (buffer_rod_link2).
    """

    name = "buffer_rod_springback"
    fast_law = "springback"  # its compiled law (fastlaws.py; this class only, not a subclass)
    params = (Param("k_E", "N m/rad", 0.0, 2.0e5, 2.0e4),)

    def pad_force(self, t: float, s: dict[str, Any]) -> FloatArray:
        n = self.ctx.normal
        loaded = (np.asarray(s["pad_force"], dtype=float) @ n) > 0.0
        mag = self.p("k_E")[:, None] * np.asarray(s["alpha_e"], dtype=float) / 0.45 * loaded
        return mag[..., None] * n


class PadFrictionOffset(Term):
    """A footpad friction coefficient different from Table 1: Eq. (2) gains d_mu * F_n.

        dF_t = -d_mu * F_n * v_t / sqrt(|v_t|^2 + v0^2),   v0 = 0.01 m/s,
    v_t the tangential pad velocity (m/s), F_n = max(F . n, 0) (N); d_mu may be negative.
    """

    name = "pad_friction"
    fast_law = "pad_friction"  # its compiled law (fastlaws.py; this class only, not a subclass)
    params = (Param("d_mu", "1", -0.35, 0.6, 0.1),)

    def pad_force(self, t: float, s: dict[str, Any]) -> FloatArray:
        n = self.ctx.normal
        F = np.asarray(s["pad_force"], dtype=float)
        v = np.asarray(s["pad_vel"], dtype=float)
        v_t = v - (v @ n)[..., None] * n
        fn = np.maximum(F @ n, 0.0)
        unit = v_t / np.sqrt((v_t * v_t).sum(-1, keepdims=True) + 1e-4)
        return -(self.p("d_mu")[:, None] * fn)[..., None] * unit

    @classmethod
    def config_equivalent(cls, cfg: Any, params: dict[str, float]) -> Any:
        """The lander config this term stands for: contact.mu += d_mu."""
        return cfg.with_updates(**{"contact.mu": float(cfg.contact.mu + params["d_mu"])})


class SoilStiffnessScale(Term):
    """Soil stiffer or softer than Table 1: the normal contact force scales by (1 + s_K).

        dF = s_K * max(F . n, 0) * n       (Eq. 2: K -> (1 + s_K) K, C_n likewise), s_K in [-0.7, 2.5].
    """

    name = "soil_stiffness"
    fast_law = "soil_stiffness"  # its compiled law (fastlaws.py; this class only, not a subclass)
    params = (Param("s_K", "1", -0.7, 2.5, 0.2),)

    def pad_force(self, t: float, s: dict[str, Any]) -> FloatArray:
        n = self.ctx.normal
        fn = np.maximum(np.asarray(s["pad_force"], dtype=float) @ n, 0.0)
        return (self.p("s_K")[:, None] * fn)[..., None] * n


class MassError(Term):
    """A main-body mass different from Table 3 by dm (kg): its weight and its inertia.

        dF_W = dm * (g_vec - a_W) = -dm * f_W,
    g_vec = (0, 0, -g), a_W the CoM acceleration, f_W = a_W - g_vec the specific force (world, m/s^2).
    """

    name = "mass_error"
    fast_law = "mass"  # its compiled law (fastlaws.py; this class only, not a subclass)
    params = (Param("dm", "kg", -150.0, 150.0, 30.0),)

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[FloatArray, FloatArray]:
        F = -self.p("dm")[:, None] * np.asarray(s["accel"], dtype=float)
        return F, np.zeros_like(F)

    @classmethod
    def config_equivalent(cls, cfg: Any, params: dict[str, float]) -> Any:
        """The lander config this term stands for: mass.main_body += dm (kg)."""
        return cfg.with_updates(**{"mass.main_body": float(cfg.mass.main_body + params["dm"])})


BUILTIN_CANDIDATES: tuple[type[Term], ...] = (
    StrutFriction, SoilNoRebound, PropellantSlosh, ThrustTailoff, ComOffset, ThrusterMisalignment,
    BufferRodSpringback, PadFrictionOffset, SoilStiffnessScale, MassError,
)


def candidate_library(extra: list[str] | None = None, *, entry_points: bool = True) -> dict[str, type[Term]]:
    """Name -> candidate class: the built-ins, installed entry points, then dotted paths ``extra``."""
    lib: dict[str, type[Term]] = {c.name: c for c in BUILTIN_CANDIDATES}
    if entry_points:
        lib.update(entry_point_terms(CANDIDATE_GROUP))
    for spec in extra or []:
        cls = load_term(spec)
        lib[cls.name] = cls
    if not lib:
        raise DiagnoseError("the candidate library is empty")
    return lib
