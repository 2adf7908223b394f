"""The compiled physics step (numba): forces of Sections 3.2-3.5 as named functions, one stepper.

One call advances every sample of a batch by `n_int` output intervals; samples never interact,
so a sample gives bit-identical numbers alone or inside any batch.

Forces per step and sample (all SI; world W = ENU, body B, see mars_lander_sim.common.frames),
each a function below that numba inlines into `advance`:
- `rod_tip`: buffer-rod tip E of the pseudo-rigid body (Section 3.3), link angle alpha_E with
  the prismatic shift S_E(alpha_E);
- `primary_strut`: a stiff bar (a numerical stand-in for the rigid strut) from E to the pad;
- `rod_moment`: elastic-plastic moment M = k_e (alpha - alpha_p) bounded by M_E(alpha)
  (forward) and -f M_E(first point) (reverse);
- `secondary_strut` (Eq. 1): one-way plastic cushion; loading branch F_S(D) with D_max = D,
  elastic unloading along k_s, no force in extension within the crushed length, a stiff end
  stop (slope k_s) beyond the original length, and (secondary_strut.end_stop_stiffness > 0)
  an elastic stop past the last stroke point, where D_max stops;
- `contact_disc` (Eq. 2) at the disc's sample points: F_n = K delta^eps + C_n s(delta)
  delta_dot (s ramps 0 -> 1 over the ramp depth; F_n >= 0), F_t = mu F_n v_t /
  sqrt(|v_t|^2 + v0^2) + c_t delta v_t against the local normal;
- `nozzle_contact` (contact.nozzle_contact): the same law at the nozzle-exit disc (centre and
  rim points, one footpad's weights), on the main body, explicit; its patch is the fifth;
- `engine_thrust` along the body axis, shut down at first contact after a delay, linear
  tail-off; `thruster_wrench`: given thrusts along their directions at their positions.

Time stepping (docs/model.md, "Time stepping"): semi-implicit (symplectic) Euler for the main
body. Each gear (footpad velocity, rod rate) is advanced either `explicit` (the impact phase) or
`stiff_implicit` (after the impact, when par[stiff_implicit] = 1), each one function of
core/model/gears.py (its docstring: the two updates).
The explicit gear's schemes (sim.fine_scheme): euler, verlet (drift-kick-drift), sdirk2 (its
second-order kick, core/model/kick.py) and sdirk2w (sdirk2 with the gear's stiff modes implicit in
the two SDIRK stages, `kick.w_gear`; compiled separately as `advance_w`).
"""

from __future__ import annotations

import math
import types
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit

from mars_lander_sim.core.model.forces import (  # noqa: F401  (slots and flags re-exported)
    FASTMATH, FLAG_OUT_OF_PATCH, FLAG_RUNAWAY, P_CN, P_CP, P_CROD, P_CS, P_CT, P_DELAY, P_DT, P_DT_FINE,
    P_EAX, P_EAY, P_EAZ, P_EPS, P_FINE_WIN, P_G, P_HOLD, P_HOLD_V, P_IMPLICIT, P_IX, P_IY, P_IZ, P_J, P_K,
    P_KP, P_KR, P_KS, P_L2, P_MB, P_MP, P_MU, P_PEN_MAX, P_POW_TABLE, P_RAMP, P_REST_T, P_REST_V, P_REV,
    P_DT_SET, P_IMPL_FINE, P_LOOKAHEAD, P_SET_V, P_NOZ_R, P_NOZZLE, P_ROD_RIGID, P_ROD_XMAX, P_STOP_K, P_STOP_REST, P_STRUT_UNL, P_ROD_UNL, P_STRUT_RIGID, P_STRUT_XMAX, P_T0, P_TAIL, P_THR_ON, P_TIPCOS,
    P_FRIC_IMPL, P_VERLET, P_HOLD_TOL, P_CRUSH_HOLD, P_SINK_FINE, P_FRIC_HOLD, P_FINE_WIN2, P_DT_HOLD, P_IMPL_HOLD, P_V0, P_WIN, POW_POINTS, POW_XMAX, ST_DIVERGED, ST_REST, ST_RUNNING, ST_TIPPED, W_ENGINE, W_EXT,
    W_PRIMARY, W_ROD, W_SOIL, W_STRUT, W_THRUSTERS, _rot, _rot_at, _table, contact_disc, disc_forces, engine_thrust,
    add_pad_damping, implicit_friction, nozzle_contact, power_table, solve_spd, primary_strut, rod_moment, rod_tip, rod_tip_at, secondary_strut, solve3, solve4_spd, thruster_wrench)
from mars_lander_sim.core.model.gears import explicit_gear, stiff_gear
from mars_lander_sim.core.model.kick import KICK_HIST, extrapolate, limit_pads, w_gear_step
from mars_lander_sim.core.model.record import record_interval
from mars_lander_sim.core.model.stepparts import ledger_bar_struts, quat_drift
from mars_lander_sim.core.model.params import N_PAR, SLOT
from mars_lander_sim.core.model.patch import block_max, disc_clear

__all__ = ["N_PAR", "KICK_HIST", "advance", "advance_w", "step_function", "P_VERLET", "P_HOLD_TOL", "block_max", "disc_clear", "P_FRIC_IMPL", "implicit_friction", "P_DT_SET", "P_SET_V", "P_IMPL_FINE", "P_LOOKAHEAD", "P_NOZ_R", "P_NOZZLE", "P_STOP_K", "P_STRUT_UNL", "P_ROD_UNL", "add_pad_damping", "nozzle_contact", "solve_spd", "FASTMATH", "FLAG_OUT_OF_PATCH", "FLAG_RUNAWAY", "P_CN", "P_CP", "P_CROD", "P_CS", "P_CT", "P_DELAY", "P_DT", "P_DT_FINE", "P_EAX", "P_EAY", "P_EAZ", "P_EPS", "P_FINE_WIN", "P_G", "P_HOLD", "P_HOLD_V", "P_IMPLICIT", "P_IX", "P_IY", "P_IZ", "P_J", "P_K", "P_KP", "P_KR", "P_KS", "P_L2", "P_MB", "P_MP", "P_MU", "P_PEN_MAX", "P_POW_TABLE", "P_RAMP", "P_REST_T", "P_REST_V", "P_REV", "P_ROD_RIGID", "P_ROD_XMAX", "P_STOP_REST", "P_STRUT_RIGID", "P_STRUT_XMAX", "P_T0", "P_TAIL", "P_THR_ON", "P_TIPCOS", "P_V0", "P_WIN", "POW_POINTS", "POW_XMAX", "ST_DIVERGED", "ST_REST", "ST_RUNNING", "ST_TIPPED", "W_ENGINE", "W_EXT", "W_PRIMARY", "W_ROD", "W_SOIL", "W_STRUT", "W_THRUSTERS", "_rot", "_table", "contact_disc", "engine_thrust", "power_table", "primary_strut", "rod_moment", "rod_tip", "secondary_strut", "solve3", "solve4_spd", "thruster_wrench"]
Arr = npt.NDArray[Any]
#: sim.fine_pad_velocity (kick.limit_pads)
P_PAD_MID = SLOT["fine_pad_velocity"]


def _advance(
        n_int: int, t0: float, out_dt: float, par: Arr, strut_tab: Arr, rod_tab: Arr,
        shift_tab: Arr, pow_tab: Arr, e_r: Arr, rod_pivot: Arr, sec_attach: Arr, prim_len0: Arr,
        sec_len0: Arr, disc_off: Arr, disc_w: Arr, thr_pos: Arr, thr_dir: Arr, H: Arr,
        GX: Arr, GY: Arr, Hb: Arr, org: Arr, res: float, noz_pts: Arr, Hn: Arr, GXn: Arr, GYn: Arr, orgn: Arr,
        resn: float, hn_max: Arr, r: Arr, v: Arr,
        q: Arr, w: Arr, p: Arr, pv: Arr, al: Arr, ald: Arr,
        alp: Arr, dmax: Arr, t_contact: Arr, t_fine: Arr, n_steps: Arr, skip: Arr, status: Arr, rest_clock: Arr,
        out_flag: Arr, thrust: Arr, ext_F: Arr, ext_M: Arr, ext_pad: Arr, ext_strut: Arr,
        ext_engine: Arr, work: Arr, kick_hist: Arr, rec_start: int, o_pos: Arr, o_quat: Arr, o_vel: Arr,
        o_omega: Arr, o_acc: Arr, o_stroke: Arr, o_alpha: Arr, o_shift: Arr, o_pad: Arr,
        o_padF: Arr, o_engine: Arr, o_thrust: Arr, o_contact: Arr, w_scheme: bool = False) -> int:
    """Advance all samples by n_int output intervals of out_dt; record each from index rec_start.

    Each interval is integrated with the fine step par[P_DT_FINE] (explicit gear) until
    par[P_FINE_WIN] s after the sample's first contact (the impact) and until t_fine[n, 0] (s),
    which moves to t + par[P_HOLD] whenever, after the first contact, a footpad is off the ground
    and falling faster than par[P_HOLD_V] (its landing again is a new impact) or a secondary
    strut crushes faster than par[P_HOLD_V] (the impact goes on); with par[P_DT] otherwise (the stiff-implicit gear if
    par[P_IMPLICIT] = 1). Session 7 switches (all off by default: the stepping above exactly): past
    par[P_FINE_WIN2] s after first contact the rest of the window and the holds run on the recontact
    step par[P_DT_HOLD] (gear par[P_IMPL_HOLD], end-of-step friction par[P_FRIC_HOLD]), and a strut
    crushing (or, par[P_SINK_FINE], a footpad on the ground sinking) that fast puts the sample back on
    the fine step until t_fine[n, 1] = t + par[P_CRUSH_HOLD]; n_steps[:, 3] counts the recontact steps.
    Session 8 switches (off by default): par[P_VERLET] = 1 makes every explicit-gear step
    drift-kick-drift (positions half a step on, the forces there at t + dt / 2, the kick, the other
    half-drift with the new velocities); par[P_HOLD_TOL] > 0 (m/s) bounds the recontact step's local
    error: each explicit step estimates it from the body's second velocity difference (centre plus
    the farthest rod pivot times the rate's), t_fine[n, 2] keeps the interval's largest as a rate
    (m/s^3, 1e300 after a coarse interval); a recontact interval starts on par[P_DT_HOLD] only when
    that rate times its square is below the bound, and a step above it puts the rest of the
    interval on the fine step.

    H, GX, GY (N, 4, ny, nx): each footpad's terrain patch (height, m; gradient); Hb: its block
    maxima (`forces.block_max`, m), with which a footpad disc clear of the ground skips its points.

    kick_hist (N, KICK_HIST): sdirk2's velocity history per sample, carried from one call to the next
    (state, like r and v): [:, :18] the last step's start-of-step body velocity (m/s), rate (rad/s) and
    footpad velocities (m/s), [:, 18] its length (s), [:, 19] 1 if it was an sdirk2 step (its
    velocities extrapolate to the middle of the next), else 0; [:, 20:32] the footpads' last velocity
    slopes (m/s^2) and [:, 32] 1 if they are valid (sim.fine_pad_velocity limited, `kick.limit_pads`);
    zeros for a fresh sample.

    Returns the number of records written. Arrays are modified in place (state and outputs).
    """
    N = r.shape[0]
    g = par[P_G]
    mb = par[P_MB]; mp = par[P_MP]; J = par[P_J]
    kp = par[P_KP]; cp = par[P_CP]; ks = par[P_KS]; cs = par[P_CS]; kr = par[P_KR]; cr = par[P_CROD]
    strut_rigid = par[P_STRUT_RIGID] > 0.5; rod_rigid = par[P_ROD_RIGID] > 0.5
    ku_s = par[P_STRUT_UNL] * ks; ku_r = par[P_ROD_UNL] * kr  # unloading slopes, N/m and N m/rad
    new_rule = par[P_LOOKAHEAD] < 1e299  # the impact rule with a look-ahead (else: any falling footpad)
    Ib0 = par[P_IX]; Ib1 = par[P_IY]; Ib2 = par[P_IZ]
    n_rec = 0
    thr_applied = False
    R = np.empty((3, 3))
    Ceff = np.zeros((3, 3))
    Fcon = np.zeros((4, 3))
    A4 = np.zeros((4, 4))
    b4 = np.zeros(4)
    sf = np.zeros(2, dtype=np.int64)
    G = np.zeros((4, 19))
    pv_old = np.zeros((4, 3))  # per gear, stiff-implicit step: forces and directions for the ledger
    sink_fine = par[P_SINK_FINE] > 0.5  # a footpad sinking fast re-arms the fine step too (sim.sink_fine)
    fric_hold = par[P_FRIC_HOLD] > 0.5  # the same on the recontact step only (sim.recontact_friction)
    fric_impl = par[P_FRIC_IMPL] > 0.5  # the fine step's friction at the end-of-step velocity (Newton)
    scheme_verlet = par[P_VERLET] > 0.5  # the explicit-gear steps drift-kick-drift (sim.fine_scheme)
    scheme_kick2 = par[P_VERLET] > 1.5  # ... with the second-order kick (sdirk2; core/model/kick.py)
    # sdirk2w's return mapping (kick.w_gear): on, and the laws' constants
    w_laws = (True, (kr, par[P_REV], rod_rigid, par[P_ROD_XMAX], ku_r),
              (ks, cs, strut_rigid, par[P_STRUT_XMAX], par[P_STOP_K], ku_s))
    k_start = np.zeros(18)  # sdirk2: the start-of-step velocities (body v, w, pads) and the last step's
    k_prev = np.zeros(18)
    pad_mid = int(par[P_PAD_MID] + 0.5)  # sim.fine_pad_velocity: 0 extrapolated, 1 limited, 2 start, 3 limited2, 4 vanleer
    k_slope = np.zeros(13)  # the footpads' last velocity slopes (m/s^2) and their validity (kick.limit_pads)
    hold_tol = par[P_HOLD_TOL]  # m/s, the recontact step's local body-velocity error bound (0: off)
    b_max = 0.0  # m, the farthest rod pivot from the centre of mass (the error of a body point)
    for i in range(4):
        b_max = max(b_max, math.sqrt(rod_pivot[i, 0] ** 2 + rod_pivot[i, 1] ** 2 + rod_pivot[i, 2] ** 2))
    dvb0 = 0.0; dvb1 = 0.0; dvb2 = 0.0; dwb0 = 0.0; dwb1 = 0.0; dwb2 = 0.0
    cpts = np.zeros((disc_off.shape[0], 7))  # the loaded disc points of one pad (contact_disc's store)
    Jf = np.zeros((3, 3))
    D6 = np.zeros((6, 6))  # settled step: the body's soil damping (body frame), and its system
    b6 = np.zeros(6)
    k_set = int(par[P_DT_SET] / out_dt + 0.5)  # output intervals per settled step (< 2: none)
    disc_r = 0.0  # m, the footpad disc's radius (its farthest sample point)
    for m in range(disc_off.shape[0]):
        disc_r = max(disc_r, math.sqrt(disc_off[m, 0] ** 2 + disc_off[m, 1] ** 2))
    for n in range(N):
        n_rec = 0
        # sdirk2: the last step was one (its velocities extrapolate), k_dt its length (s), k_prev its
        # start-of-step velocities: the sample's history from its last call (kick_hist), so that the
        # trajectory does not depend on how the caller chunks time into calls
        k_ok = kick_hist[n, 19] > 0.5
        k_dt = kick_hist[n, 18]
        for k in range(18):
            k_prev[k] = kick_hist[n, k]
        for k in range(13):
            k_slope[k] = kick_hist[n, 20 + k]
        for jint in range(n_int):
            implicit = False
            settled = False
            held = False
            t_int = t0 + jint * out_dt
            if skip[n] > 0:
                skip[n] -= 1  # inside the last settled step: its end state is recorded again
                dt = par[P_DT]
                n_sub = 0
            else:
                if t_int < t_contact[n] + par[P_FINE_WIN2] or t_int < t_fine[n, 1]:
                    dt = par[P_DT_FINE]  # the impact (before the first contact too: t_contact = 1e300)
                    implicit = par[P_IMPL_FINE] > 0.5
                elif t_int < t_contact[n] + par[P_FINE_WIN] or t_int < t_fine[n, 0]:
                    # the rest of the window and the recontact holds: the recontact step (when it is
                    # the fine step itself, the fine step's gear: the session-6 stepping exactly)
                    dt = par[P_DT_HOLD]
                    held = True
                    if hold_tol > 0.0 and t_fine[n, 2] * dt * dt > hold_tol:
                        dt = par[P_DT_FINE]  # the last interval's error rate: the long step's error above tol
                    implicit = (par[P_IMPL_HOLD] > 0.5) if dt != par[P_DT_FINE] else (par[P_IMPL_FINE] > 0.5)
                else:
                    dt = par[P_DT]
                    implicit = par[P_IMPLICIT] > 0.5
                    # settled: after the thruster window, slow; one step of k_set output intervals
                    if k_set > 1 and implicit and t_int > t_contact[n] + par[P_DELAY] + par[P_TAIL] + par[P_WIN]:
                        sp2 = v[n, 0] ** 2 + v[n, 1] ** 2 + v[n, 2] ** 2
                        om2 = w[n, 0] ** 2 + w[n, 1] ** 2 + w[n, 2] ** 2
                        if sp2 < par[P_SET_V] ** 2 and om2 < par[P_SET_V] ** 2:
                            settled = True
                            dt = k_set * out_dt
                            skip[n] = k_set - 1
                n_sub = 1 if settled else int(out_dt / dt + 0.5)
            if status[n] == ST_RUNNING and n_sub > 0:
                n_steps[n, 0 if dt == par[P_DT_FINE] else (3 if held else (2 if settled else 1))] += n_sub
            if settled:
                for k in range(6):
                    for c in range(6):
                        D6[k, c] = 0.0
            verlet = scheme_verlet and not implicit and not settled
            est = hold_tol > 0.0 and n_sub > 1 and not implicit and not settled  # the step-error rate
            est_max = 0.0
            seg_t0 = t0 + jint * out_dt  # s, the start of the steps of length dt (a switch: a second segment)
            n_seg = n_sub
            k_rest = 0  # steps of length dt left when the bound put the rest of the interval on the fine step
            for seg in range(2):
                if seg == 1:
                    if k_rest == 0:
                        break
                    ratio = int(dt / par[P_DT_FINE] + 0.5)
                    n_steps[n, 3] -= k_rest
                    n_steps[n, 0] += k_rest * ratio
                    seg_t0 = seg_t0 + n_seg * dt
                    n_seg = k_rest * ratio
                    dt = par[P_DT_FINE]
                for sub in range(n_seg):
                    t = seg_t0 + sub * dt
                    if status[n] == ST_RUNNING:
                        tf = t  # s, the time the forces are taken at (verlet: the middle of the step)
                        dth = dt  # s, the drift after the kick (verlet: half of it, the other half before)
                        if verlet:
                            # drift-kick-drift (sim.fine_scheme verlet): positions half a step on with the
                            # start-of-step velocities; the forces below at these positions
                            dth = 0.5 * dt
                            tf = t + dth
                            for k in range(3):
                                r[n, k] += dth * v[n, k]
                            quat_drift(q, n, w[n, 0], w[n, 1], w[n, 2], dth)
                            for i in range(4):
                                al[n, i] += dth * ald[n, i]
                                for k in range(3):
                                    p[n, i, k] += dth * pv[n, i, k]
                        kick2 = verlet and scheme_kick2
                        if kick2:  # the forces below at the mid-step velocities (extrapolated), the bases kept
                            extrapolate(n, v, w, pv, 0.5 * dt / k_dt if k_ok else 0.0, k_start, k_prev)
                            if pad_mid > 0:  # the footpads' increments limited or none (sim.fine_pad_velocity)
                                limit_pads(n, pv, pad_mid, dt, k_ok, k_start, k_slope)
                        _rot_at(q, n, R)
                        Fb0 = 0.0; Fb1 = 0.0; Fb2 = -mb * g
                        Mb0 = 0.0; Mb1 = 0.0; Mb2 = 0.0  # body-frame moment
                        sf[0] = 0; sf[1] = 0
                        airborne = False
                        crushing = False  # a strut crushing fast this step (sim.crush_fine_hold)
                        wx = w[n, 0]; wy = w[n, 1]; wz = w[n, 2]
                        touched = False
                        for i in range(4):
                            sf[1] = 0
                            # --- buffer rod tip E (body frame) and its velocity, world
                            a = al[n, i]
                            # (`rod_tip`, its table lookups here: no reference counting per gear and step)
                            S_E = _table(shift_tab, par[P_ROD_XMAX], a)
                            dS_E = (_table(shift_tab, par[P_ROD_XMAX], a + 1e-5) - S_E) / 1e-5
                            Eb, dE = rod_tip_at(a, e_r[i, 0], e_r[i, 1], rod_pivot[i, 0], rod_pivot[i, 1], rod_pivot[i, 2],
                                                par[P_L2], S_E, dS_E)
                            ad = ald[n, i]
                            vrel0 = dE[0] * ad; vrel1 = dE[1] * ad; vrel2 = dE[2] * ad
                            vb0 = wy * Eb[2] - wz * Eb[1] + vrel0
                            vb1 = wz * Eb[0] - wx * Eb[2] + vrel1
                            vb2 = wx * Eb[1] - wy * Eb[0] + vrel2
                            Ew0 = r[n, 0] + R[0, 0] * Eb[0] + R[0, 1] * Eb[1] + R[0, 2] * Eb[2]
                            Ew1 = r[n, 1] + R[1, 0] * Eb[0] + R[1, 1] * Eb[1] + R[1, 2] * Eb[2]
                            Ew2 = r[n, 2] + R[2, 0] * Eb[0] + R[2, 1] * Eb[1] + R[2, 2] * Eb[2]
                            vEw0 = v[n, 0] + R[0, 0] * vb0 + R[0, 1] * vb1 + R[0, 2] * vb2
                            vEw1 = v[n, 1] + R[1, 0] * vb0 + R[1, 1] * vb1 + R[1, 2] * vb2
                            vEw2 = v[n, 2] + R[2, 0] * vb0 + R[2, 1] * vb1 + R[2, 2] * vb2
                            # dE/dalpha in the world frame (the rod's column of the bar Jacobian)
                            cE0 = R[0, 0] * dE[0] + R[0, 1] * dE[1] + R[0, 2] * dE[2]
                            cE1 = R[1, 0] * dE[0] + R[1, 1] * dE[1] + R[1, 2] * dE[2]
                            cE2 = R[2, 0] * dE[0] + R[2, 1] * dE[1] + R[2, 2] * dE[2]
                            px = p[n, i, 0]; py = p[n, i, 1]; pz = p[n, i, 2]
                            vx_ = pv[n, i, 0]; vy_ = pv[n, i, 1]; vz_ = pv[n, i, 2]
                            # --- primary strut (stiff bar E -> pad)
                            fp, u0, u1, u2z, Ldot = primary_strut(kp, cp, prim_len0[i], px - Ew0, py - Ew1, pz - Ew2,
                                                                  vx_ - vEw0, vy_ - vEw1, vz_ - vEw2)
                            # --- rod elastic-plastic moment
                            Mtr, alp_new, krt = rod_moment(a, alp[n, i], kr, par[P_REV], rod_rigid, rod_tab, par[P_ROD_XMAX],
                                                         ku_r)
                            if new_rule and alp_new != alp[n, i] and abs(ad) * par[P_L2] > par[P_HOLD_V]:
                                airborne = True  # the rod yields fast: the impact goes on
                            if w_scheme:
                                b4[0] = alp[n, i]  # sdirk2w: the start-of-step state for the return mapping
                            alp[n, i] = alp_new
                            # --- secondary struts (Eq. 1): force, direction, tangent, damping
                            F0 = fp * u0; F1 = fp * u1; F2 = fp * u2z - mp * g
                            fs_j = (0.0, 0.0)
                            s_dir = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
                            kt_j = (0.0, 0.0)
                            ct_j = (0.0, 0.0)
                            Lsd_j = (0.0, 0.0)
                            for j in range(2):
                                Ab0 = sec_attach[i, j, 0]; Ab1 = sec_attach[i, j, 1]; Ab2 = sec_attach[i, j, 2]
                                Aw0 = r[n, 0] + R[0, 0] * Ab0 + R[0, 1] * Ab1 + R[0, 2] * Ab2
                                Aw1 = r[n, 1] + R[1, 0] * Ab0 + R[1, 1] * Ab1 + R[1, 2] * Ab2
                                Aw2 = r[n, 2] + R[2, 0] * Ab0 + R[2, 1] * Ab1 + R[2, 2] * Ab2
                                vA0 = wy * Ab2 - wz * Ab1; vA1 = wz * Ab0 - wx * Ab2; vA2 = wx * Ab1 - wy * Ab0
                                vAw0 = v[n, 0] + R[0, 0] * vA0 + R[0, 1] * vA1 + R[0, 2] * vA2
                                vAw1 = v[n, 1] + R[1, 0] * vA0 + R[1, 1] * vA1 + R[1, 2] * vA2
                                vAw2 = v[n, 2] + R[2, 0] * vA0 + R[2, 1] * vA1 + R[2, 2] * vA2
                                s0 = px - Aw0; s1 = py - Aw1; s2 = pz - Aw2
                                Ls = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
                                s0 /= Ls; s1 /= Ls; s2 /= Ls
                                Lsd = s0 * (vx_ - vAw0) + s1 * (vy_ - vAw1) + s2 * (vz_ - vAw2)
                                if sec_len0[i, j] - Ls > dmax[n, i, j] and Lsd < -par[P_HOLD_V]:
                                    airborne = True  # crushing fast: the impact goes on
                                    crushing = True
                                fs, dm, kt, ct = secondary_strut(sec_len0[i, j] - Ls, dmax[n, i, j], Lsd, ext_strut[n, i, j],
                                                                 ks, cs, strut_rigid, strut_tab, par[P_STRUT_XMAX],
                                                                 par[P_STOP_K], ku_s)
                                if w_scheme:  # sdirk2w: the start-of-step crush and the compression here
                                    b4[1 + j] = dmax[n, i, j]; Fcon[i, j] = sec_len0[i, j] - Ls
                                dmax[n, i, j] = dm
                                F0 += fs * s0; F1 += fs * s1; F2 += fs * s2
                                if j == 0:
                                    fs_j = (fs, fs_j[1]); s_dir = ((s0, s1, s2), s_dir[1])
                                    kt_j = (kt, kt_j[1]); ct_j = (ct, ct_j[1]); Lsd_j = (Lsd, Lsd_j[1])
                                else:
                                    fs_j = (fs_j[0], fs); s_dir = (s_dir[0], (s0, s1, s2))
                                    kt_j = (kt_j[0], kt); ct_j = (ct_j[0], ct); Lsd_j = (Lsd_j[0], Lsd)
                            F0 += ext_pad[n, i, 0]; F1 += ext_pad[n, i, 1]; F2 += ext_pad[n, i, 2]
                            # --- footpad-soil contact (Eq. 2) at the disc points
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
                            store = (fric_impl or (held and fric_hold)) and not implicit
                            need_s = implicit or (w_scheme and kick2)  # Sc: read by the stiff gears only
                            Fs0, Fs1, Fs2, Sc, gap_min, v_app, n_load = disc_forces(
                                par, pow_tab, disc_off, disc_w, H, GX, GY, Hb, org, n, i, res, disc_r, px, py, pz,
                                a0, a1, a2, b0, b1, b2, vx_, vy_, vz_, Ceff, sf, cpts, (new_rule, store, need_s))
                            if sf[1] != 0:
                                touched = True
                                if sink_fine and vz_ < -par[P_HOLD_V]:
                                    crushing = True  # a footpad sinks into the soil fast: an impact (sim.sink_fine)
                            if new_rule:
                                if v_app > par[P_HOLD_V] and gap_min < v_app * par[P_LOOKAHEAD]:
                                    airborne = True  # landing within the look-ahead, or penetrating fast: an impact
                            elif sf[1] == 0 and vz_ < -par[P_HOLD_V]:
                                airborne = True  # off the ground and falling: it will land again
                            if w_scheme and kick2:
                                # sdirk2w (kick.w_gear_step): the gear's stiff modes implicit in the two SDIRK stages,
                                # from the start-of-step velocities (the forces above took the extrapolated pad ones)
                                vx_ = k_start[6 + 3 * i]; vy_ = k_start[7 + 3 * i]; vz_ = k_start[8 + 3 * i]
                                nv0, nv1, nv2, fp_e, fs0, fs1, acc_a = w_gear_step(
                                    A4, (dt, mp, J, kp, cp, krt, cr), (fp, Ldot, Mtr), (u0, u1, u2z), (cE0, cE1, cE2), s_dir,
                                    fs_j, kt_j, ct_j, Lsd_j, Sc, Ceff, (Fs0, Fs1, Fs2), (F0, F1, F2), (vx_, vy_, vz_, ad),
                                    n, i, p, pv, al, ald, Fcon, G, work, Eb, dE, a, w_laws,
                                    (rod_tab, strut_tab, ext_strut, alp, dmax, b4))
                            elif not implicit:
                                # explicit gear: rod and pad forces at the start of the step, the soil's damping
                                # and friction implicit in the pad velocity (gears.explicit_gear)
                                nv0, nv1, nv2, fp_e, fs0, fs1, acc_a, vx_, vy_, vz_ = explicit_gear(
                                    n, i, (dt, mp, J, cr), (fp, Mtr, ad), (u0, u1, u2z), (cE0, cE1, cE2), fs_j, s_dir, Eb, dE,
                                    (F0, F1, F2), (Fs0, Fs1, Fs2), (vx_, vy_, vz_), kick2, store, n_load, par, cpts, Ceff, Jf, k_start,
                                    G, work, ald, Fcon)
                            else:
                                # stiff-implicit gear: (M + dt D + dt^2 S) y' = M y + dt F + dt D y in y = (pad
                                # velocity, rod rate); D, S of bar, struts, hinge and soil (gears.stiff_gear)
                                nv0, nv1, nv2, fp_e, fs0, fs1, acc_a = stiff_gear(
                                    n, i, (dt, mp, J, cr, kp, cp, krt), (fp, Mtr, ad), (u0, u1, u2z), (cE0, cE1, cE2), fs_j, s_dir,
                                    kt_j, ct_j, Sc, Eb, dE, (F0, F1, F2), (Fs0, Fs1, Fs2), (vx_, vy_, vz_), settled, (px, py, pz), r,
                                    R, A4, b4, Ceff, D6, G, work, ald, Fcon)
                            # --- reactions on the body: the bar at E, the struts at their joints; the
                            # moment that accelerates the rod link is not passed on to the body (axis of
                            # alpha_E is e_r x e_z = (e_r1, -e_r0, 0) in the body frame)
                            FEb0 = -(R[0, 0] * fp_e * u0 + R[1, 0] * fp_e * u1 + R[2, 0] * fp_e * u2z)
                            FEb1 = -(R[0, 1] * fp_e * u0 + R[1, 1] * fp_e * u1 + R[2, 1] * fp_e * u2z)
                            FEb2 = -(R[0, 2] * fp_e * u0 + R[1, 2] * fp_e * u1 + R[2, 2] * fp_e * u2z)
                            Mb0 -= J * acc_a * e_r[i, 1]
                            Mb1 += J * acc_a * e_r[i, 0]
                            Fb0 += R[0, 0] * FEb0 + R[0, 1] * FEb1 + R[0, 2] * FEb2
                            Fb1 += R[1, 0] * FEb0 + R[1, 1] * FEb1 + R[1, 2] * FEb2
                            Fb2 += R[2, 0] * FEb0 + R[2, 1] * FEb1 + R[2, 2] * FEb2
                            Mb0 += Eb[1] * FEb2 - Eb[2] * FEb1
                            Mb1 += Eb[2] * FEb0 - Eb[0] * FEb2
                            Mb2 += Eb[0] * FEb1 - Eb[1] * FEb0
                            for j in range(2):
                                fs = fs0 if j == 0 else fs1
                                s0, s1, s2 = s_dir[j]
                                Ab0 = sec_attach[i, j, 0]; Ab1 = sec_attach[i, j, 1]; Ab2 = sec_attach[i, j, 2]
                                Fb0 -= fs * s0; Fb1 -= fs * s1; Fb2 -= fs * s2
                                # moment in body frame: A_b x (R^T (-fs s))
                                fb0 = -(R[0, 0] * s0 + R[1, 0] * s1 + R[2, 0] * s2) * fs
                                fb1 = -(R[0, 1] * s0 + R[1, 1] * s1 + R[2, 1] * s2) * fs
                                fb2 = -(R[0, 2] * s0 + R[1, 2] * s1 + R[2, 2] * s2) * fs
                                Mb0 += Ab1 * fb2 - Ab2 * fb1
                                Mb1 += Ab2 * fb0 - Ab0 * fb2
                                Mb2 += Ab0 * fb1 - Ab1 * fb0
                            pv_old[i, 0] = vx_; pv_old[i, 1] = vy_; pv_old[i, 2] = vz_
                            pv[n, i, 0] = nv0; pv[n, i, 1] = nv1; pv[n, i, 2] = nv2

                            # work with the step's mean velocity, so the ledger matches the kinetic energy change
                            mv0 = 0.5 * (nv0 + vx_); mv1 = 0.5 * (nv1 + vy_); mv2 = 0.5 * (nv2 + vz_)
                            work[n, W_SOIL] -= dt * (Fcon[i, 0] * mv0 + Fcon[i, 1] * mv1 + Fcon[i, 2] * mv2)
                            work[n, W_EXT] += dt * (ext_pad[n, i, 0] * mv0 + ext_pad[n, i, 1] * mv1 + ext_pad[n, i, 2] * mv2)
                            # the rod angle integrates after its velocity update (symplectic)
                            al[n, i] += dth * ald[n, i]
                        # --- nozzle-exit disc on the ground (Eq. 2, explicit in the body state), when
                        # its lowest point can be below the highest node of its patch
                        Fz0 = 0.0; Fz1 = 0.0; Fz2 = 0.0; Mz0 = 0.0; Mz1 = 0.0; Mz2 = 0.0
                        if par[P_NOZZLE] > 0.5:
                            zc = r[n, 2] + R[2, 0] * noz_pts[0, 0] + R[2, 1] * noz_pts[0, 1] + R[2, 2] * noz_pts[0, 2]
                            if zc - par[P_NOZ_R] < hn_max[n]:
                                Fz0, Fz1, Fz2, Mz0, Mz1, Mz2, _pwz, fastz = nozzle_contact(
                                    par, pow_tab, noz_pts, Hn[n], GXn[n], GYn[n], orgn[n], resn, R, r[n, 0], r[n, 1],
                                    r[n, 2], v[n, 0], v[n, 1], v[n, 2], wx, wy, wz, sf)
                                Fb0 += Fz0; Fb1 += Fz1; Fb2 += Fz2
                                Mb0 += Mz0; Mb1 += Mz1; Mb2 += Mz2
                                if fastz:
                                    airborne = True  # the nozzle hits the ground: an impact, the fine step
                        out_flag[n] |= sf[0]
                        if sf[0] & FLAG_RUNAWAY:
                            status[n] = ST_DIVERGED
                        # --- first contact; a footpad off the ground afterwards keeps the fine step
                        if touched and t_contact[n] > 1e300:
                            t_contact[n] = tf
                        if airborne and tf > t_contact[n]:
                            t_fine[n, 0] = tf + par[P_HOLD]
                        if crushing and tf > t_contact[n] and par[P_CRUSH_HOLD] > 0.0:
                            t_fine[n, 1] = tf + par[P_CRUSH_HOLD]
                        # --- main engine and thrusters
                        if ext_engine[n] == ext_engine[n]:  # not NaN: an extension sets the thrust
                            Te = ext_engine[n]
                        else:
                            Te = engine_thrust(tf, t_contact[n], par[P_T0], par[P_DELAY], par[P_TAIL])
                        ex = par[P_EAX]; ey = par[P_EAY]; ez = par[P_EAZ]
                        Fe0 = Te * (R[0, 0] * ex + R[0, 1] * ey + R[0, 2] * ez)
                        Fe1 = Te * (R[1, 0] * ex + R[1, 1] * ey + R[1, 2] * ez)
                        Fe2 = Te * (R[2, 0] * ex + R[2, 1] * ey + R[2, 2] * ez)
                        Fb0 += Fe0; Fb1 += Fe1; Fb2 += Fe2
                        Ft0 = 0.0; Ft1 = 0.0; Ft2 = 0.0; Mt0 = 0.0; Mt1 = 0.0; Mt2 = 0.0
                        t_off = t_contact[n] + par[P_DELAY] + par[P_TAIL]
                        window = par[P_THR_ON] > 0.5 and tf >= t_off and tf < t_off + par[P_WIN]
                        thr_applied = window
                        if window:
                            Ft0, Ft1, Ft2, Mt0, Mt1, Mt2 = thruster_wrench(R, thrust[n], thr_pos, thr_dir)
                        Fb0 += Ft0; Fb1 += Ft1; Fb2 += Ft2
                        Mb0 += Mt0; Mb1 += Mt1; Mb2 += Mt2
                        Fb0 += ext_F[n, 0]; Fb1 += ext_F[n, 1]; Fb2 += ext_F[n, 2]
                        Mb0 += ext_M[n, 0]; Mb1 += ext_M[n, 1]; Mb2 += ext_M[n, 2]
                        # --- rigid body (symplectic Euler; Euler's equations in the body frame)
                        if kick2:  # from the start-of-step velocities (the forces took the extrapolated ones;
                            # the gyroscopic term takes the start-of-step rate: the ledger's mean rate needs it)
                            for k in range(3):
                                v[n, k] = k_start[k]; w[n, k] = k_start[3 + k]
                            wx = k_start[3]; wy = k_start[4]; wz = k_start[5]
                            k_ok = True; k_dt = dt
                        else:
                            k_ok = False
                        vo0 = v[n, 0]; vo1 = v[n, 1]; vo2 = v[n, 2]
                        if settled:
                            # linearly implicit in the body velocity (body frame): (M + dt D) dV = dt F,
                            # D the soil damping of the pads as if fixed to the body (a W-matrix: the
                            # step stays first-order consistent, the body-on-soil mode is damped)
                            b6[0] = dt * (R[0, 0] * Fb0 + R[1, 0] * Fb1 + R[2, 0] * Fb2)
                            b6[1] = dt * (R[0, 1] * Fb0 + R[1, 1] * Fb1 + R[2, 1] * Fb2)
                            b6[2] = dt * (R[0, 2] * Fb0 + R[1, 2] * Fb1 + R[2, 2] * Fb2)
                            b6[3] = dt * (Mb0 - (Ib2 - Ib1) * wy * wz)
                            b6[4] = dt * (Mb1 - (Ib0 - Ib2) * wz * wx)
                            b6[5] = dt * (Mb2 - (Ib1 - Ib0) * wx * wy)
                            for k in range(6):
                                for c in range(6):
                                    D6[k, c] *= dt
                            D6[0, 0] += mb; D6[1, 1] += mb; D6[2, 2] += mb
                            D6[3, 3] += Ib0; D6[4, 4] += Ib1; D6[5, 5] += Ib2
                            solve_spd(D6, b6)
                            dv0 = R[0, 0] * b6[0] + R[0, 1] * b6[1] + R[0, 2] * b6[2]
                            dv1 = R[1, 0] * b6[0] + R[1, 1] * b6[1] + R[1, 2] * b6[2]
                            dv2 = R[2, 0] * b6[0] + R[2, 1] * b6[1] + R[2, 2] * b6[2]
                            acc0 = dv0 / dt; acc1 = dv1 / dt; acc2 = dv2 / dt
                            v[n, 0] += dv0; v[n, 1] += dv1; v[n, 2] += dv2
                            w[n, 0] += b6[3]; w[n, 1] += b6[4]; w[n, 2] += b6[5]
                        else:
                            acc0 = Fb0 / mb; acc1 = Fb1 / mb; acc2 = Fb2 / mb
                            v[n, 0] += dt * acc0; v[n, 1] += dt * acc1; v[n, 2] += dt * acc2
                            w[n, 0] += dt * (Mb0 - (Ib2 - Ib1) * wy * wz) / Ib0
                            w[n, 1] += dt * (Mb1 - (Ib0 - Ib2) * wz * wx) / Ib1
                            w[n, 2] += dt * (Mb2 - (Ib1 - Ib0) * wx * wy) / Ib2
                        if est:
                            # the step's local velocity error ~ dt^2 |da/dt| / 2 ~ |dv_k - dv_k-1| / 2 (the
                            # second difference of two steps of the same length), of the body's centre plus
                            # b_max times that of its rate (a bound for its gear attachments), m/s
                            e0 = v[n, 0] - vo0 - dvb0; e1 = v[n, 1] - vo1 - dvb1; e2 = v[n, 2] - vo2 - dvb2
                            f0 = w[n, 0] - wx - dwb0; f1 = w[n, 1] - wy - dwb1; f2 = w[n, 2] - wz - dwb2
                            dvb0 = v[n, 0] - vo0; dvb1 = v[n, 1] - vo1; dvb2 = v[n, 2] - vo2
                            dwb0 = w[n, 0] - wx; dwb1 = w[n, 1] - wy; dwb2 = w[n, 2] - wz
                            if sub > 0:
                                err = 0.5 * (math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
                                             + b_max * math.sqrt(f0 * f0 + f1 * f1 + f2 * f2))
                                est_max = max(est_max, err / (dt * dt))
                                if held and seg == 0 and dt != par[P_DT_FINE] and err > hold_tol and sub < n_seg - 1:
                                    k_rest = n_seg - 1 - sub  # above the bound: the rest of the interval on the fine step
                        for k in range(3):
                            r[n, k] += dth * v[n, k]
                        mv0 = 0.5 * (vo0 + v[n, 0]); mv1 = 0.5 * (vo1 + v[n, 1]); mv2 = 0.5 * (vo2 + v[n, 2])
                        mw0 = 0.5 * (wx + w[n, 0]); mw1 = 0.5 * (wy + w[n, 1]); mw2 = 0.5 * (wz + w[n, 2])
                        work[n, W_ENGINE] += dt * (Fe0 * mv0 + Fe1 * mv1 + Fe2 * mv2)
                        # the nozzle contact's work with the body's mean velocities (F . v_P = F . v + M_B . w)
                        work[n, W_SOIL] -= dt * (Fz0 * mv0 + Fz1 * mv1 + Fz2 * mv2 + Mz0 * mw0 + Mz1 * mw1 + Mz2 * mw2)
                        ledger_bar_struts(dt, R, G, mv0, mv1, mv2, mw0, mw1, mw2, pv, n, pv_old, sec_attach, work)
                        work[n, W_THRUSTERS] += dt * (Ft0 * mv0 + Ft1 * mv1 + Ft2 * mv2 + Mt0 * mw0 + Mt1 * mw1 + Mt2 * mw2)
                        work[n, W_EXT] += dt * (ext_F[n, 0] * mv0 + ext_F[n, 1] * mv1 + ext_F[n, 2] * mv2
                                                + ext_M[n, 0] * mw0 + ext_M[n, 1] * mw1 + ext_M[n, 2] * mw2)
                        # quaternion: q <- q * exp(w h / 2), h = dt (the second half-drift of the verlet step: dt / 2)
                        quat_drift(q, n, w[n, 0], w[n, 1], w[n, 2], dth)
                        for i in range(4):
                            for k in range(3):
                                p[n, i, k] += dth * pv[n, i, k]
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
                    if k_rest > 0 and seg == 0:
                        n_seg = sub + 1
                        break
            if hold_tol > 0.0:
                t_fine[n, 2] = est_max if est else 1e300  # unknown after a coarse or settled interval
            # --- record at the end of the interval (the state at t0 + (jint + 1) out_dt)
            k_o = rec_start + n_rec
            record_interval(k_o, n, n_sub, (r, v, w, q, al, dmax, p, Fcon), (o_acc_now0, o_acc_now1, o_acc_now2),
                            o_eng_now, thr_applied, thrust, t_contact, par, shift_tab,
                            (o_pos, o_quat, o_vel, o_omega, o_acc, o_stroke, o_alpha, o_shift, o_pad, o_padF,
                             o_engine, o_thrust, o_contact))
            n_rec += 1
        for k in range(18):
            kick_hist[n, k] = k_prev[k]
        kick_hist[n, 18] = k_dt
        kick_hist[n, 19] = 1.0 if k_ok else 0.0
        for k in range(13):
            kick_hist[n, 20 + k] = k_slope[k]
    return n_rec


def _named(fn: Any, name: str) -> Any:
    """A copy of the function fn under another name (numba caches a function under its name)."""
    out = types.FunctionType(fn.__code__.replace(co_name=name, co_qualname=name), fn.__globals__, name,
                             fn.__defaults__)
    out.__qualname__ = name
    out.__doc__ = fn.__doc__
    return out


#: sdirk2w's compilation of the step (`_advance` with w_scheme = True), called by `step_function` for
#: that scheme only: `advance` does not reference it, so a default run never compiles it (a cold
#: compile of both took ~200 CPU s)
advance_w = njit(cache=True, fastmath=FASTMATH)(_named(_advance, "advance_w"))
advance = njit(cache=True, fastmath=FASTMATH)(_named(_advance, "advance"))


def step_function(par: Any) -> Any:
    """The compiled step for this parameter vector: `advance`, or for `sim.fine_scheme: sdirk2w`
    (par[P_VERLET] = 3) `advance_w` with its trailing w_scheme argument True bound."""
    if par[P_VERLET] > 2.5:
        return lambda *args: advance_w(*args, True)
    return advance
