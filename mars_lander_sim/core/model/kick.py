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
from mars_lander_sim.core.model.stepparts import rod_law, strut_law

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


#: kick_hist columns (`kernel.advance`): 18 last start-of-step velocities, its length, its flag; then the
#: footpads' last velocity slopes (12, m/s^2) and whether they are valid (`limit_pads`)
KICK_HIST = 33


@njit(cache=True, inline="always", fastmath=FASTMATH)
def limit_pads(n: int, pv: Arr, mode: int, dt: float, ok: bool, start: Arr, slope: Arr) -> None:
    """The footpads' mid-step velocities of sample n after `extrapolate`, in place (sim.fine_pad_velocity).

    A footpad on the soil is slaved: its soil damping (C_n = 3.6e5 N s/m on 4 kg, and the friction's
    mu F_n / v0) relaxes its velocity to the force balance within ~1e-5 s, far inside a fine step, so
    its velocity follows the forces step by step, and a change of them (a disc point loading, a
    strut's branch, stick to slip) shows as a jump of the pad's velocity within one step. The
    extrapolation x + (dt / 2) (x - x_prev) / dt_prev reads that jump as a rate that goes on and adds
    half of it again at the next step's middle, where the slaved pad has already settled.

    mode 1 (limited): each component's increment to the middle of the step is the minmod of the
    last step's, (dt / 2) (x - x_prev) / dt_prev, and the one the step before predicted,
    (dt / 2) s_old (s_old its slope, m/s^2, kept in slope[:12]): the smaller of the two if they
    have the same sign, else none (the slope limiter of TVD schemes, van Leer 1979). A resolved,
    smooth motion has two successive slopes that agree to O(dt), so it keeps the second-order
    increment; a one-step jump (the second slope far larger than the first) or a step-to-step
    oscillation (opposite signs) is not carried to the next step's forces. No increment on the
    first two steps of a run of sdirk2 steps (ok False or no valid slope: slope[12] 0).
    mode 3 (limited2): as mode 1 with the older increment doubled, minmod(inc, 2 old): a slope may
    double from one step to the next and keep its full increment (the onset of an impact, where the
    footpad's deceleration grows several-fold per step, keeps more of it), a larger growth is bounded
    by twice the older increment, and a jump after a quiet step or an oscillation still carries
    nothing on. mode 4 (vanleer): the harmonic mean 2 inc old / (inc + old) of the two increments
    when they have the same sign (van Leer's limiter: inc for a smooth motion, at most 2 old), else
    none.
    mode 2 (start): no increment (the footpads' forces at their start-of-step velocities; the
    scheme is first order in them). start: `extrapolate`'s start-of-step values (18,); ok: the last
    step was an sdirk2 step (its increment is meaningful)."""
    h = 0.5 * dt
    valid = slope[12] > 0.5
    for i in range(4):
        for k in range(3):
            s0 = start[6 + 3 * i + k]
            inc = pv[n, i, k] - s0  # the extrapolation's increment to the middle of the step, m/s
            lim = 0.0
            if (mode == 1 or mode == 3) and ok and valid:
                old = (2.0 if mode == 3 else 1.0) * h * slope[3 * i + k]  # limited2: twice the older increment
                if inc * old > 0.0:
                    lim = inc if abs(inc) < abs(old) else old
            elif mode == 4 and ok and valid:
                old = h * slope[3 * i + k]
                if inc * old > 0.0:
                    lim = 2.0 * inc * old / (inc + old)  # their harmonic mean (van Leer)
            slope[3 * i + k] = inc / h if ok else 0.0
            pv[n, i, k] = s0 + lim
    slope[12] = 1.0 if ok else 0.0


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
def _w_factor(A4: Arr, dt: float, mp: float, Jr: float, jb: Tup4, kp: float, cp: float, s_dir: Any, Sc: Any, C: Arr,
              cr: float, k_j: Any, c_j: Any, krt: float) -> Any:
    """The Cholesky factor of the stage matrix M + gamma dt D + (gamma dt)^2 S (`gear_matrix`) with the
    struts' and the hinge's tangents k_j, c_j, krt of the stage's forms."""
    hg = GAMMA * dt
    gear_matrix(A4, hg, hg * hg, mp, Jr, jb, cp, kp, C, s_dir, c_j, k_j, Sc, cr, krt)
    return _chol4(A4)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _w_stage(L: Any, st2: bool, dt: float, mp: float, Jr: float, jb: Tup4, kp: float, s_dir: Any, Sc: Any,
             gb: Tup4, Pb: Tup4, sy: Any, Lsd_j: Any, f_j: Any, k_j: Any, c_j: Any, Mr: float, krt: float, y: Tup4,
             Y1: Tup4) -> Tup4:
    """One SDIRK stage of `w_gear` (st2: the second, else the first) with the struts' and the hinge's
    linear forms f_j + k_j (D - D_m) - c_j (Lsd - Lsd_m) (N; N/m, N s/m) and Mr + krt (a - a_m) (N m;
    N m/rad) and L the factor of their stage matrix (`_w_factor`): gb, Pb the rest of the force at the
    linearisation point (N, N m) and of its time forcing (N/s), sy the struts' rates at it (m/s), y
    the start-of-step velocities, Y1 stage 1's. Returns the stage velocity Y (m/s, rad/s)."""
    hg = GAMMA * dt
    h2 = 0.5 * dt
    g0, g1, g2, g3 = gb
    P0, P1, P2, P3 = Pb
    g3 -= Mr
    for j in range(2):
        sd = s_dir[j]
        gc = f_j[j] + c_j[j] * sy[j]; pc = k_j[j] * (sy[j] - Lsd_j[j])
        g0 += gc * sd[0]; g1 += gc * sd[1]; g2 += gc * sd[2]
        P0 += pc * sd[0]; P1 += pc * sd[1]; P2 += pc * sd[2]
    y0, y1, y2, y3 = y
    if not st2:
        # stage 1 at t_m + (gamma - 1/2) dt: A Y_1 = M y + gamma dt (G + S dt y / 2 + (gamma - 1/2) dt P)
        k0, k1, k2, k3 = _stiff_times(jb, kp, s_dir, k_j, Sc, krt, h2 * y0, h2 * y1, h2 * y2, h2 * y3)
        tc = (GAMMA - 0.5) * dt
        return _chol4_solve(L, mp * y0 + hg * (g0 + k0 + tc * P0), mp * y1 + hg * (g1 + k1 + tc * P1),
                            mp * y2 + hg * (g2 + k2 + tc * P2), Jr * y3 + hg * (g3 + k3 + tc * P3))
    # stage 2 at t_m + dt/2: A Y_2 = M y + (1 - gamma) dt F_1 + gamma dt (G + S (dt y / 2 - (1 - gamma) dt Y_1)
    # + dt P / 2), F_1 = M (Y_1 - y) / (gamma dt) the first stage's force
    a0, a1, a2, a3 = Y1
    ed = (1.0 - GAMMA) * dt
    k0, k1, k2, k3 = _stiff_times(jb, kp, s_dir, k_j, Sc, krt, h2 * y0 - ed * a0, h2 * y1 - ed * a1,
                                  h2 * y2 - ed * a2, h2 * y3 - ed * a3)
    fe = ed / hg
    return _chol4_solve(L, mp * y0 + fe * mp * (a0 - y0) + hg * (g0 + k0 + h2 * P0),
                        mp * y1 + fe * mp * (a1 - y1) + hg * (g1 + k1 + h2 * P1),
                        mp * y2 + fe * mp * (a2 - y2) + hg * (g2 + k2 + h2 * P2),
                        Jr * y3 + fe * Jr * (a3 - y3) + hg * (g3 + k3 + h2 * P3))


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _w_map(Y: Tup4, dz: Tup4, tau: float, s_dir: Any, sy: Any, Lsd_j: Any, a_m: float, D_m: Any, alp0: float,
           dmax0: Any, rod_law_c: Any, rod_tab: Arr, strut_c: Any, ext_j: Any, strut_tab: Arr, f_j: Any, k_j: Any,
           c_j: Any, br_j: Any, Mr: float, krt: float, br_r: int) -> Any:
    """The return mapping of a stage: the hinge's and the struts' laws at the stage's point (link
    angle a_m + dz_3, rad; compressions D_m - s . dz - (Lsd - sy) tau, m; rates s . Y + Lsd - sy, m/s)
    from the start-of-step states alp0, dmax0. A law on another branch than its form's replaces
    the form by its own linearisation at that point (taken back to the linearisation point).
    Returns the forms (f_j, k_j, c_j, branches; Mr, krt, branch), whether any changed, and the
    states the laws reach there (plastic angle rad, crushes m)."""
    kr, rev, rigid_r, xr, ku_r = rod_law_c
    ks, cs, rigid_s, xs, stop_k, ku_s = strut_c
    changed = False
    a = a_m + dz[3]
    M, kM, alp, br = rod_law(a, alp0, kr, rev, rigid_r, rod_tab, xr, ku_r)
    if br != br_r:
        Mr = M - kM * dz[3]; krt = kM; br_r = br; changed = True
    f0, f1 = f_j; k0, k1 = k_j; c0, c1 = c_j; b0, b1 = br_j
    dm0 = dmax0[0]; dm1 = dmax0[1]
    for j in range(2):
        sd = s_dir[j]
        sdz = sd[0] * dz[0] + sd[1] * dz[1] + sd[2] * dz[2]
        dD = -sdz - (Lsd_j[j] - sy[j]) * tau
        dL = sd[0] * Y[0] + sd[1] * Y[1] + sd[2] * Y[2] - sy[j]
        fs, kt, ct, dm, brs = strut_law(D_m[j] + dD, dmax0[j], Lsd_j[j] + dL, ext_j[j], ks, cs, rigid_s, strut_tab,
                                        xs, stop_k, ku_s)
        if j == 0:
            dm0 = dm
            if brs != b0:
                f0 = fs - kt * dD + ct * dL; k0 = kt; c0 = ct; b0 = brs; changed = True
        else:
            dm1 = dm
            if brs != b1:
                f1 = fs - kt * dD + ct * dL; k1 = kt; c1 = ct; b1 = brs; changed = True
    return (f0, f1), (k0, k1), (c0, c1), (b0, b1), Mr, krt, br_r, changed, alp, (dm0, dm1)


#: re-solves of a stage by the return mapping at most (a law flipping between two branches at a corner
#: keeps the last one)
W_MAP_ITER = 3


@njit(cache=True, inline="always", fastmath=FASTMATH)
def w_gear(A4: Arr, dt: float, mp: float, Jr: float, jb: Tup4, kp: float, cp: float, fp: float, Ldot: float,
           s_dir: Any, fs_j: Any, kt_j: Any, ct_j: Any, Lsd_j: Any, Sc: Any, C: Arr, Fs: Any, krt: float,
           cr: float, Mtr: float, F0: float, F1: float, F2: float, F3: float, y: Tup4, e: Any,
           laws: Any, rod_tab: Arr, strut_tab: Arr) -> Any:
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

    laws = (rm, a_m, D_m, alp0, dmax0, rod_law_c, strut_c, ext_j) (session 11, the return mapping; at most
    30 arguments: CPython passes a longer call as *args, which numba cannot inline): the hinge (Section 3.3) and the struts (Eq. 1) are piecewise
    laws (elastic, yield / crush, end stops, slack) whose tangent jumps at a branch's end; their
    linear forms at z_m hold only on z_m's branch. After each stage solve their laws are evaluated at
    the stage's own point from the start-of-step states (plastic angle alp0 rad, crushes dmax0 m; the
    link angle a_m rad and compressions D_m m at z_m; rod_law_c = (k_r, M_rev, rigid, x_max, k_u),
    strut_c = (k_s, c_s, rigid, x_max, k_stop, k_u), ext_j the struts' extension forces, N); a law on
    another branch replaces its form by its linearisation at the stage's point and the stage is
    solved again (at most W_MAP_ITER times; the stage matrix refactored): the stage's force is then the law's at the stage
    (clipped to the yield / crush curve, on the plastic tangent), as a fully implicit stage would
    take it; a step without a change of branch is the session-10 step. rm False: the forms at z_m
    throughout (session 10).

    Returns the end-of-step gear velocity (4), the position correction to add to z_m before the
    kernel's second half-drift by dt/2 times the new velocity (m, rad; so the gear ends on Z_2), the
    step's mean element forces, which are what moved the gear (the stages' weighted mean, as
    (1 - gamma) F(stage 1) + gamma F(stage 2) = M (Y_2 - y) / dt): the bar fp (N, + compression),
    the struts fs_0, fs_1 (N), the soil on the pad (3, N) and the rod hinge's moment (N m); and the
    laws' states at Z_2 (plastic angle rad, crushes m; rm False: alp0, dmax0)."""
    rm, a_m, D_m, alp0, dmax0, rod_law_c, strut_c, ext_j = laws
    Fs0, Fs1, Fs2 = Fs
    y0, y1, y2, y3 = y
    e0, e1, e2 = e
    hg = GAMMA * dt
    om = 1.0 - GAMMA
    ed = om * dt
    h2 = 0.5 * dt
    tc = (GAMMA - 0.5) * dt
    # the forces at the linearisation point with their damping at it added back, without the struts'
    # and the hinge's forms (gb), and the bar's time forcing (Pb, N/s)
    jy = jb[0] * e0 + jb[1] * e1 + jb[2] * e2 + jb[3] * y3
    gb0 = F0 + Fs0 + cp * jy * jb[0]; gb1 = F1 + Fs1 + cp * jy * jb[1]; gb2 = F2 + Fs2 + cp * jy * jb[2]
    gb3 = F3 + Mtr + cp * jy * jb[3] + cr * y3
    pb = kp * (jy - Ldot)
    sy0 = 0.0; sy1 = 0.0
    for j in range(2):
        sd = s_dir[j]
        sy = sd[0] * e0 + sd[1] * e1 + sd[2] * e2
        if j == 0:
            sy0 = sy
        else:
            sy1 = sy
        gb0 -= fs_j[j] * sd[0]; gb1 -= fs_j[j] * sd[1]; gb2 -= fs_j[j] * sd[2]
    gb = (gb0, gb1, gb2, gb3)
    Pb = (pb * jb[0], pb * jb[1], pb * jb[2], pb * jb[3])
    syj = (sy0, sy1)
    # the forms at z_m: the kernel's values and tangents there, on the branches of the laws there
    f_j = fs_j; k_j = kt_j; c_j = ct_j; Mr = Mtr; kM = krt
    br_j = (-1, -1); br_r = -1
    alp = alp0; dmx = dmax0
    if rm:
        br_r = rod_law(a_m, alp0, rod_law_c[0], rod_law_c[1], rod_law_c[2], rod_tab, rod_law_c[3], rod_law_c[4])[3]
        br_j = (strut_law(D_m[0], dmax0[0], Lsd_j[0], ext_j[0], strut_c[0], strut_c[1], strut_c[2], strut_tab,
                          strut_c[3], strut_c[4], strut_c[5])[4],
                strut_law(D_m[1], dmax0[1], Lsd_j[1], ext_j[1], strut_c[0], strut_c[1], strut_c[2], strut_tab,
                          strut_c[3], strut_c[4], strut_c[5])[4])
    # one factor for both stages unless the return mapping changes a form (session 10: always one)
    L = _w_factor(A4, dt, mp, Jr, jb, kp, cp, s_dir, Sc, C, cr, k_j, c_j, kM)
    Y1 = _w_stage(L, False, dt, mp, Jr, jb, kp, s_dir, Sc, gb, Pb, syj, Lsd_j, f_j, k_j, c_j, Mr, kM, y, y)
    f1j = f_j; k1j = k_j; c1j = c_j; Mr1 = Mr; kM1 = kM
    if rm:
        for _ in range(W_MAP_ITER):
            dz = (hg * Y1[0] - h2 * y0, hg * Y1[1] - h2 * y1, hg * Y1[2] - h2 * y2, hg * Y1[3] - h2 * y3)
            f1j, k1j, c1j, br_j, Mr1, kM1, br_r, changed, alp, dmx = _w_map(
                Y1, dz, tc, s_dir, syj, Lsd_j, a_m, D_m, alp0, dmax0, rod_law_c, rod_tab, strut_c, ext_j, strut_tab,
                f1j, k1j, c1j, br_j, Mr1, kM1, br_r)
            if not changed:
                break
            L = _w_factor(A4, dt, mp, Jr, jb, kp, cp, s_dir, Sc, C, cr, k1j, c1j, kM1)
            Y1 = _w_stage(L, False, dt, mp, Jr, jb, kp, s_dir, Sc, gb, Pb, syj, Lsd_j, f1j, k1j, c1j, Mr1, kM1, y, y)
    # stage 2 starts on stage 1's forms when they changed, else on z_m's
    f2j = f1j; k2j = k1j; c2j = c1j; Mr2 = Mr1; kM2 = kM1
    Y2 = _w_stage(L, True, dt, mp, Jr, jb, kp, s_dir, Sc, gb, Pb, syj, Lsd_j, f2j, k2j, c2j, Mr2, kM2, y, Y1)
    if rm:
        # the last pass only maps (its forms are kept if it still changes one: a law at a corner); the
        # states are those the laws reach at the stage's final point
        for it in range(W_MAP_ITER + 1):
            dz = (ed * Y1[0] + hg * Y2[0] - h2 * y0, ed * Y1[1] + hg * Y2[1] - h2 * y1,
                  ed * Y1[2] + hg * Y2[2] - h2 * y2, ed * Y1[3] + hg * Y2[3] - h2 * y3)
            g2j, l2j, e2j, b2j, Mq, kq, bq, changed, alp, dmx = _w_map(
                Y2, dz, h2, s_dir, syj, Lsd_j, a_m, D_m, alp0, dmax0, rod_law_c, rod_tab, strut_c, ext_j, strut_tab,
                f2j, k2j, c2j, br_j, Mr2, kM2, br_r)
            if not changed or it == W_MAP_ITER:
                break
            f2j = g2j; k2j = l2j; c2j = e2j; br_j = b2j; Mr2 = Mq; kM2 = kq; br_r = bq
            L = _w_factor(A4, dt, mp, Jr, jb, kp, cp, s_dir, Sc, C, cr, k2j, c2j, kM2)
            Y2 = _w_stage(L, True, dt, mp, Jr, jb, kp, s_dir, Sc, gb, Pb, syj, Lsd_j, f2j, k2j, c2j, Mr2, kM2, y, Y1)
    a0, a1, a2, a3 = Y1
    x0, x1, x2, x3 = Y2
    # each stage's displacement from z_m and the element forces there (the time forcing enters the
    # struts' compressions; the stages' weights 1 - gamma, gamma average it to zero)
    d10 = hg * a0 - h2 * y0; d11 = hg * a1 - h2 * y1; d12 = hg * a2 - h2 * y2; d13 = hg * a3 - h2 * y3
    d20 = ed * a0 + hg * x0 - h2 * y0; d21 = ed * a1 + hg * x1 - h2 * y1; d22 = ed * a2 + hg * x2 - h2 * y2
    d23 = ed * a3 + hg * x3 - h2 * y3
    z0 = om * d10 + GAMMA * d20; z1 = om * d11 + GAMMA * d21; z2 = om * d12 + GAMMA * d22
    m0 = om * a0 + GAMMA * x0; m1 = om * a1 + GAMMA * x1; m2 = om * a2 + GAMMA * x2; m3 = om * a3 + GAMMA * x3
    fpm = fp - kp * (jb[0] * z0 + jb[1] * z1 + jb[2] * z2 + jb[3] * (om * d13 + GAMMA * d23)) \
        - cp * (jb[0] * m0 + jb[1] * m1 + jb[2] * m2 + jb[3] * m3 - jy)
    fsm0 = 0.0; fsm1 = 0.0
    for j in range(2):
        sd = s_dir[j]
        lj = Lsd_j[j] - syj[j]
        dD1 = -(sd[0] * d10 + sd[1] * d11 + sd[2] * d12) - lj * tc
        dD2 = -(sd[0] * d20 + sd[1] * d21 + sd[2] * d22) - lj * h2
        dL1 = sd[0] * a0 + sd[1] * a1 + sd[2] * a2 - syj[j]
        dL2 = sd[0] * x0 + sd[1] * x1 + sd[2] * x2 - syj[j]
        f = om * (f1j[j] + k1j[j] * dD1 - c1j[j] * dL1) + GAMMA * (f2j[j] + k2j[j] * dD2 - c2j[j] * dL2)
        if j == 0:
            fsm0 = f
        else:
            fsm1 = f
    so0 = Fs0 - (Sc[0] * z0 + Sc[1] * z1 + Sc[2] * z2) - (C[0, 0] * m0 + C[0, 1] * m1 + C[0, 2] * m2)
    so1 = Fs1 - (Sc[1] * z0 + Sc[3] * z1 + Sc[4] * z2) - (C[1, 0] * m0 + C[1, 1] * m1 + C[1, 2] * m2)
    so2 = Fs2 - (Sc[2] * z0 + Sc[4] * z1 + Sc[5] * z2) - (C[2, 0] * m0 + C[2, 1] * m1 + C[2, 2] * m2)
    Mh = om * (Mr1 + kM1 * d13) + GAMMA * (Mr2 + kM2 * d23) + cr * m3
    # Z_2 - z_m - (dt/2) Y_2: the correction before the second half-drift
    c0 = d20 - h2 * x0; c1 = d21 - h2 * x1; c2 = d22 - h2 * x2; c3 = d23 - h2 * x3
    return x0, x1, x2, x3, c0, c1, c2, c3, fpm, fsm0, fsm1, so0, so1, so2, Mh, alp, dmx[0], dmx[1]


@njit(cache=True, inline="always", fastmath=FASTMATH)
def w_gear_step(A4: Arr, consts: Any, loads: Any, u: Any, cE: Any, s_dir: Any, fs_j: Any, kt_j: Any, ct_j: Any,
                Lsd_j: Any, Sc: Any, C: Arr, Fs: Any, F: Any, y: Tup4, n: int, i: int, p: Arr, pv: Arr, al: Arr,
                ald: Arr, Fcon: Arr, G: Arr, work: Arr, Eb: Any, dE: Any, a_m: float, laws: Any, arrs: Any) -> Any:
    """kernel.advance's sdirk2w update of gear i of sample n (`w_gear`), its state and records in
    place: the footpad position p and rod angle al corrected to the stages' end positions (before
    the second half-drift), the rod rate ald, the soil's mean force Fcon (N), the ledger's row G
    (mean bar and strut forces, rod rate, directions), the hinge's work (work[n, W_ROD], J) and the
    laws' states at the stages' end (alp[n, i] rad, dmax[n, i] m; the return mapping).
    consts = (dt s, mp kg, J kg m^2, kp N/m, cp N s/m, krt N m/rad, cr N m s/rad); loads = (fp N,
    Ldot m/s, Mtr N m) at the middle of the step; u the bar direction, cE = dE/dalpha (world, m/rad);
    y the start-of-step velocities; pv[n, i] the footpad's extrapolated one; Eb, dE the rod tip and
    dE/dalpha (body frame); a_m the link angle (rad) at the middle of the step; laws = (rm,
    rod_law_c, strut_c) (`w_gear`); arrs = (rod_tab, strut_tab, ext_strut, alp, dmax, b4): the laws'
    tables, the struts' extension forces (N) and the states (at most 30 arguments, see w_gear); the kernel left the start-of-step states in b4[0] (plastic angle,
    rad), b4[1], b4[2] (crushes, m) and the struts' compressions at the middle of the step in
    Fcon[i, 0], Fcon[i, 1] (m). Returns the new footpad velocity (m/s), the mean bar and strut forces the
    body receives (N) and the rod's angular acceleration (rad/s^2)."""
    dt, mp, Jr, kp, cp, krt, cr = consts
    fp, Ldot, Mtr = loads
    rm, rod_law_c, strut_c = laws
    rod_tab, strut_tab, ext_strut, alp, dmax, b4 = arrs
    jb3 = -(u[0] * cE[0] + u[1] * cE[1] + u[2] * cE[2])  # dL/dalpha of the bar, m/rad
    ad = y[3]
    (x0, x1, x2, x3, c0, c1, c2, c3, fpm, fsm0, fsm1, so0, so1, so2, Mh, alp_e, dm0, dm1) = w_gear(
        A4, dt, mp, Jr, (u[0], u[1], u[2], jb3), kp, cp, fp, Ldot, s_dir, fs_j, kt_j, ct_j, Lsd_j, Sc, C, Fs, krt, cr,
        Mtr, F[0], F[1], F[2], fp * jb3 - Mtr - cr * ad, y, (pv[n, i, 0], pv[n, i, 1], pv[n, i, 2]),
        (rm, a_m, (Fcon[i, 0], Fcon[i, 1]), b4[0], (b4[1], b4[2]), rod_law_c, strut_c,
         (ext_strut[n, i, 0], ext_strut[n, i, 1])), rod_tab, strut_tab)
    if rm:
        alp[n, i] = alp_e; dmax[n, i, 0] = dm0; dmax[n, i, 1] = dm1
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
