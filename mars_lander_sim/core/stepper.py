"""The stepper: owns time, builds the initial state, calls the compiled kernel per control period.

`Stepper` is what the dynamics node drives (sensors -> thrust command -> advance) and what
`simulate()` drives with an in-process controller; both step the same kernel at the same
instants, so a ROS run and an in-process run of the same landing give the same numbers.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from mars_lander_sim.common import frames
from mars_lander_sim.core.conditions import ConditionsBatch, LandingConditions
from mars_lander_sim.core.config import LanderConfig
from mars_lander_sim.common.errors import PhysicsError
from mars_lander_sim.common.frames import FloatArray
from mars_lander_sim.core.model import kernel as K
from mars_lander_sim.core import patch_gate
from mars_lander_sim.core.protocols import (BodyWrenchHook, EngineThrustHook, Extension, PadForceHook,
                                            StrutForceHook, Surface)
from mars_lander_sim.core.protocols import BoolArray
from mars_lander_sim.core.protocols import Controller as Controller  # re-exported: what the caller drives
from mars_lander_sim.core.model.geometry import LanderGeometry, build_geometry
from mars_lander_sim.core.model.params import fill as fill_params
from mars_lander_sim.core.trajectory import Trajectory, phases_from

#: footpad terrain patch: half size (m) and resolution (m); see docs/model.md. A re-centred patch
#: keeps the grid nodes of the footpad's first patch (its corner moves by whole cells).
PATCH_HALF = 0.30
PATCH_RES = 0.0125
#: a footpad penetration deeper than this (m) means the state diverged (the static sinkage is 0.04 m)
RUNAWAY_PENETRATION = 0.5
#: a patch is re-centred when its footpad centre comes this close to the edge, m: the disc radius
#: (0.1 m) plus the largest footpad travel over one control period (4 m/s x 10 ms) and a margin
PATCH_MARGIN = 0.16
#: nozzle-exit terrain patch (contact.nozzle_contact): half size and resolution (m), and the
#: re-centring margin: the exit radius (0.2 m) plus 4 m/s over a control period and a margin
NOZZLE_PATCH_HALF = 0.60
NOZZLE_PATCH_RES = 0.025
NOZZLE_PATCH_MARGIN = 0.30
#: nozzle-exit disc points in the exit plane: the centre and this many on the rim (as H_min's)
NOZZLE_RIM_POINTS = 8


def _as_batch(conditions: ConditionsBatch | LandingConditions | Sequence[LandingConditions]) -> ConditionsBatch:
    if isinstance(conditions, ConditionsBatch):
        return conditions
    if isinstance(conditions, LandingConditions):
        return ConditionsBatch.from_conditions([conditions])
    return ConditionsBatch.from_conditions(list(conditions))


def _params(cfg: LanderConfig, geo: LanderGeometry, thrusters_on: bool) -> FloatArray:
    """The kernel's parameter vector, filled from the one table (core/model/params.py)."""
    return fill_params(cfg, geo, thrusters_on, RUNAWAY_PENETRATION)


def _disc_points_body(geo: LanderGeometry) -> FloatArray:
    """Disc sample points of each footpad sole in the body frame, standing (4, P, 3)."""
    tip = geo.rod_pivot + geo.rod_link2 * geo.e_r
    out = np.empty((4, geo.disc_offsets.shape[0], 3))
    for i in range(4):
        ax = tip[i] - geo.pad0[i]
        ax /= np.linalg.norm(ax)
        a = geo.e_r[i] - (geo.e_r[i] @ ax) * ax
        a /= np.linalg.norm(a)
        b = np.cross(ax, a)
        out[i] = geo.pad0[i] + geo.disc_offsets[:, :1] * a + geo.disc_offsets[:, 1:] * b
    return out


class Stepper:
    """Steps N independent landings; one landing is the batch of one (bit-identical)."""

    def __init__(self, cfg: LanderConfig, conditions: ConditionsBatch | LandingConditions | Sequence[LandingConditions],
                 surface: Surface, sites_xy: Any = None, *, thrusters_on: bool = True,
                 extensions: Sequence[Extension] = (), t_end: float | None = None) -> None:
        self.cfg = cfg
        self.cond = _as_batch(conditions)
        self.surface = surface
        self.geo = geo = build_geometry(cfg)
        self.thrusters_on = thrusters_on
        self.extensions = list(extensions)
        N = self.n = len(self.cond)
        sites = np.zeros((N, 2)) if sites_xy is None else np.asarray(sites_xy, dtype=float).reshape(N, 2)
        self.sites = sites
        s = cfg.sim
        self.dt = s.dt
        self.out_dt = s.output_dt
        self.n_ctrl = int(round(s.control_period / s.output_dt))  # output intervals per control period
        self.t_end = float(t_end if t_end is not None else s.t_end)
        n_periods = int(math.ceil(self.t_end / s.control_period - 1e-9))
        self.n_periods = n_periods
        self.t_end = n_periods * s.control_period
        self.interval = 0  # output intervals done
        self.par = _params(cfg, geo, thrusters_on)
        if self.extensions:
            self.par[K.P_DT_SET] = 0.0  # extensions act per output interval: no settled steps across them
        self.pow_tab = K.power_table(cfg.contact.eps)

        c = self.cond
        R = frames.R_world_from_body_zxy(np.deg2rad(c.theta_z_deg), np.deg2rad(c.theta_x_deg), np.deg2rad(c.theta_y_deg))
        R = R.reshape(N, 3, 3)
        disc_b = _disc_points_body(geo)                                   # (4,P,3)
        disc_w = np.einsum("nij,kpj->nkpi", R, disc_b)                     # (N,4,P,3) relative to CoM
        gx = sites[:, None, None, 0] + disc_w[..., 0]
        gy = sites[:, None, None, 1] + disc_w[..., 1]
        h = np.asarray(surface.height(gx, gy), dtype=float)
        z = np.max(h - disc_w[..., 2], axis=(1, 2)) + s.initial_clearance
        self.r = np.column_stack([sites, z])
        vh = c.v_h[:, None] * frames.azimuth_unit(np.deg2rad(c.beta_v_deg))
        self.v = vh + np.column_stack([np.zeros(N), np.zeros(N), -c.v_x])
        self.q = frames.quat_from_R(R)
        w_c = np.deg2rad(np.column_stack([c.omega_x_dps, c.omega_y_dps, c.omega_z_dps]))
        self.w = frames.body_from_control_vectors(w_c)
        pad_b = geo.pad0
        self.p = self.r[:, None, :] + np.einsum("nij,kj->nki", R, pad_b)
        wxr = np.cross(self.w[:, None, :], pad_b[None, :, :])
        self.pv = self.v[:, None, :] + np.einsum("nij,nkj->nki", R, wxr)
        self.al = np.zeros((N, 4))
        self.ald = np.zeros((N, 4))
        self.alp = np.zeros((N, 4))
        self.dmax = np.zeros((N, 4, 2))
        self.t_contact = np.full(N, np.inf)
        # s, until then: [:, 0] the recontact step (a footpad fell, a strut crushed), [:, 1] the fine
        # step itself (a strut crushed, sim.crush_fine_hold); [:, 2] (m/s^3, not a time) the last
        # interval's footpad step-error rate |d2v| / (2 dt^2) for sim.recontact_tol (1e300: unknown)
        self.t_fine = np.full((N, 3), -np.inf)
        self.t_fine[:, 2] = 1e300
        self.n_steps = np.zeros((N, 4), dtype=np.int64)  # physics steps: fine, coarse, settled, sim.recontact_dt
        self.skip = np.zeros(N, dtype=np.int64)  # output intervals still covered by a settled step
        self.status = np.zeros(N, dtype=np.int64)
        self.rest_clock = np.zeros(N)
        self.out_flag = np.zeros(N, dtype=np.int64)
        self.work = np.zeros((N, 7))
        # sdirk2's velocity history (kernel.advance's kick_hist): state, carried across kernel calls so
        # that a trajectory does not depend on how time is chunked into calls (and copied with the rest
        # of the state by a checkpoint, diagnose/prefix.py)
        self.kick_hist = np.zeros((N, K.KICK_HIST))
        self.energy0 = self.mechanical_energy()
        self.patch_refreshes = 0
        self._build_patches()
        T = n_periods * self.n_ctrl + 1
        self.out = {
            "pos": np.zeros((N, T, 3)), "quat": np.zeros((N, T, 4)), "vel": np.zeros((N, T, 3)),
            "omega": np.zeros((N, T, 3)), "accel": np.zeros((N, T, 3)), "stroke": np.zeros((N, T, 4, 2)),
            "alpha_e": np.zeros((N, T, 4)), "shift_e": np.zeros((N, T, 4)), "pad_pos": np.zeros((N, T, 4, 3)),
            "pad_force": np.zeros((N, T, 4, 3)), "engine": np.zeros((N, T)), "thrust": np.zeros((N, T, 10)),
            "t_contact": np.zeros((N, T)),
        }
        self._record_initial()
        self.k_out = 1
        self._zero_ext()

    # ------------------------------------------------------------------ set-up
    def _patch_grids(self, org: FloatArray, half: float | None = None,
                     res: float | None = None) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Heights and gradients on square grids with corners org (..., 2), from the surface;
        half size and resolution (m) default to the footpad patch's."""
        half = PATCH_HALF if half is None else half
        res = PATCH_RES if res is None else res
        n1 = int(round(2 * half / res)) + 1
        ax = np.arange(n1) * res
        X = org[..., 0][..., None, None] + ax[None, :]
        Y = org[..., 1][..., None, None] + ax[:, None]
        X, Y = np.broadcast_arrays(X, Y)
        h, nrm = self.surface.height_normal(np.ascontiguousarray(X), np.ascontiguousarray(Y))
        nrm = np.asarray(nrm, dtype=float)
        return np.asarray(h, dtype=float), -nrm[..., 0] / nrm[..., 2], -nrm[..., 1] / nrm[..., 2]

    def _build_patches(self) -> None:
        """A terrain patch around each footpad (the kernel's bilinear lookup; docs/model.md)."""
        org = self.p[:, :, :2] - PATCH_HALF                                 # (N,4,2)
        self.org0 = org.copy()
        H, GX, GY = self._patch_grids(org)
        self.H, self.GX, self.GY = (np.ascontiguousarray(a) for a in (H, GX, GY))
        self.Hb = np.ascontiguousarray(K.block_max(self.H))  # block maxima: the kernel skips discs clear of them
        self.org = np.ascontiguousarray(org)
        self.res = PATCH_RES
        self._build_nozzle_patch()

    def _nozzle_xy(self) -> FloatArray:
        """World x, y (N, 2) of the nozzle-exit centre, m."""
        R = frames.R_from_quat(self.q)
        return np.asarray(self.r[:, :2] + np.einsum("nij,j->ni", R, self.geo.nozzle)[:, :2], dtype=np.float64)

    def _build_nozzle_patch(self) -> None:
        """The nozzle-exit disc's points (body frame) and a terrain patch around it when
        contact.nozzle_contact is on (a 2 x 2 dummy otherwise; the kernel does not read it)."""
        ang = np.linspace(0.0, 2 * np.pi, NOZZLE_RIM_POINTS, endpoint=False)
        rim = self.geo.nozzle_radius * np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], axis=1)
        self.noz_pts = np.ascontiguousarray(self.geo.nozzle[None, :] + np.concatenate([np.zeros((1, 3)), rim]))
        if not self.cfg.contact.nozzle_contact:
            self.Hn = self.GXn = self.GYn = np.zeros((self.n, 2, 2))
            self.orgn = np.zeros((self.n, 2))
            self.hn_max = np.full(self.n, -np.inf)
            return
        org = self._nozzle_xy() - NOZZLE_PATCH_HALF
        self.orgn0 = org.copy()
        H, GX, GY = self._patch_grids(org, NOZZLE_PATCH_HALF, NOZZLE_PATCH_RES)
        self.Hn, self.GXn, self.GYn = (np.ascontiguousarray(a) for a in (H, GX, GY))
        self.orgn = np.ascontiguousarray(org)
        self.hn_max = np.ascontiguousarray(H.max(axis=(1, 2)))

    def _refresh_nozzle_patch(self) -> None:
        """Re-centre the nozzle patch of a sample whose nozzle came within its margin of the edge."""
        off = self._nozzle_xy() - (self.orgn + NOZZLE_PATCH_HALF)
        far = (np.max(np.abs(off), axis=-1) > NOZZLE_PATCH_HALF - NOZZLE_PATCH_MARGIN) & (self.status == K.ST_RUNNING)
        if not np.any(far):
            return
        nn = np.flatnonzero(far)
        o0 = self.orgn0[nn]
        org = o0 + np.floor((self._nozzle_xy()[nn] - NOZZLE_PATCH_HALF - o0) / NOZZLE_PATCH_RES) * NOZZLE_PATCH_RES
        H, GX, GY = self._patch_grids(org, NOZZLE_PATCH_HALF, NOZZLE_PATCH_RES)
        self.Hn[nn], self.GXn[nn], self.GYn[nn] = H, GX, GY
        self.orgn[nn] = org
        self.hn_max[nn] = H.max(axis=(1, 2))
        self.patch_refreshes += int(nn.size)

    def _refresh_patches(self) -> None:
        """Re-centre the patch of any footpad that came within PATCH_MARGIN of its edge."""
        off = self.p[:, :, :2] - (self.org + PATCH_HALF)
        far = np.max(np.abs(off), axis=-1) > PATCH_HALF - PATCH_MARGIN
        far &= (self.status == K.ST_RUNNING)[:, None]
        if not np.any(far):
            return
        nn, ii = np.nonzero(far)
        o0 = self.org0[nn, ii]
        org = o0 + np.floor((self.p[nn, ii, :2] - PATCH_HALF - o0) / PATCH_RES) * PATCH_RES
        H, GX, GY = self._patch_grids(org)
        self.H[nn, ii], self.GX[nn, ii], self.GY[nn, ii] = H, GX, GY
        self.Hb[nn, ii] = K.block_max(H)
        self.org[nn, ii] = org
        self.patch_refreshes += int(nn.size)

    def _refresh_all_patches(self) -> None:
        if patch_gate.all_well_inside(self.p, self.org, PATCH_HALF, PATCH_HALF - PATCH_MARGIN, self.status,
                                      K.ST_RUNNING, bool(self.cfg.contact.nozzle_contact), self.r, self.q,
                                      self.geo.nozzle, self.orgn, NOZZLE_PATCH_HALF,
                                      NOZZLE_PATCH_HALF - NOZZLE_PATCH_MARGIN):
            return  # nothing near a patch edge: the exact tests below would re-centre nothing
        self._refresh_patches()
        if self.cfg.contact.nozzle_contact:
            self._refresh_nozzle_patch()

    def _zero_ext(self) -> None:
        N = self.n
        self.ext_F = np.zeros((N, 3))
        self.ext_M = np.zeros((N, 3))
        self.ext_pad = np.zeros((N, 4, 3))
        self.ext_strut = np.zeros((N, 4, 2))
        self.ext_engine = np.full(N, np.nan)

    def _record_initial(self) -> None:
        o = self.out
        o["pos"][:, 0] = self.r
        o["quat"][:, 0] = self.q
        o["vel"][:, 0] = self.v
        o["omega"][:, 0] = self.w
        o["pad_pos"][:, 0] = self.p
        o["engine"][:, 0] = self.par[K.P_T0]
        # the acceleration at t = 0 (no strut or soil force yet): gravity and the engine
        axis_w = frames.apply(frames.R_from_quat(self.q), self.par[K.P_EAX:K.P_EAZ + 1])
        o["accel"][:, 0] = self.par[K.P_T0] / self.geo.m_body * axis_w
        o["accel"][:, 0, 2] -= self.cfg.planet.gravity
        o["t_contact"][:, 0] = np.inf

    # ------------------------------------------------------------------ queries
    @property
    def t(self) -> float:
        return self.interval * self.out_dt

    @property
    def done(self) -> bool:
        return self.interval >= self.n_periods * self.n_ctrl or bool(np.all(self.status != K.ST_RUNNING))

    def engine_off_time(self) -> FloatArray:
        return np.asarray(self.t_contact + self.par[K.P_DELAY] + self.par[K.P_TAIL], dtype=np.float64)

    def active(self) -> BoolArray:
        """True inside the thruster window (Section 3.5: 2 s after main-engine cut-off)."""
        t_off = self.engine_off_time()
        t = self.t
        return np.asarray((self.status == K.ST_RUNNING) & (t >= t_off) & (t < t_off + self.cfg.thrusters.window)
                          & self.thrusters_on, dtype=np.bool_)

    def sensors(self) -> tuple[FloatArray, FloatArray, BoolArray]:
        """(attitude (N,3) theta_X, theta_Y, theta_Z rad; rates (N,3) rad/s; active (N,))."""
        return frames.control_angles_from_quat(self.q), frames.control_rates_from_body(self.w), self.active()

    def mechanical_energy(self) -> FloatArray:
        """Kinetic + gravitational energy (N,) of body, footpads and rod links, J (z = 0 datum)."""
        g = self.geo
        grav = self.cfg.planet.gravity
        ke = 0.5 * g.m_body * np.sum(self.v**2, axis=1) + 0.5 * np.sum(g.inertia * self.w**2, axis=1)
        ke += 0.5 * g.m_pad * np.sum(self.pv**2, axis=(1, 2))
        ke += 0.5 * self.cfg.mass.buffer_rod_tip_inertia * np.sum(self.ald**2, axis=1)
        pe = grav * (g.m_body * self.r[:, 2] + g.m_pad * self.p[:, :, 2].sum(axis=1))
        return np.asarray(ke + pe, dtype=np.float64)

    def energy_ledger(self) -> dict[str, FloatArray]:
        """Work-energy ledger (N,) in J: E0 = E + W_struts + W_primary + W_rods + W_soil - W_inputs + residual."""
        w = self.work
        E = self.mechanical_energy()
        inputs = w[:, K.W_ENGINE] + w[:, K.W_THRUSTERS] + w[:, K.W_EXT]
        absorbed = w[:, K.W_STRUT] + w[:, K.W_PRIMARY] + w[:, K.W_ROD] + w[:, K.W_SOIL]
        return {"E0": self.energy0.copy(), "E": E, "struts": w[:, K.W_STRUT].copy(), "primary": w[:, K.W_PRIMARY].copy(),
                "rods": w[:, K.W_ROD].copy(), "soil": w[:, K.W_SOIL].copy(), "engine": w[:, K.W_ENGINE].copy(),
                "thrusters": w[:, K.W_THRUSTERS].copy(), "extensions": w[:, K.W_EXT].copy(),
                "residual": self.energy0 - E - absorbed + inputs}

    @property
    def n_recorded(self) -> int:
        """Output instants recorded so far (instant k is at t = k * output_dt)."""
        return int(self.k_out)

    def recorded(self, k0: int = 0, k1: int | None = None) -> dict[str, FloatArray]:
        """Read-only views (N, k1 - k0, ...) of the outputs recorded at instants k0..k1-1 (default:
        all so far), keys as the Trajectory channels; the views change as the stepper records."""
        k1 = self.k_out if k1 is None else k1
        if not 0 <= k0 <= k1 <= self.k_out:
            raise IndexError(f"instants {k0}..{k1} outside the {self.k_out} recorded")
        out = {}
        for key, v in self.out.items():
            view = v[:, k0:k1]
            view.flags.writeable = False
            out[key] = view
        return out

    def record_at(self, k: int) -> dict[str, FloatArray]:
        """Read-only views (N, ...) of the outputs recorded at instant k."""
        return {key: v[:, 0] for key, v in self.recorded(k, k + 1).items()}

    def snapshot(self) -> dict[str, Any]:
        """Current state, keys as the Trajectory channels (shape (N, ...)); accel, pad_force, engine
        and thrust are those of the last output interval (kinematic acceleration, world m/s^2)."""
        shift = np.interp(self.al, np.linspace(0, self.geo.rod_shift.x_max, self.geo.rod_shift.y.size), self.geo.rod_shift.y)
        k = self.k_out - 1  # the last recorded output instant, = self.t
        o = self.out
        return {"t": self.t, "pos": self.r.copy(), "quat": self.q.copy(), "vel": self.v.copy(), "omega": self.w.copy(),
                "stroke": self.dmax.copy(), "alpha_e": self.al.copy(), "shift_e": shift, "pad_pos": self.p.copy(),
                "pad_vel": self.pv.copy(), "t_contact": self.t_contact.copy(), "status": self.status.copy(),
                "accel": o["accel"][:, k].copy(), "pad_force": o["pad_force"][:, k].copy(),
                "engine": o["engine"][:, k].copy(), "thrust": o["thrust"][:, k].copy()}

    # ------------------------------------------------------------------ stepping
    def _kernel(self, n_int: int, thrusts: FloatArray) -> None:
        g = self.geo
        o = self.out
        n_rec = K.step_function(self.par)(
            n_int, self.t, self.out_dt, self.par, g.strut.y, g.rod_moment.y, g.rod_shift.y, self.pow_tab,
            g.e_r, g.rod_pivot, g.sec_attach, g.primary_len0, g.sec_len0, g.disc_offsets, g.disc_weights,
            g.thruster_pos, g.thruster_dir, self.H, self.GX, self.GY, self.Hb, self.org, self.res,
            self.noz_pts, self.Hn, self.GXn, self.GYn, self.orgn, NOZZLE_PATCH_RES, self.hn_max,
            self.r, self.v, self.q, self.w, self.p, self.pv, self.al, self.ald, self.alp, self.dmax,
            self.t_contact, self.t_fine, self.n_steps, self.skip, self.status, self.rest_clock, self.out_flag,
            thrusts, self.ext_F, self.ext_M, self.ext_pad, self.ext_strut, self.ext_engine, self.work,
            self.kick_hist, self.k_out, o["pos"], o["quat"], o["vel"], o["omega"], o["accel"], o["stroke"],
            o["alpha_e"], o["shift_e"], o["pad_pos"], o["pad_force"], o["engine"], o["thrust"], o["t_contact"])
        self.k_out += n_rec
        self.interval += n_int
        self._refresh_all_patches()
        if np.any(self.status == K.ST_DIVERGED):
            k = int(np.flatnonzero(self.status == K.ST_DIVERGED)[0])
            if self.out_flag[k] & K.FLAG_RUNAWAY:
                raise PhysicsError(f"sample {k}: runaway footpad penetration beyond {RUNAWAY_PENETRATION} m "
                                   f"by t = {self.t:.4f} s")
            raise PhysicsError(f"sample {k} diverged (non-finite state) by t = {self.t:.4f} s; "
                               f"try smaller sim.dt / sim.dt_impact than {self.dt} / {self.cfg.sim.dt_impact} s")

    def advance(self, thrusts: Any) -> None:
        """Advance one control period with the given thrusts (N,10) in N (A1, A2, B1..B8)."""
        if self.done:
            return
        thr = self._thrusts(thrusts)
        if not self.extensions:
            self._kernel(self.n_ctrl, thr)
            return
        # with extensions: one output interval at a time, extension forces held over it
        for _ in range(self.n_ctrl):
            self._apply_extensions()
            self._kernel(1, thr)

    def _thrusts(self, thrusts: Any) -> FloatArray:
        """The thrust command as (N, 10) contiguous N, negative parts cut; PhysicsError if not finite."""
        thr = np.ascontiguousarray(np.broadcast_to(np.asarray(thrusts, dtype=float), (self.n, 10)))
        if not np.all(np.isfinite(thr)):
            raise PhysicsError("thrust command is not finite")
        return np.asarray(np.maximum(thr, 0.0), dtype=float)

    def _apply_extensions(self) -> None:
        self._zero_ext()
        s = self.snapshot()
        t = self.t
        for ext in self.extensions:
            if isinstance(ext, BodyWrenchHook):
                F, M = ext.body_wrench(t, s)
                self.ext_F += F
                self.ext_M += M
            if isinstance(ext, PadForceHook):
                self.ext_pad += ext.pad_force(t, s)
            if isinstance(ext, StrutForceHook):
                self.ext_strut += ext.strut_force(t, s)
            if isinstance(ext, EngineThrustHook):
                nominal = np.array([K.engine_thrust(t, tc, self.par[K.P_T0], self.par[K.P_DELAY], self.par[K.P_TAIL])
                                    for tc in self.t_contact])
                self.ext_engine = np.asarray(ext.engine_thrust(t, s, nominal), dtype=float)

    def trajectory(self) -> Trajectory:
        """Outputs recorded so far as a Trajectory (t at the output instants)."""
        T = self.k_out
        t = np.arange(T, dtype=np.float64) * self.cfg.sim.output_dt
        o = {k: v[:, :T] for k, v in self.out.items()}
        # a stopped sample (tipped, at rest) is recorded frozen by the kernel
        tc = self.t_contact
        phase = phases_from(t, tc, self.cfg, o["vel"], o["omega"])
        return Trajectory(t=t, pos=o["pos"], quat=o["quat"], vel=o["vel"], omega=o["omega"], accel=o["accel"],
                          stroke=o["stroke"], alpha_e=o["alpha_e"], shift_e=o["shift_e"], pad_pos=o["pad_pos"],
                          pad_force=o["pad_force"], engine=o["engine"], thrust=o["thrust"], phase=phase,
                          t_contact=tc.copy(), status=self.status.copy(), sites=self.sites.copy(),
                          out_of_patch=(self.out_flag & K.FLAG_OUT_OF_PATCH).astype(bool), nozzle_body=self.geo.nozzle.copy(),
                          nozzle_radius=self.geo.nozzle_radius, m_body=self.geo.m_body, m_pad=self.geo.m_pad)
