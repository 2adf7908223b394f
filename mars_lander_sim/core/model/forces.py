"""The force laws of the touchdown model as named functions (numba inlines them into the step).

Each function is one element of Sections 3.2-3.5 (docs/model.md, "Force laws"); `kernel.advance`
calls them per gear and step. All SI: m, s, kg, N, rad; world W = ENU, body B.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit

from mars_lander_sim.core.model.params import SLOT
from mars_lander_sim.core.model.patch import FASTMATH as FASTMATH  # re-exported: the kernel's flags
from mars_lander_sim.core.model.patch import _patch_grad, _patch_grad_at, _patch_h, _patch_h_at, disc_clear
from mars_lander_sim.core.model.wrench import add_pad_damping as add_pad_damping  # re-exported (kernel, gears)
from mars_lander_sim.core.model.wrench import solve_spd as solve_spd  # re-exported
from mars_lander_sim.core.model.wrench import thruster_wrench as thruster_wrench  # re-exported

#: array arguments of the compiled functions (float64 or int64, any shape)
Arr = npt.NDArray[Any]
Vec3 = tuple[float, float, float]
Sym6 = tuple[float, float, float, float, float, float]

# slots of the parameter vector (the table is mars_lander_sim.core.model.params.PARAMS)
P_DT, P_G, P_MB, P_MP = SLOT["dt"], SLOT["g"], SLOT["m_body"], SLOT["m_pad"]
P_IX, P_IY, P_IZ, P_J = SLOT["I_x"], SLOT["I_y"], SLOT["I_z"], SLOT["J_rod"]
P_KP, P_CP, P_K, P_EPS, P_MU = SLOT["k_primary"], SLOT["c_primary"], SLOT["K"], SLOT["eps"], SLOT["mu"]
P_CN, P_CT, P_RAMP, P_V0 = SLOT["C_n"], SLOT["c_t"], SLOT["ramp"], SLOT["v0"]
P_KS, P_CS, P_KR, P_REV, P_L2 = SLOT["k_strut"], SLOT["c_strut"], SLOT["k_rod"], SLOT["M_reverse"], SLOT["rod_link2"]
P_T0, P_DELAY, P_TAIL, P_WIN = SLOT["thrust0"], SLOT["delay"], SLOT["tailoff"], SLOT["thr_window"]
P_TIPCOS, P_REST_V, P_REST_T, P_STOP_REST = SLOT["tip_cos"], SLOT["rest_speed"], SLOT["rest_time"], SLOT["stop_at_rest"]
P_STRUT_XMAX, P_ROD_XMAX = SLOT["strut_xmax"], SLOT["rod_xmax"]
P_EAX, P_EAY, P_EAZ, P_THR_ON = SLOT["engine_ax_x"], SLOT["engine_ax_y"], SLOT["engine_ax_z"], SLOT["thrusters_on"]
P_STRUT_RIGID, P_ROD_RIGID, P_CROD = SLOT["strut_rigid"], SLOT["rod_rigid"], SLOT["c_rod"]
P_DT_FINE, P_FINE_WIN, P_PEN_MAX = SLOT["dt_impact"], SLOT["impact_window"], SLOT["pen_max"]
P_IMPLICIT, P_POW_TABLE, P_HOLD, P_HOLD_V = SLOT["stiff_implicit"], SLOT["power_table"], SLOT["recontact_hold"], SLOT["recontact_speed"]
P_STOP_K, P_NOZZLE, P_NOZ_R = SLOT["strut_stop_k"], SLOT["nozzle_contact"], SLOT["nozzle_radius"]
P_LOOKAHEAD, P_IMPL_FINE = SLOT["recontact_lookahead"], SLOT["impact_implicit"]
P_DT_SET, P_SET_V = SLOT["dt_settled"], SLOT["settled_speed"]
P_STRUT_UNL, P_ROD_UNL = SLOT["strut_unload"], SLOT["rod_unload"]
P_FRIC_IMPL = SLOT["impact_friction"]
P_FINE_WIN2, P_DT_HOLD, P_IMPL_HOLD = SLOT["impact_fine_window"], SLOT["recontact_dt"], SLOT["recontact_implicit"]
P_CRUSH_HOLD, P_SINK_FINE = SLOT["crush_fine_hold"], SLOT["sink_fine"]
P_FRIC_HOLD = SLOT["recontact_friction"]
P_VERLET, P_HOLD_TOL = SLOT["fine_scheme"], SLOT["recontact_tol"]
# columns of the work ledger (J): into secondary struts, primary struts, buffer rods, soil;
# done by the main engine, the thrusters, the extensions
W_STRUT, W_PRIMARY, W_ROD, W_SOIL, W_ENGINE, W_THRUSTERS, W_EXT = range(7)


# bits of out_flag
FLAG_OUT_OF_PATCH, FLAG_RUNAWAY = 1, 2

# status flags
ST_RUNNING, ST_REST, ST_TIPPED, ST_DIVERGED = 0, 1, 2, 3

#: the penetration table of delta^eps: uniform on [0, POW_XMAX] m, POW_POINTS points
POW_XMAX, POW_POINTS = 0.25, 16385


def power_table(eps: float) -> Arr:
    """delta^eps (m^eps) on the uniform grid of [0, POW_XMAX] m, for the contact law (Eq. 2)."""
    return np.linspace(0.0, POW_XMAX, POW_POINTS) ** eps


@njit(cache=True, inline="always")
def _table(tab: Arr, xmax: float, x: float) -> float:
    """Linear lookup in a uniform table on [0, xmax], linear extrapolation beyond."""
    n = tab.shape[0] - 1
    if x <= 0.0:
        return float(tab[0] + (tab[1] - tab[0]) * (x / xmax * n))
    u = x / xmax * n
    i = int(u)
    if i >= n:
        return float(tab[n] + (tab[n] - tab[n - 1]) * (u - n))
    f = u - i
    return float(tab[i] * (1.0 - f) + tab[i + 1] * f)


@njit(cache=True, inline="always")
def _slope(tab: Arr, xmax: float, x: float) -> float:
    """Slope dy/dx of the piecewise-linear table at x (end slopes beyond the ends)."""
    n = tab.shape[0] - 1
    i = int(x / xmax * n)
    if i < 0:
        i = 0
    elif i >= n:
        i = n - 1
    return float((tab[i + 1] - tab[i]) * n / xmax)


@njit(cache=True)
def engine_thrust(t: float, t_contact: float, t0: float, delay: float, tail: float) -> float:
    """Main-engine thrust, N: t0 until t_contact + delay, then linear tail-off over `tail` s."""
    if t < t_contact + delay:
        return t0
    if tail <= 0.0:
        return 0.0
    f = 1.0 - (t - t_contact - delay) / tail
    return t0 * f if f > 0.0 else 0.0


@njit(cache=True, inline="always")
def _rot(q: Arr, R: Arr) -> None:
    x, y, z, w = q[0], q[1], q[2], q[3]
    R[0, 0] = 1 - 2 * (y * y + z * z); R[0, 1] = 2 * (x * y - z * w); R[0, 2] = 2 * (x * z + y * w)
    R[1, 0] = 2 * (x * y + z * w); R[1, 1] = 1 - 2 * (x * x + z * z); R[1, 2] = 2 * (y * z - x * w)
    R[2, 0] = 2 * (x * z - y * w); R[2, 1] = 2 * (y * z + x * w); R[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=True, inline="always")
def _rot_at(q: Arr, n: int, R: Arr) -> None:
    """`_rot` of row n of a (N, 4) quaternion array, indexed in place (no array view)."""
    x, y, z, w = q[n, 0], q[n, 1], q[n, 2], q[n, 3]
    R[0, 0] = 1 - 2 * (y * y + z * z); R[0, 1] = 2 * (x * y - z * w); R[0, 2] = 2 * (x * z + y * w)
    R[1, 0] = 2 * (x * y + z * w); R[1, 1] = 1 - 2 * (x * x + z * z); R[1, 2] = 2 * (y * z - x * w)
    R[2, 0] = 2 * (x * z - y * w); R[2, 1] = 2 * (y * z + x * w); R[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def rod_tip_at(a: float, e0: float, e1: float, p0: float, p1: float, p2: float, L2: float, S: float,
               dS: float) -> tuple[Vec3, Vec3]:
    """`rod_tip` from scalars: link angle a (rad), the gear's radial direction (e0, e1) and rod pivot
    p (m, body frame), l2 (m), the prismatic shift S = S_E(a) (m) and its slope dS (m/rad). No
    array argument: the kernel's step calls this once per gear and step, and an inlined helper
    that takes arrays and calls another with branches (`_table`) costs reference-count calls
    (NRT_incref / NRT_decref) numba does not prune (session 20)."""
    ca = math.cos(a); sa = math.sin(a)
    Lr = L2 + S
    u0 = ca * e0; u1 = ca * e1; u2 = sa
    d0 = -sa * e0; d1 = -sa * e1; d2 = ca
    dE0 = Lr * d0 + dS * u0; dE1 = Lr * d1 + dS * u1; dE2 = Lr * d2 + dS * u2
    return (p0 + Lr * u0, p1 + Lr * u1, p2 + Lr * u2), (dE0, dE1, dE2)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def rod_tip(a: float, e_r: Arr, pivot: Arr, i: int, L2: float, shift_tab: Arr, xmax: float) -> tuple[Vec3, Vec3]:
    """Rod tip E of gear i in the body frame and dE/dalpha_E (m, m/rad) at link angle a (rad),
    Section 3.3 (e_r, pivot: the (4, 3) radial directions and rod pivots, indexed in place).

    E = pivot + (l2 + S_E(a)) u2(a), u2 = (cos a e_r, sin a) rotated about e_r x e_z; dS/da by a
    forward difference of 1e-5 rad on the shift table (`rod_tip_at` does the geometry)."""
    S = _table(shift_tab, xmax, a)
    dS = (_table(shift_tab, xmax, a + 1e-5) - S) / 1e-5
    return rod_tip_at(a, e_r[i, 0], e_r[i, 1], pivot[i, 0], pivot[i, 1], pivot[i, 2], L2, S, dS)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def primary_strut(kp: float, cp: float, L0: float, d0: float, d1: float, d2: float, dv0: float, dv1: float,
                  dv2: float) -> tuple[float, float, float, float, float]:
    """Stiff bar force fp (N, + in compression) along the unit vector u (E -> pad), its length
    rate Ldot (m/s), from the E -> pad vector d (m) and relative velocity dv (m/s)."""
    L = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    u0 = d0 / L; u1 = d1 / L; u2 = d2 / L
    Ldot = u0 * dv0 + u1 * dv1 + u2 * dv2
    return kp * (L0 - L) - cp * Ldot, u0, u1, u2, Ldot


@njit(cache=True, inline="always", fastmath=FASTMATH)
def rod_moment(a: float, alp: float, kr: float, rev: float, rigid: bool, rod_tab: Arr,
               xmax: float, k_unload: float = -1.0) -> tuple[float, float, float]:
    """Elastic-plastic hinge moment M (N m), the new plastic angle alpha_p (rad) and the
    tangent stiffness dM/dalpha (N m/rad) of the pseudo-rigid-body rod (Section 3.3, Fig. 5-6):
    M = k_u (a - alpha_p) within [-M_rev, M_E(a)], with the elastic (unloading) slope
    k_u = k_unload (N m/rad, = buffer_rod.unloading_stiffness_factor x k_r; < 0: k_r, the curve's
    initial slope). On yield alpha_p =
    a - M_L(a) / k_u on the loading curve M_L(a) = min(M_E(a), k_r a): the virgin rod loads along
    k_r up to Fig. 6's curve for every k_u (the monotone-cubic M_E rises above the secant k_r a
    inside its first segment). At k_u = k_r the k_r a bound is implied by the elastic branch
    (alpha_p >= 0) and is not applied, so the reverse-yield corner (alpha_p < 0) stays as before."""
    kru = k_unload if k_unload > 0.0 else kr
    Mtr = kru * (a - alp)
    Mfw = _table(rod_tab, xmax, a if a > 0.0 else 0.0)
    if rigid:
        return kr * (a - alp), alp, kr
    kfw = 0.0
    if kru > kr and kr * a < Mfw:
        Mfw = kr * a; kfw = kr
    if Mtr > Mfw and a > 0.0:
        return Mfw, a - Mfw / kru, kfw if kfw > 0.0 else _slope(rod_tab, xmax, a)
    if Mtr < -rev:
        return -rev, a + rev / kru, 0.0
    return Mtr, alp, kru


@njit(cache=True, inline="always", fastmath=FASTMATH)
def secondary_strut(D: float, dmax: float, Lsd: float, ext: float, ks: float, cs: float, rigid: bool, strut_tab: Arr,
                    xmax: float, stop_k: float, k_unload: float = -1.0) -> tuple[float, float, float, float]:
    """Eq. 1: axial force fs (N, + pushes the pad away from the body), the new crush D_max (m),
    the tangent stiffness -dfs/dL (N/m) and the damping coefficient in use (N s/m), from the
    compression D (m), the length rate Lsd (m/s) and an extension force ext (N).

    stop_k > 0 (N/m): the stroke ends at the curve's last point xmax (the cushion bottoms out):
    past it D_max stays xmax and an elastic end stop adds stop_k (D - xmax); stop_k = 0: the
    curve extrapolates linearly (its last slope) and D_max follows D.

    Below D_max (unloading, reloading) the cushion is elastic with the slope k_u = k_unload (N/m,
    = secondary_strut.unloading_stiffness_factor x ks; < 0: ks): fs = F_S(D_max) - k_u (D_max - D),
    Eq. 1's "unidirectional plastic deformation"; k_u = ks springs back along the curve's initial
    slope, k_u -> inf gives
    Eq. 1's force "only capable when compression" (no springback). The loading curve is unchanged."""
    kt = ks
    if rigid:
        fs = ks * D  # held rigid: elastic both ways, no crush
    elif stop_k > 0.0 and D > xmax:
        dmax = xmax  # bottomed out: no crush beyond the stroke, the stop is elastic
        fs = _table(strut_tab, xmax, xmax) + stop_k * (D - xmax)
        kt = stop_k
    elif D >= dmax:
        dmax = D
        fs = _table(strut_tab, xmax, D)
        kt = _slope(strut_tab, xmax, D)
    else:
        ku = k_unload if k_unload > 0.0 else ks
        fs = _table(strut_tab, xmax, dmax) - ku * (dmax - D)
        kt = ku
    ct = cs
    if rigid:
        fs -= cs * Lsd
    elif fs > 0.0:
        fs -= cs * Lsd
        if fs < 0.0:
            fs = 0.0; kt = 0.0; ct = 0.0
    elif D < 0.0:
        # extension stop at the strut's original length (telescope end)
        fs = ks * D - cs * Lsd
        kt = ks
        if fs > 0.0:
            fs = 0.0; kt = 0.0; ct = 0.0
    else:
        fs = 0.0; kt = 0.0; ct = 0.0
    return fs + ext, dmax, kt, ct


@njit(cache=True, inline="always", fastmath=FASTMATH)
def soil_ramp(ramp: float, delta: float) -> float:
    """Eq. 2's damping ramp s(delta) in [0, 1] at a penetration delta (m) > 0: smoothstep over the
    ramp depth (m), 1.0 past it (nearly every touching point: no division). Scalars only: an
    inlined helper with array arguments and branches costs a reference-count increment and
    decrement per call (NRT_incref / NRT_decref, atomic) that numba does not prune, and this one
    runs once per touching disc point (session 20, docs/performance.md "The in-contact step")."""
    if delta >= ramp:
        return 1.0
    sr = delta / ramp
    return 1.0 if sr >= 1.0 else sr * sr * (3.0 - 2.0 * sr)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def soil_normal(par: Arr, pow_tab: Arr, eps: float, use_tab: bool, delta: float) -> tuple[float, float]:
    """Eq. 2's normal law at a penetration delta (m) > 0, the two factors its callers scale by
    the point's weight: delta^eps (m^eps; from the table below POW_XMAX if use_tab, linear
    interpolation, by pow otherwise) and the damping ramp s(delta) in [0, 1] (`soil_ramp`).
    The elastic force is then wm K delta^eps (N), the damping coefficient wm C_n s (N s/m).
    The kernel's disc loops do not call this (they index the table in place, `contact_disc`,
    to avoid the reference counting of an array argument per point); it is the law's
    reference form for tests and scripts."""
    if use_tab and delta < POW_XMAX:
        u = delta * ((POW_POINTS - 1) / POW_XMAX)
        iu = int(u)
        fu = u - iu
        dpow = pow_tab[iu] * (1.0 - fu) + pow_tab[iu + 1] * fu
    else:
        dpow = delta ** eps
    return dpow, soil_ramp(par[P_RAMP], delta)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def disc_forces(par: Arr, pow_tab: Arr, disc_off: Arr, disc_w: Arr, H: Arr, GX: Arr, GY: Arr, Hb: Arr, org: Arr,
                 n: int, ip: int, res: float, disc_r: float, px: float, py: float, pz: float, a0: float, a1: float, a2: float,
                b0: float, b1: float, b2: float, vx: float, vy: float, vz: float, C: Arr, status_flags: Arr, pts: Arr,
                opts: tuple[bool, bool, bool]) -> tuple[float, float, float, Sym6, float, float, int]:
    """Eq. 2 over the disc of footpad ip of sample n (H, GX, GY, Hb, org: the (N, 4, ...) patch
    stacks, indexed in place): elastic soil force F (N, world), the damping-friction matrix C
    (3 x 3, N s/m, written into C), the normal tangent stiffness matrix (6 unique entries,
    N/m), the smallest vertical gap of a disc point above the ground (m, < 0 touching) and the
    rate it closes at, -d(gap)/dt = -(v_z - grad h . v_xy) at that point (m/s, > 0 approaching);
    those two only if track (else 1e300 and 0: the fine-step rule without look-ahead needs neither).
    status_flags[0]: out-of-patch / runaway bits, [1]: 1 if any point touches.
    store: each point that carries load is written to a row of pts (normal n, elastic force fk N,
    normal damping cn N s/m, weight wm, penetration delta m), their number returned last (0 if
    not store), for `implicit_friction`. opts: (track, store, need_s), one tuple (a call of more than
    30 arguments compiles to CALL_FUNCTION_EX, which numba cannot inline); need_s False: the
    tangent stiffness is not accumulated (all six zeros; the explicit gear does not read it;
    every other output the same).
    Hb, disc_r: the patch's block maxima (`block_max`, m) and the disc radius (m): a disc that
    `disc_clear` shows off the ground returns no force without visiting its points (exact: the
    same zeros; not while track, which needs the smallest gap)."""
    track, store, need_s = opts
    if not track and disc_clear(disc_r, Hb, n, ip, org[n, ip, 0], org[n, ip, 1], res, H.shape[3], H.shape[2], px, py, pz,
                                    a0, a1, a2, b0, b1, b2):
        for k in range(3):
            for c in range(3):
                C[k, c] = 0.0
        return 0.0, 0.0, 0.0, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), 1e300, 0.0, 0
    F0 = 0.0; F1 = 0.0; F2 = 0.0
    S00 = 0.0; S01 = 0.0; S02 = 0.0; S11 = 0.0; S12 = 0.0; S22 = 0.0
    C00 = 0.0; C01 = 0.0; C02 = 0.0; C11 = 0.0; C12 = 0.0; C22 = 0.0; cfs = 0.0
    K = par[P_K]; eps = par[P_EPS]; use_tab = par[P_POW_TABLE] > 0.5; ramp = par[P_RAMP]
    n_load = 0
    gmin = 1e300
    lw0 = 0.0; lw1 = 0.0; lw2 = 0.0; lw3 = 0.0; li = 0; lj = 0
    for m in range(disc_off.shape[0]):
        ox = disc_off[m, 0]; oy = disc_off[m, 1]
        x = px + ox * a0 + oy * b0
        y = py + ox * a1 + oy * b1
        z = pz + ox * a2 + oy * b2
        h, fl, ic, jc, w00, w10, w01, w11 = _patch_h_at(H, n, ip, org[n, ip, 0], org[n, ip, 1], res, x, y)
        if fl:
            status_flags[0] |= FLAG_OUT_OF_PATCH
        gap = z - h
        if track and gap < gmin:
            gmin = gap; li = ic; lj = jc; lw0 = w00; lw1 = w10; lw2 = w01; lw3 = w11
        if gap >= 0.0:
            continue  # off the ground: the gradients are not needed
        gx = _patch_grad_at(GX, n, ip, ic, jc, w00, w10, w01, w11)
        gy = _patch_grad_at(GY, n, ip, ic, jc, w00, w10, w01, w11)
        nn = 1.0 / math.sqrt(1.0 + gx * gx + gy * gy)
        n0 = -gx * nn; n1 = -gy * nn; n2 = nn
        delta = -gap * n2
        if delta > par[P_PEN_MAX]:
            status_flags[0] |= FLAG_RUNAWAY  # the state is no longer physical
        status_flags[1] = 1
        wm = disc_w[m]
        vn = vx * n0 + vy * n1 + vz * n2
        if use_tab and delta < POW_XMAX:  # delta^eps (`soil_normal`), the table indexed in place
            u = delta * ((POW_POINTS - 1) / POW_XMAX)
            iu = int(u)
            fu = u - iu
            dpow = pow_tab[iu] * (1.0 - fu) + pow_tab[iu + 1] * fu
        else:
            dpow = delta ** eps
        sramp = soil_ramp(ramp, delta)
        fk = wm * K * dpow
        cn = wm * par[P_CN] * sramp
        fn_old = fk - cn * vn
        if fn_old <= 0.0:
            cn = 0.0
            fn_old = 0.0
            if fk <= 0.0:
                continue
        # tangential
        vt0 = vx - vn * n0; vt1 = vy - vn * n1; vt2 = vz - vn * n2
        vt2s = vt0 * vt0 + vt1 * vt1 + vt2 * vt2
        cf = par[P_MU] * fn_old / math.sqrt(vt2s + par[P_V0] * par[P_V0]) + wm * par[P_CT] * delta
        if store:  # only values the law above uses more than once (no new products: the same fused arithmetic)
            pts[n_load, 0] = n0; pts[n_load, 1] = n1; pts[n_load, 2] = n2
            pts[n_load, 3] = fk; pts[n_load, 4] = cn; pts[n_load, 5] = wm; pts[n_load, 6] = delta
            n_load += 1
        # C += cn n n^T + cf (I - n n^T) = cf I + (cn - cf) n n^T: the scalar and 6 unique sums
        cfs += cf
        dc = cn - cf
        C00 += dc * n0 * n0; C01 += dc * n0 * n1; C02 += dc * n0 * n2
        C11 += dc * n1 * n1; C12 += dc * n1 * n2; C22 += dc * n2 * n2
        F0 += fk * n0; F1 += fk * n1; F2 += fk * n2
        if need_s:  # the tangent stiffness: only the stiff-implicit gears read it
            kn = eps * fk / delta  # d(K delta^eps)/d delta, along the normal
            S00 += kn * n0 * n0; S01 += kn * n0 * n1; S02 += kn * n0 * n2
            S11 += kn * n1 * n1; S12 += kn * n1 * n2; S22 += kn * n2 * n2
    C[0, 0] = C00 + cfs; C[0, 1] = C01; C[0, 2] = C02
    C[1, 0] = C01; C[1, 1] = C11 + cfs; C[1, 2] = C12
    C[2, 0] = C02; C[2, 1] = C12; C[2, 2] = C22 + cfs
    if not track:
        return F0, F1, F2, (S00, S01, S02, S11, S12, S22), gmin, 0.0, n_load
    gx = _patch_grad_at(GX, n, ip, li, lj, lw0, lw1, lw2, lw3)
    gy = _patch_grad_at(GY, n, ip, li, lj, lw0, lw1, lw2, lw3)
    return F0, F1, F2, (S00, S01, S02, S11, S12, S22), gmin, gx * vx + gy * vy - vz, n_load


@njit(cache=True, inline="always", fastmath=FASTMATH)
def contact_disc(par: Arr, pow_tab: Arr, disc_off: Arr, disc_w: Arr, H: Arr, GX: Arr, GY: Arr, Hb: Arr, org: Arr,
                 n: int, ip: int, res: float, disc_r: float, px: float, py: float, pz: float, a0: float, a1: float, a2: float,
                 b0: float, b1: float, b2: float, vx: float, vy: float, vz: float, C: Arr, status_flags: Arr,
                 track: bool, pts: Arr, store: bool) -> tuple[float, float, float, Sym6, float, float, int]:
    """`disc_forces` with the tangent stiffness (need_s True): Eq. 2 over a footpad disc, every output
    (scripts and tests call this; the kernel calls `disc_forces` with need_s False on its explicit
    steps)."""
    return disc_forces(par, pow_tab, disc_off, disc_w, H, GX, GY, Hb, org, n, ip, res, disc_r, px, py, pz, a0, a1, a2,
                       b0, b1, b2, vx, vy, vz, C, status_flags, pts, (track, store, True))


@njit(cache=True, inline="always", fastmath=FASTMATH)
def nozzle_contact(par: Arr, pow_tab: Arr, noz_pts: Arr, H: Arr, GX: Arr, GY: Arr, org: Arr, res: float,
                   R: Arr, r0: float, r1: float, r2: float, v0: float, v1: float, v2: float, w0: float, w1: float,
                   w2: float, status_flags: Arr) -> tuple[float, float, float, float, float, float, float, bool]:
    """Eq. 2 at the nozzle-exit disc points noz_pts (P,3, body frame, equal weights summing to 1,
    the footpad's law): the world force F (N), the body-frame moment M about the CoM (N m), the
    power F . v of the contact (W) and whether a point penetrates faster than par[P_HOLD_V]
    (m/s, an impact). Explicit in the body state r (m), v (m/s), w (rad/s, body), R (world from body)."""
    F0 = 0.0; F1 = 0.0; F2 = 0.0; M0 = 0.0; M1 = 0.0; M2 = 0.0; pw = 0.0
    fast = False
    K = par[P_K]; eps = par[P_EPS]; use_tab = par[P_POW_TABLE] > 0.5; ramp = par[P_RAMP]
    P = noz_pts.shape[0]
    wm = 1.0 / P
    for m in range(P):
        b0 = noz_pts[m, 0]; b1 = noz_pts[m, 1]; b2 = noz_pts[m, 2]
        x = r0 + R[0, 0] * b0 + R[0, 1] * b1 + R[0, 2] * b2
        y = r1 + R[1, 0] * b0 + R[1, 1] * b1 + R[1, 2] * b2
        z = r2 + R[2, 0] * b0 + R[2, 1] * b1 + R[2, 2] * b2
        h, fl, ic, jc, w00, w10, w01, w11 = _patch_h(H, org, res, x, y)
        gap = z - h
        if gap >= 0.0:
            continue
        if fl:
            status_flags[0] |= FLAG_OUT_OF_PATCH
        gx = _patch_grad(GX, ic, jc, w00, w10, w01, w11)
        gy = _patch_grad(GY, ic, jc, w00, w10, w01, w11)
        nn = 1.0 / math.sqrt(1.0 + gx * gx + gy * gy)
        n0 = -gx * nn; n1 = -gy * nn; n2 = nn
        delta = -gap * n2
        if delta > par[P_PEN_MAX]:
            status_flags[0] |= FLAG_RUNAWAY
        c0 = w1 * b2 - w2 * b1; c1 = w2 * b0 - w0 * b2; c2 = w0 * b1 - w1 * b0
        vx = v0 + R[0, 0] * c0 + R[0, 1] * c1 + R[0, 2] * c2
        vy = v1 + R[1, 0] * c0 + R[1, 1] * c1 + R[1, 2] * c2
        vz = v2 + R[2, 0] * c0 + R[2, 1] * c1 + R[2, 2] * c2
        vn = vx * n0 + vy * n1 + vz * n2
        if use_tab and delta < POW_XMAX:  # delta^eps (`soil_normal`), the table indexed in place
            u = delta * ((POW_POINTS - 1) / POW_XMAX)
            iu = int(u)
            fu = u - iu
            dpow = pow_tab[iu] * (1.0 - fu) + pow_tab[iu + 1] * fu
        else:
            dpow = delta ** eps
        sramp = soil_ramp(ramp, delta)
        fk = wm * K * dpow
        fn = fk - wm * par[P_CN] * sramp * vn
        if fn <= 0.0:
            continue
        if vn < -par[P_HOLD_V]:
            fast = True
        vt0 = vx - vn * n0; vt1 = vy - vn * n1; vt2 = vz - vn * n2
        vt = math.sqrt(vt0 * vt0 + vt1 * vt1 + vt2 * vt2)
        cf = par[P_MU] * fn / math.sqrt(vt * vt + par[P_V0] * par[P_V0]) + wm * par[P_CT] * delta
        f0 = fn * n0 - cf * vt0; f1 = fn * n1 - cf * vt1; f2 = fn * n2 - cf * vt2
        F0 += f0; F1 += f1; F2 += f2
        pw += f0 * vx + f1 * vy + f2 * vz
        fb0 = R[0, 0] * f0 + R[1, 0] * f1 + R[2, 0] * f2
        fb1 = R[0, 1] * f0 + R[1, 1] * f1 + R[2, 1] * f2
        fb2 = R[0, 2] * f0 + R[1, 2] * f1 + R[2, 2] * f2
        M0 += b1 * fb2 - b2 * fb1; M1 += b2 * fb0 - b0 * fb2; M2 += b0 * fb1 - b1 * fb0
    return F0, F1, F2, M0, M1, M2, pw, fast


@njit(cache=True, inline="always", fastmath=FASTMATH)
def solve3(mp: float, dt: float, C: Arr, b0: float, b1: float, b2: float) -> Vec3:
    """(mp I + dt C) v = b by Cramer's rule (3 x 3)."""
    A00 = mp + dt * C[0, 0]; A01 = dt * C[0, 1]; A02 = dt * C[0, 2]
    A10 = dt * C[1, 0]; A11 = mp + dt * C[1, 1]; A12 = dt * C[1, 2]
    A20 = dt * C[2, 0]; A21 = dt * C[2, 1]; A22 = mp + dt * C[2, 2]
    det = A00 * (A11 * A22 - A12 * A21) - A01 * (A10 * A22 - A12 * A20) + A02 * (A10 * A21 - A11 * A20)
    v0 = (b0 * (A11 * A22 - A12 * A21) - A01 * (b1 * A22 - A12 * b2) + A02 * (b1 * A21 - A11 * b2)) / det
    v1 = (A00 * (b1 * A22 - A12 * b2) - b0 * (A10 * A22 - A12 * A20) + A02 * (A10 * b2 - b1 * A20)) / det
    v2 = (A00 * (A11 * b2 - b1 * A21) - A01 * (A10 * b2 - b1 * A20) + b0 * (A10 * A21 - A11 * A20)) / det
    return v0, v1, v2


@njit(cache=True, inline="always", fastmath=FASTMATH)
def soil_damping_force(par: Arr, pts: Arr, n_load: int, v0: float, v1: float, v2: float, J: Arr) -> Vec3:
    """The soil's velocity-dependent force on a footpad moving at v (m/s), N, as a resistance
    (the force is minus it): per loaded point of `contact_disc` (pts rows) the normal damping
    cn (v . n) n and Eq. 2's regularized Coulomb friction mu F_n v_t / sqrt(|v_t|^2 + v0^2) plus
    c_t delta v_t, F_n = fk - cn (v . n) >= 0 at this velocity. Its Jacobian d/dv (N s/m) into J."""
    mu = par[P_MU]; vs2 = par[P_V0] * par[P_V0]
    R0 = 0.0; R1 = 0.0; R2 = 0.0
    for a in range(3):
        for b in range(3):
            J[a, b] = 0.0
    for m in range(n_load):
        n0 = pts[m, 0]; n1 = pts[m, 1]; n2 = pts[m, 2]
        fk = pts[m, 3]; cn = pts[m, 4]; ctd = pts[m, 5] * par[P_CT] * pts[m, 6]
        vn = v0 * n0 + v1 * n1 + v2 * n2
        t0 = v0 - vn * n0; t1 = v1 - vn * n1; t2 = v2 - vn * n2
        sq = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2 + vs2)
        fn = fk - cn * vn
        dfn = cn  # -dF_n/d(v . n)
        if fn < 0.0:
            fn = 0.0; dfn = 0.0
        cf = mu * fn / sq + ctd
        R0 += cn * vn * n0 + cf * t0; R1 += cn * vn * n1 + cf * t1; R2 += cn * vn * n2 + cf * t2
        # d/dv: cn n n^T + cf (I - n n^T) - mu F_n / sq^3 t t^T - mu dfn / sq t n^T
        g = mu * fn / (sq * sq * sq); h = mu * dfn / sq
        d = cn - cf
        J[0, 0] += cf + d * n0 * n0 - g * t0 * t0 - h * t0 * n0
        J[0, 1] += d * n0 * n1 - g * t0 * t1 - h * t0 * n1
        J[0, 2] += d * n0 * n2 - g * t0 * t2 - h * t0 * n2
        J[1, 0] += d * n1 * n0 - g * t1 * t0 - h * t1 * n0
        J[1, 1] += cf + d * n1 * n1 - g * t1 * t1 - h * t1 * n1
        J[1, 2] += d * n1 * n2 - g * t1 * t2 - h * t1 * n2
        J[2, 0] += d * n2 * n0 - g * t2 * t0 - h * t2 * n0
        J[2, 1] += d * n2 * n1 - g * t2 * t1 - h * t2 * n1
        J[2, 2] += cf + d * n2 * n2 - g * t2 * t2 - h * t2 * n2
    return R0, R1, R2


@njit(cache=True, inline="always", fastmath=FASTMATH)
def implicit_friction(par: Arr, pts: Arr, n_load: int, mp: float, dt: float, b0: float, b1: float, b2: float,
                      x0: float, x1: float, x2: float, J: Arr) -> tuple[float, float, float, float, float, float]:
    """Backward Euler for a footpad's velocity with the soil's damping and friction taken at the
    END-of-step velocity: mp v' + dt D(v') = b (b = mp v + dt F_explicit, N s), D the resistance
    of `soil_damping_force`, by Newton's method from x (m/s, the solution with the friction
    coefficient frozen at the start of the step), each step halved until the residual |r| drops
    (the regularized Coulomb law bends sharply within v0 of rest, where a full Newton step can
    overshoot). Returns v' (m/s) and the soil resistance (b - mp v') / dt (N): the force that
    changed the pad's momentum, D(v') once converged, so the work ledger stays exact."""
    R0, R1, R2 = soil_damping_force(par, pts, n_load, x0, x1, x2, J)
    r0 = mp * x0 + dt * R0 - b0; r1 = mp * x1 + dt * R1 - b1; r2 = mp * x2 + dt * R2 - b2
    nr = r0 * r0 + r1 * r1 + r2 * r2
    for _it in range(20):
        d0, d1, d2 = solve3(mp, dt, J, -r0, -r1, -r2)
        lam = 1.0
        for _ls in range(10):
            y0 = x0 + lam * d0; y1 = x1 + lam * d1; y2 = x2 + lam * d2
            R0, R1, R2 = soil_damping_force(par, pts, n_load, y0, y1, y2, J)
            q0 = mp * y0 + dt * R0 - b0; q1 = mp * y1 + dt * R1 - b1; q2 = mp * y2 + dt * R2 - b2
            nq = q0 * q0 + q1 * q1 + q2 * q2
            if nq < nr:
                break
            lam *= 0.5
        step = lam * (abs(d0) + abs(d1) + abs(d2))
        x0 = y0; x1 = y1; x2 = y2; r0 = q0; r1 = q1; r2 = q2; nr = nq
        if step < 1e-10:
            break
    return x0, x1, x2, (b0 - mp * x0) / dt, (b1 - mp * x1) / dt, (b2 - mp * x2) / dt


@njit(cache=True, inline="always", fastmath=FASTMATH)
def solve4_spd(A: Arr, b: Arr) -> None:
    """Solve A x = b for a symmetric positive definite 4 x 4 A (Cholesky, in place in b)."""
    l00 = math.sqrt(A[0, 0])
    l10 = A[1, 0] / l00; l20 = A[2, 0] / l00; l30 = A[3, 0] / l00
    l11 = math.sqrt(A[1, 1] - l10 * l10)
    l21 = (A[2, 1] - l20 * l10) / l11; l31 = (A[3, 1] - l30 * l10) / l11
    l22 = math.sqrt(A[2, 2] - l20 * l20 - l21 * l21)
    l32 = (A[3, 2] - l30 * l20 - l31 * l21) / l22
    l33 = math.sqrt(A[3, 3] - l30 * l30 - l31 * l31 - l32 * l32)
    y0 = b[0] / l00
    y1 = (b[1] - l10 * y0) / l11
    y2 = (b[2] - l20 * y0 - l21 * y1) / l22
    y3 = (b[3] - l30 * y0 - l31 * y1 - l32 * y2) / l33
    b[3] = y3 / l33
    b[2] = (y2 - l32 * b[3]) / l22
    b[1] = (y1 - l21 * b[2] - l31 * b[3]) / l11
    b[0] = (y0 - l10 * b[1] - l20 * b[2] - l30 * b[3]) / l00
