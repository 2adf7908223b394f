"""The library terms' force laws compiled (numba), for the diagnosis Stepper's output intervals.

With extensions the diagnosis Stepper calls the kernel once per output interval (0.5 ms) and,
before each call, builds a snapshot of the state (a dict of ~16 array copies) and calls every
term's numpy hook (simchannels.DiagnosisStepper._apply_extensions). For the library's own terms
(candidates.py, their leg-local forms in sensors.py, the force scan's boxes) this module is the
fast path: one compiled call per term per interval, reading the Stepper's arrays directly (no
snapshot), adding into its extension inputs in the same order as the hooks would. The laws are
the terms' own (the equations in their docstrings, candidates.py; paper Eqs. 1-2, 7 as cited
there); each compiled law repeats its hook's arithmetic, so the forces agree with the hooks' to
round-off (test/test_diagnose_fastlaws.py checks every term, interval by interval, against the
generic path, and whole trajectories). Term state (a backward-difference rate's history, the
slosh mode) is read from the term object when the fast path starts (prefix.py may have fed it the
nominal's snapshots) and kept here from then on.

Any other extension (a plug-in, a truth effect, an ``engine_thrust`` hook, a subclass of a library
term) makes the Stepper take the generic path for the whole run: the plug-in API is unchanged.
Units: SI (N, N m, m, m/s, s); arrays (N, ...) per sample as in docs/contracts.md.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

import mars_lander_sim.core.model  # noqa: F401  (the numba cache directory, keyed by the model's sources)

#: The fast path on (False: every run takes the generic path, the hooks; for checks).
ENABLED = True

_jit: Any = njit(cache=True)  # (typed Any: mypy does not see a compiled function's signature)
_V_E = 0.005  # m/s, StrutFriction's / StrutBindPast's tanh velocity scale (candidates.py)


@_jit
def _rate(t: float, x: Any, hist: Any, prev: Any, r: Any) -> None:
    """Term.rate in place: r = (x - prev) / (t - t_prev) (unit/s); hist = [t_prev, known (0/1)].
    The first call stores x and gives zeros; a call at the same t (<= 1e-12 s on) keeps r."""
    if hist[1] < 0.5:
        for idx in np.ndindex(x.shape):
            prev[idx] = x[idx]
            r[idx] = 0.0
        hist[0] = t
        hist[1] = 1.0
        return
    if t - hist[0] <= 1e-12:
        return
    d = t - hist[0]
    for idx in np.ndindex(x.shape):
        r[idx] = (x[idx] - prev[idx]) / d
        prev[idx] = x[idx]
    hist[0] = t


@_jit
def _strut_friction(t: float, dmax: Any, th: Any, leg: int, hist: Any, prev: Any, r: Any, out: Any) -> None:
    """StrutFriction (+ its one-leg forms): F_f = F_c tanh(v / v_e) + c_v v along each secondary
    strut (N), v the stroke's backward-difference rate (m/s); ``leg`` 0-3 or -1 for every leg."""
    _rate(t, dmax, hist, prev, r)
    for n in range(dmax.shape[0]):
        for i in range(4):
            if leg >= 0 and i != leg:
                continue
            for j in range(2):
                v = r[n, i, j]
                out[n, i, j] += th[n, 0] * math.tanh(v / _V_E) + th[n, 1] * v


@_jit
def _gear_spring(dmax: Any, th: Any, leg: int, out: Any) -> None:
    """GearSpring (one leg): F_s = k D (N), D the stroke (m)."""
    for n in range(dmax.shape[0]):
        for i in range(4):
            if leg >= 0 and i != leg:
                continue
            for j in range(2):
                out[n, i, j] += th[n, 0] * dmax[n, i, j]


@_jit
def _strut_bind(t: float, dmax: Any, th: Any, leg: int, hist: Any, prev: Any, r: Any, out: Any) -> None:
    """StrutBindPast (one leg): F = F_b tanh(v / v_e) clip((D - D_b) / 1 mm, 0, 1) (N)."""
    _rate(t, dmax, hist, prev, r)
    for n in range(dmax.shape[0]):
        for i in range(4):
            if leg >= 0 and i != leg:
                continue
            for j in range(2):
                on = min(max((dmax[n, i, j] - th[n, 1]) / 0.001, 0.0), 1.0)
                out[n, i, j] += th[n, 0] * math.tanh(r[n, i, j] / _V_E) * on


@_jit
def _pad_law(kind: int, nrm: Any, F: Any, pv: Any, al: Any, th: Any, leg: int, out: Any) -> None:
    """The footpad terms (N, world), F the last recorded contact forces (N), n the plane normal:
    0 SoilNoRebound -kappa max(F.n, 0) n while the pad withdraws (pv.n > 1e-4 m/s);
    1 BufferRodSpringback (k_E alpha_E / 0.45 m) n while loaded (F.n > 0);
    2 PadFrictionOffset -d_mu max(F.n, 0) v_t / sqrt(|v_t|^2 + v0^2), v0 = 0.01 m/s;
    3 SoilStiffnessScale s_K max(F.n, 0) n.  ``leg`` 0-3 (one pad) or -1."""
    n0, n1, n2 = nrm[0], nrm[1], nrm[2]
    for n in range(F.shape[0]):
        for i in range(4):
            if leg >= 0 and i != leg:
                continue
            fdn = F[n, i, 0] * n0 + F[n, i, 1] * n1 + F[n, i, 2] * n2
            if kind == 0:
                wd = 1.0 if pv[n, i, 0] * n0 + pv[n, i, 1] * n1 + pv[n, i, 2] * n2 > 1e-4 else 0.0
                mag = -(th[n, 0] * max(fdn, 0.0) * wd)
            elif kind == 1:
                mag = th[n, 0] * al[n, i] / 0.45 * (1.0 if fdn > 0.0 else 0.0)
            elif kind == 3:
                mag = th[n, 0] * max(fdn, 0.0)
            else:
                vdn = pv[n, i, 0] * n0 + pv[n, i, 1] * n1 + pv[n, i, 2] * n2
                t0 = pv[n, i, 0] - vdn * n0
                t1 = pv[n, i, 1] - vdn * n1
                t2 = pv[n, i, 2] - vdn * n2
                den = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2 + 1e-4)
                a = th[n, 0] * max(fdn, 0.0)
                out[n, i, 0] += -a * (t0 / den)
                out[n, i, 1] += -a * (t1 / den)
                out[n, i, 2] += -a * (t2 / den)
                continue
            out[n, i, 0] += mag * n0
            out[n, i, 1] += mag * n1
            out[n, i, 2] += mag * n2


@_jit
def _rot(q: Any, n: int, R: Any) -> None:
    """candidates._R for sample n: body->world rotation of the normalised quaternion (x, y, z, w)."""
    nq = math.sqrt(q[n, 0] * q[n, 0] + q[n, 1] * q[n, 1] + q[n, 2] * q[n, 2] + q[n, 3] * q[n, 3])
    x, y, z, w = q[n, 0] / nq, q[n, 1] / nq, q[n, 2] / nq, q[n, 3] / nq
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - z * w)
    R[0, 2] = 2 * (x * z + y * w)
    R[1, 0] = 2 * (x * y + z * w)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - x * w)
    R[2, 0] = 2 * (x * z - y * w)
    R[2, 1] = 2 * (y * z + x * w)
    R[2, 2] = 1 - 2 * (x * x + y * y)


@_jit
def _slosh(t: float, q: Any, acc: Any, th: Any, xi: Any, xid: Any, clock: Any, outF: Any, outM: Any) -> None:
    """PropellantSlosh: xi'' = -w^2 xi - 2 zeta w xi' - (R^T f)_xy, w = 2 pi f_s (explicit Euler over
    the interval since the last call); F_B = -m_s xi'', M_B = (0, 0, h_s) x F_B; F world (N), M body
    (N m); acc the specific force (world, m/s^2); clock = [t_last, known (0/1)]."""
    dt = 0.0 if clock[1] < 0.5 else max(0.0, t - clock[0])
    clock[0] = t
    clock[1] = 1.0
    R = np.empty((3, 3))
    for n in range(q.shape[0]):
        _rot(q, n, R)
        w = 2.0 * np.pi * max(th[n, 1], 1e-3)
        a = np.empty(2)
        for k in range(2):
            drive = -(R[0, k] * acc[n, 0] + R[1, k] * acc[n, 1] + R[2, k] * acc[n, 2])
            a[k] = -w * w * xi[n, k] - 2.0 * th[n, 2] * w * xid[n, k] + drive
        if dt > 0.0:
            for k in range(2):
                xid[n, k] = xid[n, k] + a[k] * dt
                xi[n, k] = xi[n, k] + xid[n, k] * dt
        fb0 = -th[n, 0] * a[0]
        fb1 = -th[n, 0] * a[1]
        for k in range(3):
            outF[n, k] += R[k, 0] * fb0 + R[k, 1] * fb1 + R[k, 2] * 0.0
        outM[n, 0] += 0.0 * 0.0 - th[n, 3] * fb1
        outM[n, 1] += th[n, 3] * fb0 - 0.0 * 0.0
        outM[n, 2] += 0.0 * fb1 - 0.0 * fb0


@_jit
def _com_offset(t: float, q: Any, padF: Any, eng: Any, om: Any, th: Any, mass: float, hist: Any, prev: Any,
                r: Any, outF: Any, outM: Any) -> None:
    """ComOffset: dM_B = -r x R^T (sum F_pad + T e_z), dF_W = -m_b R (alpha x r + omega x (omega x r)),
    r = (d_x, d_y, 0) m body, alpha the body rate's backward-difference rate (rad/s^2)."""
    _rate(t, om, hist, prev, r)
    R = np.empty((3, 3))
    for n in range(q.shape[0]):
        _rot(q, n, R)
        fw = np.empty(3)
        for k in range(3):
            fw[k] = ((padF[n, 0, k] + padF[n, 1, k]) + padF[n, 2, k]) + padF[n, 3, k]
            fw[k] = fw[k] + eng[n] * R[k, 2]
        fb = np.empty(3)
        for k in range(3):
            fb[k] = R[0, k] * fw[0] + R[1, k] * fw[1] + R[2, k] * fw[2]
        rx, ry, rz = th[n, 0], th[n, 1], 0.0
        al0, al1, al2 = r[n, 0], r[n, 1], r[n, 2]
        w0, w1, w2 = om[n, 0], om[n, 1], om[n, 2]
        c0, c1, c2 = w1 * rz - w2 * ry, w2 * rx - w0 * rz, w0 * ry - w1 * rx  # omega x r
        ab0 = (al1 * rz - al2 * ry) + (w1 * c2 - w2 * c1)
        ab1 = (al2 * rx - al0 * rz) + (w2 * c0 - w0 * c2)
        ab2 = (al0 * ry - al1 * rx) + (w0 * c1 - w1 * c0)
        for k in range(3):
            outF[n, k] += -mass * (R[k, 0] * ab0 + R[k, 1] * ab1 + R[k, 2] * ab2)
        outM[n, 0] += -(ry * fb[2] - rz * fb[1])
        outM[n, 1] += -(rz * fb[0] - rx * fb[2])
        outM[n, 2] += -(rx * fb[1] - ry * fb[0])


@_jit
def _misalignment(q: Any, eng: Any, th: Any, outF: Any, outM: Any) -> None:
    """ThrusterMisalignment: dF_B = T (g_x, g_y, 0), dM_B = (0, 0, -0.45 m) x dF_B; F world (N)."""
    R = np.empty((3, 3))
    for n in range(q.shape[0]):
        _rot(q, n, R)
        fb0 = eng[n] * th[n, 0]
        fb1 = eng[n] * th[n, 1]
        fb2 = 0.0
        for k in range(3):
            outF[n, k] += R[k, 0] * fb0 + R[k, 1] * fb1 + R[k, 2] * fb2
        outM[n, 0] += 0.0 * fb2 - -0.45 * fb1
        outM[n, 1] += -0.45 * fb0 - 0.0 * fb2
        outM[n, 2] += 0.0 * fb1 - 0.0 * fb0


@_jit
def _mass_error(acc: Any, th: Any, outF: Any) -> None:
    """MassError: dF_W = -dm f_W (N), f_W the specific force (world, m/s^2)."""
    for n in range(acc.shape[0]):
        for k in range(3):
            outF[n, k] += -th[n, 0] * acc[n, k]


@_jit
def _force_box(t: float, th: Any, elem: float, outF: Any) -> None:
    """forcescan.ForceBoxes: F_W = (F_x, F_y, 0) N for t0 <= t < t0 + elem (s), else 0."""
    for n in range(th.shape[0]):
        if t >= th[n, 0] and t < th[n, 0] + elem:
            outF[n, 0] += th[n, 1]
            outF[n, 1] += th[n, 2]


@_jit
def _body_box(t: float, th: Any, edge: float, outF: Any, outM: Any) -> None:
    """boxterm.BodyForceBoxTerm: F_W = (F_x, F_y, F_z) w (N, world), M_B = (M_x, M_y, M_z) w
    (N m, body), w = clip(min(tau, T - tau) / edge, 0, 1), tau = t - t_0 (s); theta (n, 8)."""
    for n in range(th.shape[0]):
        tau = t - th[n, 6]
        w = min(max(min(tau, th[n, 7] - tau) / edge, 0.0), 1.0)
        for k in range(3):
            outF[n, k] += th[n, k] * w
            outM[n, k] += th[n, 3 + k] * w


@_jit
def _body_hold(t: float, th: Any, edge: float, outF: Any, outM: Any) -> None:
    """boxterm.BodyForceHoldTerm: F_W = (F_x, F_y, F_z) h (N, world), M_B = (M_x, M_y, M_z) h
    (N m, body), h = clip((t - t_0) / max(T, edge), 0, 1) (s); theta (n, 8); the hook's arithmetic
    (np.maximum, a true division, np.clip as min(max(., 0), 1)), so the same forces to the bit."""
    for n in range(th.shape[0]):
        w = min(max((t - th[n, 6]) / max(th[n, 7], edge), 0.0), 1.0)
        for k in range(3):
            outF[n, k] += th[n, k] * w
            outM[n, k] += th[n, 3 + k] * w


@_jit
def _glitch_box(t: float, th: Any, outF: Any, outM: Any) -> None:
    """sensorscan.GlitchRival: F_W = (F_x, F_y, F_z) on (N, world), M_B = (M_x, M_y, M_z) on (N m,
    body), on = 1 for t_0 <= t < t_0 + T (s), else 0 (sharp edges); theta (n, 8); the hook's product
    by 0.0 / 1.0, so the same forces to the bit."""
    for n in range(th.shape[0]):
        on = 1.0 if (t >= th[n, 6] and t < th[n, 6] + th[n, 7]) else 0.0
        for k in range(3):
            outF[n, k] += th[n, k] * on
            outM[n, k] += th[n, 3 + k] * on


@_jit
def _pad_tangent(t: float, F: Any, nrm: Any, e1: Any, e2: Any, th: Any, elem: float, press: float, out: Any) -> None:
    """padforce.PadTangentBox: F_W = F e_j at pad ``leg`` (1-4) for t0 <= t < t0 + elem (s) while that
    pad presses (its last recorded contact force along the plane normal n > press, N), else 0;
    e_1, e_2 the plane's tangent axes (padforce.tangent_axes; ``dir`` 2: e_2); theta (n, 4) =
    (t0, leg, F, dir). The hook's arithmetic: (F press) e_j, press 0.0 / 1.0."""
    for n in range(th.shape[0]):
        leg = int(th[n, 1])
        if not (t >= th[n, 0] and t < th[n, 0] + elem and leg >= 1):
            continue
        i = leg - 1
        fdn = F[n, i, 0] * nrm[0] + F[n, i, 1] * nrm[1] + F[n, i, 2] * nrm[2]
        a = th[n, 2] * (1.0 if fdn > press else 0.0)
        for k in range(3):
            out[n, i, k] += a * (e2[k] if th[n, 3] == 2 else e1[k])


@_jit
def _pad_normal(t: float, F: Any, nrm: Any, th: Any, elem: float, press: float, outF: Any, outM: Any,
                outP: Any) -> None:
    """padnormal.PadNormalElements, on t0 <= t < t0 + elem (s), else 0; theta (n, 3) = (t0, kind, F):
    kind 1-4 F n at pad ``kind`` while it presses (its last recorded contact force along the plane
    normal n > press, N; pad force, N world); 5 F n on the main body (N, world); 6, 7 a moment F about
    the body's x, y axis (N m, body). The hook's arithmetic ((1.0 F) press n_k, press 0.0 / 1.0), so
    the same forces to the bit."""
    for n in range(th.shape[0]):
        if not (t >= th[n, 0] and t < th[n, 0] + elem):
            continue
        kind = int(th[n, 1])
        a = th[n, 2]
        if kind >= 1 and kind <= 4:
            i = kind - 1
            fdn = F[n, i, 0] * nrm[0] + F[n, i, 1] * nrm[1] + F[n, i, 2] * nrm[2]
            a = a * (1.0 if fdn > press else 0.0)
            for k in range(3):
                outP[n, i, k] += a * nrm[k]
        elif kind == 5:
            for k in range(3):
                outF[n, k] += a * nrm[k]
        elif kind == 6:
            outM[n, 0] += a
        elif kind == 7:
            outM[n, 1] += a


class _Law:
    """One extension's compiled law: ``apply(st, t, acc)`` adds its forces into the Stepper ``st``'s
    extension inputs (``acc``: the snapshot's specific force, world m/s^2, for the body terms)."""

    def __init__(self, ext: Any, kind: str, n: int) -> None:
        self.ext = ext
        self.kind = kind
        self.th = np.ascontiguousarray(ext.theta, dtype=np.float64)
        self.leg = int(getattr(type(ext), "leg", 0)) - 1  # -1: every leg
        self.nrm = np.ascontiguousarray(ext.ctx.normal, dtype=np.float64)
        self.pad = _PAD_KIND.get(kind, -1)
        self.body = kind in ("slosh", "mass")  # reads the specific force
        self.quiet = math.inf  # s: from this time on the law adds exact zeros (inf: not known)
        #: s: from this time on the law adds the same forces on every interval (inf: not known); the
        #: held force's rise is over: h = 1 exactly, so F h = F to the bit
        self.steady = math.inf
        self.state: tuple[Any, ...] = ()
        self.pad_consts = (0.0, 0.0)  # padforce's / padnormal's (ELEM_S s, PRESS_N N), "pad_tangent" / "pad_normal"
        self.axes: tuple[Any, ...] = ()  # the plane's tangent axes e_1, e_2, for "pad_tangent"
        if kind in ("strut_friction", "strut_bind"):
            self.state = self._hist("stroke", (n, 4, 2))
        elif kind == "com":
            self.state = self._hist("omega", (n, 3))
        elif kind == "slosh":
            last = ext._tlast.get("slosh")
            self.state = (np.array(ext.xi, dtype=float).copy(), np.array(ext.xid, dtype=float).copy(),
                          np.array([0.0 if last is None else last, 0.0 if last is None else 1.0]))
        elif kind == "box":
            self.quiet = float(np.max(self.th[:, 0] + _ELEM_S)) if n else -math.inf  # every box over
        elif kind == "body_box":  # w = 0 from tau >= T on
            self.quiet = float(np.max(self.th[:, 6] + self.th[:, 7])) if n else -math.inf
        elif kind == "pad_tangent":  # F = 0 from t >= t0 + ELEM_S on
            from mars_lander_sim.diagnose import padforce as pf
            self.pad_consts = (float(pf.ELEM_S), float(pf.PRESS_N))
            self.axes = tuple(np.ascontiguousarray(e, dtype=np.float64) for e in pf.tangent_axes(self.nrm))
            self.quiet = float(np.max(self.th[:, 0] + pf.ELEM_S)) if n else -math.inf
        elif kind == "pad_normal":  # F = 0 from t >= t0 + ELEM_S on, but no tail per control period:
            # stepped so, seed 294 rec_003's pad-4 template moved by 1.5 % (the kernel's times t0 + j dt
            # within one call against (i + j) dt per interval round apart; docs/diagnose.md, session 19)
            from mars_lander_sim.diagnose import padnormal as pn
            self.pad_consts = (float(pn.ELEM_S), float(pn.PRESS_N))
        elif kind == "glitch_box":  # on = 0 from t >= t_0 + T on
            self.quiet = float(np.max(self.th[:, 6] + self.th[:, 7])) if n else -math.inf
        elif kind == "body_hold":  # h = 1 from tau >= max(T, edge) on (the rise over, held)
            self.steady = float(np.max(self.th[:, 6] + np.maximum(self.th[:, 7], _EDGE_S))) if n else -math.inf
        self.steady = min(self.steady, self.quiet)  # adding exact zeros is adding the same forces

    def _hist(self, key: str, shape: tuple[int, ...]) -> tuple[Any, Any, Any]:
        """The term's Term.rate history of ``key`` as arrays ([t_prev, known], prev value, rate)."""
        h = self.ext._hist.get(key)
        if h is None:
            return np.zeros(2), np.zeros(shape), np.zeros(shape)
        return np.array([h[0], 1.0]), np.array(h[1], dtype=float).copy(), np.array(h[2], dtype=float).copy()

    def apply(self, s: Any, t: float, acc: Any) -> None:
        kind = self.kind
        if self.pad >= 0:
            _pad_law(self.pad, self.nrm, s.out["pad_force"][:, s.k_out - 1], s.pv, s.al, self.th, self.leg, s.ext_pad)
        elif kind == "strut_friction":
            _strut_friction(t, s.dmax, self.th, self.leg, *self.state, s.ext_strut)
        elif kind == "box":
            _force_box(t, self.th, _ELEM_S, s.ext_F)
        elif kind == "slosh":
            _slosh(t, s.q, acc, self.th, *self.state, s.ext_F, s.ext_M)
        elif kind == "com":
            k = s.k_out - 1
            _com_offset(t, s.q, s.out["pad_force"][:, k], s.out["engine"][:, k], s.w, self.th, float(self.ext.ctx.mass),
                        *self.state, s.ext_F, s.ext_M)
        elif kind == "mass":
            _mass_error(acc, self.th, s.ext_F)
        elif kind == "misalignment":
            _misalignment(s.q, s.out["engine"][:, s.k_out - 1], self.th, s.ext_F, s.ext_M)
        elif kind == "body_box":
            _body_box(t, self.th, _EDGE_S, s.ext_F, s.ext_M)
        elif kind == "pad_tangent":
            _pad_tangent(t, s.out["pad_force"][:, s.k_out - 1], self.nrm, self.axes[0], self.axes[1], self.th,
                         self.pad_consts[0], self.pad_consts[1], s.ext_pad)
        elif kind == "pad_normal":
            _pad_normal(t, s.out["pad_force"][:, s.k_out - 1], self.nrm, self.th, self.pad_consts[0], self.pad_consts[1],
                        s.ext_F, s.ext_M, s.ext_pad)
        elif kind == "glitch_box":
            _glitch_box(t, self.th, s.ext_F, s.ext_M)
        elif kind == "body_hold":
            _body_hold(t, self.th, _EDGE_S, s.ext_F, s.ext_M)
        elif kind == "gear_spring":
            _gear_spring(s.dmax, self.th, self.leg, s.ext_strut)
        else:
            _strut_bind(t, s.dmax, self.th, self.leg, *self.state, s.ext_strut)


_PAD_KIND = {"soil_no_rebound": 0, "springback": 1, "pad_friction": 2, "soil_stiffness": 3}
_ELEM_S = 0.01  # s, forcescan.ELEM_S (test_diagnose_fastlaws.py checks it)
_EDGE_S = 0.005  # s, boxterm.EDGE_S (test_diagnose_simcount15.py checks it)
#: the kinds a term class may name by its own ``fast_law`` attribute (candidates.py, sensors.py,
#: forcescan.py set it on the library's classes; read from the class itself, so a subclass, whose
#: hooks may differ, takes the generic path unless it sets it again)
KINDS = ("strut_friction", "soil_no_rebound", "slosh", "com", "misalignment", "springback", "pad_friction",
         "soil_stiffness", "mass", "gear_spring", "strut_bind", "box", "body_box", "body_hold",
         "glitch_box", "pad_tangent", "pad_normal")
#: classes of the decision's own modules given a law here, by their exact module and qualified name
#: (the same rule as the class dict's: a subclass, e.g. onset.probed's, keeps the generic path); the
#: proposal's late body-force box took 34.6 of rec_006's 126 CPU s on the hooks (docs/diagnose.md,
#: "Diagnosis speed, session 15"); the held-force family's ~360 runs and the sensor scan's rival
#: boxes (twelve per glitch) and the pad scan's templates (192 per set, on a clean recording too) are
#: on laws since session 18 ("Diagnosis speed, session 18"; test_diagnose_hold18.py checks each law
#: against its hook to the bit: a change of the hook fails there); the pad-normal scan's template batch
#: (padnormal.PadNormalElements, 168 runs per unexplained diagnosis) since session 19
#: (test_diagnose_padnormal19.py)
EXTERNAL = {("mars_lander_sim.diagnose.boxterm", "BodyForceBoxTerm"): "body_box",
            ("mars_lander_sim.diagnose.boxterm", "BodyForceHoldTerm"): "body_hold",
            ("mars_lander_sim.diagnose.sensorscan", "GlitchRival"): "glitch_box",
            ("mars_lander_sim.diagnose.padforce", "PadTangentBox"): "pad_tangent",
            ("mars_lander_sim.diagnose.padnormal", "PadNormalElements"): "pad_normal"}


def _kind(cls: type) -> Any:
    """The compiled law's kind of a term class (its class dict's ``fast_law``, else ``EXTERNAL``), or None."""
    kind = vars(cls).get("fast_law")
    return kind if kind is not None else EXTERNAL.get((cls.__module__, cls.__qualname__))


def has_law(cls: type) -> bool:
    """Whether a term class has a compiled law of its own (its class dict's ``fast_law`` or
    ``EXTERNAL``, as :func:`_make` reads it); a run of any other class takes the generic path (simchannels._chunks
    keeps such rows out of the chunks of classes that have one)."""
    return _kind(cls) in KINDS


def _make(ext: Any, st: Any) -> _Law | None:
    """The compiled law of one extension of the Stepper ``st``, or None (the generic path then)."""
    kind = _kind(type(ext))
    th = getattr(ext, "theta", None)
    if kind not in KINDS or not isinstance(th, np.ndarray) or th.ndim != 2 or th.shape[0] != st.n:
        return None
    return _Law(ext, kind, st.n)


def laws_for(st: Any) -> list[_Law] | None:
    """The compiled laws of every extension of the Stepper ``st``, in its order; None when the
    fast path is off or any extension has no compiled law (the generic path for the run)."""
    if not ENABLED or not st.extensions:
        return None
    out = []
    for ext in st.extensions:
        law = _make(ext, st)
        if law is None:
            return None
        out.append(law)
    return out


#: the kinds whose law reads no state of its term object (_Law reads a rate's history or the slosh mode
#: of the others when the fast path starts): their run does not depend on what the term was fed before
STATELESS = tuple(k for k in KINDS if k not in ("strut_friction", "strut_bind", "com", "slosh"))


def unfed(exts: list[Any], n: int) -> bool:
    """Whether a run of the extensions ``exts`` (n rows each) takes the fast path on laws that read no
    term state (``STATELESS``): feeding the terms the nominal's snapshots before a late start (prefix.py,
    simchannels._simulate) then changes nothing of the run (the hooks are never called on the fast path,
    and the laws read theta and the context only), so it can be left out."""
    if not ENABLED or not exts:
        return False
    for ext in exts:
        th = getattr(ext, "theta", None)
        if _kind(type(ext)) not in STATELESS or not isinstance(th, np.ndarray) or th.ndim != 2 or th.shape[0] != n:
            return False
    return True


def steady_from(laws: list[_Law] | None) -> float:
    """The time (s, sim clock) from which every law of a run adds the same forces on every output
    interval (exact zeros, or a held force's constant; inf: never known)."""
    if not laws:
        return math.inf
    return max(law.steady for law in laws)
