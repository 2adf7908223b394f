"""Simulate a touchdown with model terms and predict what each recorded channel would show.

The simulator starts with the lowest footpad ``sim.initial_clearance`` above the ground; the
recordings also hold ``pre_s`` seconds of free flight before touchdown. That flight segment is
extended backwards analytically (constant specific force and body rate, the state at t = 0), so
the whole recording window is predicted without simulating a long fall.

Times here are on the simulation clock (s, t = 0 at the simulator's start).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mars_lander_sim.core.extensions.plugins import SimContext, Term
from mars_lander_sim.diagnose.profiles import RecordingProfile
from mars_lander_sim.diagnose.recording import ChannelData, channel_signals, plane_normal
from mars_lander_sim.common.errors import DiagnoseError
from mars_lander_sim.core.protocols import Surface

FloatArray = NDArray[np.float64]


#: The kernel records ``accel`` as the kinematic CoM acceleration F/m_b, gravity included (it
#: reads -g in free flight; model/kernel.py), although the contract wording asks for the
#: specific force. Everything here converts with :func:`specific_force`; test_diagnose checks
#: the free-flight reading so that a change of convention is caught.
KINEMATIC_ACCEL = True


def specific_force(accel: FloatArray, g: float) -> FloatArray:
    """Specific force f = a - g_vec (world, m/s^2) from the recorded ``accel`` (..., 3)."""
    a = np.asarray(accel, dtype=float)
    if not KINEMATIC_ACCEL:
        return a
    out = a.copy()
    out[..., 2] += g
    return out


@dataclass
class SimRun:
    """A batch of simulated samples: trajectory, the term objects used, the context."""

    traj: Any
    terms: list[Term]
    ctx: SimContext
    t_touch: FloatArray  # (N,) first-contact time of each sample, s (sim clock)


def rig_config(cfg: Any, setup: dict[str, Any], dt: float, output_dt: float, t_end: float,
               dt_after: float | None = None) -> Any:
    """The lander config for simulating one recording: the test environment and the numerics.

    ``dt`` (s) is the physics step of the impact (``sim.dt_impact``); ``dt_after`` (s) the step
    after it (``sim.dt``, the config's integrator, impact window and re-contact hold apply), or
    None for ``dt`` throughout (the corpus' truth). The setup's ``environment`` gives the gravity
    (m/s^2; an Earth drop rig has 9.81) and ``engine: false`` for a rig without main engine
    (paper Section 5: "the effects of the thrusters are not included in the experiment"); the
    thrust-to-weight is then 0.
    """
    upd: dict[str, Any] = {"sim.dt": dt if dt_after is None else dt_after, "sim.output_dt": output_dt,
                           "sim.t_end": t_end, "sim.control_period": 0.01, "sim.stop_at_rest": False}
    if hasattr(cfg.sim, "dt_impact"):
        upd["sim.dt_impact"] = dt
    env = setup.get("environment", {}) or {}
    if "gravity" in env:
        upd["planet.gravity"] = float(env["gravity"])
    if not env.get("engine", True):
        upd["main_engine.thrust_to_weight"] = 0.0
    return cfg.with_updates(**upd)


def make_context(cfg: Any, plane: tuple[float, float], n: int) -> SimContext:
    """SimContext of a config on a plane (alpha_s, beta_s rad) for n samples."""
    return SimContext(g=float(cfg.planet.gravity), mass=float(cfg.mass.main_body),
                      normal=plane_normal(*plane), n_samples=n, cfg=cfg)


def _stepper_class() -> type:
    from mars_lander_sim.core.model import kernel as K
    from mars_lander_sim.core.protocols import BodyWrenchHook, EngineThrustHook, PadForceHook, StrutForceHook
    from mars_lander_sim.core.stepper import Stepper

    class DiagnosisStepper(Stepper):
        """The project's Stepper whose snapshot also carries the last recorded accel (as the
        specific force, world, m/s^2), pad_force (N,4,3) N and engine (N,) N, as
        docs/contracts.md lists them."""

        def snapshot(self) -> dict[str, Any]:
            s = super().snapshot()
            missing = [key for key in ("accel", "pad_force", "engine") if key not in s]
            if missing:  # an older Stepper's snapshot without them
                last = self.record_at(max(self.n_recorded - 1, 0))
                for key in missing:
                    s[key] = last[key].copy()
            s["accel"] = specific_force(s["accel"], float(self.cfg.planet.gravity))
            if self.n_recorded <= 1:  # nothing recorded yet: free flight, the engine's thrust only
                R = Rotation.from_quat(s["quat"]).as_matrix()
                s["accel"] = (s["engine"] / float(self.geo.m_body))[:, None] * R[:, :, 2]
            return s

        def _refresh_patches(self) -> None:
            """Re-centre the footpad patches once per control period, as the Stepper does without
            extensions (its margin, PATCH_MARGIN, is sized for a control period's travel), not
            after every output interval; on the diagnosis' plane a patch's bilinear heights are
            the plane's wherever it is centred."""
            if self.interval % self.n_ctrl == 0 or self.done:
                super()._refresh_patches()

        def _apply_extensions(self) -> None:
            """As the Stepper's, with each extension's hooks found once (a runtime-checkable
            Protocol's isinstance walks its attributes on every call: measured 14 s of a 69 s
            diagnosis, 346 000 checks); the same hooks in the same order, the same forces."""
            hooks: list[tuple[Any, bool, bool, bool, bool]] | None = getattr(self, "_hooks", None)
            if hooks is None:
                hooks = self._hooks = [(ext, isinstance(ext, BodyWrenchHook), isinstance(ext, PadForceHook),
                                        isinstance(ext, StrutForceHook), isinstance(ext, EngineThrustHook))
                                       for ext in self.extensions]
            self._zero_ext()
            s = self.snapshot()
            t = self.t
            ext: Any
            for ext, body, pad, strut, engine in hooks:
                if body:
                    F, M = ext.body_wrench(t, s)
                    self.ext_F += F
                    self.ext_M += M
                if pad:
                    self.ext_pad += ext.pad_force(t, s)
                if strut:
                    self.ext_strut += ext.strut_force(t, s)
                if engine:
                    nominal = np.array([K.engine_thrust(t, tc, self.par[K.P_T0], self.par[K.P_DELAY], self.par[K.P_TAIL])
                                        for tc in self.t_contact])
                    self.ext_engine = np.asarray(ext.engine_thrust(t, s, nominal), dtype=float)

    return DiagnosisStepper


def _simulate(cfg: Any, batch: Any, surface: Surface, n: int, exts: list[Any]) -> Any:
    """Run the thruster-free touchdown (the rig has none; flight thrusters are not modelled here)."""
    st = _stepper_class()(cfg, batch, surface, np.zeros((n, 2)), thrusters_on=False,
                          extensions=exts, t_end=cfg.sim.t_end)
    zero = np.zeros((n, 10))
    while not st.done:
        st.advance(zero)
    return st.trajectory()


def run_terms(cfg: Any, conditions: Any, plane: tuple[float, float],
              terms: list[tuple[type[Term], FloatArray]], n: int) -> SimRun:
    """Simulate n samples; term i gets parameter rows ``terms[i][1]`` (n, k_i).

    ``conditions``: one LandingConditions for all samples, or a list of n.
    """
    from mars_lander_sim.core.conditions import ConditionsBatch
    from mars_lander_terrain.surface import PlaneSurface

    ctx = make_context(cfg, plane, n)
    objs = [cls(np.asarray(theta, dtype=float).reshape(n, len(cls.params)), ctx) for cls, theta in terms]
    conds = list(conditions) if isinstance(conditions, (list, tuple)) else [conditions] * n
    if len(conds) != n:
        raise DiagnoseError(f"{len(conds)} conditions for {n} samples")
    batch = ConditionsBatch.from_conditions(conds)
    traj = _simulate(cfg, batch, PlaneSurface(*plane), n, objs)
    fn = np.linalg.norm(np.asarray(traj.pad_force), axis=-1).max(axis=-1)  # (N, T)
    touched = fn > 0.0
    if not touched.any(axis=1).all():
        raise DiagnoseError("the simulated lander never touched the ground; check the conditions")
    t = np.asarray(traj.t)
    t_touch = t[np.argmax(touched, axis=1)]
    return SimRun(traj=traj, terms=objs, ctx=ctx, t_touch=t_touch)


def raw_channels(run: SimRun, k: int, profile: RecordingProfile, pre_s: float) -> dict[str, ChannelData]:
    """Raw arrays of every profile channel for sample k, on the sim output grid extended back by pre_s.

    Pose: CoM position (m) and body->world quaternion; strokes (m); accel: specific force in
    body axes (m/s^2); imu: quaternion, body rate (rad/s), specific force; touchdown switches.
    """
    tr = run.traj
    t = np.asarray(tr.t, dtype=float)
    dt_out = float(t[1] - t[0])
    n_pre = int(round(pre_s / dt_out))
    tp = t[0] - dt_out * np.arange(n_pre, 0, -1)
    pos, vel = np.asarray(tr.pos[k]), np.asarray(tr.vel[k])
    quat, omega = np.asarray(tr.quat[k]), np.asarray(tr.omega[k])
    f_w = specific_force(np.asarray(tr.accel[k]), run.ctx.g)
    f_w[0] = f_w[1]  # the initial record holds no acceleration yet
    g_vec = np.array([0.0, 0.0, -run.ctx.g])
    a0 = f_w[0] + g_vec
    tau = (tp - t[0])[:, None]
    pos_pre = pos[0] + vel[0] * tau + 0.5 * a0 * tau * tau
    rot_pre = Rotation.from_quat(quat[0]) * Rotation.from_rotvec(omega[0] * tau)
    quat_all = np.vstack([rot_pre.as_quat(), quat])
    pos_all = np.vstack([pos_pre, pos])
    f_all = np.vstack([np.repeat(f_w[:1], n_pre, axis=0), f_w])
    w_all = np.vstack([np.repeat(omega[:1], n_pre, axis=0), omega])
    R = Rotation.from_quat(quat_all).as_matrix()
    t_all = np.concatenate([tp, t])
    for term in run.terms:  # a term that moves the tracked point (CoM): p_CoM = p + R r_B
        hook = getattr(term, "tracked_point", None)
        if hook is not None:
            off = np.einsum("tij,j->ti", R, np.asarray(hook(), dtype=float)[k])
            pos_all = pos_all + off
            # and the accelerometer at that point reads p'' + d^2(R r)/dt^2 as well
            f_all = f_all + np.gradient(np.gradient(off, t_all, axis=0), t_all, axis=0)
    f_body = np.einsum("tji,tj->ti", R, f_all)
    stroke = np.asarray(tr.stroke[k]).reshape(len(t), 8)
    stroke_all = np.vstack([np.zeros((n_pre, 8)), stroke])
    pf = np.linalg.norm(np.asarray(tr.pad_force[k]), axis=-1)
    contact_all = np.vstack([np.zeros((n_pre, 4)), (pf > 0).astype(float)])
    out: dict[str, ChannelData] = {}
    for name in profile.channels:
        if name == "pose":
            raw = {"pos": pos_all, "quat": quat_all}
        elif name == "strokes":
            raw = {"stroke": stroke_all}
        elif name == "accel":
            raw = {"f": f_body}
        elif name == "imu":
            raw = {"quat": quat_all, "w": w_all, "f": f_body}
        elif name == "touchdown":
            raw = {"contact": contact_all}
        else:
            raise DiagnoseError(f"cannot predict channel {name!r}")
        for term in run.terms:  # the sensor hook (plugins.py): what this channel reads
            hook = getattr(term, "sensor", None)
            if callable(hook):
                raw = hook(name, t_all, raw, k, float(run.t_touch[k]))
        out[name] = ChannelData(t=t_all, raw=raw)
    return out


def predicted_signals(run: SimRun, k: int, profile: RecordingProfile, plane: tuple[float, float],
                      pre_s: float) -> dict[str, tuple[FloatArray, FloatArray]]:
    """Channel -> (t (T,) sim clock, signals (T, n)) for sample k."""
    out = {}
    for name, data in raw_channels(run, k, profile, pre_s).items():
        out[name] = (data.t, channel_signals(profile.channels[name], data.raw, plane))
    return out


def resample_raw(data: ChannelData, t_new: FloatArray) -> dict[str, FloatArray]:
    """Raw arrays interpolated (linearly; quaternions renormalised, contacts held) at t_new."""
    out = {}
    for key, arr in data.raw.items():
        if key == "contact":
            idx = np.clip(np.searchsorted(data.t, t_new, side="right") - 1, 0, len(data.t) - 1)
            out[key] = arr[idx]
            continue
        cols = np.column_stack([np.interp(t_new, data.t, arr[:, j]) for j in range(arr.shape[1])])
        if key == "quat":
            cols /= np.linalg.norm(cols, axis=1, keepdims=True)
        out[key] = cols
    return out
