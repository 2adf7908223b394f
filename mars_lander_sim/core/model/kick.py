"""The second-order kick of the explicit gear (`sim.fine_scheme: sdirk2`; docs/performance.md,
"The fine kick, session 9").

The drift-kick-drift step (`verlet`) takes every force at the mid-step positions, but its kick is
first order: the explicit damping (primary bar, secondary struts, rod hinge) and the soil's
normal force and friction coefficient are taken at the start-of-step velocities, and the
footpad's soil damping by backward Euler. This kick, on the same drift-kick-drift step:

- takes every force at velocities extrapolated to the middle of the step from the last two
  steps, v + (dt / 2) (v - v_prev) / dt_prev (`extrapolate`; a second-order estimate of v(t + dt/2)
  for a smooth motion; none on a sample's first step or after a step of another gear; the history
  is the Stepper's state `kick_hist`, carried across calls of `advance` since session 11, so the
  trajectory does not depend on how the caller chunks time). Measured on the table4-1 drop, the
  footpads' extrapolation is what turns the step's crush error from first to second order (the
  body's and the rods' alone do not);
- advances each footpad's velocity by the two-stage, L-stable, stiffly accurate SDIRK rule
  (Alexander 1977; gamma = 1 - 1/sqrt(2)) in the soil's damping-friction resistance, the pad's
  other forces (bar, struts, weight, the soil's elastic force) held at their mid-step value
  (`sdirk2_pad`; without soil damping exactly the drift-kick-drift kick). The friction
  coefficient is frozen at the extrapolated mid-step velocity, or (`sim.impact_friction:
  implicit`) taken at each stage's own velocity by `forces.implicit_friction`'s Newton solve.

The body's gyroscopic term stays at the start-of-step rate (the work ledger's mean rate needs the
start value; the term is a small first-order remainder). Forces linear in time through the step
(extrapolated from the last step's, which makes a soil-slaved pad's end-of-step velocity that of
the end-of-step force) were measured and left out: no gain at 5e-5 / 1e-4 s, worse at 2e-4 s.
"""

# ruff: noqa: E702  (short component updates on one line, as in kernel.py and forces.py)
from __future__ import annotations

import math
from typing import Any

import numpy.typing as npt
from numba import njit

from mars_lander_sim.core.model.forces import W_ROD, implicit_friction, solve3
from mars_lander_sim.core.model.patch import FASTMATH

Arr = npt.NDArray[Any]
Vec6 = tuple[float, float, float, float, float, float]

#: the SDIRK stage coefficient, 1 - 1/sqrt(2) (L-stable, second order; Alexander 1977)
GAMMA = 1.0 - 1.0 / math.sqrt(2.0)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def extrapolate(n: int, v: Arr, w: Arr, pv: Arr, fx: float, start: Arr, prev: Arr) -> None:
    """The velocities of sample n at the middle of the step, in place: each of the body velocity v
    (m/s), rate w (rad/s) and footpad velocities pv (m/s) becomes x + fx (x - x_prev),
    fx = (dt / 2) / dt_prev (0: no history, x unchanged). The start-of-step values are kept in
    start (18,) and become prev (18,) for the next step (`kernel.advance` loads prev from and
    stores it to the sample's kick_hist row at the start and end of each call)."""
    for k in range(3):
        start[k] = v[n, k]
        start[3 + k] = w[n, k]
    for i in range(4):
        for k in range(3):
            start[6 + 3 * i + k] = pv[n, i, k]
    for k in range(3):
        v[n, k] += fx * (start[k] - prev[k])
        w[n, k] += fx * (start[3 + k] - prev[3 + k])
    for i in range(4):
        for k in range(3):
            pv[n, i, k] += fx * (start[6 + 3 * i + k] - prev[6 + 3 * i + k])
    for k in range(18):
        prev[k] = start[k]


@njit(cache=True, inline="always", fastmath=FASTMATH)
def sdirk2_pad(par: Arr, pts: Arr, n_load: int, newton: bool, mp: float, dt: float, C: Arr, J: Arr,
               u0: float, u1: float, u2: float, f0: float, f1: float, f2: float,
               s0: float, s1: float, s2: float) -> Vec6:
    """One footpad's velocity over a step by the two-stage SDIRK rule (Alexander, gamma =
    1 - 1/sqrt(2); L-stable, stiffly accurate, second order) in the soil's resistance D(v):
    mp dv/dt = f + s - D(v), f and s held at their mid-step values.

    u (m/s): the start-of-step velocity; f (N): the pad's explicit gear forces at the middle of
    the step (bar, struts, weight, extension); s (N): the soil's elastic force there; C (3 x 3,
    N s/m): D's matrix, D(v) = C v with the friction coefficient frozen; newton: D at each stage's
    own velocity instead (`forces.implicit_friction` on the loaded disc points pts, n_load of them;
    J its Jacobian work array). Stage 1: mp V1 + gamma dt D(V1) = mp u + gamma dt (f + s); stage 2:
    mp v' + gamma dt D(v') = mp u + dt (f + s - (1 - gamma) D(V1)). Without D: v' = u + dt (f + s)
    / mp, the drift-kick-drift kick.

    Returns v' (m/s) and the soil's mean force on the pad over the step (N), mp (v' - u) / dt - f:
    exactly what the momentum update applied, for the work ledger. (f and s are summed in this
    function, not by the caller: a sum shared with the euler kick's code would let the compiler's
    fast-math rewrite that kick's arithmetic and the default stepping would not stay bit-identical.)"""
    hg = GAMMA * dt
    b0 = mp * u0 + hg * f0 + hg * s0
    b1 = mp * u1 + hg * f1 + hg * s1
    b2 = mp * u2 + hg * f2 + hg * s2
    V0, V1, V2 = solve3(mp, hg, C, b0, b1, b2)
    if newton and n_load > 0:
        V0, V1, V2, D0, D1, D2 = implicit_friction(par, pts, n_load, mp, hg, b0, b1, b2, V0, V1, V2, J)
    else:
        D0 = C[0, 0] * V0 + C[0, 1] * V1 + C[0, 2] * V2
        D1 = C[1, 0] * V0 + C[1, 1] * V1 + C[1, 2] * V2
        D2 = C[2, 0] * V0 + C[2, 1] * V1 + C[2, 2] * V2
    e = 1.0 - GAMMA
    b0 = mp * u0 + dt * (f0 + s0 - e * D0)
    b1 = mp * u1 + dt * (f1 + s1 - e * D1)
    b2 = mp * u2 + dt * (f2 + s2 - e * D2)
    x0, x1, x2 = solve3(mp, hg, C, b0, b1, b2)
    if newton and n_load > 0:
        x0, x1, x2, _d0, _d1, _d2 = implicit_friction(par, pts, n_load, mp, hg, b0, b1, b2, x0, x1, x2, J)
    return x0, x1, x2, mp * (x0 - u0) / dt - f0, mp * (x1 - u1) / dt - f1, mp * (x2 - u2) / dt - f2


# --- sdirk2w (session 10; docs/performance.md, "The fine step, session 10"): the gear's stiff
# internal modes (primary bar, rod hinge, secondary struts, soil stiffness and damping) implicit
# inside the two SDIRK stages; the main body drift-kick-drift as in sdirk2.

Tup4 = tuple[float, float, float, float]


@njit(cache=True, inline="always", fastmath=FASTMATH)
def gear_matrix(A4: Arr, hd: float, hk: float, mp: float, Jr: float, jb: Tup4, cp: float, kp: float, C: Arr,
                s_dir: Any, ct_j: Any, kt_j: Any, Sc: Any, cr: float, krt: float) -> None:
    """A4 (4 x 4) <- M + hd D + hk S of one gear in y = (footpad velocity, rod rate): M = diag(mp, mp,
    mp, Jr) (kg, kg m^2), D and S the damping (N s/m) and tangent stiffness (N/m) of the primary bar
    (cp, kp along jb = dL/dy), the two struts (ct_j, kt_j along s_dir[j]), the soil (C, Sc: 3 x 3 and
    its 6 unique entries) and the rod hinge (cr, krt). The stiff-implicit gear's matrix (hd = dt,
    hk = dt^2; docs/model.md, Time stepping) and sdirk2w's stage matrix (hd = gamma dt, hk = hd^2)."""
    cbar = hd * cp; kbar = hk * kp
    for k in range(4):
        for c in range(4):
            A4[k, c] = (cbar + kbar) * jb[k] * jb[c]
    for k in range(3):
        for c in range(3):
            A4[k, c] += hd * C[k, c]
    for j in range(2):
        sd = s_dir[j]
        csj = hd * ct_j[j] + hk * kt_j[j]
        for k in range(3):
            for c in range(3):
                A4[k, c] += csj * sd[k] * sd[c]
    A4[0, 0] += hk * Sc[0] + mp; A4[0, 1] += hk * Sc[1]; A4[0, 2] += hk * Sc[2]
    A4[1, 0] += hk * Sc[1]; A4[1, 1] += hk * Sc[3] + mp; A4[1, 2] += hk * Sc[4]
    A4[2, 0] += hk * Sc[2]; A4[2, 1] += hk * Sc[4]; A4[2, 2] += hk * Sc[5] + mp
    A4[3, 3] += Jr + hd * cr + hk * krt


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _chol4(A: Arr) -> tuple[float, float, float, float, float, float, float, float, float, float]:
    """The Cholesky factor of a symmetric positive definite 4 x 4 A (its 10 entries, row by row)."""
    l00 = math.sqrt(A[0, 0])
    l10 = A[1, 0] / l00; l20 = A[2, 0] / l00; l30 = A[3, 0] / l00
    l11 = math.sqrt(A[1, 1] - l10 * l10)
    l21 = (A[2, 1] - l20 * l10) / l11; l31 = (A[3, 1] - l30 * l10) / l11
    l22 = math.sqrt(A[2, 2] - l20 * l20 - l21 * l21)
    l32 = (A[3, 2] - l30 * l20 - l31 * l21) / l22
    l33 = math.sqrt(A[3, 3] - l30 * l30 - l31 * l31 - l32 * l32)
    return l00, l10, l20, l30, l11, l21, l31, l22, l32, l33


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _chol4_solve(L: Any, b0: float, b1: float, b2: float, b3: float) -> Tup4:
    """x of L L^T x = b for `_chol4`'s factor L."""
    l00, l10, l20, l30, l11, l21, l31, l22, l32, l33 = L
    y0 = b0 / l00
    y1 = (b1 - l10 * y0) / l11
    y2 = (b2 - l20 * y0 - l21 * y1) / l22
    y3 = (b3 - l30 * y0 - l31 * y1 - l32 * y2) / l33
    x3 = y3 / l33
    x2 = (y2 - l32 * x3) / l22
    x1 = (y1 - l21 * x2 - l31 * x3) / l11
    x0 = (y0 - l10 * x1 - l20 * x2 - l30 * x3) / l00
    return x0, x1, x2, x3


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _stiff_times(jb: Tup4, kp: float, s_dir: Any, kt_j: Any, Sc: Any, krt: float, x0: float, x1: float, x2: float,
                 x3: float) -> Tup4:
    """S x for the gear's tangent stiffness S (`gear_matrix`; N/m, N m/rad) and a displacement x (m, rad)."""
    bx = kp * (jb[0] * x0 + jb[1] * x1 + jb[2] * x2 + jb[3] * x3)
    r0 = bx * jb[0] + Sc[0] * x0 + Sc[1] * x1 + Sc[2] * x2
    r1 = bx * jb[1] + Sc[1] * x0 + Sc[3] * x1 + Sc[4] * x2
    r2 = bx * jb[2] + Sc[2] * x0 + Sc[4] * x1 + Sc[5] * x2
    r3 = bx * jb[3] + krt * x3
    for j in range(2):
        sd = s_dir[j]
        sx = kt_j[j] * (sd[0] * x0 + sd[1] * x1 + sd[2] * x2)
        r0 += sx * sd[0]; r1 += sx * sd[1]; r2 += sx * sd[2]
    return r0, r1, r2, r3


@njit(cache=True, inline="always", fastmath=FASTMATH)
def w_gear(A4: Arr, dt: float, mp: float, Jr: float, jb: Tup4, kp: float, cp: float, fp: float, Ldot: float,
           s_dir: Any, fs_j: Any, kt_j: Any, ct_j: Any, Lsd_j: Any, Sc: Any, C: Arr, Fs: Any, krt: float,
           cr: float, Mtr: float, F0: float, F1: float, F2: float, F3: float, y: Tup4, e: Any) -> Any:
    """One gear over a step of sdirk2w: the two-stage SDIRK rule (Alexander, gamma = 1 - 1/sqrt(2);
    L-stable, stiffly accurate, second order) on the gear's positions z and velocities y = (footpad
    velocity m/s, rod rate rad/s), M dy/dt = F(t, z, y), dz/dt = y, with the force linearised at the
    middle of the step (the drifted positions z_m, the footpad's extrapolated velocity e, the rod's
    start rate y3): F = F_m - D (y - y_m) - S (z - z_m) + P (t - t_m), F_m the explicit gear's
    forces there (F pad, N, without the soil: bar, struts, weight, extension; Fs (3) the soil's elastic
    force; F3 the rod's moment, N m; y (4) the start-of-step velocities, e (3) the footpad's extrapolated one), D, S the stiff-implicit gear's damping and stiffness
    (`gear_matrix`) and P = sum_e k_e g_e (g_e . v_body) the elements' stretching by the main body's
    motion, held over the step (bar: jb (jy - Ldot); struts: s (sy - Lsd)). The nonlinear remainder
    F - (F_m - D (y - y_m) - S (z - z_m)) is frozen, and its derivative at the linearisation point is
    zero, so the step stays second order with this approximate Jacobian (a W-type use of the stage
    solve). Stage k: (M + gamma dt D + (gamma dt)^2 S) Y_k = rhs (one Cholesky factor, two solves);
    Z_1 = z0 + gamma dt Y_1, Z_2 = z0 + dt ((1 - gamma) Y_1 + gamma Y_2) (z0 = z_m - dt y / 2).

    Returns the end-of-step gear velocity (4), the position correction to add to z_m before the
    kernel's second half-drift by dt/2 times the new velocity (m, rad; so the gear ends on Z_2), and
    the step's mean element forces, which are what moved the gear (the stages' weighted mean, as
    (1 - gamma) F(stage 1) + gamma F(stage 2) = M (Y_2 - y) / dt): the bar fp (N, + compression),
    the struts fs_0, fs_1 (N), the soil on the pad (3, N) and the rod hinge's moment (N m)."""
    Fs0, Fs1, Fs2 = Fs
    y0, y1, y2, y3 = y
    e0, e1, e2 = e
    hg = GAMMA * dt
    gear_matrix(A4, hg, hg * hg, mp, Jr, jb, cp, kp, C, s_dir, ct_j, kt_j, Sc, cr, krt)
    L = _chol4(A4)
    # the forces at the linearisation point with their damping at it added back (G), and P (N/s)
    jy = jb[0] * e0 + jb[1] * e1 + jb[2] * e2 + jb[3] * y3
    g0 = F0 + Fs0 + cp * jy * jb[0]; g1 = F1 + Fs1 + cp * jy * jb[1]; g2 = F2 + Fs2 + cp * jy * jb[2]
    g3 = F3 + cp * jy * jb[3] + cr * y3
    pb = kp * (jy - Ldot)
    P0 = pb * jb[0]; P1 = pb * jb[1]; P2 = pb * jb[2]; P3 = pb * jb[3]
    sy0 = 0.0; sy1 = 0.0
    for j in range(2):
        sd = s_dir[j]
        sy = sd[0] * e0 + sd[1] * e1 + sd[2] * e2
        if j == 0:
            sy0 = sy
        else:
            sy1 = sy
        gc = ct_j[j] * sy; pc = kt_j[j] * (sy - Lsd_j[j])
        g0 += gc * sd[0]; g1 += gc * sd[1]; g2 += gc * sd[2]
        P0 += pc * sd[0]; P1 += pc * sd[1]; P2 += pc * sd[2]
    h2 = 0.5 * dt
    # stage 1 at t_m + (gamma - 1/2) dt: A Y_1 = M y + gamma dt (G + S dt y / 2 + (gamma - 1/2) dt P)
    k0, k1, k2, k3 = _stiff_times(jb, kp, s_dir, kt_j, Sc, krt, h2 * y0, h2 * y1, h2 * y2, h2 * y3)
    tc = (GAMMA - 0.5) * dt
    a0, a1, a2, a3 = _chol4_solve(L, mp * y0 + hg * (g0 + k0 + tc * P0), mp * y1 + hg * (g1 + k1 + tc * P1),
                                  mp * y2 + hg * (g2 + k2 + tc * P2), Jr * y3 + hg * (g3 + k3 + tc * P3))
    # stage 2 at t_m + dt/2: A Y_2 = M y + (1 - gamma) dt F_1 + gamma dt (G + S (dt y / 2 - (1 - gamma) dt Y_1)
    # + dt P / 2), F_1 = M (Y_1 - y) / (gamma dt) the first stage's force
    om = 1.0 - GAMMA
    ed = om * dt
    k0, k1, k2, k3 = _stiff_times(jb, kp, s_dir, kt_j, Sc, krt, h2 * y0 - ed * a0, h2 * y1 - ed * a1,
                                  h2 * y2 - ed * a2, h2 * y3 - ed * a3)
    fe = ed / hg
    x0, x1, x2, x3 = _chol4_solve(L, mp * y0 + fe * mp * (a0 - y0) + hg * (g0 + k0 + h2 * P0),
                                  mp * y1 + fe * mp * (a1 - y1) + hg * (g1 + k1 + h2 * P1),
                                  mp * y2 + fe * mp * (a2 - y2) + hg * (g2 + k2 + h2 * P2),
                                  Jr * y3 + fe * Jr * (a3 - y3) + hg * (g3 + k3 + h2 * P3))
    # the stages' mean displacement from z_m and mean velocity (weights 1 - gamma, gamma; the time
    # forcing P averages to zero: (1 - gamma)(gamma - 1/2) + gamma / 2 = 0)
    wa = 2.0 * GAMMA * ed; wx = GAMMA * GAMMA * dt
    z0 = wa * a0 + wx * x0 - h2 * y0; z1 = wa * a1 + wx * x1 - h2 * y1; z2 = wa * a2 + wx * x2 - h2 * y2
    z3 = wa * a3 + wx * x3 - h2 * y3
    m0 = om * a0 + GAMMA * x0; m1 = om * a1 + GAMMA * x1; m2 = om * a2 + GAMMA * x2; m3 = om * a3 + GAMMA * x3
    fpm = fp - kp * (jb[0] * z0 + jb[1] * z1 + jb[2] * z2 + jb[3] * z3) \
        - cp * (jb[0] * m0 + jb[1] * m1 + jb[2] * m2 + jb[3] * m3 - jy)
    fsm0 = 0.0; fsm1 = 0.0
    for j in range(2):
        sd = s_dir[j]
        f = fs_j[j] - kt_j[j] * (sd[0] * z0 + sd[1] * z1 + sd[2] * z2) \
            - ct_j[j] * (sd[0] * m0 + sd[1] * m1 + sd[2] * m2 - (sy0 if j == 0 else sy1))
        if j == 0:
            fsm0 = f
        else:
            fsm1 = f
    so0 = Fs0 - (Sc[0] * z0 + Sc[1] * z1 + Sc[2] * z2) - (C[0, 0] * m0 + C[0, 1] * m1 + C[0, 2] * m2)
    so1 = Fs1 - (Sc[1] * z0 + Sc[3] * z1 + Sc[4] * z2) - (C[1, 0] * m0 + C[1, 1] * m1 + C[1, 2] * m2)
    so2 = Fs2 - (Sc[2] * z0 + Sc[4] * z1 + Sc[5] * z2) - (C[2, 0] * m0 + C[2, 1] * m1 + C[2, 2] * m2)
    Mh = Mtr + krt * z3 + cr * m3
    # Z_2 - z_m - (dt/2) Y_2: the correction before the second half-drift
    c0 = ed * a0 + (GAMMA - 0.5) * dt * x0 - h2 * y0; c1 = ed * a1 + (GAMMA - 0.5) * dt * x1 - h2 * y1
    c2 = ed * a2 + (GAMMA - 0.5) * dt * x2 - h2 * y2; c3 = ed * a3 + (GAMMA - 0.5) * dt * x3 - h2 * y3
    return x0, x1, x2, x3, c0, c1, c2, c3, fpm, fsm0, fsm1, so0, so1, so2, Mh


@njit(cache=True, inline="always", fastmath=FASTMATH)
def w_gear_step(A4: Arr, consts: Any, loads: Any, u: Any, cE: Any, s_dir: Any, fs_j: Any, kt_j: Any, ct_j: Any,
                Lsd_j: Any, Sc: Any, C: Arr, Fs: Any, F: Any, y: Tup4, n: int, i: int, p: Arr, pv: Arr, al: Arr,
                ald: Arr, Fcon: Arr, G: Arr, work: Arr, Eb: Any, dE: Any) -> Any:
    """kernel.advance's sdirk2w update of gear i of sample n (`w_gear`), its state and records in
    place: the footpad position p and rod angle al corrected to the stages' end positions (before
    the second half-drift), the rod rate ald, the soil's mean force Fcon (N), the ledger's row G
    (mean bar and strut forces, rod rate, directions) and the hinge's work (work[n, W_ROD], J).
    consts = (dt s, mp kg, J kg m^2, kp N/m, cp N s/m, krt N m/rad, cr N m s/rad); loads = (fp N,
    Ldot m/s, Mtr N m) at the middle of the step; u the bar direction, cE = dE/dalpha (world, m/rad);
    y the start-of-step velocities; pv[n, i] the footpad's extrapolated one; Eb, dE the rod tip and
    dE/dalpha (body frame). Returns the new footpad velocity (m/s), the mean bar and strut forces the
    body receives (N) and the rod's angular acceleration (rad/s^2)."""
    dt, mp, Jr, kp, cp, krt, cr = consts
    fp, Ldot, Mtr = loads
    jb3 = -(u[0] * cE[0] + u[1] * cE[1] + u[2] * cE[2])  # dL/dalpha of the bar, m/rad
    ad = y[3]
    (x0, x1, x2, x3, c0, c1, c2, c3, fpm, fsm0, fsm1, so0, so1, so2, Mh) = w_gear(
        A4, dt, mp, Jr, (u[0], u[1], u[2], jb3), kp, cp, fp, Ldot, s_dir, fs_j, kt_j, ct_j, Lsd_j, Sc, C, Fs, krt, cr,
        Mtr, F[0], F[1], F[2], fp * jb3 - Mtr - cr * ad, y, (pv[n, i, 0], pv[n, i, 1], pv[n, i, 2]))
    p[n, i, 0] += c0; p[n, i, 1] += c1; p[n, i, 2] += c2; al[n, i] += c3
    Fcon[i, 0] = so0; Fcon[i, 1] = so1; Fcon[i, 2] = so2
    G[i, 0] = fpm; G[i, 1] = u[0]; G[i, 2] = u[1]; G[i, 3] = u[2]
    G[i, 4] = Eb[0]; G[i, 5] = Eb[1]; G[i, 6] = Eb[2]
    G[i, 7] = 0.5 * (ad + x3); G[i, 8] = fsm0; G[i, 9] = fsm1
    G[i, 16] = dE[0]; G[i, 17] = dE[1]; G[i, 18] = dE[2]
    for j in range(2):
        for k in range(3):
            G[i, 10 + 3 * j + k] = s_dir[j][k]
    work[n, W_ROD] += dt * Mh * 0.5 * (ad + x3)
    ald[n, i] = x3
    return x0, x1, x2, fpm, fsm0, fsm1, (x3 - ad) / dt
