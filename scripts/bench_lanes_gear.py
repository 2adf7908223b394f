#!/usr/bin/env python3
"""Lanes of samples, measured on the gear: the four gears' rod tip, primary strut, rod hinge and
secondary struts (Section 3.3, Eq. 1) one sample at a time against L samples in lockstep
(issue 13; docs/performance.md, "Lanes of samples, measured (session 8)").

The snapshots are bench_lanes.py's (`--save`): each footpad row carries its sample's whole
state; one row per sample snapshot is used. Forms, timed interleaved (best of --rounds, each
sample repeated --reps times in a row):
  scalar   `kernel.advance`'s gear loop up to the contact disc, calling the project's own
           rod_tip, primary_strut, rod_moment and secondary_strut, compiled with its flags;
  scalar-np the same compiled with error_model="numpy";
  lanes-L  the same algebra over L samples (structure of arrays, every branch a select,
           error_model="numpy", noalias as in bench_lanes.py; the table lookups as selects of
           the clamped segment; lanes-1 is that code one sample at a time, which separates the
           rewrite's own gain from the lanes', cos / sin in a scalar pass before the packed loop: this numba has no SVML).
Checked: every output of every gear equal to the scalar form to rounding (column-relative 1e-9).

    python scripts/bench_lanes_gear.py SNAP.npz [--rounds 7] [--reps 20] [--zmm]
"""
# ruff: noqa: E702, E741
from __future__ import annotations

import argparse
import functools
import math
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import bench_lanes as BL  # noqa: E402  (--zmm is read there, before numba is imported)
from numba import njit  # noqa: E402

from mars_lander_sim.core.model import forces as F  # noqa: E402
from mars_lander_sim.core.model.patch import FASTMATH  # noqa: E402

Arr = Any
#: outputs per gear: pad force F0..F2 (N), fp (N), Ldot (m/s), rod moment Mtr (N m), alpha_p (rad),
#: krt (N m/rad), dmax x2 (m), kt x2 (N/m), ct x2 (N s/m), cE0..cE2 (m/rad)
N_G = 17
# offsets of the state row (bench_lanes.STATE_FIELDS)
O_R, O_V, O_Q, O_W, O_P, O_PV, O_AL, O_ALD, O_ALP, O_DM = 0, 3, 6, 10, 13, 25, 37, 41, 45, 49
N_S = 57


@njit(cache=False, fastmath=FASTMATH)
def run_scalar(par: Arr, strut_tab: Arr, rod_tab: Arr, shift_tab: Arr, e_r: Arr, rod_pivot: Arr, sec_attach: Arr,
               prim_len0: Arr, sec_len0: Arr, S: Arr, Q: Arr, reps: int, out: Arr) -> None:
    """advance's gear algebra (no ledger, no step rules) on every state row S[m] (quaternion Q[m])."""
    kp = par[F.P_KP]; cp = par[F.P_CP]; ks = par[F.P_KS]; cs = par[F.P_CS]; kr = par[F.P_KR]; mp = par[F.P_MP]
    g = par[F.P_G]
    strut_rigid = par[F.P_STRUT_RIGID] > 0.5; rod_rigid = par[F.P_ROD_RIGID] > 0.5
    ku_s = par[F.P_STRUT_UNL] * ks; ku_r = par[F.P_ROD_UNL] * kr
    R = np.empty((3, 3))
    for m in range(S.shape[0]):
        for _ in range(reps):
            F._rot_at(Q, m, R)
            wx = S[m, O_W]; wy = S[m, O_W + 1]; wz = S[m, O_W + 2]
            for i in range(4):
                a = S[m, O_AL + i]
                Eb, dE = F.rod_tip(a, e_r, rod_pivot, i, par[F.P_L2], shift_tab, par[F.P_ROD_XMAX])
                ad = S[m, O_ALD + i]
                vb0 = wy * Eb[2] - wz * Eb[1] + dE[0] * ad
                vb1 = wz * Eb[0] - wx * Eb[2] + dE[1] * ad
                vb2 = wx * Eb[1] - wy * Eb[0] + dE[2] * ad
                Ew0 = S[m, O_R] + R[0, 0] * Eb[0] + R[0, 1] * Eb[1] + R[0, 2] * Eb[2]
                Ew1 = S[m, O_R + 1] + R[1, 0] * Eb[0] + R[1, 1] * Eb[1] + R[1, 2] * Eb[2]
                Ew2 = S[m, O_R + 2] + R[2, 0] * Eb[0] + R[2, 1] * Eb[1] + R[2, 2] * Eb[2]
                vEw0 = S[m, O_V] + R[0, 0] * vb0 + R[0, 1] * vb1 + R[0, 2] * vb2
                vEw1 = S[m, O_V + 1] + R[1, 0] * vb0 + R[1, 1] * vb1 + R[1, 2] * vb2
                vEw2 = S[m, O_V + 2] + R[2, 0] * vb0 + R[2, 1] * vb1 + R[2, 2] * vb2
                cE0 = R[0, 0] * dE[0] + R[0, 1] * dE[1] + R[0, 2] * dE[2]
                cE1 = R[1, 0] * dE[0] + R[1, 1] * dE[1] + R[1, 2] * dE[2]
                cE2 = R[2, 0] * dE[0] + R[2, 1] * dE[1] + R[2, 2] * dE[2]
                px = S[m, O_P + 3 * i]; py = S[m, O_P + 3 * i + 1]; pz = S[m, O_P + 3 * i + 2]
                vx_ = S[m, O_PV + 3 * i]; vy_ = S[m, O_PV + 3 * i + 1]; vz_ = S[m, O_PV + 3 * i + 2]
                fp, u0, u1, u2z, Ldot = F.primary_strut(kp, cp, prim_len0[i], px - Ew0, py - Ew1, pz - Ew2,
                                                        vx_ - vEw0, vy_ - vEw1, vz_ - vEw2)
                Mtr, alp_new, krt = F.rod_moment(a, S[m, O_ALP + i], kr, par[F.P_REV], rod_rigid, rod_tab,
                                                 par[F.P_ROD_XMAX], ku_r)
                F0 = fp * u0; F1 = fp * u1; F2 = fp * u2z - mp * g
                for j in range(2):
                    Ab0 = sec_attach[i, j, 0]; Ab1 = sec_attach[i, j, 1]; Ab2 = sec_attach[i, j, 2]
                    Aw0 = S[m, O_R] + R[0, 0] * Ab0 + R[0, 1] * Ab1 + R[0, 2] * Ab2
                    Aw1 = S[m, O_R + 1] + R[1, 0] * Ab0 + R[1, 1] * Ab1 + R[1, 2] * Ab2
                    Aw2 = S[m, O_R + 2] + R[2, 0] * Ab0 + R[2, 1] * Ab1 + R[2, 2] * Ab2
                    vA0 = wy * Ab2 - wz * Ab1; vA1 = wz * Ab0 - wx * Ab2; vA2 = wx * Ab1 - wy * Ab0
                    vAw0 = S[m, O_V] + R[0, 0] * vA0 + R[0, 1] * vA1 + R[0, 2] * vA2
                    vAw1 = S[m, O_V + 1] + R[1, 0] * vA0 + R[1, 1] * vA1 + R[1, 2] * vA2
                    vAw2 = S[m, O_V + 2] + R[2, 0] * vA0 + R[2, 1] * vA1 + R[2, 2] * vA2
                    s0 = px - Aw0; s1 = py - Aw1; s2 = pz - Aw2
                    Ls = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
                    s0 /= Ls; s1 /= Ls; s2 /= Ls
                    Lsd = s0 * (vx_ - vAw0) + s1 * (vy_ - vAw1) + s2 * (vz_ - vAw2)
                    fs, dm, kt, ct = F.secondary_strut(sec_len0[i, j] - Ls, S[m, O_DM + 2 * i + j], Lsd, 0.0, ks, cs,
                                                       strut_rigid, strut_tab, par[F.P_STRUT_XMAX], par[F.P_STOP_K],
                                                       ku_s)
                    F0 += fs * s0; F1 += fs * s1; F2 += fs * s2
                    out[m, i, 8 + j] = dm; out[m, i, 10 + j] = kt; out[m, i, 12 + j] = ct
                out[m, i, 0] = F0; out[m, i, 1] = F1; out[m, i, 2] = F2; out[m, i, 3] = fp; out[m, i, 4] = Ldot
                out[m, i, 5] = Mtr; out[m, i, 6] = alp_new; out[m, i, 7] = krt
                out[m, i, 14] = cE0; out[m, i, 15] = cE1; out[m, i, 16] = cE2


#: the same scalar code with error_model="numpy" (no ZeroDivisionError checks): the error model's own share
run_scalar_np = njit(cache=False, fastmath=FASTMATH, error_model="numpy")(run_scalar.py_func)


@njit(cache=False, inline="always", fastmath=FASTMATH, error_model="numpy")
def _tab(tab: Arr, xmax: float, x: float) -> float:
    """forces._table without branches: the clamped segment, linear beyond the ends."""
    n = tab.shape[0] - 1
    u = x / xmax * n
    i = min(max(int(u), 0), n - 1)
    f = u - i
    return float(tab[i] * (1.0 - f) + tab[i + 1] * f)


@njit(cache=False, inline="always", fastmath=FASTMATH, error_model="numpy")
def _slp(tab: Arr, xmax: float, x: float) -> float:
    """forces._slope (already branch-free up to the clamp)."""
    n = tab.shape[0] - 1
    i = min(max(int(x / xmax * n), 0), n - 1)
    return float((tab[i + 1] - tab[i]) * n / xmax)


@functools.lru_cache(maxsize=None)
def make_lanes(L: int) -> Callable[..., None]:
    """The gear over L samples in lockstep (SoA state SL (G, N_S, L), rotation RL (G, 9, L))."""

    opts: dict[str, Any] = {"_noalias": True}  # bench_lanes._enable_noalias

    @njit(cache=False, fastmath=FASTMATH, error_model="numpy", **opts)
    def run_lanes(par: Arr, strut_tab: Arr, rod_tab: Arr, shift_tab: Arr, e_r: Arr, rod_pivot: Arr,
                  sec_attach: Arr, prim_len0: Arr, sec_len0: Arr, SL: Arr, QL: Arr, reps: int, out: Arr,
                  groups: Arr, R: Arr, o: Arr, cs2: Arr) -> None:
        kp = par[F.P_KP]; cp = par[F.P_CP]; ks = par[F.P_KS]; cs = par[F.P_CS]; kr = par[F.P_KR]
        mpg = par[F.P_MP] * par[F.P_G]; L2 = par[F.P_L2]; rxm = par[F.P_ROD_XMAX]; sxm = par[F.P_STRUT_XMAX]
        rev = par[F.P_REV]; stop_k = par[F.P_STOP_K]
        ku_s = par[F.P_STRUT_UNL] * ks; ku_r = par[F.P_ROD_UNL] * kr
        kru = ku_r if ku_r > 0.0 else kr
        kus = ku_s if ku_s > 0.0 else ks
        for g in range(groups.shape[0]):
            for _ in range(reps):
                for l in range(L):  # the rotation matrices (forces._rot)
                    x = QL[g, 0, l]; y = QL[g, 1, l]; z = QL[g, 2, l]; w = QL[g, 3, l]  # scalar last
                    R[0, l] = 1 - 2 * (y * y + z * z); R[1, l] = 2 * (x * y - z * w); R[2, l] = 2 * (x * z + y * w)
                    R[3, l] = 2 * (x * y + z * w); R[4, l] = 1 - 2 * (x * x + z * z); R[5, l] = 2 * (y * z - x * w)
                    R[6, l] = 2 * (x * z - y * w); R[7, l] = 2 * (y * z + x * w); R[8, l] = 1 - 2 * (x * x + y * y)
                for i in range(4):  # cos / sin: libm calls (no SVML), kept out of the packed loop
                    for l in range(L):
                        cs2[0, i, l] = math.cos(SL[g, O_AL + i, l]); cs2[1, i, l] = math.sin(SL[g, O_AL + i, l])
                for i in range(4):
                    for l in range(L):
                        a = SL[g, O_AL + i, l]
                        Sh = _tab(shift_tab, rxm, a)
                        dS = (_tab(shift_tab, rxm, a + 1e-5) - Sh) / 1e-5
                        ca = cs2[0, i, l]; sa = cs2[1, i, l]
                        Lr = L2 + Sh
                        e0 = e_r[i, 0]; e1 = e_r[i, 1]
                        Eb0 = rod_pivot[i, 0] + Lr * ca * e0; Eb1 = rod_pivot[i, 1] + Lr * ca * e1
                        Eb2 = rod_pivot[i, 2] + Lr * sa
                        dE0 = Lr * (-sa * e0) + dS * (ca * e0); dE1 = Lr * (-sa * e1) + dS * (ca * e1)
                        dE2 = Lr * ca + dS * sa
                        wx = SL[g, O_W, l]; wy = SL[g, O_W + 1, l]; wz = SL[g, O_W + 2, l]
                        ad = SL[g, O_ALD + i, l]
                        vb0 = wy * Eb2 - wz * Eb1 + dE0 * ad
                        vb1 = wz * Eb0 - wx * Eb2 + dE1 * ad
                        vb2 = wx * Eb1 - wy * Eb0 + dE2 * ad
                        R0 = R[0, l]; R1 = R[1, l]; R2 = R[2, l]; R3 = R[3, l]; R4 = R[4, l]; R5 = R[5, l]
                        R6 = R[6, l]; R7 = R[7, l]; R8 = R[8, l]
                        r0 = SL[g, O_R, l]; r1 = SL[g, O_R + 1, l]; r2 = SL[g, O_R + 2, l]
                        v0 = SL[g, O_V, l]; v1 = SL[g, O_V + 1, l]; v2 = SL[g, O_V + 2, l]
                        Ew0 = r0 + R0 * Eb0 + R1 * Eb1 + R2 * Eb2
                        Ew1 = r1 + R3 * Eb0 + R4 * Eb1 + R5 * Eb2
                        Ew2 = r2 + R6 * Eb0 + R7 * Eb1 + R8 * Eb2
                        vEw0 = v0 + R0 * vb0 + R1 * vb1 + R2 * vb2
                        vEw1 = v1 + R3 * vb0 + R4 * vb1 + R5 * vb2
                        vEw2 = v2 + R6 * vb0 + R7 * vb1 + R8 * vb2
                        px = SL[g, O_P + 3 * i, l]; py = SL[g, O_P + 3 * i + 1, l]; pz = SL[g, O_P + 3 * i + 2, l]
                        vx_ = SL[g, O_PV + 3 * i, l]; vy_ = SL[g, O_PV + 3 * i + 1, l]
                        vz_ = SL[g, O_PV + 3 * i + 2, l]
                        d0 = px - Ew0; d1 = py - Ew1; d2 = pz - Ew2
                        Lp = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                        u0 = d0 / Lp; u1 = d1 / Lp; u2 = d2 / Lp
                        Ldot = u0 * (vx_ - vEw0) + u1 * (vy_ - vEw1) + u2 * (vz_ - vEw2)
                        fp = kp * (prim_len0[i] - Lp) - cp * Ldot
                        # rod_moment, every branch a select (not rigid)
                        alp = SL[g, O_ALP + i, l]
                        Mtr = kru * (a - alp)
                        Mfw = _tab(rod_tab, rxm, a if a > 0.0 else 0.0)
                        c1 = (kru > kr) & (kr * a < Mfw)
                        Mfw = kr * a if c1 else Mfw
                        kfw = kr if c1 else 0.0
                        yl = (Mtr > Mfw) & (a > 0.0)
                        yr = (~yl) & (Mtr < -rev)
                        sl = _slp(rod_tab, rxm, a)
                        M_o = Mfw if yl else (-rev if yr else Mtr)
                        alp_o = (a - Mfw / kru) if yl else ((a + rev / kru) if yr else alp)
                        k_o = (kfw if kfw > 0.0 else sl) if yl else (0.0 if yr else kru)
                        F0 = fp * u0; F1 = fp * u1; F2 = fp * u2 - mpg
                        for j in range(2):
                            Ab0 = sec_attach[i, j, 0]; Ab1 = sec_attach[i, j, 1]; Ab2 = sec_attach[i, j, 2]
                            Aw0 = r0 + R0 * Ab0 + R1 * Ab1 + R2 * Ab2
                            Aw1 = r1 + R3 * Ab0 + R4 * Ab1 + R5 * Ab2
                            Aw2 = r2 + R6 * Ab0 + R7 * Ab1 + R8 * Ab2
                            vA0 = wy * Ab2 - wz * Ab1; vA1 = wz * Ab0 - wx * Ab2; vA2 = wx * Ab1 - wy * Ab0
                            vAw0 = v0 + R0 * vA0 + R1 * vA1 + R2 * vA2
                            vAw1 = v1 + R3 * vA0 + R4 * vA1 + R5 * vA2
                            vAw2 = v2 + R6 * vA0 + R7 * vA1 + R8 * vA2
                            s0 = px - Aw0; s1 = py - Aw1; s2 = pz - Aw2
                            Ls = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
                            s0 /= Ls; s1 /= Ls; s2 /= Ls
                            Lsd = s0 * (vx_ - vAw0) + s1 * (vy_ - vAw1) + s2 * (vz_ - vAw2)
                            # secondary_strut (Eq. 1), every branch a select (not rigid)
                            D = sec_len0[i, j] - Ls
                            dmax = SL[g, O_DM + 2 * i + j, l]
                            b1 = (stop_k > 0.0) & (D > sxm)
                            b2 = (~b1) & (D >= dmax)
                            tD = _tab(strut_tab, sxm, D if b2 else (sxm if b1 else dmax))
                            fs = (tD + stop_k * (D - sxm)) if b1 else (tD if b2 else tD - kus * (dmax - D))
                            dm = sxm if b1 else (D if b2 else dmax)
                            kt = stop_k if b1 else (_slp(strut_tab, sxm, D) if b2 else kus)
                            pos = fs > 0.0
                            ext = (~pos) & (D < 0.0)
                            f1 = fs - cs * Lsd
                            f2 = ks * D - cs * Lsd
                            keep1 = pos & (f1 >= 0.0)
                            keep2 = ext & (f2 <= 0.0)
                            fs = f1 if keep1 else (f2 if keep2 else 0.0)
                            kt = kt if keep1 else (ks if keep2 else 0.0)
                            ct = cs if (keep1 | keep2) else 0.0
                            F0 += fs * s0; F1 += fs * s1; F2 += fs * s2
                            o[8 + j, i, l] = dm; o[10 + j, i, l] = kt; o[12 + j, i, l] = ct
                        o[0, i, l] = F0; o[1, i, l] = F1; o[2, i, l] = F2; o[3, i, l] = fp; o[4, i, l] = Ldot
                        o[5, i, l] = M_o; o[6, i, l] = alp_o; o[7, i, l] = k_o
                        o[14, i, l] = R0 * dE0 + R1 * dE1 + R2 * dE2
                        o[15, i, l] = R3 * dE0 + R4 * dE1 + R5 * dE2
                        o[16, i, l] = R6 * dE0 + R7 * dE1 + R8 * dE2
            for l in range(L):
                m = groups[g, l]
                for i in range(4):
                    for k in range(N_G):
                        out[m, i, k] = o[k, i, l]

    return run_lanes


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("snap", help="bench_lanes.py --save file (with the sample states)")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--reps", type=int, default=20)
    ap.add_argument("--zmm", action="store_true", help="as bench_lanes.py --zmm")
    a = ap.parse_args(argv)
    snap = dict(np.load(a.snap))
    par = snap["par"]
    if par[F.P_ROD_RIGID] > 0.5 or par[F.P_STRUT_RIGID] > 0.5:
        raise SystemExit("bench_lanes_gear: the lanes form implements the non-rigid gear only")
    keys = snap["keys"]
    rows = np.flatnonzero(keys[:, 1] == 0)  # one row per sample snapshot
    rows = rows[np.lexsort(keys[rows].T[::-1])]
    M = len(rows) - len(rows) % 8
    S = np.ascontiguousarray(snap["S"][rows[:M]])
    Q = np.ascontiguousarray(S[:, O_Q:O_Q + 4])
    tabs = tuple(np.ascontiguousarray(snap[k]) for k in ("strut_tab", "rod_tab", "shift_tab", "e_r", "rod_pivot",
                                                          "sec_attach", "prim_len0", "sec_len0"))
    forms: dict[str, Callable[[int], Arr]] = {}
    kernels: dict[str, Any] = {"scalar": run_scalar}

    def scalar(reps: int) -> Arr:
        out = np.zeros((M, 4, N_G))
        rs: Any = run_scalar
        rs(par, *tabs, S, Q, reps, out)
        return out
    forms["scalar"] = scalar

    def scalar_np(reps: int) -> Arr:
        out = np.zeros((M, 4, N_G))
        rsn: Any = run_scalar_np
        rsn(par, *tabs, S, Q, reps, out)
        return out
    forms["scalar-np"] = scalar_np
    kernels["scalar-np"] = run_scalar_np
    for L in (1, 2, 4, 8):  # lanes-1: the same branch-free code one sample at a time (the rewrite without lanes)
        groups = np.arange(M, dtype=np.int64).reshape(-1, L)
        SL = np.ascontiguousarray(S[groups].transpose(0, 2, 1))
        QL = np.ascontiguousarray(Q[groups].transpose(0, 2, 1))
        run = make_lanes(L)
        kernels[f"lanes-{L}-na"] = run

        def form(reps: int, run: Any = run, groups: Arr = groups, SL: Arr = SL, QL: Arr = QL, L: int = L) -> Arr:
            out = np.zeros((M, 4, N_G))
            run(par, *tabs, SL, QL, reps, out, groups, np.zeros((9, L)), np.zeros((N_G, 4, L)), np.zeros((2, 4, L)))
            return out
        forms[f"lanes-{L}-na"] = form
    ref = forms["scalar"](1)
    scale = np.maximum(np.max(np.abs(ref), axis=0), 1e-300)
    dev = {}
    for k, f in forms.items():
        d = float(np.max(np.abs(f(1) - ref) / scale))
        if d > 1e-9:
            raise AssertionError(f"{k}: deviates from the scalar gear by {d:.2e} (column-relative)")
        dev[k] = d
    yielding = float(np.mean(ref[:, :, 6] != S[:, O_ALP:O_ALP + 4]))
    crushing = float(np.mean(ref[:, :, 8:10] != S[:, O_DM:O_DM + 8].reshape(M, 4, 2)))
    print(f"{M} sample snapshots of the fine phase; gears yielding this step {yielding:.0%}, struts crushing {crushing:.0%}")
    best = {k: math.inf for k in forms}
    for _ in range(a.rounds):
        for k, f in forms.items():
            t0 = time.process_time()
            f(a.reps)
            best[k] = min(best[k], time.process_time() - t0)
    ns = {k: v / (M * a.reps) * 1e9 for k, v in best.items()}
    print(f"\n{'form':11s} {'ns/sample (4 gears)':>20s} {'speed-up':>9s} {'max rel. dev.':>14s}   "
          "asm: packed pd xmm/ymm/zmm, scalar sd, gathers")
    for k, v in ns.items():
        c = BL.asm_counts(kernels[k])
        print(f"{k:11s} {v:20.1f} {ns['scalar'] / v:9.2f} {dev[k]:14.1e}   "
              f"{c['pd_xmm']}/{c['pd_ymm']}/{c['pd_zmm']}, {c['sd']}, {c['gather']}")


if __name__ == "__main__":
    main()
