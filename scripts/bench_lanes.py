#!/usr/bin/env python3
"""Lanes of samples, measured: the footpad contact disc (Eq. 2) one sample at a time against
L samples in lockstep (issue 13; docs/performance.md, "Lanes of samples, measured (session 8)").

1. capture: default-campaign samples 0..N-1, both arms, run through the real `Stepper`; after
   every 4th control period (40 ms) every footpad of every sample still on the fine step is
   recorded exactly as `kernel.advance` hands it to `contact_disc` (pad centre p, m; pad
   velocity, m/s; the in-plane unit axes a, b; its terrain patch H, GX, GY, block maxima, corner).
2. three forms timed interleaved in this one process, best of --rounds, each footpad call
   repeated --reps times in a row (the fine sub-steps of the kernel's sample-outer loop keep a
   sample's patches in cache):
     scalar   `forces.contact_disc` itself, compiled with `advance`'s flags, one sample per call;
     lanes-L  the same algebra over L = 2 / 4 / 8 samples in structure-of-arrays form, every
              branch a select, error_model="numpy" (no ZeroDivisionError exits), the kernel's
              fast-math flags; the exact cull (`patch.disc_clear`) per lane, the points skipped
              only if all L discs are clear. The lanes are snapshots at the same time and footpad
              of different samples (what a lockstep kernel would group), in capture order.
   Lanes of 2 is the "two samples interleaved" form (two independent dependency chains).
3. every form's force F (N), stiffness S (N/m), damping-friction matrix C (N s/m) and flags
   are checked against the scalar form on every snapshot (relative 1e-9: rounding, since the
   sums are the same but fused differently); the generated code is inspected (packed ...pd
   against scalar ...sd arithmetic, gathers).

    python scripts/bench_lanes.py [--samples 6] [--rounds 7] [--reps 20] [--save SNAP.npz | --load SNAP.npz] [--zmm]
"""
# ruff: noqa: E702, E741
from __future__ import annotations

import argparse
import functools
import math
import re
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

if "--zmm" in sys.argv:  # before numba is imported: let LLVM use 512-bit vectors (rocketlake prefers 256)
    import os

    import llvmlite.binding as _llvm
    os.environ["NUMBA_CPU_FEATURES"] = _llvm.get_host_cpu_features().flatten() + ",-prefer-256-bit"

from numba import njit  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mars_lander_sim.core.model import forces as F  # noqa: E402
from mars_lander_sim.core.model.patch import FASTMATH, disc_clear  # noqa: E402

Arr = Any
#: rows of a snapshot's state: pad centre (m), pad velocity (m/s), in-plane axes a, b (-)
X_FIELDS = ("px", "py", "pz", "vx", "vy", "vz", "a0", "a1", "a2", "b0", "b1", "b2")
#: the 15 outputs compared: F0..F2 (N), S00 S01 S02 S11 S12 S22 (N/m), C00 C01 C02 C11 C12 C22 (N s/m)
N_OUT = 15
#: the sample state recorded with each snapshot (row S): r, v (3), q (4), w (3), p, pv (4, 3), al, ald, alp (4), dmax (4, 2)
STATE_FIELDS = ("r", "v", "q", "w", "p", "pv", "al", "ald", "alp", "dmax")


# ---------------------------------------------------------------------------------- capture
@njit(cache=False)
def _pad_axes(par: Arr, shift_tab: Arr, e_r: Arr, rod_pivot: Arr, q: Arr, r: Arr, p: Arr, pv: Arr, al: Arr,
              out: Arr) -> None:
    """The four footpads' contact_disc inputs of one sample, as `advance` forms them (rows of
    X_FIELDS): the pad axis along the primary strut (rod tip E -> pad), a = e_r projected off it."""
    R = np.empty((3, 3))
    F._rot(q, R)
    for i in range(4):
        Eb, dE = F.rod_tip(al[i], e_r, rod_pivot, i, par[F.P_L2], shift_tab, par[F.P_ROD_XMAX])
        d0 = p[i, 0] - (r[0] + R[0, 0] * Eb[0] + R[0, 1] * Eb[1] + R[0, 2] * Eb[2])
        d1 = p[i, 1] - (r[1] + R[1, 0] * Eb[0] + R[1, 1] * Eb[1] + R[1, 2] * Eb[2])
        d2 = p[i, 2] - (r[2] + R[2, 0] * Eb[0] + R[2, 1] * Eb[1] + R[2, 2] * Eb[2])
        L = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        ax0 = -d0 / L; ax1 = -d1 / L; ax2 = -d2 / L
        er0 = R[0, 0] * e_r[i, 0] + R[0, 1] * e_r[i, 1]
        er1 = R[1, 0] * e_r[i, 0] + R[1, 1] * e_r[i, 1]
        er2 = R[2, 0] * e_r[i, 0] + R[2, 1] * e_r[i, 1]
        dd = er0 * ax0 + er1 * ax1 + er2 * ax2
        a0 = er0 - dd * ax0; a1 = er1 - dd * ax1; a2 = er2 - dd * ax2
        na = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        a0 /= na; a1 /= na; a2 /= na
        b0 = ax1 * a2 - ax2 * a1; b1 = ax2 * a0 - ax0 * a2; b2 = ax0 * a1 - ax1 * a0
        v = (p[i, 0], p[i, 1], p[i, 2], pv[i, 0], pv[i, 1], pv[i, 2], a0, a1, a2, b0, b1, b2)
        for k in range(12):
            out[i, k] = v[k]


def capture(n_samples: int, every: int = 4) -> dict[str, Arr]:
    """Fine-phase footpad snapshots of default-campaign samples 0..n_samples-1, both arms."""
    from mars_lander_sim.campaign.config import load_campaign_config
    from mars_lander_sim.campaign.engine import build_terrain, load_lander
    from mars_lander_sim.campaign.seeds import draw_samples
    from mars_lander_sim.campaign.table import CONDITION_FIELDS
    from mars_lander_sim.core import simulate as sim_mod
    from mars_lander_sim.core.conditions import ConditionsBatch
    from mars_lander_sim.core.stepper import Stepper

    cfg = load_campaign_config(None, samples=n_samples, workers=1)
    lander = load_lander(cfg)
    surface = build_terrain(cfg)
    d = draw_samples(cfg, list(range(n_samples)))
    cb = ConditionsBatch(**{f: np.asarray(d.values[f], dtype=float) for f in CONDITION_FIELDS})
    rows: list[Arr] = []
    states: list[Arr] = []  # the sample's whole state (for the gear benchmark, bench_lanes_gear.py)
    keys: list[tuple[int, int, int, int]] = []
    grids: dict[str, list[Arr]] = {"H": [], "GX": [], "GY": [], "Hb": [], "org": []}
    buf = np.zeros((4, 12))
    st = None
    for arm, on in enumerate((True, False)):
        st = Stepper(lander, cb, surface, d.site_xy, thrusters_on=on, t_end=cfg.t_end_s)
        ctrl = sim_mod.default_controller() if on else None
        zero = np.zeros((st.n, 10))
        g = st.geo
        period = 0
        while not st.done:
            thr = zero
            if ctrl is not None and np.any(st.active()):
                att, rates, active = st.sensors()
                thr = ctrl(st.t, att, rates, active)
            fine0 = st.n_steps[:, 0].copy()
            st.advance(thr)
            period += 1
            if period % every:
                continue
            for n in range(st.n):  # on the fine step through the last period, still running
                if st.status[n] != 0 or st.n_steps[n, 0] - fine0[n] == 0:
                    continue
                _pad_axes(st.par, g.rod_shift.y, g.e_r, g.rod_pivot, st.q[n], st.r[n], st.p[n], st.pv[n], st.al[n], buf)
                state = np.concatenate([np.ravel(getattr(st, k)[n]) for k in STATE_FIELDS])
                for i in range(4):
                    rows.append(buf[i].copy())
                    states.append(state)
                    keys.append((arm, i, period, n))
                    for name in grids:
                        grids[name].append(getattr(st, name)[n, i].copy())
    assert st is not None
    snap: dict[str, Arr] = {k: np.ascontiguousarray(np.array(v)[:, None]) for k, v in grids.items()}  # pad index 0
    g = st.geo
    snap.update(S=np.array(states), strut_tab=g.strut.y, rod_tab=g.rod_moment.y, shift_tab=g.rod_shift.y, e_r=g.e_r,
                rod_pivot=g.rod_pivot, sec_attach=g.sec_attach, prim_len0=g.primary_len0, sec_len0=g.sec_len0)
    snap.update(X=np.array(rows), keys=np.array(keys, dtype=np.int64), par=st.par.copy(), pow_tab=st.pow_tab,
                disc_off=np.ascontiguousarray(st.geo.disc_offsets), disc_w=np.ascontiguousarray(st.geo.disc_weights),
                res=np.float64(st.res))
    return snap


# ---------------------------------------------------------------------------------- form 1
@njit(cache=False, fastmath=FASTMATH)  # `advance`'s own flags: contact_disc inlined as the kernel has it
def run_scalar(par: Arr, pow_tab: Arr, disc_off: Arr, disc_w: Arr, H: Arr, GX: Arr, GY: Arr, Hb: Arr, org: Arr,
               res: float, disc_r: float, X: Arr, reps: int, out: Arr, flags: Arr) -> None:
    """contact_disc on every snapshot m (sample index m, footpad 0 of the (M, 1, ...) stacks),
    reps times in a row (track and store off: the default configuration's fine step)."""
    C = np.zeros((3, 3))
    sf = np.zeros(2, dtype=np.int64)
    pts = np.zeros((disc_off.shape[0], 7))
    for m in range(X.shape[0]):
        for _ in range(reps):
            sf[0] = 0; sf[1] = 0
            F0, F1, F2, S, _g, _v, _nl = F.contact_disc(
                par, pow_tab, disc_off, disc_w, H, GX, GY, Hb, org, m, 0, res, disc_r, X[m, 0], X[m, 1], X[m, 2],
                X[m, 6], X[m, 7], X[m, 8], X[m, 9], X[m, 10], X[m, 11], X[m, 3], X[m, 4], X[m, 5], C, sf, False,
                pts, False)
        out[m, 0] = F0; out[m, 1] = F1; out[m, 2] = F2
        for k in range(6):
            out[m, 3 + k] = S[k]
        out[m, 9] = C[0, 0]; out[m, 10] = C[0, 1]; out[m, 11] = C[0, 2]
        out[m, 12] = C[1, 1]; out[m, 13] = C[1, 2]; out[m, 14] = C[2, 2]
        flags[m, 0] = sf[0]; flags[m, 1] = sf[1]


# ---------------------------------------------------------------------------------- form 2
@functools.lru_cache(maxsize=None)
def make_lanes(L: int, noalias: bool = False) -> tuple[Callable[..., None], Callable[..., None]]:
    """The disc over L samples in lockstep (a compile-time constant L) and its timing driver;
    noalias: the driver's array arguments marked noalias for LLVM (numba's internal flag, see
    `_enable_noalias`), so its loop vectorizer needs no runtime alias checks around the indirect loads."""
    TSCALE = (F.POW_POINTS - 1) / F.POW_XMAX
    UMAX_TAB = F.POW_POINTS - 1.5

    @njit(cache=False, fastmath=FASTMATH, error_model="numpy", inline="always")
    def disc_lanes(par: Arr, pow_tab: Arr, disc_off: Arr, disc_w: Arr, Hf: Arr, GXf: Arr, GYf: Arr, Hb: Arr,
                   org: Arr, res: float, disc_r: float, ny: int, nx: int, idx: Arr, XL: Arr, acc: Arr,
                   fl: Arr, sc: Arr, isc: Arr, ct: Arr) -> None:
        """Eq. 2 over the discs of L footpads (lane l: sample idx[l] of the (M, 1, ny, nx) stacks,
        flat in Hf, GXf, GYf; state XL (12, L), rows X_FIELDS). Writes acc (N_OUT, L): F, S and
        C's six unique entries (contact_disc's sums, the same formulas), fl (3, L): out-of-patch,
        runaway, touching. All points of all lanes are visited (non-touching ones masked out)
        unless every lane's disc is clear of the ground (patch.disc_clear, exact)."""
        for k in range(N_OUT):
            for l in range(L):
                acc[k, l] = 0.0
        for l in range(L):
            fl[0, l] = 0; fl[1, l] = 0; fl[2, l] = 0
        n_clear = 0
        for l in range(L):
            n_clear += disc_clear(disc_r, Hb, idx[l], 0, org[idx[l], 0, 0], org[idx[l], 0, 1], res, nx, ny,
                                  XL[0, l], XL[1, l], XL[2, l], XL[6, l], XL[7, l], XL[8, l], XL[9, l], XL[10, l],
                                  XL[11, l])
        if n_clear == L:
            return
        for l in range(L):  # the lanes' patch corners and sample rows (m)
            sc[16, l] = org[idx[l], 0, 0]; sc[17, l] = org[idx[l], 0, 1]; isc[3, l] = idx[l]
        K = par[F.P_K]; eps = par[F.P_EPS]; CN = par[F.P_CN]; MU = par[F.P_MU]; CT = par[F.P_CT]
        ramp = par[F.P_RAMP]; pen_max = par[F.P_PEN_MAX]; v02 = par[F.P_V0] * par[F.P_V0]
        umax = nx - 1.000001; vmax = ny - 1.000001
        P = disc_off.shape[0]
        PL = P * L  # the (point, lane) pairs, k = m L + l
        for m in range(P):  # packed: the points, their cells and bilinear weights (affine accesses only)
            for l in range(L):  # inner: the lanes, contiguous
                k = m * L + l
                ox = disc_off[m, 0]; oy = disc_off[m, 1]
                x = XL[0, l] + ox * XL[6, l] + oy * XL[9, l]
                y = XL[1, l] + ox * XL[7, l] + oy * XL[10, l]
                sc[0, k] = XL[2, l] + ox * XL[8, l] + oy * XL[11, l]
                u = (x - sc[16, l]) / res
                v = (y - sc[17, l]) / res
                isc[2, k] = 1 if (u < 0.0) | (u > umax) | (v < 0.0) | (v > vmax) else 0
                u = min(max(u, 0.0), umax)
                v = min(max(v, 0.0), vmax)
                i = int(u); j = int(v)
                fu = u - i; fv = v - j
                sc[1, k] = (1 - fu) * (1 - fv); sc[2, k] = fu * (1 - fv); sc[3, k] = (1 - fu) * fv; sc[4, k] = fu * fv
                isc[0, k] = (isc[3, l] * ny + j) * nx + i
        for k in range(PL):  # the corner loads (indirect: scalar loads, gathers if noalias), bilinear h, grad h
            b = isc[0, k]
            w00 = sc[1, k]; w10 = sc[2, k]; w01 = sc[3, k]; w11 = sc[4, k]
            sc[5, k] = sc[0, k] - (w00 * Hf[b] + w10 * Hf[b + 1] + w01 * Hf[b + nx] + w11 * Hf[b + nx + 1])
            sc[6, k] = w00 * GXf[b] + w10 * GXf[b + 1] + w01 * GXf[b + nx] + w11 * GXf[b + nx + 1]
            sc[7, k] = w00 * GYf[b] + w10 * GYf[b + 1] + w01 * GYf[b + nx] + w11 * GYf[b + nx + 1]
        nbig = 0
        for k in range(PL):  # packed: normal, penetration, flags, the delta^eps table index
            gap = sc[5, k]; gx = sc[6, k]; gy = sc[7, k]
            t = gap < 0.0
            nn = 1.0 / math.sqrt(1.0 + gx * gx + gy * gy)
            sc[8, k] = -gx * nn; sc[9, k] = -gy * nn; sc[10, k] = nn
            delta = -gap * nn
            sc[11, k] = delta
            isc[1, k] = (1 if t else 0) + (2 if t & (delta > pen_max) else 0)
            nbig += t & (delta >= F.POW_XMAX)
            uu = min(max(delta * TSCALE, 0.0), UMAX_TAB)  # soil_normal's table (delta^eps)
            iu = int(uu)
            sc[12, k] = uu - iu
            isc[0, k] = iu
        for k in range(PL):  # the table loads (indirect: scalar, or gathers)
            iu = isc[0, k]; fu2 = sc[12, k]
            sc[13, k] = pow_tab[iu] * (1.0 - fu2) + pow_tab[iu + 1] * fu2
        for m in range(P):  # packed: Eq. 2, every branch of contact_disc a select
            for l in range(L):  # inner: the lanes, contiguous
                k = m * L + l
                wm = disc_w[m]
                delta = sc[11, k]; n0 = sc[8, k]; n1 = sc[9, k]; n2 = sc[10, k]
                t = sc[5, k] < 0.0
                sr = delta / ramp
                sramp = 1.0 if delta >= ramp else sr * sr * (3.0 - 2.0 * sr)
                vx = XL[3, l]; vy = XL[4, l]; vz = XL[5, l]
                vn = vx * n0 + vy * n1 + vz * n2
                fk = wm * K * sc[13, k]
                cn = wm * CN * sramp
                fn_old = fk - cn * vn
                neg = fn_old <= 0.0
                cn = 0.0 if neg else cn
                fn_old = 0.0 if neg else fn_old
                live = t & (fk > 0.0)
                vt0 = vx - vn * n0; vt1 = vy - vn * n1; vt2 = vz - vn * n2
                vt2s = vt0 * vt0 + vt1 * vt1 + vt2 * vt2
                cf = MU * fn_old / math.sqrt(vt2s + v02) + wm * CT * delta
                dc = cn - cf
                kn = eps * fk / (delta if live else 1.0)
                cf = cf if live else 0.0
                dc = dc if live else 0.0
                fk = fk if live else 0.0
                kn = kn if live else 0.0
                ct[0, k] = fk * n0; ct[1, k] = fk * n1; ct[2, k] = fk * n2
                ct[3, k] = kn * n0 * n0; ct[4, k] = kn * n0 * n1; ct[5, k] = kn * n0 * n2
                ct[6, k] = kn * n1 * n1; ct[7, k] = kn * n1 * n2; ct[8, k] = kn * n2 * n2
                ct[9, k] = dc * n0 * n0 + cf; ct[10, k] = dc * n0 * n1; ct[11, k] = dc * n0 * n2
                ct[12, k] = dc * n1 * n1 + cf; ct[13, k] = dc * n1 * n2; ct[14, k] = dc * n2 * n2 + cf
        for m in range(disc_off.shape[0]):  # packed over lanes: the sums in contact_disc's point order
            for c in range(N_OUT):
                for l in range(L):
                    acc[c, l] += ct[c, m * L + l]
            for l in range(L):
                fl[0, l] |= isc[2, m * L + l]
                fl[1, l] |= isc[1, m * L + l] >> 1
                fl[2, l] |= isc[1, m * L + l] & 1
        if nbig > 0:
            fl[1, 0] |= 4  # a penetration past the table (never in the captured data): the caller refuses

    opts: dict[str, Any] = {"_noalias": True} if noalias else {}

    @njit(cache=False, fastmath=FASTMATH, error_model="numpy", **opts)
    def run_lanes(par: Arr, pow_tab: Arr, disc_off: Arr, disc_w: Arr, Hf: Arr, GXf: Arr, GYf: Arr, Hb: Arr,
                  org: Arr, res: float, disc_r: float, ny: int, nx: int, groups: Arr, XG: Arr, reps: int,
                  out: Arr, flags: Arr, acc: Arr, fl: Arr, sc: Arr, isc: Arr, ct: Arr) -> None:
        """disc_lanes on every group g of L snapshots (groups (G, L), state XG (G, 12, L)), reps
        times in a row; results scattered back to the snapshots' rows of out, flags. acc, fl, sc,
        isc, ct: scratch (`scratch`), distinct arrays (the noalias form relies on it)."""
        for g in range(groups.shape[0]):
            for _ in range(reps):
                disc_lanes(par, pow_tab, disc_off, disc_w, Hf, GXf, GYf, Hb, org, res, disc_r, ny, nx, groups[g],
                           XG[g], acc, fl, sc, isc, ct)
            for l in range(L):
                m = groups[g, l]
                for k in range(N_OUT):
                    out[m, k] = acc[k, l]
                flags[m, 0] = (F.FLAG_OUT_OF_PATCH if fl[0, l] else 0) | (F.FLAG_RUNAWAY if fl[1, l] & 1 else 0)
                flags[m, 1] = fl[2, l]
                if fl[1, 0] & 4:
                    flags[m, 0] = -1

    return disc_lanes, run_lanes


def scratch(L: int, P: int) -> tuple[Arr, ...]:
    """run_lanes' scratch arrays for L lanes and P disc points: acc, fl, sc, isc, ct."""
    PL = P * L
    return (np.zeros((N_OUT, L)), np.zeros((3, L), dtype=np.int64), np.zeros((18, max(PL, 18))),
            np.zeros((4, PL), dtype=np.int64), np.zeros((N_OUT, PL)))


def _enable_noalias() -> None:
    """Let `njit(_noalias=True)` set numba's compiler flag `noalias` (not a public option: it marks
    every array data pointer argument of the compiled function noalias / captures(none))."""
    from numba.core.cpu import CPUTargetOptions
    from numba.core.options import TargetOptions
    if not hasattr(CPUTargetOptions, "_noalias"):
        CPUTargetOptions._noalias = TargetOptions.Mapping("noalias")


_enable_noalias()


# ---------------------------------------------------------------------------------- driver
def disc_radius(disc_off: Arr) -> float:
    """m, the farthest disc point, as `advance` computes it."""
    r = 0.0
    for m in range(disc_off.shape[0]):
        r = max(r, math.sqrt(disc_off[m, 0] ** 2 + disc_off[m, 1] ** 2))
    return r


class Bench:
    """The snapshots and the forms, ready to time and compare."""

    def __init__(self, snap: dict[str, Arr], lanes: tuple[int, ...] = (2, 4, 8), limit: int | None = None,
                 noalias: tuple[bool, ...] = (False, True)) -> None:
        if snap["par"][F.P_POW_TABLE] < 0.5:
            raise SystemExit("bench_lanes: the lanes form implements the delta^eps table only (contact_power: table)")
        order = np.lexsort(snap["keys"].T[::-1])  # arm, footpad, period, sample: lockstep groups
        lmax = max(lanes)
        M = len(order) if limit is None else min(limit, len(order))
        M -= M % lmax
        self.order = order[:M]
        s = {k: (np.ascontiguousarray(v[self.order]) if k in PER_SNAPSHOT else v)
             for k, v in snap.items()}
        self.s = s
        self.M = M
        self.ny, self.nx = s["H"].shape[2:]
        self.disc_r = disc_radius(s["disc_off"])
        self.flat = {k: np.ascontiguousarray(s[k]).ravel() for k in ("H", "GX", "GY")}
        self.forms: dict[str, Callable[[int], tuple[Arr, Arr]]] = {"scalar": self._scalar}
        self.kernels: dict[str, Any] = {"scalar": run_scalar}
        for na in noalias:
            for L in lanes:
                _, run = make_lanes(L, na)
                groups = np.arange(M, dtype=np.int64).reshape(-1, L)
                XG = np.ascontiguousarray(s["X"][groups].transpose(0, 2, 1))  # (G, 12, L): structure of arrays
                name = f"lanes-{L}" + ("-na" if na else "")
                self.forms[name] = self._lanes_form(run, groups, XG, scratch(L, s["disc_off"].shape[0]))
                self.kernels[name] = run

    def _scalar(self, reps: int) -> tuple[Arr, Arr]:
        s = self.s
        out = np.zeros((self.M, N_OUT)); flags = np.zeros((self.M, 2), dtype=np.int64)
        run_scalar(s["par"], s["pow_tab"], s["disc_off"], s["disc_w"], s["H"], s["GX"], s["GY"], s["Hb"], s["org"],
                   float(s["res"]), self.disc_r, s["X"], reps, out, flags)
        return out, flags

    def _lanes_form(self, run: Callable[..., None], groups: Arr, XG: Arr,
                    scr: tuple[Arr, ...]) -> Callable[[int], tuple[Arr, Arr]]:
        def form(reps: int) -> tuple[Arr, Arr]:
            s = self.s; f = self.flat
            out = np.zeros((self.M, N_OUT)); flags = np.zeros((self.M, 2), dtype=np.int64)
            run(s["par"], s["pow_tab"], s["disc_off"], s["disc_w"], f["H"], f["GX"], f["GY"], s["Hb"], s["org"],
                float(s["res"]), self.disc_r, self.ny, self.nx, groups, XG, reps, out, flags, *scr)
            return out, flags
        return form

    def check(self) -> dict[str, float]:
        """Largest relative deviation of each form from the scalar one over all snapshots (per
        snapshot: max |diff| of the 15 outputs over the largest |output| of its family F, S, C);
        raises if any deviation exceeds 1e-9 or any flag differs."""
        ref, rf = self.forms["scalar"](1)
        res: dict[str, float] = {}
        fam = (slice(0, 3), slice(3, 9), slice(9, 15))
        for name, form in self.forms.items():
            out, fl = form(1)
            if not np.array_equal(fl, rf):
                bad = np.flatnonzero(np.any(fl != rf, axis=1))
                raise AssertionError(f"{name}: flags differ from contact_disc on {bad.size} snapshots (first {bad[0]})")
            worst = 0.0
            for sl in fam:
                scale = np.maximum(np.max(np.abs(ref[:, sl]), axis=1), 1e-300)
                worst = max(worst, float(np.max(np.max(np.abs(out[:, sl] - ref[:, sl]), axis=1) / scale)))
            if worst > 1e-9:
                raise AssertionError(f"{name}: deviates from contact_disc by {worst:.2e} (relative)")
            res[name] = worst
        return res

    def time(self, rounds: int, reps: int) -> dict[str, float]:
        """ns per footpad call per sample, best of rounds, the forms interleaved in each round."""
        best = {k: math.inf for k in self.forms}
        for _ in range(rounds):
            for name, form in self.forms.items():
                t0 = time.process_time()  # this process's CPU: the machine is shared
                form(reps)
                best[name] = min(best[name], time.process_time() - t0)
        return {k: v / (self.M * reps) * 1e9 for k, v in best.items()}


ARITH = re.compile(r"^\s*(v(?:add|sub|mul|div|sqrt|max|min|fn?m(?:add|sub)\d{3})(pd|sd))\s+(\S+)", re.M)
GATHER = re.compile(r"^\s*(vgather\w+|vpgather\w+)", re.M)


def asm_counts(disp: Any) -> dict[str, int]:
    """Packed (...pd, by register width) and scalar (...sd) floating-point arithmetic and gathers
    in the generated code of a compiled dispatcher (all its signatures)."""
    c = {"pd_xmm": 0, "pd_ymm": 0, "pd_zmm": 0, "sd": 0, "gather": 0}
    for asm in disp.inspect_asm().values():
        for _op, kind, reg in ARITH.findall(asm):
            if kind == "sd":
                c["sd"] += 1
            else:
                c["pd_" + ("zmm" if "zmm" in reg else "ymm" if "ymm" in reg else "xmm")] += 1
        c["gather"] += len(GATHER.findall(asm))
    return c


def touch_stats(b: Bench, L: int) -> tuple[float, float]:
    """(fraction of footpad calls on the ground, fraction of L-lane groups that mix on- and
    off-ground lanes), from the scalar form's touching flag."""
    _, fl = b.forms["scalar"](1)
    t = fl[:, 1].reshape(-1, L)
    return float(t.mean()), float(np.mean(t.any(axis=1) & ~t.all(axis=1)))


PER_SNAPSHOT = ("X", "S", "keys", "H", "GX", "GY", "Hb", "org")


def subset(snap: dict[str, Arr], idx: Arr) -> dict[str, Arr]:
    """The snapshots idx (rows of the arrays in PER_SNAPSHOT) with the shared tables."""
    return {k: (v[idx] if k in PER_SNAPSHOT else v) for k, v in snap.items()}


def report(b: Bench, ns: dict[str, float], dev: dict[str, float] | None, title: str) -> None:
    """One table: ns per footpad call per sample, speed-up, deviation, generated code."""
    print(f"\n{title}\n{'form':11s} {'ns/call/sample':>15s} {'speed-up':>9s} {'max rel. dev.':>14s}   "
          "asm: packed pd xmm/ymm/zmm, scalar sd, gathers")
    for k, v in ns.items():
        c = asm_counts(b.kernels[k])
        d = f"{dev[k]:14.1e}" if dev else f"{'-':>14s}"
        print(f"{k:11s} {v:15.1f} {ns['scalar'] / v:9.2f} {d}   "
              f"{c['pd_xmm']}/{c['pd_ymm']}/{c['pd_zmm']}, {c['sd']}, {c['gather']}")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=6, help="default-campaign samples captured (both arms)")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--reps", type=int, default=20, help="calls in a row per footpad (the fine sub-steps)")
    ap.add_argument("--save", help="write the captured snapshots to this .npz")
    ap.add_argument("--load", help="read snapshots from this .npz instead of capturing")
    ap.add_argument("--zmm", action="store_true", help="NUMBA_CPU_FEATURES without prefer-256-bit (zmm registers)")
    ap.add_argument("--disc-share", type=float, default=0.40, help="the disc's share of the kernel (docs: ~40 %%)")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    snap = dict(np.load(a.load)) if a.load else capture(a.samples)
    if a.save:
        np.savez(a.save, **snap)
    b = Bench(snap)
    print(f"{b.M} footpad snapshots of the fine phase ({time.perf_counter() - t0:.0f} s to capture/load)")
    dev = b.check()
    on, mixed = touch_stats(b, 8)
    _, mixed4 = touch_stats(b, 4)
    print(f"on the ground: {on:.0%} of calls; groups mixing on/off-ground lanes: {mixed4:.0%} of 4, {mixed:.0%} of 8")
    ns = b.time(a.rounds, a.reps)
    report(b, ns, dev, f"all {b.M} fine-phase footpad calls, lanes in lockstep order (best of {a.rounds}, x{a.reps} calls)")
    _, fl = b.forms["scalar"](1)
    ordered = {k: (v[b.order] if k in PER_SNAPSHOT else v) for k, v in snap.items()}
    ns_on: dict[str, float] = {}
    for label, sel in (("on", fl[:, 1] != 0), ("off", fl[:, 1] == 0)):
        b_sub = Bench(subset(ordered, np.flatnonzero(sel)))
        dev_sub = b_sub.check()
        ns_sub = b_sub.time(a.rounds, a.reps)
        ns_on = ns_sub if label == "on" else ns_on
        report(b_sub, ns_sub, dev_sub, f"only the {b_sub.M} calls {label} the ground (no divergence: every lane "
               + ("touching, the lanes' best case)" if label == "on" else "clear or nearly, the scalar cull's best case)"))
    f = a.disc_share
    print()
    for k, v in ns.items():
        if k == "scalar":
            continue
        for label, r in (("all calls", ns["scalar"] / v), ("best case, on the ground", ns_on["scalar"] / ns_on[k])):
            print(f"Amdahl (an estimate), {k}, {label}: disc x{r:.2f}; the disc alone laned (share {f:.0%}): kernel "
                  f"x{1 / ((1 - f) + f / r):.2f}; the whole step laned at the disc's ratio: x{r:.2f}")


if __name__ == "__main__":
    main()
