"""The gear's velocity update over one step of `kernel.advance` (moved out of kernel.py unchanged in
session 13; numba inlines both into the step). Each gear (footpad velocity, rod rate) is advanced
either
- `explicit_gear` (the impact phase): contact damping and friction implicit in the footpad
  velocity (a 3 x 3 solve), every other force explicit; the friction coefficient
  mu F_n / sqrt(|v_t|^2 + v0^2) frozen at the start of the step, or (par[impact_friction] = 1)
  the damping and friction taken at the end-of-step velocity, solved by Newton's method
  (`forces.implicit_friction`: the frozen coefficient is the first-order error behind D_S's
  step dependence, docs/performance.md "The kernel, session 5"); or
- `stiff_gear` (after the impact, when par[stiff_implicit] = 1): linearly implicit Euler
  in the four gear velocities, (M + dt D + dt^2 S) y' = M y + dt F + dt D y, with D and S the
  damping and tangent stiffness of the primary bar, the two struts, the rod hinge and the
  soil (a 4 x 4 Cholesky solve per gear), the main body held over the gear solve and
  given the reactions of the end-of-step gear forces. This removes the explicit limit of the
  rod / primary-bar mode (3900 rad/s: 5e-4 s diverges explicitly) so the step after the
  impact can be 1 ms.
The explicit gear's sdirk2 (sim.fine_scheme) is its second-order kick in the soil's damping and
friction (`kick.sdirk2_pad`); sdirk2w's gear (the stiff modes implicit in the SDIRK stages) is
`kick.w_gear_step`.

Both take one gear i of sample n (the forces at the step's point, computed by `kernel.advance`:
fp the primary bar's tension, N; u its unit vector; cE dE/dalpha in the world frame, m/rad; Mtr
the rod hinge's moment, N m; F the gear forces on the footpad but the soil's, N; Fs the soil's
spring part, N; vx_, vy_, vz_ the footpad velocity, m/s; ad the rod rate, rad/s), update ald, G
(the ledger's bar and strut data), work and Fcon in place, and return the end-of-step footpad
velocity (m/s), the bar and strut forces the body receives (N) and the rod's acceleration (rad/s^2).
"""

# ruff: noqa: E702  (short component updates on one line, as in kernel.py and forces.py)
from __future__ import annotations

from typing import Any

import numpy.typing as npt
from numba import njit

from mars_lander_sim.core.model.forces import W_ROD, add_pad_damping, implicit_friction, solve3, solve4_spd
from mars_lander_sim.core.model.kick import sdirk2_pad
from mars_lander_sim.core.model.patch import FASTMATH

Arr = npt.NDArray[Any]
Pair = tuple[float, float]
Vec3 = tuple[float, float, float]
Vec4 = tuple[float, float, float, float]
Vec7 = tuple[float, float, float, float, float, float, float]
Dirs = tuple[tuple[float, float, float], tuple[float, float, float]]


@njit(cache=True, inline="always", fastmath=FASTMATH)
def explicit_gear(n: int, i: int, consts: Vec4, loads: Vec3, u: Vec3, cE: Vec3, fs_j: Pair, s_dir: Dirs, Eb: Vec3,
                  dE: Vec3, F: Vec3, Fs: Vec3, vel: Vec3, kick2: bool, store: bool, n_load: int, par: Arr, cpts: Arr,
                  Ceff: Arr, Jf: Arr, k_start: Arr, G: Arr, work: Arr, ald: Arr,
                  Fcon: Arr) -> tuple[float, float, float, float, float, float, float, float, float, float]:
    """The explicit gear's step (consts: dt, s; mp, kg; J, kg m^2; cr, N m s/rad; loads: fp, Mtr, ad;
    vel: the footpad's velocity; euler, verlet, sdirk2 when kick2: the footpad's kick from the
    start-of-step velocity k_start[6 + 3 i:9 + 3 i], m/s, which is returned as vx_, vy_, vz_; store:
    the soil's damping and friction at the end-of-step velocity by Newton, `forces.implicit_friction`,
    on cpts' n_load loaded points). Returns (nv0, nv1, nv2, fp_e, fs0, fs1, acc_a, vx_, vy_, vz_)."""
    dt, mp, J, cr = consts; fp, Mtr, ad = loads; u0, u1, u2z = u; cE0, cE1, cE2 = cE
    F0, F1, F2 = F; Fs0, Fs1, Fs2 = Fs; vx_, vy_, vz_ = vel
    # explicit gear: rod and pad forces at the start of the step, the soil's
    # damping and friction implicit in the pad velocity (3 x 3)
    acc_a = (-fp * (u0 * cE0 + u1 * cE1 + u2z * cE2) - Mtr - cr * ad) / J
    fp_e = fp
    fs0 = fs_j[0]; fs1 = fs_j[1]
    # bar and strut work with the step's mean velocities (after the body
    # update, as for the stiff-implicit gear): the start-of-step rates
    # biased the ledger by dt^2 f^2 / m per step of a bar vibration
    G[i, 0] = fp; G[i, 1] = u0; G[i, 2] = u1; G[i, 3] = u2z
    G[i, 4] = Eb[0]; G[i, 5] = Eb[1]; G[i, 6] = Eb[2]
    G[i, 7] = ad + 0.5 * dt * acc_a; G[i, 8] = fs0; G[i, 9] = fs1
    G[i, 16] = dE[0]; G[i, 17] = dE[1]; G[i, 18] = dE[2]
    for j in range(2):
        for k in range(3):
            G[i, 10 + 3 * j + k] = s_dir[j][k]
    work[n, W_ROD] += dt * (Mtr + cr * ad) * (ad + 0.5 * dt * acc_a)
    ald[n, i] = ad + dt * acc_a
    if kick2:
        # the two-stage L-stable kick in the soil's damping and friction, from the
        # start-of-step velocity (the forces took the extrapolated one)
        vx_ = k_start[6 + 3 * i]; vy_ = k_start[7 + 3 * i]; vz_ = k_start[8 + 3 * i]
        nv0, nv1, nv2, fc0, fc1, fc2 = sdirk2_pad(par, cpts, n_load, store, mp, dt, Ceff, Jf, vx_,
                                                  vy_, vz_, F0, F1, F2, Fs0, Fs1, Fs2)
        Fcon[i, 0] = fc0; Fcon[i, 1] = fc1; Fcon[i, 2] = fc2
    else:
        nv0, nv1, nv2 = solve3(mp, dt, Ceff, mp * vx_ + dt * (F0 + Fs0),
                               mp * vy_ + dt * (F1 + Fs1), mp * vz_ + dt * (F2 + Fs2))
        if store and n_load > 0:
            # the soil's damping and friction at the end-of-step velocity (Newton,
            # from the frozen-coefficient solution above): the frozen coefficient
            # mu F_n / |v_t| of the start of the step is a first-order error
            # whenever the sliding speed changes within the step
            nv0, nv1, nv2, Dr0, Dr1, Dr2 = implicit_friction(
                par, cpts, n_load, mp, dt, mp * vx_ + dt * (F0 + Fs0), mp * vy_ + dt * (F1 + Fs1),
                mp * vz_ + dt * (F2 + Fs2), nv0, nv1, nv2, Jf)
            Fcon[i, 0] = Fs0 - Dr0; Fcon[i, 1] = Fs1 - Dr1; Fcon[i, 2] = Fs2 - Dr2
        else:
            Fcon[i, 0] = Fs0 - (Ceff[0, 0] * nv0 + Ceff[0, 1] * nv1 + Ceff[0, 2] * nv2)
            Fcon[i, 1] = Fs1 - (Ceff[1, 0] * nv0 + Ceff[1, 1] * nv1 + Ceff[1, 2] * nv2)
            Fcon[i, 2] = Fs2 - (Ceff[2, 0] * nv0 + Ceff[2, 1] * nv1 + Ceff[2, 2] * nv2)
    return nv0, nv1, nv2, fp_e, fs0, fs1, acc_a, vx_, vy_, vz_


@njit(cache=True, inline="always", fastmath=FASTMATH)
def stiff_gear(n: int, i: int, consts: Vec7, loads: Vec3, u: Vec3, cE: Vec3, fs_j: Pair, s_dir: Dirs, kt_j: Pair,
               ct_j: Pair, Sc: Any, Eb: Vec3, dE: Vec3, F: Vec3, Fs: Vec3, vel: Vec3, settled: bool, pad: Vec3, r: Arr,
               R: Arr, A4: Arr, b4: Arr, Ceff: Arr, D6: Arr, G: Arr, work: Arr, ald: Arr,
               Fcon: Arr) -> tuple[float, float, float, float, float, float, float]:
    """The stiff-implicit gear's step (consts: dt, mp, J, cr as `explicit_gear`'s, then kp, cp, krt;
    pad: the footpad's position px, py, pz, m): kp, cp the bar's stiffness (N/m) and damping (N s/m); krt the
    hinge's tangent stiffness (N m/rad); kt_j, ct_j the struts' tangent stiffness (N/m) and damping
    (N s/m) along s_dir; Sc the soil's tangent stiffness (6 entries of a symmetric 3 x 3, N/m); A4,
    b4 the 4 x 4 system's storage; settled: the soil's damping of this footpad added to D6 (the
    settled step's body system, `forces.add_pad_damping`). Returns (nv0, nv1, nv2, fp_e, fs0, fs1,
    acc_a)."""
    dt, mp, J, cr, kp, cp, krt = consts; fp, Mtr, ad = loads; u0, u1, u2z = u; cE0, cE1, cE2 = cE
    F0, F1, F2 = F; Fs0, Fs1, Fs2 = Fs; vx_, vy_, vz_ = vel; px, py, pz = pad
    # stiff-implicit gear: (M + dt D + dt^2 S) y' = M y + dt F + dt D y in
    # y = (pad velocity, rod rate); D, S of bar, struts, hinge and soil
    jb3 = -(u0 * cE0 + u1 * cE1 + u2z * cE2)  # dL/dalpha of the bar, m/rad
    jb = (u0, u1, u2z, jb3)
    yv = (vx_, vy_, vz_, ad)
    cbar = dt * cp; kbar = dt * dt * kp
    for k in range(4):
        for c in range(4):
            A4[k, c] = (cbar + kbar) * jb[k] * jb[c]
    for k in range(3):
        for c in range(3):
            A4[k, c] += dt * Ceff[k, c]
    for j in range(2):
        sd = s_dir[j]
        csj = dt * ct_j[j] + dt * dt * kt_j[j]
        for k in range(3):
            for c in range(3):
                A4[k, c] += csj * sd[k] * sd[c]
    A4[0, 0] += dt * dt * Sc[0] + mp; A4[0, 1] += dt * dt * Sc[1]; A4[0, 2] += dt * dt * Sc[2]
    A4[1, 0] += dt * dt * Sc[1]; A4[1, 1] += dt * dt * Sc[3] + mp; A4[1, 2] += dt * dt * Sc[4]
    A4[2, 0] += dt * dt * Sc[2]; A4[2, 1] += dt * dt * Sc[4]; A4[2, 2] += dt * dt * Sc[5] + mp
    A4[3, 3] += J + dt * cr + dt * dt * krt
    # right-hand side: momentum + explicit forces + the damping of the gear
    # part of the velocities (bar, struts, hinge; the soil's is not explicit)
    jy = jb[0] * yv[0] + jb[1] * yv[1] + jb[2] * yv[2] + jb[3] * yv[3]
    F3 = fp * jb3 - Mtr - cr * ad
    b4[0] = mp * vx_ + dt * (F0 + Fs0) + dt * cp * jy * jb[0]
    b4[1] = mp * vy_ + dt * (F1 + Fs1) + dt * cp * jy * jb[1]
    b4[2] = mp * vz_ + dt * (F2 + Fs2) + dt * cp * jy * jb[2]
    b4[3] = J * ad + dt * F3 + dt * (cp * jy * jb3 + cr * ad)
    for j in range(2):
        sd = s_dir[j]
        sy = sd[0] * vx_ + sd[1] * vy_ + sd[2] * vz_
        for k in range(3):
            b4[k] += dt * ct_j[j] * sy * sd[k]
    solve4_spd(A4, b4)
    if settled:
        add_pad_damping(D6, R, Ceff, Sc, dt, px - r[n, 0], py - r[n, 1], pz - r[n, 2])
    nv0 = b4[0]; nv1 = b4[1]; nv2 = b4[2]; ad_new = b4[3]
    # end-of-step element forces (the reactions the body receives)
    jy_new = jb[0] * nv0 + jb[1] * nv1 + jb[2] * nv2 + jb3 * ad_new
    fp_e = fp - cp * (jy_new - jy) - dt * kp * jy_new
    fs0 = 0.0; fs1 = 0.0
    for j in range(2):
        sd = s_dir[j]
        sy = sd[0] * vx_ + sd[1] * vy_ + sd[2] * vz_
        sy_new = sd[0] * nv0 + sd[1] * nv1 + sd[2] * nv2
        fe = fs_j[j] - ct_j[j] * (sy_new - sy) - dt * kt_j[j] * sy_new
        if j == 0:
            fs0 = fe
        else:
            fs1 = fe
        for k in range(3):
            G[i, 10 + 3 * j + k] = sd[k]
    # the bar and strut work needs the body's mean velocity: after its update
    G[i, 0] = fp_e; G[i, 1] = u0; G[i, 2] = u1; G[i, 3] = u2z
    G[i, 4] = Eb[0]; G[i, 5] = Eb[1]; G[i, 6] = Eb[2]
    G[i, 7] = 0.5 * (ad + ad_new); G[i, 8] = fs0; G[i, 9] = fs1
    G[i, 16] = dE[0]; G[i, 17] = dE[1]; G[i, 18] = dE[2]
    Mrod = Mtr + cr * ad_new + dt * krt * ad_new
    acc_a = (ad_new - ad) / dt
    work[n, W_ROD] += dt * Mrod * 0.5 * (ad + ad_new)
    ald[n, i] = ad_new
    Fcon[i, 0] = Fs0 - (Ceff[0, 0] * nv0 + Ceff[0, 1] * nv1 + Ceff[0, 2] * nv2) \
        - dt * (Sc[0] * nv0 + Sc[1] * nv1 + Sc[2] * nv2)
    Fcon[i, 1] = Fs1 - (Ceff[1, 0] * nv0 + Ceff[1, 1] * nv1 + Ceff[1, 2] * nv2) \
        - dt * (Sc[1] * nv0 + Sc[3] * nv1 + Sc[4] * nv2)
    Fcon[i, 2] = Fs2 - (Ceff[2, 0] * nv0 + Ceff[2, 1] * nv1 + Ceff[2, 2] * nv2) \
        - dt * (Sc[2] * nv0 + Sc[4] * nv1 + Sc[5] * nv2)
    return nv0, nv1, nv2, fp_e, fs0, fs1, acc_a
