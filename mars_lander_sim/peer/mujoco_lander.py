"""The lander of config/lander.yaml built in MuJoCo: a peer simulator for benchmarks and diagnosis.

Same lander, independent numerics and contact (docs/peer_mujoco.md for the full list):

* main body: free joint, the mass and principal inertias of `mass:` (Table 3) after the moving
  gear parts below are taken out of it, so the whole lander keeps its mass, CoM and inertia;
* each gear an inverted tripod with closed kinematic loops (Section 2, Fig. 1): buffer rod link 2
  on a revolute joint (alpha_E, Section 3.3) with the shift S_E(alpha_E) as a slide joint tied
  to it by a polynomial joint equality; the primary strut rigidly fixed with the footpad, on a
  universal joint (two hinges) at the rod tip; two secondary struts, each an outer cylinder on a
  universal joint at the body and an inner cylinder on a slide joint, closed on the footpad by a
  ball (`connect` equality) - 3 DOF per gear (alpha_E and the two strokes), as in ours;
* the secondary-strut crush (Eq. 1, Fig. 4) as an elastic-perfectly-plastic spring on each
  strut's slide joint (MuJoCo's `springyield`): slope k_s of the curve's start, yield force
  F_S(D_max) of the stroke reached so far (hardening), updated every control period (10 ms);
  an end stop at the original length (joint limit); `plastic="friction"` instead uses dry
  friction (`frictionloss`) at F_S(D_max), which creeps under sustained load;
* the buffer-rod plastic hinge (Fig. 6) the same way: slope k_e, yield M_E(alpha_max);
* footpads: MuJoCo soft contact (cylinder on plane, Coulomb mu of Table 1, solref/solimp of
  `PeerSettings`) in place of Eq. 2's normal law, plus Eq. 2's trapped-pad tangential damping
  C_t = c_t delta (delta = the pad's deepest MuJoCo penetration, held over a control period) as
  two velocity dampers per pad in the plane of the ground;
* the main engine (shutdown-at-touchdown) and the attitude thrusters (Eq. 3-4, the project's
  default controller called every 10 ms) as actuators at the body's sites;
* a 1 ms step (the paper's, Section 3.6), MuJoCo's `discrete` integrator (springs, dampers and
  constraints implicit in the step).

The whole batch advances with `mujoco.rollout` one control period at a time (open loop within
the period), one MjModel per sample so each keeps its own plastic state and plane.
Output: a core `Trajectory` with the same channels as the project's stepper, so
`mars_lander_sim.core.criteria.observations` gives the six observations of Section 6.1.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from mars_lander_sim.common import frames
from mars_lander_sim.common.errors import PhysicsError
from mars_lander_sim.common.frames import FloatArray
from mars_lander_sim.core.conditions import ConditionsBatch, LandingConditions
from mars_lander_sim.core.config import LanderConfig
from mars_lander_sim.core.criteria import Observations, observations
from mars_lander_sim.core.model.geometry import build_geometry
from mars_lander_sim.core.trajectory import Trajectory, phases_from
from mars_lander_sim.peer import PeerError
from mars_lander_sim.peer.mjcf import (  # noqa: F401  (re-exported)
    M_INNER, M_OUTER, M_ROD, N_SENSORS, PAD_THICKNESS, SENSOR_SLICES, PeerSettings, _pad_axes, build_mjcf,
    main_body_inertial, rod_moment, strut_force,
)

ST_RUNNING, ST_TIPPED = 0, 2


def import_mujoco() -> Any:
    """The mujoco module, or PeerError with the install line."""
    try:
        import mujoco
        from mujoco import rollout as _  # noqa: F401  (mujoco >= 3.2)
    except ImportError as err:
        raise PeerError(f"the MuJoCo peer needs mujoco: pip install -r requirements-bench.txt ({err})") from err
    return mujoco



@dataclass
class PeerRun:
    """A MuJoCo batch: its trajectory (core channels), observations and energy (J)."""

    traj: Trajectory
    obs: Observations
    energy: FloatArray  # (N, T) J, MuJoCo's kinetic + potential (gravity and springs) at the output instants
    max_penetration: FloatArray  # m, deepest footpad sole below the plane over the landing
    rollout_calls: int



class Plane:
    """The landing plane through the origin with upward unit normal n (3,): what criteria reads."""

    def __init__(self, normal: FloatArray) -> None:
        self.n = np.asarray(normal, dtype=float)

    def height(self, x: Any, y: Any) -> FloatArray:
        """Height z (m) of the plane n . p = 0 at (x, y) (m)."""
        return -(self.n[0] * np.asarray(x, dtype=float) + self.n[1] * np.asarray(y, dtype=float)) / self.n[2]

    def height_normal(self, x: Any, y: Any) -> tuple[FloatArray, FloatArray]:
        """Heights (m, shape of x) and the plane's unit normal at every point (shape of x + (3,))."""
        z = self.height(x, y)
        return z, np.broadcast_to(self.n / np.linalg.norm(self.n), z.shape + (3,)).copy()


def slope_rotations(normal: FloatArray) -> FloatArray:
    """R_WS (N, 3, 3): the shortest rotation taking world z onto each plane normal (N, 3)."""
    out = np.empty((normal.shape[0], 3, 3))
    z = np.array([0.0, 0.0, 1.0])
    for n, nv in enumerate(normal):
        ax = np.cross(z, nv)
        s, c = float(np.linalg.norm(ax)), float(nv @ z)
        if s < 1e-12:
            out[n] = np.eye(3)
            continue
        k = ax / s
        K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
        out[n] = np.eye(3) + s * K + (1.0 - c) * K @ K  # Rodrigues
    return out


def plane_normals(cond: ConditionsBatch) -> FloatArray:
    """Upward unit normals (N, 3) of the planes of slope alpha_s descending towards beta_s (Section 3.1)."""
    a = np.deg2rad(cond.alpha_s_deg)
    b = np.deg2rad(cond.beta_s_deg)
    return np.column_stack([np.sin(a) * np.cos(b), np.sin(a) * np.sin(b), np.cos(a)])


# ---------------------------------------------------------------- the lander
class MujocoLander:
    """A compiled MuJoCo lander for one LanderConfig; `simulate` runs batches of touchdowns."""

    def __init__(self, cfg: LanderConfig, settings: PeerSettings = PeerSettings()) -> None:
        self.mj = mj = import_mujoco()
        self.cfg, self.settings = cfg, settings
        if abs(cfg.sim.output_dt / settings.dt - round(cfg.sim.output_dt / settings.dt)) > 1e-9:
            raise PeerError(f"sim.output_dt {cfg.sim.output_dt} s is not a whole number of MuJoCo steps {settings.dt} s")
        self.geo = build_geometry(cfg)
        self.xml = build_mjcf(cfg, settings)
        self.model = mj.MjModel.from_xml_string(self.xml)
        m = self.model
        if m.nsensordata != N_SENSORS:
            raise PeerError(f"sensor layout mismatch: {m.nsensordata} != {N_SENSORS}")
        self.data = mj.MjData(m)
        self.nstate = mj.mj_stateSize(m, mj.mjtState.mjSTATE_FULLPHYSICS)
        jid = lambda n: mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, n)  # noqa: E731
        self.crush_dof = np.array([m.jnt_dofadr[jid(f"crush{i}{j}")] for i in range(4) for j in range(2)])
        self.alpha_dof = np.array([m.jnt_dofadr[jid(f"alpha{i}")] for i in range(4)])
        self.crush_jnt = np.array([jid(f"crush{i}{j}") for i in range(4) for j in range(2)])
        self.alpha_jnt = np.array([jid(f"alpha{i}") for i in range(4)])
        self.ground = mj.mj_name2id(m, mj.mjtObj.mjOBJ_GEOM, "ground")
        self.soil_act = np.array([mj.mj_name2id(m, mj.mjtObj.mjOBJ_ACTUATOR, f"soil{i}{a}") for i in range(4) for a in "xy"])
        self.strut_x = np.linspace(0.0, self.geo.strut.x_max, self.geo.strut.y.size)
        self.rod_x = np.linspace(0.0, self.geo.rod_moment.x_max, self.geo.rod_moment.y.size)
        self.plastic0 = (strut_force(self.geo, settings.plateau_mm * 1e-3),
                         rod_moment(self.geo, math.radians(settings.plateau_deg)))

    # -------------------------------------------------------------- set-up
    def initial_states(self, cond: ConditionsBatch) -> tuple[FloatArray, FloatArray]:
        """Full-physics states (N, nstate) at t = 0 and slope rotations R_WS (N, 3, 3) for a batch.

        As the project's stepper: attitude from the Z-X-Y angles, the lowest footpad sole point
        sim.initial_clearance (m) above the plane, every part moving with the body's velocity.
        MuJoCo's ground is the level plane z = 0 of the slope frame S (a static world geom cannot
        be turned per sample): states are in S, gravity is turned instead (`models_for`).
        """
        mj, m, d = self.mj, self.model, self.data
        N = len(cond)
        R_ws = slope_rotations(plane_normals(cond))
        R = frames.R_world_from_body_zxy(np.deg2rad(cond.theta_z_deg), np.deg2rad(cond.theta_x_deg),
                                         np.deg2rad(cond.theta_y_deg)).reshape(N, 3, 3)
        R_sb = np.einsum("nji,njk->nik", R_ws, R)
        phi = np.linspace(0.0, 2 * np.pi, 73)[:-1]
        rims = []
        for i in range(4):
            _, pa, pb = _pad_axes(self.geo, i)
            rims.append(self.geo.pad0[i] + self.geo.pad_radius * (np.cos(phi)[:, None] * pa + np.sin(phi)[:, None] * pb))
        pts = np.einsum("nij,pj->npi", R_sb, np.concatenate(rims))        # (N, P, 3) relative to the CoM, S
        h0 = -pts[..., 2].min(axis=1) + self.cfg.sim.initial_clearance    # CoM height above the plane, m
        # the project's stepper lifts the CoM vertically (world z) above the site: same point here
        p_w = np.column_stack([np.zeros(N), np.zeros(N), h0 / R_ws[:, 2, 2]])
        p_s = np.einsum("nji,nj->ni", R_ws, p_w)
        vh = cond.v_h[:, None] * frames.azimuth_unit(np.deg2rad(cond.beta_v_deg))
        v_w = vh + np.column_stack([np.zeros(N), np.zeros(N), -cond.v_x])
        v_s = np.einsum("nji,nj->ni", R_ws, v_w)
        w_c = np.deg2rad(np.column_stack([cond.omega_x_dps, cond.omega_y_dps, cond.omega_z_dps]))
        w0 = frames.body_from_control_vectors(w_c)
        q_xyzw = frames.quat_from_R(R_sb)
        states = np.empty((N, self.nstate))
        for n in range(N):
            mj.mj_resetData(m, d)
            d.qpos[:3] = p_s[n]
            d.qpos[3:7] = [q_xyzw[n, 3], q_xyzw[n, 0], q_xyzw[n, 1], q_xyzw[n, 2]]
            d.qvel[:3] = v_s[n]
            d.qvel[3:6] = w0[n]  # free-joint angular velocity is in the body frame
            d.ctrl[0] = self.engine_thrust0()
            mj.mj_getState(m, d, states[n], mj.mjtState.mjSTATE_FULLPHYSICS)
        return states, R_ws

    def engine_thrust0(self) -> float:
        """Main-engine thrust before touchdown, N (thrust-to-weight of the whole lander)."""
        return float(self.cfg.main_engine.thrust_to_weight * self.geo.m_total * self.cfg.planet.gravity)

    def models_for(self, R_ws: FloatArray) -> list[Any]:
        """One MjModel per sample, gravity turned into its slope frame S."""
        g_w = np.array([0.0, 0.0, -self.cfg.planet.gravity])
        out = []
        for n in range(R_ws.shape[0]):
            mm = copy.copy(self.model)
            mm.opt.gravity[:] = R_ws[n].T @ g_w
            out.append(mm)
        return out

    # -------------------------------------------------------------- running
    def _engine(self, t: np.ndarray, t_contact: np.ndarray) -> FloatArray:
        """Main-engine thrust (N, len(t)) N: full until contact + delay, then linear tail-off."""
        me = self.cfg.main_engine
        T0 = self.engine_thrust0()
        after = t[None, :] - (t_contact[:, None] + me.shutdown_delay)
        if me.tailoff_time <= 0.0:
            return np.where(after < 0.0, T0, 0.0)
        return T0 * np.clip(1.0 - after / me.tailoff_time, 0.0, 1.0)

    def simulate(self, conditions: ConditionsBatch | LandingConditions | Sequence[LandingConditions], *,
                 thrusters_on: bool = False, t_end: float | None = None, controller: Any = None) -> PeerRun:
        """Simulate N touchdowns on planes (the conditions' slopes) to t_end (s, default sim.t_end).

        thrusters_on: the attitude thrusters in their window (Section 3.5) with `controller`
        (default: the project's, mars_lander_sim.core.simulate.default_controller).
        """
        from mujoco import rollout

        s, cfg = self.settings, self.cfg
        cond = conditions if isinstance(conditions, ConditionsBatch) else ConditionsBatch.from_conditions(
            [conditions] if isinstance(conditions, LandingConditions) else list(conditions))
        if thrusters_on and controller is None:
            from mars_lander_sim.core.simulate import default_controller
            controller = default_controller()
        N = len(cond)
        t_end = float(cfg.sim.t_end if t_end is None else t_end)
        n_steps = int(round(t_end / s.dt)) + 1  # sensors at t = 0, dt, ..., t_end
        states, R_ws = self.initial_states(cond)
        models = self.models_for(R_ws)
        rec = np.zeros((N, n_steps, N_SENSORS))
        ctrl_rec = np.zeros((N, n_steps, 11))
        t_contact = np.full(N, np.inf)
        status = np.zeros(N, dtype=np.int64)
        d_max = np.zeros((N, 8))
        a_max = np.zeros((N, 4))
        thr = np.zeros((N, 10))
        depth = np.zeros((N, 4))  # m, deepest contact point of each footpad at the end of a period
        ct = cfg.contact.c_t
        tip_cos = math.cos(math.radians(cfg.criteria.tipped_deg))
        k0: int = 0
        calls = 0
        # open loop after touchdown (no hardening, no thrusters): control periods only until every
        # sample has touched down (the engine schedule needs its contact time), then one rollout
        open_loop = not (s.hardening or thrusters_on or s.soil_damping)
        while k0 < n_steps:
            run = np.flatnonzero(status == ST_RUNNING)
            if run.size == 0:
                break
            whole = open_loop and bool(np.all(np.isfinite(t_contact[run])))
            ns = n_steps - k0 if whole else min(s.chunk_steps, n_steps - k0)
            t = (k0 + np.arange(ns)) * s.dt
            ctrl = np.zeros((run.size, ns, self.model.nu))
            ctrl[:, :, 0] = self._engine(t, t_contact[run])
            ctrl[:, :, 1:11] = thr[run, None, :]
            if s.soil_damping:  # Eq. 2: C_t = c_t delta, held over the period (implicit in velocity)
                for n in run:
                    models[n].actuator_biasprm[self.soil_act, 2] = -ct * np.repeat(depth[n], 2)
            if s.hardening:
                fs = np.interp(d_max[run], self.strut_x, self.geo.strut.y)
                fs = np.maximum(fs, np.interp(5e-4, self.strut_x, self.geo.strut.y))
                me = np.maximum(np.interp(a_max[run], self.rod_x, self.geo.rod_moment.y),
                                np.interp(math.radians(0.25), self.rod_x, self.geo.rod_moment.y))
                for jj, n in enumerate(run):
                    if s.plastic == "friction":
                        models[n].dof_frictionloss[self.crush_dof] = fs[jj]
                        models[n].dof_frictionloss[self.alpha_dof] = me[jj]
                    else:  # yield thresholds are displacements: force / stiffness
                        models[n].jnt_springyield[self.crush_jnt] = fs[jj] / self.geo.strut_k
                        models[n].jnt_springyield[self.alpha_jnt] = me[jj] / self.geo.rod_k
            st, sd = rollout.rollout([models[n] for n in run], self.data, states[run], ctrl, nstep=ns)
            calls += 1
            states[run] = st[:, -1]
            rec[run, k0:k0 + ns] = sd
            ctrl_rec[run, k0:k0 + ns] = ctrl[:, :, :11]
            depth[run] = np.maximum(-sd[:, -1, SENSOR_SLICES["dist"]], 0.0)
            self._check(sd, run, k0)
            crush = -sd[:, :, SENSOR_SLICES["crush"]]
            d_max[run] = np.maximum(d_max[run], crush.max(axis=1))
            a_max[run] = np.maximum(a_max[run], sd[:, :, SENSOR_SLICES["alpha"]].max(axis=1))
            found = sd[:, :, SENSOR_SLICES["contact"]][:, :, 0::4] > 0
            first = found.any(axis=2)
            new = np.isinf(t_contact[run]) & first.any(axis=1)
            t_contact[run[new]] = t[np.argmax(first[new], axis=1)]
            qw = st[:, -1, 4:8]  # free-joint quaternion w, x, y, z (slope frame) after the chunk
            R_sb = frames.R_from_quat(qw[:, [1, 2, 3, 0]])
            cz = np.einsum("ni,ni->n", R_ws[run, 2, :], R_sb[:, :, 2])  # body z . world z
            tipped = cz < tip_cos
            status[run[tipped]] = ST_TIPPED
            k0 += ns
            if tipped.any():  # a tipped sample stops, recorded frozen as in ours
                for n_tip in run[tipped]:
                    rec[n_tip, k0:] = rec[n_tip, k0 - 1]
                    ctrl_rec[n_tip, k0:] = 0.0
            if thrusters_on and k0 < n_steps:
                thr[:] = 0.0
                t_now = k0 * s.dt
                t_off = t_contact + cfg.main_engine.shutdown_delay + cfg.main_engine.tailoff_time
                active = (status == ST_RUNNING) & (t_now >= t_off) & (t_now < t_off + cfg.thrusters.window)
                if active.any():
                    last = rec[:, k0 - 1]
                    R_wb = np.einsum("nij,njk->nik", R_ws, frames.R_from_quat(last[:, SENSOR_SLICES["quat"]][:, [1, 2, 3, 0]]))
                    att = frames.control_angles_from_R(R_wb)
                    rates = frames.control_rates_from_body(last[:, SENSOR_SLICES["gyro"]])
                    thr[:] = np.maximum(np.asarray(controller(t_now, att, rates, active), dtype=float), 0.0)
                    thr[~active] = 0.0
        return self._result(rec, ctrl_rec, t_contact, status, R_ws, cond, calls)

    def _check(self, sd: np.ndarray, run: np.ndarray, k0: int) -> None:
        """PhysicsError on a non-finite or jumping state (MuJoCo resets a diverged data silently)."""
        pos = sd[:, :, SENSOR_SLICES["pos"]]
        bad = ~np.isfinite(sd).all(axis=(1, 2))
        jump = np.zeros(len(run), dtype=bool)
        if pos.shape[1] > 1:
            jump = np.abs(np.diff(pos, axis=1)).max(axis=(1, 2)) > 0.2  # m in one step: 200 m/s
        if (bad | jump).any():
            n = int(run[np.flatnonzero(bad | jump)[0]])
            raise PhysicsError(f"MuJoCo peer: sample {n} diverged near t = {k0 * self.settings.dt:.3f} s")

    def _result(self, rec: FloatArray, ctrl: FloatArray, t_contact: FloatArray, status: np.ndarray,
                R_ws: FloatArray, cond: ConditionsBatch, calls: int) -> PeerRun:
        """Sensor records (slope frame) -> a world-frame core Trajectory, observations, energy."""
        cfg, geo, s = self.cfg, self.geo, self.settings
        every = int(round(cfg.sim.output_dt / s.dt))
        r = rec[:, ::every]
        ctl = ctrl[:, ::every]
        N, T = r.shape[:2]
        t: FloatArray = np.arange(T, dtype=np.float64) * cfg.sim.output_dt
        sl = SENSOR_SLICES
        to_w = lambda v: np.einsum("nij,n...j->n...i", R_ws, v)  # noqa: E731  slope -> world
        R_wb = np.einsum("nij,ntjk->ntik", R_ws, frames.R_from_quat(r[:, :, sl["quat"]][..., [1, 2, 3, 0]]))
        quat = frames.quat_from_R(R_wb)
        accel = np.einsum("ntij,ntj->nti", R_wb, r[:, :, sl["acc"]])
        accel[..., 2] -= cfg.planet.gravity  # kinematic acceleration, as the project's stepper records
        crush = np.maximum.accumulate(np.maximum(-r[:, :, sl["crush"]], 0.0), axis=1).reshape(N, T, 4, 2)
        con = r[:, :, sl["contact"]].reshape(N, T, 4, 4)
        f_s = np.where(con[..., :1] > 0, con[..., 1:], 0.0)
        # the netforce is that of one geom on the other: orient it as the soil's push on the pad (+z_S)
        f_s = f_s * np.where(f_s[..., 2:3].sum(axis=(1, 2), keepdims=True) < 0, -1.0, 1.0)
        pad_s = r[:, :, sl["pad"]].reshape(N, T, 4, 3)
        vel = to_w(r[:, :, sl["vel"]])
        omega = r[:, :, sl["gyro"]]
        traj = Trajectory(
            t=t, pos=to_w(r[:, :, sl["pos"]]), quat=quat, vel=vel, omega=omega, accel=accel, stroke=crush,
            alpha_e=r[:, :, sl["alpha"]], shift_e=r[:, :, sl["shift"]], pad_pos=to_w(pad_s), pad_force=to_w(f_s),
            engine=ctl[:, :, 0], thrust=ctl[:, :, 1:],
            phase=phases_from(t, t_contact, cfg, vel, omega), t_contact=t_contact.copy(), status=status.copy(),
            sites=np.zeros((N, 2)), out_of_patch=np.zeros(N, dtype=bool), nozzle_body=geo.nozzle.copy(),
            nozzle_radius=geo.nozzle_radius, m_body=geo.m_body, m_pad=geo.m_pad)
        obs = _observations_on_planes(traj, cond, cfg)
        # MuJoCo's potential energy is gravity's in S; the same number as in the world frame
        energy = rec[:, :, sl["epot"]][..., 0] + rec[:, :, sl["ekin"]][..., 0]
        pen = np.maximum(-pad_s[..., 2].min(axis=(1, 2)), 0.0)
        return PeerRun(traj=traj, obs=obs, energy=energy[:, ::every],
                       max_penetration=pen, rollout_calls=calls)


def _observations_on_planes(traj: Trajectory, cond: ConditionsBatch, cfg: LanderConfig) -> Observations:
    """The six observations, each sample on its own plane (criteria.observations takes one surface)."""
    normals = plane_normals(cond)
    if np.all(normals == normals[0]):
        return observations(traj, Plane(normals[0]), cfg)
    parts = [observations(traj.sample(k), Plane(normals[k]), cfg) for k in range(traj.n)]
    return Observations(**{f: np.concatenate([np.asarray(getattr(p, f)) for p in parts])
                           for f in Observations.__dataclass_fields__})
