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

#: The diagnosis Stepper's own snapshot (the rod-shift abscissae built once); False: the Stepper's.
_FAST_SNAPSHOT = True

#: A batch of one touchdown re-simulated with terms (one LandingConditions for all samples) is
#: stepped in chunks of at most this many samples. With extensions the kernel is called once per
#: 0.5 ms output interval for every sample in turn, so each sample's state and terrain patches
#: (4 x 49 x 49 x 3 doubles, 230 kB) leave the cache between its intervals: the 82 force-scan
#: templates took 6.3-9.7 s CPU in one batch, 4.8-5.4 s in chunks of 21 and 5.0-5.1 s in chunks
#: of 11 (rec_001 of generate(9, 1), load 10; docs/diagnose.md "Speed"). Samples are
#: independent (the kernel integrates each alone; the terms are row-wise), so the trajectories
#: are those of one batch (test_diagnose_fit.py).
CHUNK = 16

#: A chunk starts from the nominal's state where its terms start to act (prefix.py); False: t = 0.
PREFIX = True

#: A batch of one chunk (at most CHUNK samples, one touchdown, terms) starts from the nominal's
#: state where its rows start to act, as a chunk of a larger batch does (prefix.py); its own term
#: objects are stepped and fed the nominal's snapshots before that (so that what a caller reads of
#: them, a probed term's log, is a full run's); False: from t = 0.
PREFIX_SMALL = True

#: A late-starting chunk's terms are fed the nominal's snapshots before its start even where its laws read
#: no term state (fastlaws.unfed); False: not fed then (the same run; session 19).
FEED_STATELESS = False

#: Rows of terms without a compiled law in chunks of their own (_chunks); False: packed with any.
SEPARATE_GENERIC = True

#: The opt-in instrument's hook (simcount.SimCount): called after every stepped batch; None: off.
COUNT: Any = None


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
    from mars_lander_sim.diagnose import fastlaws

    class DiagnosisStepper(Stepper):
        """The project's Stepper whose snapshot also carries the last recorded accel (as the
        specific force, world, m/s^2), pad_force (N,4,3) N and engine (N,) N, as
        docs/contracts.md lists them."""

        def _base_snapshot(self) -> dict[str, Any]:
            """Stepper.snapshot with the rod-shift table's abscissae built once, not on every
            output interval (np.linspace was a third of the snapshot's cost); the same keys and
            values (test_diagnose_fit.py compares them with the Stepper's)."""
            grid = getattr(self, "_shift_grid", None)
            if grid is None:
                tab = self.geo.rod_shift
                grid = self._shift_grid = np.linspace(0, tab.x_max, tab.y.size)
            k = self.k_out - 1  # the last recorded output instant, = self.t
            o = self.out
            return {"t": self.t, "pos": self.r.copy(), "quat": self.q.copy(), "vel": self.v.copy(),
                    "omega": self.w.copy(), "stroke": self.dmax.copy(), "alpha_e": self.al.copy(),
                    "shift_e": np.interp(self.al, grid, self.geo.rod_shift.y), "pad_pos": self.p.copy(),
                    "pad_vel": self.pv.copy(), "t_contact": self.t_contact.copy(), "status": self.status.copy(),
                    "accel": o["accel"][:, k].copy(), "pad_force": o["pad_force"][:, k].copy(),
                    "engine": o["engine"][:, k].copy(), "thrust": o["thrust"][:, k].copy()}

        def snapshot(self) -> dict[str, Any]:
            s = self._base_snapshot() if _FAST_SNAPSHOT else super().snapshot()
            missing = [key for key in ("accel", "pad_force", "engine") if key not in s]
            if missing:  # an older Stepper's snapshot without them
                last = self.record_at(max(self.n_recorded - 1, 0))
                for key in missing:
                    s[key] = last[key].copy()
            s["accel"] = self._specific_force(s["accel"], s["quat"], s["engine"])
            return s

        def _specific_force(self, accel: FloatArray, quat: FloatArray, engine: FloatArray) -> FloatArray:
            """The snapshot's accel: the last recorded one as the specific force (world, m/s^2)."""
            if self.n_recorded <= 1:  # nothing recorded yet: free flight, the engine's thrust only
                R = Rotation.from_quat(quat).as_matrix()
                return np.asarray((engine / float(self.geo.m_body))[:, None] * R[:, :, 2], dtype=float)
            return specific_force(accel, float(self.cfg.planet.gravity))

        def _refresh_all_patches(self) -> None:
            """Re-centre the footpad and nozzle patches once per control period, as the Stepper
            does without extensions (its margins, PATCH_MARGIN and NOZZLE_PATCH_MARGIN, are sized
            for a control period's travel), not after every output interval; on the diagnosis'
            plane a patch's bilinear heights are the plane's wherever it is centred."""
            if self.interval % self.n_ctrl == 0 or self.done:
                super()._refresh_all_patches()

        def advance(self, thrusts: Any) -> None:
            """As the Stepper's; once every compiled law of the run adds the same forces on every
            interval from now on (fastlaws.steady_from: exact zeros once the force scan's boxes are
            over, a held force's constant once its rise is), the rest is stepped per control period
            (one kernel call for its output intervals, as a run without extensions, settled steps
            still off), the laws applied once before: the same kernel on the same inputs, the
            trajectory of per-interval stepping (test_diagnose_fastlaws.py, test_diagnose_hold18.py)."""
            quiet = getattr(self, "_quiet_from", None)
            if quiet is None:
                if getattr(self, "_laws", self) is self:
                    self._find_laws()
                quiet = self._quiet_from = fastlaws.steady_from(self._laws)
            if self.t < quiet or self.interval % self.n_ctrl or self.done:
                super().advance(thrusts)
                return
            if not getattr(self, "_quiet", False):
                self._apply_laws(self._laws or [])  # (not None: steady_from is inf without laws)
                self._quiet = True
            self._kernel(self.n_ctrl, self._thrusts(thrusts))

        def _find_laws(self) -> None:
            """The run's compiled laws (fastlaws.laws_for; None: the hooks), found once, at its first
            interval (prefix.py may have fed the terms the nominal's snapshots before)."""
            laws = fastlaws.laws_for(self) if getattr(self, "_record_snapshots", None) is None else None
            self._laws = laws
            self._laws_body = laws is not None and any(law.body for law in laws)

        def _zero_ext(self) -> None:
            """The extension inputs zeroed in place (the hooks add into them) after the first
            interval; the engine's override is a new array each time (a hook returns it)."""
            if getattr(self, "ext_F", None) is None or self.ext_F.shape[0] != self.n:
                super()._zero_ext()
                return
            self._zero_forces()
            self.ext_engine = np.full(self.n, np.nan)

        def _zero_forces(self) -> None:
            """The extension forces and moments zeroed in place (the engine's override left as it is)."""
            for a in (self.ext_F, self.ext_M, self.ext_pad, self.ext_strut):
                a.fill(0.0)

        def _apply_extensions(self) -> None:
            """As the Stepper's, with each extension's hooks found once (a runtime-checkable
            Protocol's isinstance walks its attributes on every call: measured 14 s of a 69 s
            diagnosis, 346 000 checks); the same hooks in the same order, the same forces."""
            if getattr(self, "_laws", self) is self:
                self._find_laws()
            laws = self._laws
            if laws is not None:
                self._apply_laws(laws)
                return
            hooks: list[tuple[Any, bool, bool, bool, bool]] | None = getattr(self, "_hooks", None)
            if hooks is None:
                hooks = self._hooks = [(ext, isinstance(ext, BodyWrenchHook), isinstance(ext, PadForceHook),
                                        isinstance(ext, StrutForceHook), isinstance(ext, EngineThrustHook))
                                       for ext in self.extensions]
            self._zero_ext()
            s = self.snapshot()
            rec = getattr(self, "_record_snapshots", None)
            if rec is not None:  # the nominal of prefix.py keeps every interval's snapshot
                rec.append(s)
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

        def _apply_laws(self, laws: list[Any]) -> None:
            """The fast path (fastlaws.py): the library terms' compiled laws read the state arrays
            (no snapshot) and add into the extension inputs, zeroed in place, in the hooks' order.
            No engine hook is among them: ext_engine stays NaN (the kernel's nominal thrust)."""
            self._zero_forces()
            acc = None
            if self._laws_body:
                k = self.k_out - 1
                o = self.out
                acc = self._specific_force(o["accel"][:, k].copy(), self.q.copy(), o["engine"][:, k].copy())
            t = self.t
            for law in laws:
                law.apply(self, t, acc)

    return DiagnosisStepper


def _simulate(cfg: Any, batch: Any, surface: Surface, n: int, exts: list[Any], start: int = 0,
              nominal: Any = None) -> Any:
    """Run the thruster-free touchdown (the rig has none; flight thrusters are not modelled here);
    from output interval ``start`` (a control period's) of ``nominal`` (prefix.py) when > 0."""
    from mars_lander_sim.diagnose import fastlaws, prefix

    st = _stepper_class()(cfg, batch, surface, np.zeros((n, 2)), thrusters_on=False,
                          extensions=exts, t_end=cfg.sim.t_end)
    if start > 0 and nominal is not None and prefix.start_from(nominal, st, start):
        # the terms fed the nominal's snapshots up to the start (their own state, a probed term's log), and
        # checked not to act before it (cannot be: the probe was the same); left out where the run's laws
        # read no term state (fastlaws.unfed: the same run; it took ~6 of rec_000's 56 CPU s, session 19)
        fed = FEED_STATELESS or not fastlaws.unfed(exts, n)
        if fed and prefix.first_active(nominal, exts, n, start) < start:
            raise DiagnoseError("the shared prefix of a batch acted before its start (prefix.py)")
    zero = np.zeros((n, 10))
    count = COUNT
    if count is not None:  # the opt-in instrument (simcount.py): reads the Stepper after its run
        from time import process_time as clock

        t0, steps0, c0, calls = float(st.t), st.n_steps.copy(), clock(), [0, 0.0, 0.0]
        kernel, apply = st._kernel, st._apply_extensions

        def counted(*a: Any) -> None:
            calls[0] += 1
            k0 = clock()
            kernel(*a)
            calls[1] += clock() - k0

        def applied() -> None:
            k0 = clock()
            apply()
            calls[2] += clock() - k0

        st._kernel = counted
        st._apply_extensions = applied
    while not st.done:
        st.advance(zero)
    if count is not None:
        count(st, t0, steps0, int(calls[0]), clock() - c0, calls[1], calls[2])
    return st.trajectory()


_NOMINAL: list[Any] = []  # [(cfg, conditions repr, plane, prefix.Nominal)]: the last one


def _nominal(cfg: Any, cond: Any, plane: tuple[float, float]) -> Any:
    """The prefix.Nominal of one touchdown, kept for the next batch of the same one."""
    from mars_lander_sim.core.conditions import ConditionsBatch
    from mars_lander_sim.diagnose import prefix
    from mars_lander_terrain.surface import PlaneSurface

    key = (repr(cond), tuple(float(a) for a in plane))
    if _NOMINAL and _NOMINAL[0][1] == key and (_NOMINAL[0][0] is cfg or _NOMINAL[0][0] == cfg):
        return _NOMINAL[0][2]  # (equal, not the same object: a config sent to simpool's worker)
    nom = prefix.Nominal(_stepper_class(), cfg, ConditionsBatch.from_conditions([cond]), PlaneSurface(*plane))
    _NOMINAL[:] = [(cfg, key, nom)]
    return nom


def run_terms(cfg: Any, conditions: Any, plane: tuple[float, float],
              terms: list[tuple[type[Term], FloatArray]], n: int, chunk: int | None = None,
              parallel: bool = True) -> SimRun:
    """Simulate n samples; term i gets parameter rows ``terms[i][1]`` (n, k_i).

    ``conditions``: one LandingConditions for all samples, or a list of n. With one
    LandingConditions, terms and more than ``chunk`` samples (default ``CHUNK``; 0: never) the
    batch is stepped in chunks (module docstring of ``CHUNK``), a smaller one as one chunk from where
    its rows start to act (``PREFIX_SMALL``; ``chunk`` 0: from t = 0); the SimRun's terms are then fresh
    objects of the full batch's parameters that never stepped (what the predictions read of them,
    ``tracked_point`` and the sensor hook, depends on the parameters only). A list of conditions
    (the ensemble, the corpus' truth, whose effects log what they did) is one batch. (In the one-chunk
    case the SimRun's terms are the objects stepped.) With
    ``simpool.workers() > 1`` (and ``parallel``) the chunks, or a batch's two halves, are shared
    with a worker process (simpool.py; the same trajectories).
    """
    from mars_lander_sim.diagnose import prefix, simpool

    ctx = make_context(cfg, plane, n)
    thetas = [np.asarray(theta, dtype=float).reshape(n, len(cls.params)) for cls, theta in terms]
    objs = [cls(th, ctx) for (cls, _), th in zip(terms, thetas)]
    single = not isinstance(conditions, (list, tuple))
    conds = [conditions] * n if single else list(conditions)
    if len(conds) != n:
        raise DiagnoseError(f"{len(conds)} conditions for {n} samples")
    two = parallel and simpool.pool(warm_kernel) is not None and n > 1  # (the pool starts with the first run)
    size = CHUNK if chunk is None else int(chunk)
    if two and size > 0 and terms and single:
        size = min(size, -(-n // 2))  # at least two chunks to share
    if single and terms and 0 < size < n:
        nom = _nominal(cfg, conditions, plane) if PREFIX else None
        first = None if nom is None else prefix.row_starts(nom, [cls(th, ctx) for (cls, _), th in zip(terms, thetas)], n)
        chunks = _chunks(terms, thetas, n, size, first)
        jobs, costs = [], []
        for on, idx in chunks:
            c = 0 if nom is None or first is None else prefix.period_start(nom, int(first[idx].min()))
            sub = [(cls, th[idx]) for (cls, _), th, o in zip(terms, thetas, on) if o]
            jobs.append((cfg, [conds[i] for i in idx], plane, sub, c))
            n_int = len(nom.snaps) if nom is not None else 1
            costs.append(len(idx) * (1.0 - c / max(n_int, 1)) + 0.1)
        parts = simpool.run_jobs(jobs, costs, run_chunk) if two else [run_chunk(*job) for job in jobs]
        order = np.concatenate([idx for _, idx in chunks])
        traj = _concat(parts, np.argsort(order, kind="stable"))
    elif two and not terms:  # no terms: the batch's two halves, one in the worker
        h = n // 2
        halves = [(0, h), (h, n)]
        jobs = [(cfg, conds[a:b], plane, [(cls, th[a:b]) for (cls, _), th in zip(terms, thetas)], 0) for a, b in halves]
        traj = _concat(simpool.run_jobs(jobs, [float(h), float(n - h)], run_chunk), np.arange(n))
    else:
        c, nom = 0, None
        if single and terms and size > 0 and PREFIX and PREFIX_SMALL:  # one chunk: from where its rows act
            probe = [cls(th, ctx) for (cls, _), th in zip(terms, thetas)]
            if prefix.may_start_late(probe, n):
                nom = _nominal(cfg, conditions, plane)  # the first interval any row acts: the rows' min
                c = prefix.period_start(nom, prefix.first_active(nom, probe, n))
        traj = _simulate(cfg, _batch_of(conds), _plane_surface(plane), n, objs, start=c, nominal=nom)
    fn = np.linalg.norm(np.asarray(traj.pad_force), axis=-1).max(axis=-1)  # (N, T)
    touched = fn > 0.0
    if not touched.any(axis=1).all():
        raise DiagnoseError("the simulated lander never touched the ground; check the conditions")
    t = np.asarray(traj.t)
    t_touch = t[np.argmax(touched, axis=1)]
    return SimRun(traj=traj, terms=objs, ctx=ctx, t_touch=t_touch)


def _batch_of(conds: list[Any]) -> Any:
    """The ConditionsBatch of a list of LandingConditions."""
    from mars_lander_sim.core.conditions import ConditionsBatch

    return ConditionsBatch.from_conditions(conds)


def _plane_surface(plane: tuple[float, float]) -> Any:
    from mars_lander_terrain.surface import PlaneSurface

    return PlaneSurface(*plane)


def warm_kernel() -> None:
    """Load the kernel with one short nominal (simpool's worker, before its first chunk)."""
    from mars_lander_sim.core.conditions import LandingConditions
    from mars_lander_sim.core.config import load_lander_config

    cfg = rig_config(load_lander_config(), {"environment": {"gravity": 9.81, "engine": False}}, 5e-5, 5e-4, 0.05, 5e-4)
    try:
        run_terms(cfg, LandingConditions(v_x=3.0), (0.0, 0.0), [], 1, parallel=False)
    except DiagnoseError:  # a 50 ms run may end before contact: the kernel is loaded all the same
        pass


def run_chunk(cfg: Any, conds: list[Any], plane: tuple[float, float],
              terms: list[tuple[type[Term], FloatArray]], start: int) -> Any:
    """The Trajectory of one chunk: samples of ``conds`` (one touchdown when ``start`` > 0) with
    the term rows ``terms`` [(class, theta (m, k))], from the nominal's state at output interval
    ``start`` (prefix.py; 0: from t = 0). Here or in simpool's worker: the same trajectory."""
    m = len(conds)
    sub_ctx = make_context(cfg, plane, m)
    sub = [cls(np.asarray(th, dtype=float), sub_ctx) for cls, th in terms]
    nom = _nominal(cfg, conds[0], plane) if start > 0 else None
    return _simulate(cfg, _batch_of(conds), _plane_surface(plane), m, sub, start=start, nominal=nom)


def _chunks(terms: list[tuple[type[Term], FloatArray]], thetas: list[FloatArray], n: int,
            size: int, first: NDArray[np.intp] | None = None) -> list[tuple[list[bool], NDArray[np.intp]]]:
    """The chunks of a batch: (which terms it carries, its sample indices), at most ``size`` samples.

    Samples are grouped by the terms active in their row (a row at the term's ``null`` is absent:
    its hooks add exact zeros, the plug-in contract), so that a chunk steps only the hooks of its
    own candidates (in a grid batch every sample has one of ~10); groups larger than ``size``
    are split evenly, smaller ones packed in order into chunks of up to ``size``. A chunk keeps
    one term even if none is active, so that it is stepped as with extensions (per interval).
    Rows of a term without a compiled law (fastlaws.has_law: an ``engine_thrust`` hook, a plug-in)
    are packed only with each other (``SEPARATE_GENERIC``): one such row made its whole chunk take
    the generic path (rec_001's linear starts: 16 of 19 samples at 27 us per physics step, against
    ~9 on the compiled laws; docs/diagnose.md, "Diagnosis speed, session 15").
    ``first`` (n,): the interval each sample's terms start to act (prefix.row_starts); a group is
    then split in that order, so that a chunk's samples start together (prefix.py)."""
    from mars_lander_sim.diagnose import fastlaws

    nulls = [np.array([p.null for p in cls.params], dtype=float) for cls, _ in terms]
    groups: dict[tuple[bool, ...], list[int]] = {}
    for i in range(n):
        groups.setdefault(tuple(not np.array_equal(th[i], nl) for th, nl in zip(thetas, nulls)), []).append(i)
    pieces: list[tuple[tuple[bool, ...], list[int]]] = []
    for sig, idx in groups.items():
        if first is not None:
            idx = sorted(idx, key=lambda i: (int(first[i]), i))
        k = -(-len(idx) // size)
        cuts = [round(j * len(idx) / k) for j in range(k + 1)]
        pieces += [(sig, idx[a:b]) for a, b in zip(cuts[:-1], cuts[1:])]
    lawful = [fastlaws.has_law(cls) for cls, _ in terms]
    out: list[tuple[list[bool], list[int]]] = []
    kinds: list[bool] = []  # per chunk: whether it takes the generic path (SEPARATE_GENERIC)
    for sig, idx in pieces:
        generic = SEPARATE_GENERIC and any(s and not ok for s, ok in zip(sig, lawful))
        if out and len(out[-1][1]) + len(idx) <= size and kinds[-1] == generic:
            out[-1] = ([a or b for a, b in zip(out[-1][0], sig)], out[-1][1] + idx)
        else:
            out.append((list(sig), list(idx)))
            kinds.append(generic)
    for on, _ in out:
        if not any(on):  # no term acts in the chunk: carry one (with a compiled law if there is one)
            on[lawful.index(True) if SEPARATE_GENERIC and any(lawful) else 0] = True
    return [(on, np.array(idx, dtype=np.intp)) for on, idx in out]


def _concat(parts: list[Any], inverse: NDArray[np.intp]) -> Any:
    """One Trajectory of the samples of several (same times): per-sample fields concatenated,
    then put back in the batch's order (``inverse``: the position of each sample's row), each
    written once into its place (not concatenated, then copied again in order)."""
    from dataclasses import fields

    first = parts[0]
    order = np.empty_like(inverse)
    order[inverse] = np.arange(inverse.size)  # the batch row of each concatenated row
    sizes = np.cumsum([0] + [int(p.n) for p in parts])
    kw: dict[str, Any] = {}
    for f in fields(first):
        val = getattr(first, f.name)
        if (isinstance(val, np.ndarray) and val.ndim >= 1 and f.name not in ("t", "nozzle_body")
                and val.shape[0] == first.n):
            out = np.empty((int(sizes[-1]),) + val.shape[1:], dtype=val.dtype)
            for p, a, b in zip(parts, sizes[:-1], sizes[1:]):
                out[order[a:b]] = getattr(p, f.name)
            kw[f.name] = out
        else:
            kw[f.name] = val
    return type(first)(**kw)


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
