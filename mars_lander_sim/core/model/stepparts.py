"""Pieces of `kernel.advance`'s step that are not forces (moved out of kernel.py unchanged in
session 10): the stiff-implicit / explicit gear's bar and strut work for the energy ledger, the
attitude drift, and the repeated record inside a settled step; and (session 11) the hinge's and the
struts' laws with their branch, for sdirk2w's return mapping (`kick.w_gear`)."""

# ruff: noqa: E702  (short component updates on one line, as in kernel.py and forces.py)
from __future__ import annotations

import math
from typing import Any

import numpy.typing as npt
from numba import njit

from mars_lander_sim.core.model.forces import W_PRIMARY, W_STRUT, rod_moment, secondary_strut
from mars_lander_sim.core.model.patch import FASTMATH

Arr = npt.NDArray[Any]


@njit(cache=True, inline="always", fastmath=FASTMATH)
def ledger_bar_struts(dt: float, R: Arr, G: Arr, mv0: float, mv1: float, mv2: float, mw0: float, mw1: float,
                       mw2: float, pv_new: Arr, n: int, pv_old: Arr, sec_attach: Arr, work: Arr) -> None:
    """Work (J) into the primary bars and the struts over a stiff-implicit step, with the mean
    velocities of the step (the body's and the pads'), so it matches the kinetic energy change;
    pv_new (N, 4, 3) and work (N, 7): sample n's rows, indexed in place (no array views)."""
    for i in range(4):
        pm0 = 0.5 * (pv_new[n, i, 0] + pv_old[i, 0]); pm1 = 0.5 * (pv_new[n, i, 1] + pv_old[i, 1])
        pm2 = 0.5 * (pv_new[n, i, 2] + pv_old[i, 2])
        Eb0 = G[i, 4]; Eb1 = G[i, 5]; Eb2 = G[i, 6]; am = G[i, 7]
        vb0 = mw1 * Eb2 - mw2 * Eb1 + G[i, 16] * am
        vb1 = mw2 * Eb0 - mw0 * Eb2 + G[i, 17] * am
        vb2 = mw0 * Eb1 - mw1 * Eb0 + G[i, 18] * am
        vE0 = mv0 + R[0, 0] * vb0 + R[0, 1] * vb1 + R[0, 2] * vb2
        vE1 = mv1 + R[1, 0] * vb0 + R[1, 1] * vb1 + R[1, 2] * vb2
        vE2 = mv2 + R[2, 0] * vb0 + R[2, 1] * vb1 + R[2, 2] * vb2
        work[n, W_PRIMARY] -= dt * G[i, 0] * (G[i, 1] * (pm0 - vE0) + G[i, 2] * (pm1 - vE1) + G[i, 3] * (pm2 - vE2))
        for j in range(2):
            Ab0 = sec_attach[i, j, 0]; Ab1 = sec_attach[i, j, 1]; Ab2 = sec_attach[i, j, 2]
            va0 = mw1 * Ab2 - mw2 * Ab1; va1 = mw2 * Ab0 - mw0 * Ab2; va2 = mw0 * Ab1 - mw1 * Ab0
            vA0 = mv0 + R[0, 0] * va0 + R[0, 1] * va1 + R[0, 2] * va2
            vA1 = mv1 + R[1, 0] * va0 + R[1, 1] * va1 + R[1, 2] * va2
            vA2 = mv2 + R[2, 0] * va0 + R[2, 1] * va1 + R[2, 2] * va2
            k = 10 + 3 * j
            work[n, W_STRUT] -= dt * G[i, 8 + j] * (G[i, k] * (pm0 - vA0) + G[i, k + 1] * (pm1 - vA1)
                                                   + G[i, k + 2] * (pm2 - vA2))


@njit(cache=True, inline="always", fastmath=FASTMATH)
def quat_drift(q: Arr, n: int, wx: float, wy: float, wz: float, h: float) -> None:
    """q[n] <- q[n] * exp(w h / 2), renormalised: the attitude drift by the body rate w (rad/s,
    body frame) over h (s)."""
    wn = math.sqrt(wx * wx + wy * wy + wz * wz)
    if wn > 0.0:
        ha = 0.5 * wn * h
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


@njit(cache=True, inline="always")
def repeat_record(k: int, n: int, o_pos: Arr, o_quat: Arr, o_vel: Arr, o_omega: Arr, o_acc: Arr, o_stroke: Arr,
                   o_alpha: Arr, o_shift: Arr, o_pad: Arr, o_padF: Arr, o_engine: Arr, o_thrust: Arr,
                   o_contact: Arr) -> None:
    """Output instant k of sample n = instant k - 1 (inside a settled step: its end state)."""
    o_pos[n, k] = o_pos[n, k - 1]; o_quat[n, k] = o_quat[n, k - 1]; o_vel[n, k] = o_vel[n, k - 1]
    o_omega[n, k] = o_omega[n, k - 1]; o_acc[n, k] = o_acc[n, k - 1]; o_stroke[n, k] = o_stroke[n, k - 1]
    o_alpha[n, k] = o_alpha[n, k - 1]; o_shift[n, k] = o_shift[n, k - 1]; o_pad[n, k] = o_pad[n, k - 1]
    o_padF[n, k] = o_padF[n, k - 1]; o_engine[n, k] = o_engine[n, k - 1]; o_thrust[n, k] = o_thrust[n, k - 1]
    o_contact[n, k] = o_contact[n, k - 1]


# --- sdirk2w's return mapping (session 11): the hinge's and the struts' laws at a stage's point, with
# the branch each is on, so that a stage that leaves the branch of its linearisation is re-solved on
# the branch it reaches (kick.w_gear)

#: branches of the rod hinge (`rod_law`): elastic, forward yield on M_E, reverse yield, forward on the k_r a bound
ROD_ELASTIC, ROD_YIELD, ROD_REVERSE, ROD_BOUND = 0, 1, 2, 3
#: branches of a secondary strut (`strut_law`): elastic (unloading / reloading), crushing on F_S, bottomed
#: out on the end stop, no force (slack, or its damping would pull), extension stop, held rigid
ST_ELASTIC, ST_CRUSH, ST_STOP, ST_FREE, ST_EXTEND, ST_RIGID = 0, 1, 2, 3, 4, 5


@njit(cache=True, inline="always", fastmath=FASTMATH)
def rod_law(a: float, alp0: float, kr: float, rev: float, rigid: bool, rod_tab: Arr, xmax: float,
            ku: float) -> tuple[float, float, float, int]:
    """The hinge law `forces.rod_moment` (Section 3.3, Fig. 5-6) at link angle a (rad) from the
    start-of-step plastic angle alp0 (rad): the moment M (N m), its tangent dM/da (N m/rad), the
    new plastic angle (rad) and the branch (ROD_*)."""
    M, alp, k = rod_moment(a, alp0, kr, rev, rigid, rod_tab, xmax, ku)
    br = ROD_ELASTIC
    if alp != alp0:
        if M < 0.0:
            br = ROD_REVERSE
        elif (ku if ku > 0.0 else kr) > kr and k == kr:
            br = ROD_BOUND
        else:
            br = ROD_YIELD
    return M, k, alp, br


@njit(cache=True, inline="always", fastmath=FASTMATH)
def strut_law(D: float, dmax0: float, Lsd: float, ext: float, ks: float, cs: float, rigid: bool, strut_tab: Arr,
              xmax: float, stop_k: float, ku: float) -> tuple[float, float, float, float, int]:
    """The strut law `forces.secondary_strut` (Eq. 1) at compression D (m) and length rate Lsd (m/s)
    from the start-of-step crush dmax0 (m): the force fs (N, with the extension force ext), the
    tangent dfs/dD (N/m), the damping in use (N s/m), the new crush (m) and the branch (ST_*),
    decided by the same tests as secondary_strut's."""
    fs, dm, kt, ct = secondary_strut(D, dmax0, Lsd, ext, ks, cs, rigid, strut_tab, xmax, stop_k, ku)
    if rigid:
        br = ST_RIGID
    elif kt == 0.0 and ct == 0.0:
        br = ST_FREE
    elif stop_k > 0.0 and D > xmax:
        br = ST_STOP
    elif D < 0.0 and D < dmax0:
        br = ST_EXTEND
    elif D >= dmax0:
        br = ST_CRUSH
    else:
        br = ST_ELASTIC
    return fs, kt, ct, dm, br
