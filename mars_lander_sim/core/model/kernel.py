"""The compiled physics step (numba): forces of Sections 3.2-3.5 and a semi-implicit stepper.

One call advances every sample of a batch by `n_steps` physics steps of `dt`; samples never
interact, so a sample gives bit-identical numbers alone or inside any batch.

Per step and sample (all SI; world W = ENU, body B, see mars_lander_sim.common.frames):
- secondary struts (Eq. 1): one-way plastic cushion. Compression D = L0 - L; on the loading
  branch (D >= D_max) the force is F_S(D) and D_max = D; below it the strut unloads elastically
  along the initial slope k_s, F = max(0, F_S(D_max) - k_s (D_max - D)); no force in extension
  within the crushed length, no spring-back of the crush D_max (the stroke D_S we report), and
  a stiff end stop (slope k_s) against extension beyond the original length (D < 0), the
  telescope's end, without which an unloaded gear would be a free mechanism;
- buffer rod (Section 3.3): pseudo-rigid body, revolute angle alpha_E with the elastic-plastic
  moment M = k_e (alpha - alpha_p) bounded by the curve M_E(alpha) (forward) and by
  -f M_E(first point) (reverse), and the prismatic shift S_E(alpha_E) of the tip;
- primary strut: a stiff bar (a numerical stand-in for the rigid strut) from the rod tip to
  the footpad;
- footpad-soil contact (Eq. 2) at the disc's sample points: F_n = K delta^eps + C_n s(delta)
  delta_dot (s ramps 0 -> 1 over the ramp depth, IMPACT-style; F_n >= 0), F_t = mu F_n
  v_t / sqrt(|v_t|^2 + v0^2) + c_t delta v_t against the local normal;
- main engine along the body axis, shutdown at first contact after a delay, linear tail-off;
- attitude thrusters: given thrusts (N) along their directions at their positions.
Time stepping: semi-implicit (symplectic) Euler; contact damping and friction, which are far
too stiff for an explicit step on a 4 kg footpad (C_n dt / m ~ 9 at dt = 1e-4 s), are taken
implicitly in the footpad velocity (a 3x3 linear solve per pad).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# indices into the scalar parameter vector `par`
P_DT, P_G, P_MB, P_MP, P_IX, P_IY, P_IZ, P_J, P_KP, P_CP, P_K, P_EPS, P_MU, P_CN, P_CT, \
    P_RAMP, P_V0, P_KS, P_CS, P_KR, P_REV, P_L2, P_T0, P_DELAY, P_TAIL, P_WIN, P_TIPCOS, \
    P_REST_V, P_REST_T, P_STOP_REST, P_STRUT_XMAX, P_ROD_XMAX, P_EAX, P_EAY, P_EAZ, P_THR_ON, \
    P_STRUT_RIGID, P_ROD_RIGID, P_CROD, P_DT_FINE, P_FINE_WIN, P_PEN_MAX = range(42)
N_PAR = 42

# columns of the work ledger (J): into secondary struts, primary struts, buffer rods, soil;
# done by the main engine, the thrusters, the extensions
W_STRUT, W_PRIMARY, W_ROD, W_SOIL, W_ENGINE, W_THRUSTERS, W_EXT = range(7)

#: fast-math flags without nnan/ninf, so the divergence checks stay
FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}

# bits of out_flag
FLAG_OUT_OF_PATCH, FLAG_RUNAWAY = 1, 2

# status flags
ST_RUNNING, ST_REST, ST_TIPPED, ST_DIVERGED = 0, 1, 2, 3


@njit(cache=True, inline="always")
def _table(tab: np.ndarray, xmax: float, x: float) -> float:
    """Linear lookup in a uniform table on [0, xmax], linear extrapolation beyond."""
    n = tab.shape[0] - 1
    if x <= 0.0:
        return tab[0] + (tab[1] - tab[0]) * (x / xmax * n)
    u = x / xmax * n
    i = int(u)
    if i >= n:
        return tab[n] + (tab[n] - tab[n - 1]) * (u - n)
    f = u - i
    return tab[i] * (1.0 - f) + tab[i + 1] * f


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
def _rot(q: np.ndarray, R: np.ndarray) -> None:
    x, y, z, w = q[0], q[1], q[2], q[3]
    R[0, 0] = 1 - 2 * (y * y + z * z); R[0, 1] = 2 * (x * y - z * w); R[0, 2] = 2 * (x * z + y * w)
    R[1, 0] = 2 * (x * y + z * w); R[1, 1] = 1 - 2 * (x * x + z * z); R[1, 2] = 2 * (y * z - x * w)
    R[2, 0] = 2 * (x * z - y * w); R[2, 1] = 2 * (y * z + x * w); R[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _patch(H, GX, GY, org, res, x, y):
    """Bilinear height and gradient from a patch grid; clamps outside (flag returned)."""
    ny, nx = H.shape
    u = (x - org[0]) / res
    v = (y - org[1]) / res
    out = 0
    if u < 0.0:
        u = 0.0; out = 1
    elif u > nx - 1.000001:
        u = nx - 1.000001; out = 1
    if v < 0.0:
        v = 0.0; out = 1
    elif v > ny - 1.000001:
        v = ny - 1.000001; out = 1
    i = int(u); j = int(v)
    fu = u - i; fv = v - j
    w00 = (1 - fu) * (1 - fv); w10 = fu * (1 - fv); w01 = (1 - fu) * fv; w11 = fu * fv
    h = w00 * H[j, i] + w10 * H[j, i + 1] + w01 * H[j + 1, i] + w11 * H[j + 1, i + 1]
    gx = w00 * GX[j, i] + w10 * GX[j, i + 1] + w01 * GX[j + 1, i] + w11 * GX[j + 1, i + 1]
    gy = w00 * GY[j, i] + w10 * GY[j, i + 1] + w01 * GY[j + 1, i] + w11 * GY[j + 1, i + 1]
    return h, gx, gy, out


@njit(cache=True, fastmath=FASTMATH)
def advance(n_int, t0, out_dt, par, strut_tab, rod_tab, shift_tab,
            e_r, rod_pivot, sec_attach, prim_len0, sec_len0, disc_off, disc_w, thr_pos, thr_dir,
            H, GX, GY, org, res,
            r, v, q, w, p, pv, al, ald, alp, dmax, t_contact, status, rest_clock, out_flag,
            thrust, ext_F, ext_M, ext_pad, ext_strut, ext_engine, work,
            rec_start, o_pos, o_quat, o_vel, o_omega, o_acc, o_stroke, o_alpha, o_shift,
            o_pad, o_padF, o_engine, o_thrust, o_contact):
    """Advance all samples by n_int output intervals of out_dt; record each from index rec_start.

    Each interval is integrated with the fine step par[P_DT_FINE] until par[P_FINE_WIN] s after
    the sample's first contact (the impact), with par[P_DT] afterwards.

    Returns the number of records written. Arrays are modified in place (state and outputs).
    """
    N = r.shape[0]
    P = disc_off.shape[0]
    g = par[P_G]
    mb = par[P_MB]; mp = par[P_MP]
    Ib = np.array([par[P_IX], par[P_IY], par[P_IZ]])
    n_rec = 0
    thr_applied = False
    R = np.empty((3, 3))
    Fpad = np.zeros((4, 3))
    Ceff = np.zeros((3, 3))
    Fcon = np.zeros((4, 3))
    for n in range(N):
        n_rec = 0
        for jint in range(n_int):
            if t0 + jint * out_dt < t_contact[n] + par[P_FINE_WIN]:
                dt = par[P_DT_FINE]
            else:
                dt = par[P_DT]
            n_sub = int(out_dt / dt + 0.5)
            for sub in range(n_sub):
                t = t0 + jint * out_dt + sub * dt
                if status[n] == ST_RUNNING:
                    _rot(q[n], R)
                    Fb0 = 0.0; Fb1 = 0.0; Fb2 = -mb * g
                    Mb0 = 0.0; Mb1 = 0.0; Mb2 = 0.0  # body-frame moment
                    any_contact = False
                    for i in range(4):
                        # --- buffer rod tip E (body frame) and its velocity
                        a = al[n, i]
                        S = _table(shift_tab, par[P_ROD_XMAX], a)
                        dS = (_table(shift_tab, par[P_ROD_XMAX], a + 1e-5) - S) / 1e-5
                        ca = math.cos(a); sa = math.sin(a)
                        Lr = par[P_L2] + S
                        u2 = (ca * e_r[i, 0], ca * e_r[i, 1], sa)
                        du2 = (-sa * e_r[i, 0], -sa * e_r[i, 1], ca)
                        dE = (Lr * du2[0] + dS * u2[0], Lr * du2[1] + dS * u2[1], Lr * du2[2] + dS * u2[2])
                        Eb = (rod_pivot[i, 0] + Lr * u2[0], rod_pivot[i, 1] + Lr * u2[1], rod_pivot[i, 2] + Lr * u2[2])
                        # body-frame velocity of E relative to the body, then world
                        vrel = (dE[0] * ald[n, i], dE[1] * ald[n, i], dE[2] * ald[n, i])
                        wx = w[n, 0]; wy = w[n, 1]; wz = w[n, 2]
                        vb = (wy * Eb[2] - wz * Eb[1] + vrel[0], wz * Eb[0] - wx * Eb[2] + vrel[1], wx * Eb[1] - wy * Eb[0] + vrel[2])
                        Ew0 = r[n, 0] + R[0, 0] * Eb[0] + R[0, 1] * Eb[1] + R[0, 2] * Eb[2]
                        Ew1 = r[n, 1] + R[1, 0] * Eb[0] + R[1, 1] * Eb[1] + R[1, 2] * Eb[2]
                        Ew2 = r[n, 2] + R[2, 0] * Eb[0] + R[2, 1] * Eb[1] + R[2, 2] * Eb[2]
                        vEw0 = v[n, 0] + R[0, 0] * vb[0] + R[0, 1] * vb[1] + R[0, 2] * vb[2]
                        vEw1 = v[n, 1] + R[1, 0] * vb[0] + R[1, 1] * vb[1] + R[1, 2] * vb[2]
                        vEw2 = v[n, 2] + R[2, 0] * vb[0] + R[2, 1] * vb[1] + R[2, 2] * vb[2]
                        # --- primary strut (stiff bar E -> pad)
                        d0 = p[n, i, 0] - Ew0; d1 = p[n, i, 1] - Ew1; d2 = p[n, i, 2] - Ew2
                        L = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                        u0 = d0 / L; u1 = d1 / L; u2z = d2 / L
                        Ldot = u0 * (pv[n, i, 0] - vEw0) + u1 * (pv[n, i, 1] - vEw1) + u2z * (pv[n, i, 2] - vEw2)
                        fp = par[P_KP] * (prim_len0[i] - L) - par[P_CP] * Ldot
                        work[n, W_PRIMARY] -= dt * fp * Ldot
                        Fpad[i, 0] = fp * u0; Fpad[i, 1] = fp * u1; Fpad[i, 2] = fp * u2z - mp * g
                        # force on E (world) = -fp u ; generalized force on alpha_E
                        FEb0 = -(R[0, 0] * fp * u0 + R[1, 0] * fp * u1 + R[2, 0] * fp * u2z)
                        FEb1 = -(R[0, 1] * fp * u0 + R[1, 1] * fp * u1 + R[2, 1] * fp * u2z)
                        FEb2 = -(R[0, 2] * fp * u0 + R[1, 2] * fp * u1 + R[2, 2] * fp * u2z)
                        Qa = FEb0 * dE[0] + FEb1 * dE[1] + FEb2 * dE[2]
                        # rod elastic-plastic moment
                        Mtr = par[P_KR] * (a - alp[n, i])
                        Mfw = _table(rod_tab, par[P_ROD_XMAX], a if a > 0.0 else 0.0)
                        Mrv = -par[P_REV]  # reverse yield moment, N m
                        if par[P_ROD_RIGID] > 0.5:
                            pass  # held rigid: elastic, no yield
                        elif Mtr > Mfw and a > 0.0:
                            alp[n, i] = a - Mfw / par[P_KR]
                            Mtr = Mfw
                        elif Mtr < Mrv:
                            alp[n, i] = a - Mrv / par[P_KR]
                            Mtr = Mrv
                        cr = par[P_CROD]
                        acc_a = (Qa - Mtr - cr * ald[n, i]) / par[P_J]
                        work[n, W_ROD] += dt * (Mtr + cr * ald[n, i]) * (ald[n, i] + 0.5 * dt * acc_a)
                        # the moment that accelerates the rod link is not passed on to the body:
                        # axis of alpha_E is e_r x e_z = (e_r1, -e_r0, 0) in the body frame
                        Mb0 -= par[P_J] * acc_a * e_r[i, 1]
                        Mb1 += par[P_J] * acc_a * e_r[i, 0]
                        # the body carries the rod: force F_E at E
                        Fb0 += R[0, 0] * FEb0 + R[0, 1] * FEb1 + R[0, 2] * FEb2
                        Fb1 += R[1, 0] * FEb0 + R[1, 1] * FEb1 + R[1, 2] * FEb2
                        Fb2 += R[2, 0] * FEb0 + R[2, 1] * FEb1 + R[2, 2] * FEb2
                        Mb0 += Eb[1] * FEb2 - Eb[2] * FEb1
                        Mb1 += Eb[2] * FEb0 - Eb[0] * FEb2
                        Mb2 += Eb[0] * FEb1 - Eb[1] * FEb0
                        ald[n, i] += dt * acc_a
                        # --- secondary struts (Eq. 1)
                        for j in range(2):
                            Ab0 = sec_attach[i, j, 0]; Ab1 = sec_attach[i, j, 1]; Ab2 = sec_attach[i, j, 2]
                            Aw0 = r[n, 0] + R[0, 0] * Ab0 + R[0, 1] * Ab1 + R[0, 2] * Ab2
                            Aw1 = r[n, 1] + R[1, 0] * Ab0 + R[1, 1] * Ab1 + R[1, 2] * Ab2
                            Aw2 = r[n, 2] + R[2, 0] * Ab0 + R[2, 1] * Ab1 + R[2, 2] * Ab2
                            vA0 = wy * Ab2 - wz * Ab1; vA1 = wz * Ab0 - wx * Ab2; vA2 = wx * Ab1 - wy * Ab0
                            vAw0 = v[n, 0] + R[0, 0] * vA0 + R[0, 1] * vA1 + R[0, 2] * vA2
                            vAw1 = v[n, 1] + R[1, 0] * vA0 + R[1, 1] * vA1 + R[1, 2] * vA2
                            vAw2 = v[n, 2] + R[2, 0] * vA0 + R[2, 1] * vA1 + R[2, 2] * vA2
                            s0 = p[n, i, 0] - Aw0; s1 = p[n, i, 1] - Aw1; s2 = p[n, i, 2] - Aw2
                            Ls = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
                            s0 /= Ls; s1 /= Ls; s2 /= Ls
                            Lsd = s0 * (pv[n, i, 0] - vAw0) + s1 * (pv[n, i, 1] - vAw1) + s2 * (pv[n, i, 2] - vAw2)
                            D = sec_len0[i, j] - Ls
                            if par[P_STRUT_RIGID] > 0.5:
                                fs = par[P_KS] * D  # held rigid: elastic both ways, no crush
                            elif D >= dmax[n, i, j]:
                                dmax[n, i, j] = D
                                fs = _table(strut_tab, par[P_STRUT_XMAX], D)
                            else:
                                fs = _table(strut_tab, par[P_STRUT_XMAX], dmax[n, i, j]) - par[P_KS] * (dmax[n, i, j] - D)
                            if par[P_STRUT_RIGID] > 0.5:
                                fs -= par[P_CS] * Lsd
                            elif fs > 0.0:
                                fs -= par[P_CS] * Lsd
                                if fs < 0.0:
                                    fs = 0.0
                            elif D < 0.0:
                                # extension stop at the strut's original length (telescope end)
                                fs = par[P_KS] * D - par[P_CS] * Lsd
                                if fs > 0.0:
                                    fs = 0.0
                            else:
                                fs = 0.0
                            fs += ext_strut[n, i, j]
                            work[n, W_STRUT] -= dt * fs * Lsd
                            Fpad[i, 0] += fs * s0; Fpad[i, 1] += fs * s1; Fpad[i, 2] += fs * s2
                            Fb0 -= fs * s0; Fb1 -= fs * s1; Fb2 -= fs * s2
                            # moment in body frame: A_b x (R^T (-fs s))
                            fb0 = -(R[0, 0] * s0 + R[1, 0] * s1 + R[2, 0] * s2) * fs
                            fb1 = -(R[0, 1] * s0 + R[1, 1] * s1 + R[2, 1] * s2) * fs
                            fb2 = -(R[0, 2] * s0 + R[1, 2] * s1 + R[2, 2] * s2) * fs
                            Mb0 += Ab1 * fb2 - Ab2 * fb1
                            Mb1 += Ab2 * fb0 - Ab0 * fb2
                            Mb2 += Ab0 * fb1 - Ab1 * fb0
                        for k in range(3):
                            Fpad[i, k] += ext_pad[n, i, k]
                        # --- footpad-soil contact (Eq. 2) at the disc points, implicit damping
                        # pad axis along the primary strut (the pad is rigidly joined to it)
                        ax0 = -u0; ax1 = -u1; ax2 = -u2z
                        er0 = R[0, 0] * e_r[i, 0] + R[0, 1] * e_r[i, 1]
                        er1 = R[1, 0] * e_r[i, 0] + R[1, 1] * e_r[i, 1]
                        er2 = R[2, 0] * e_r[i, 0] + R[2, 1] * e_r[i, 1]
                        dd = er0 * ax0 + er1 * ax1 + er2 * ax2
                        a0 = er0 - dd * ax0; a1 = er1 - dd * ax1; a2 = er2 - dd * ax2
                        na = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
                        a0 /= na; a1 /= na; a2 /= na
                        b0 = ax1 * a2 - ax2 * a1; b1 = ax2 * a0 - ax0 * a2; b2 = ax0 * a1 - ax1 * a0
                        for k in range(3):
                            for l in range(3):
                                Ceff[k, l] = 0.0
                        Fs0 = 0.0; Fs1 = 0.0; Fs2 = 0.0
                        vx_ = pv[n, i, 0]; vy_ = pv[n, i, 1]; vz_ = pv[n, i, 2]
                        for m in range(P):
                            ox = disc_off[m, 0]; oy = disc_off[m, 1]
                            x = p[n, i, 0] + ox * a0 + oy * b0
                            y = p[n, i, 1] + ox * a1 + oy * b1
                            z = p[n, i, 2] + ox * a2 + oy * b2
                            h, gx, gy, fl = _patch(H[n, i], GX[n, i], GY[n, i], org[n, i], res, x, y)
                            if fl:
                                out_flag[n] |= FLAG_OUT_OF_PATCH
                            gap = z - h
                            if gap >= 0.0:
                                continue
                            nn = 1.0 / math.sqrt(1.0 + gx * gx + gy * gy)
                            n0 = -gx * nn; n1 = -gy * nn; n2 = nn
                            delta = -gap * n2
                            if delta > par[P_PEN_MAX]:
                                out_flag[n] |= FLAG_RUNAWAY  # the state is no longer physical
                                status[n] = ST_DIVERGED
                            any_contact = True
                            wm = disc_w[m]
                            vn = vx_ * n0 + vy_ * n1 + vz_ * n2
                            fk = wm * par[P_K] * delta ** par[P_EPS]
                            sr = delta / par[P_RAMP]
                            sramp = 1.0 if sr >= 1.0 else sr * sr * (3.0 - 2.0 * sr)
                            cn = wm * par[P_CN] * sramp
                            fn_old = fk - cn * vn
                            if fn_old <= 0.0:
                                cn = 0.0
                                fn_old = 0.0
                                if fk <= 0.0:
                                    continue
                            # tangential
                            vt0 = vx_ - vn * n0; vt1 = vy_ - vn * n1; vt2 = vz_ - vn * n2
                            vt = math.sqrt(vt0 * vt0 + vt1 * vt1 + vt2 * vt2)
                            cf = par[P_MU] * fn_old / math.sqrt(vt * vt + par[P_V0] * par[P_V0]) + wm * par[P_CT] * delta
                            nv = (n0, n1, n2)
                            for k in range(3):
                                for l in range(3):
                                    dkl = 1.0 if k == l else 0.0
                                    Ceff[k, l] += cn * nv[k] * nv[l] + cf * (dkl - nv[k] * nv[l])
                            Fs0 += fk * n0; Fs1 += fk * n1; Fs2 += fk * n2
                        # implicit velocity update: (m I + dt C) v' = m v + dt F
                        b_0 = mp * vx_ + dt * (Fpad[i, 0] + Fs0)
                        b_1 = mp * vy_ + dt * (Fpad[i, 1] + Fs1)
                        b_2 = mp * vz_ + dt * (Fpad[i, 2] + Fs2)
                        A00 = mp + dt * Ceff[0, 0]; A01 = dt * Ceff[0, 1]; A02 = dt * Ceff[0, 2]
                        A10 = dt * Ceff[1, 0]; A11 = mp + dt * Ceff[1, 1]; A12 = dt * Ceff[1, 2]
                        A20 = dt * Ceff[2, 0]; A21 = dt * Ceff[2, 1]; A22 = mp + dt * Ceff[2, 2]
                        det = A00 * (A11 * A22 - A12 * A21) - A01 * (A10 * A22 - A12 * A20) + A02 * (A10 * A21 - A11 * A20)
                        nv0 = (b_0 * (A11 * A22 - A12 * A21) - A01 * (b_1 * A22 - A12 * b_2) + A02 * (b_1 * A21 - A11 * b_2)) / det
                        nv1 = (A00 * (b_1 * A22 - A12 * b_2) - b_0 * (A10 * A22 - A12 * A20) + A02 * (A10 * b_2 - b_1 * A20)) / det
                        nv2 = (A00 * (A11 * b_2 - b_1 * A21) - A01 * (A10 * b_2 - b_1 * A20) + b_0 * (A10 * A21 - A11 * A20)) / det
                        Fcon[i, 0] = Fs0 - (Ceff[0, 0] * nv0 + Ceff[0, 1] * nv1 + Ceff[0, 2] * nv2)
                        Fcon[i, 1] = Fs1 - (Ceff[1, 0] * nv0 + Ceff[1, 1] * nv1 + Ceff[1, 2] * nv2)
                        Fcon[i, 2] = Fs2 - (Ceff[2, 0] * nv0 + Ceff[2, 1] * nv1 + Ceff[2, 2] * nv2)
                        pv[n, i, 0] = nv0; pv[n, i, 1] = nv1; pv[n, i, 2] = nv2
                        # work with the step's mean velocity, so the ledger matches the kinetic energy change
                        mv0 = 0.5 * (nv0 + vx_); mv1 = 0.5 * (nv1 + vy_); mv2 = 0.5 * (nv2 + vz_)
                        work[n, W_SOIL] -= dt * (Fcon[i, 0] * mv0 + Fcon[i, 1] * mv1 + Fcon[i, 2] * mv2)
                        work[n, W_EXT] += dt * (ext_pad[n, i, 0] * mv0 + ext_pad[n, i, 1] * mv1 + ext_pad[n, i, 2] * mv2)
                        # the rod angle integrates after its velocity update (symplectic)
                        al[n, i] += dt * ald[n, i]
                    # --- main engine and thrusters
                    if any_contact and t_contact[n] > 1e300:
                        t_contact[n] = t
                    if ext_engine[n] == ext_engine[n]:  # not NaN: an extension sets the thrust
                        Te = ext_engine[n]
                    else:
                        Te = engine_thrust(t, t_contact[n], par[P_T0], par[P_DELAY], par[P_TAIL])
                    eax = (par[P_EAX], par[P_EAY], par[P_EAZ])
                    Fe0 = Te * (R[0, 0] * eax[0] + R[0, 1] * eax[1] + R[0, 2] * eax[2])
                    Fe1 = Te * (R[1, 0] * eax[0] + R[1, 1] * eax[1] + R[1, 2] * eax[2])
                    Fe2 = Te * (R[2, 0] * eax[0] + R[2, 1] * eax[1] + R[2, 2] * eax[2])
                    Fb0 += Fe0; Fb1 += Fe1; Fb2 += Fe2
                    Ft0 = 0.0; Ft1 = 0.0; Ft2 = 0.0; Mt0 = 0.0; Mt1 = 0.0; Mt2 = 0.0
                    t_off = t_contact[n] + par[P_DELAY] + par[P_TAIL]
                    window = par[P_THR_ON] > 0.5 and t >= t_off and t < t_off + par[P_WIN]
                    thr_applied = window
                    if window:
                        for k in range(10):
                            f = thrust[n, k]
                            if f <= 0.0:
                                continue
                            fx = f * thr_dir[k, 0]; fy = f * thr_dir[k, 1]; fz = f * thr_dir[k, 2]
                            Ft0 += R[0, 0] * fx + R[0, 1] * fy + R[0, 2] * fz
                            Ft1 += R[1, 0] * fx + R[1, 1] * fy + R[1, 2] * fz
                            Ft2 += R[2, 0] * fx + R[2, 1] * fy + R[2, 2] * fz
                            Mt0 += thr_pos[k, 1] * fz - thr_pos[k, 2] * fy
                            Mt1 += thr_pos[k, 2] * fx - thr_pos[k, 0] * fz
                            Mt2 += thr_pos[k, 0] * fy - thr_pos[k, 1] * fx
                    Fb0 += Ft0; Fb1 += Ft1; Fb2 += Ft2
                    Mb0 += Mt0; Mb1 += Mt1; Mb2 += Mt2
                    Fb0 += ext_F[n, 0]; Fb1 += ext_F[n, 1]; Fb2 += ext_F[n, 2]
                    Mb0 += ext_M[n, 0]; Mb1 += ext_M[n, 1]; Mb2 += ext_M[n, 2]
                    # --- rigid body (symplectic Euler; Euler's equations in the body frame)
                    acc0 = Fb0 / mb; acc1 = Fb1 / mb; acc2 = Fb2 / mb
                    vo0 = v[n, 0]; vo1 = v[n, 1]; vo2 = v[n, 2]
                    v[n, 0] += dt * acc0; v[n, 1] += dt * acc1; v[n, 2] += dt * acc2
                    wx = w[n, 0]; wy = w[n, 1]; wz = w[n, 2]
                    w[n, 0] += dt * (Mb0 - (Ib[2] - Ib[1]) * wy * wz) / Ib[0]
                    w[n, 1] += dt * (Mb1 - (Ib[0] - Ib[2]) * wz * wx) / Ib[1]
                    w[n, 2] += dt * (Mb2 - (Ib[1] - Ib[0]) * wx * wy) / Ib[2]
                    for k in range(3):
                        r[n, k] += dt * v[n, k]
                    mv0 = 0.5 * (vo0 + v[n, 0]); mv1 = 0.5 * (vo1 + v[n, 1]); mv2 = 0.5 * (vo2 + v[n, 2])
                    mw0 = 0.5 * (wx + w[n, 0]); mw1 = 0.5 * (wy + w[n, 1]); mw2 = 0.5 * (wz + w[n, 2])
                    work[n, W_ENGINE] += dt * (Fe0 * mv0 + Fe1 * mv1 + Fe2 * mv2)
                    work[n, W_THRUSTERS] += dt * (Ft0 * mv0 + Ft1 * mv1 + Ft2 * mv2 + Mt0 * mw0 + Mt1 * mw1 + Mt2 * mw2)
                    work[n, W_EXT] += dt * (ext_F[n, 0] * mv0 + ext_F[n, 1] * mv1 + ext_F[n, 2] * mv2
                                            + ext_M[n, 0] * mw0 + ext_M[n, 1] * mw1 + ext_M[n, 2] * mw2)
                    # quaternion: q <- q * exp(w dt / 2)
                    wx = w[n, 0]; wy = w[n, 1]; wz = w[n, 2]
                    wn = math.sqrt(wx * wx + wy * wy + wz * wz)
                    if wn > 0.0:
                        ha = 0.5 * wn * dt
                        sh = math.sin(ha) / wn
                        dx = wx * sh; dy = wy * sh; dz = wz * sh; dw = math.cos(ha)
                        x_, y_, z_, w_ = q[n, 0], q[n, 1], q[n, 2], q[n, 3]
                        q[n, 0] = w_ * dx + x_ * dw + y_ * dz - z_ * dy
                        q[n, 1] = w_ * dy - x_ * dz + y_ * dw + z_ * dx
                        q[n, 2] = w_ * dz + x_ * dy - y_ * dx + z_ * dw
                        q[n, 3] = w_ * dw - x_ * dx - y_ * dy - z_ * dz
                        qn = math.sqrt(q[n, 0] ** 2 + q[n, 1] ** 2 + q[n, 2] ** 2 + q[n, 3] ** 2)
                        for k in range(4):
                            q[n, k] /= qn
                    for i in range(4):
                        for k in range(3):
                            p[n, i, k] += dt * pv[n, i, k]
                    # --- status: diverged, tipped, at rest
                    bad = not (math.isfinite(r[n, 2]) and math.isfinite(w[n, 0]) and math.isfinite(q[n, 3]))
                    if bad:
                        status[n] = ST_DIVERGED
                    else:
                        cz = 1.0 - 2.0 * (q[n, 0] ** 2 + q[n, 1] ** 2)  # body z . world z
                        if cz < par[P_TIPCOS]:
                            status[n] = ST_TIPPED
                        elif t > t_off + par[P_WIN]:
                            sp = math.sqrt(v[n, 0] ** 2 + v[n, 1] ** 2 + v[n, 2] ** 2)
                            om = math.sqrt(w[n, 0] ** 2 + w[n, 1] ** 2 + w[n, 2] ** 2)
                            if sp < par[P_REST_V] and om < par[P_REST_V]:
                                rest_clock[n] += dt
                            else:
                                rest_clock[n] = 0.0
                            if rest_clock[n] >= par[P_REST_T] and par[P_STOP_REST] > 0.5:
                                status[n] = ST_REST
                    o_acc_now0 = acc0; o_acc_now1 = acc1; o_acc_now2 = acc2
                    o_eng_now = Te
                else:
                    o_acc_now0 = 0.0; o_acc_now1 = 0.0; o_acc_now2 = 0.0
                    o_eng_now = 0.0
                    thr_applied = False
                    for i in range(4):
                        for k in range(3):
                            Fcon[i, k] = 0.0
            # --- record at the end of the interval (the state at t0 + (jint + 1) out_dt)
            k_o = rec_start + n_rec
            if k_o < o_pos.shape[1]:
                for k in range(3):
                    o_pos[n, k_o, k] = r[n, k]; o_vel[n, k_o, k] = v[n, k]; o_omega[n, k_o, k] = w[n, k]
                o_acc[n, k_o, 0] = o_acc_now0; o_acc[n, k_o, 1] = o_acc_now1; o_acc[n, k_o, 2] = o_acc_now2
                for k in range(4):
                    o_quat[n, k_o, k] = q[n, k]
                for i in range(4):
                    o_stroke[n, k_o, i, 0] = dmax[n, i, 0]; o_stroke[n, k_o, i, 1] = dmax[n, i, 1]
                    o_alpha[n, k_o, i] = al[n, i]
                    o_shift[n, k_o, i] = _table(shift_tab, par[P_ROD_XMAX], al[n, i])
                    for k in range(3):
                        o_pad[n, k_o, i, k] = p[n, i, k]; o_padF[n, k_o, i, k] = Fcon[i, k]
                o_engine[n, k_o] = o_eng_now
                for k in range(10):
                    o_thrust[n, k_o, k] = thrust[n, k] if thr_applied else 0.0
                o_contact[n, k_o] = t_contact[n]
            n_rec += 1
    return n_rec
