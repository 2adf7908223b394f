"""The diagnosis: align, locate, fit candidate terms by re-simulation, rank them, decide.

``Diagnoser(settings).fit(recording)`` (scikit-learn style: settings in ``__init__``, ``fit``
returns self, fitted attributes end with ``_``, ``report()`` reads them).

Fitting a candidate = bounded least squares of the normalised residuals
``z = (recording - prediction(theta)) / sigma`` over every fitted signal from 10 ms before
touchdown to the end, by re-simulation. All candidates' grid points run as one batch (every
term is vectorised over samples); the best ``top_k`` are refined together by
``scipy.optimize.least_squares`` (localfit.py) whose finite-difference Jacobians are again one
batch per iteration. Starting points: the grid (for a term with shape parameters, ``Param.grid``:
the shape values with the amplitudes solved linearly, variable projection), plus one Gauss-Newton
step from 'absent' per candidate.
Ranking: BIC = chi^2 + k ln(n) (n residuals, k parameters). The decision (named, unexplained,
ambiguous) is decide.py's.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mars_lander_sim.core.conditions import LandingConditions
from mars_lander_sim.diagnose import align as al
from mars_lander_sim.diagnose.sensors import LEG_CANDIDATES, full_candidate_library
from mars_lander_sim.diagnose.locate import (
    SignalMismatch, corroborated, legs_involved, locate, mismatch_window,
)
from mars_lander_sim.diagnose import verdict
from mars_lander_sim.diagnose import decide
from mars_lander_sim.diagnose.decide import ALTERNATIVE_RATIO  # noqa: F401  (re-exported)
from mars_lander_sim.diagnose.verdict import strict_json  # noqa: F401  (re-exported)
from mars_lander_sim.diagnose import zvector
from mars_lander_sim.diagnose.localfit import Problem, robust_cov, run_problems
from mars_lander_sim.diagnose.onset import effect_onset
from mars_lander_sim.core.extensions.plugins import Term, is_sensor_only, load_term
from mars_lander_sim.diagnose.recording import Recording, read_bag
from mars_lander_sim.diagnose.simchannels import SimRun, make_context, predicted_signals, rig_config, run_terms
from mars_lander_sim.diagnose.chaosfloor import add_floor
from mars_lander_sim.diagnose.uncertainty import (
    interpolation_variance, sigma_model_at, step_uncertainty, uncertainty_basis,
)
from mars_lander_sim.diagnose.grid import (
    grid_points, linear_starts, other_basin, screen_z, shape_points, simulate_linear_starts,
)
from mars_lander_sim.diagnose.detect import THRESHOLD as SCAN_THRESHOLD, BoxHit, merge_scan, scan, series_of
from mars_lander_sim.common.errors import DiagnoseError

FloatArray = NDArray[np.float64]


#: Beyond top_k, candidates within this factor of the best coarse chi^2 are refined too (up to
#: 2 top_k; a strong Stribeck friction was 4th on the coarse grid and never refined: docs).
REFINE_RATIO = 4.0


class Diagnoser:
    """Sim-versus-real diagnosis of one touchdown recording.

    Args:
        cfg: LanderConfig (default: config/lander.yaml).
        candidates: names of library candidates to test (default: all), or dotted paths.
        extra_candidates: dotted paths ``pkg.module:Class`` of user candidate terms.
        conditions: LandingConditions fields overriding the bag's (user units).
        dt: physics step of the impact, s (``sim.dt_impact``).  output_dt: the output step, s.
        dt_after: physics step after the impact, s (``sim.dt``, the config's integrator, impact
            window and re-contact hold); None: the config's ``sim.dt`` shortened to a whole
            fraction of ``output_dt`` (5e-4 s with the default config); ``dt`` for one step
            throughout.
        threshold: window score above which a signal mismatches.  window_s: window, s.
        grid: grid points per parameter for one-parameter candidates.
        top_k: candidates refined after the grid.  max_iter: refinement iterations (least_squares
            gets max_iter + 1 residual evaluations per start).  n_starts: starts of the leading
            candidate (the others get one).
        explain_ratio: chi^2 excess left by a candidate, relative to nominal, to count as explained.
        residual_threshold: the largest window score left after the fit may be at most
            max(residual_threshold x threshold, 1.25 x the largest score before the fit).
        ensemble: joint random draws of the estimated conditions in the model-uncertainty batch.
        scan_threshold: max |Z| of the whitened box scan (detect.py) above which a signal mismatches.
        imu_velocity: without a pose channel, fuse the log-sheet velocities with the IMU integral
            (flightvel.py; off: no better than the log sheet, docs/diagnose.md "Flight profile").
        screen_dt: impact step of a screening model of the linear starts and the grid, s
            (grid.screen_z: sdirk2, shifted onto the full model by its nominal); 0 (default):
            the full model. Measured and not adopted (docs/diagnose.md, "Session 10: diagnosis
            speed": 1.01x, and a weak recording's refined set changed).
    """

    #: set on a copy by ``check``: align and locate only, keep the fitted parameters
    _locate_only: bool = False
    #: this fit's residual vectors by row (_batch_z; None until the fit's inputs are fixed)
    _zcache: dict[Any, FloatArray] | None = None
    #: this fit's nominal runs (_run): (config object, conditions and plane, run)
    _nominal_cache: list[tuple[Any, Any, SimRun]] = []
    #: the screening model's residual vectors by row, its config and shift (grid.screen_z)
    _zscreen: dict[Any, FloatArray] = {}
    _screen_cfg: Any = None
    _screen_shift: Any = None
    cfg_run_: Any
    cond_: Any
    #: the step correction (uncertainty.step_uncertainty): channel -> pred(dt/2) - pred(dt)
    correction_: dict[str, FloatArray]
    #: the detector's inputs from the model-uncertainty batches (uncertainty.step_uncertainty)
    _perturbed: tuple[Any, int, Any, Any]
    #: candidates refitted in their exact config form (configfit.py); names of an ambiguous verdict
    config_form_: set[str]
    ambiguous_: list[str]
    conditions_std_: Any

    def __init__(self, cfg: Any = None, candidates: list[str] | None = None,
                 extra_candidates: list[str] | None = None, conditions: dict[str, float] | None = None,
                 dt: float = 5e-5, output_dt: float = 5e-4, threshold: float = 7.0, window_s: float = 0.02,
                 dt_after: float | None = None,
                 grid: int = 5, top_k: int = 3, max_iter: int = 5, explain_ratio: float = 0.35, n_starts: int = 2,
                 residual_threshold: float = 2.0, ensemble: int = 16, scan_threshold: float = SCAN_THRESHOLD,
                 imu_velocity: bool = False, screen_dt: float = 0.0) -> None:
        self.cfg = cfg
        self.candidates = candidates
        self.extra_candidates = extra_candidates
        self.conditions = conditions
        self.dt = dt
        self.dt_after = dt_after
        self.output_dt = output_dt
        self.threshold = threshold
        self.window_s = window_s
        self.grid = grid
        self.top_k = top_k
        self.max_iter = max_iter
        self.n_starts = n_starts
        self.explain_ratio = explain_ratio
        self.residual_threshold = residual_threshold
        self.ensemble = ensemble
        self.scan_threshold = scan_threshold
        self.imu_velocity = imu_velocity
        self.screen_dt = screen_dt

    # ------------------------------------------------------------------ set-up
    def _library(self) -> dict[str, type[Term]]:
        lib = full_candidate_library(self.extra_candidates)
        if self.candidates is None:
            return lib
        lib = {**{c.name: c for cs in LEG_CANDIDATES.values() for c in cs}, **lib}  # by name too
        out = {}
        for name in self.candidates:
            if ":" in name:
                cls = load_term(name)
                out[cls.name] = cls
            elif name in lib:
                out[name] = lib[name]
            else:
                raise DiagnoseError(f"unknown candidate {name!r} (library: {', '.join(sorted(lib))})")
        return out

    def _check_lander(self, rec: Recording, cfg: Any) -> None:
        lander = rec.setup.get("lander")
        if not isinstance(lander, dict):
            return
        for key, have, unit in (("main_body_kg", cfg.mass.main_body, "kg"),
                                ("footpad_spacing_m", cfg.geometry.footpad_spacing, "m")):
            if key in lander and abs(float(lander[key]) - have) > 0.01 * abs(have):
                raise DiagnoseError(
                    f"{rec.source or 'recording'} is of a different lander: its setup says {key} = "
                    f"{float(lander[key]):g} {unit}, the config has {have:g} {unit}; pass that lander's --config")

    # ------------------------------------------------------------------ simulation helpers
    def _dt_after(self, cfg: Any) -> float:
        """Physics step after the impact, s: ``dt_after``, or the config's shortened to a whole
        fraction of the output step (whole steps per output interval), at least ``dt``."""
        if self.dt_after is not None:
            return float(self.dt_after)
        k = max(1, round(self.output_dt / float(cfg.sim.dt)))
        return max(self.output_dt / k, self.dt)

    def _run(self, terms: list[tuple[type[Term], FloatArray]], n: int) -> SimRun:
        """Simulate n samples of the diagnosis' touchdown with term rows. The nominal (no terms,
        one sample) of the same config object, conditions and plane is simulated once: the
        alignment's last pass, the step correction's coarse run and the fit's nominal are the
        same run."""
        if terms or n != 1:
            return run_terms(self.cfg_run_, self.cond_, self.plane_, terms, n)
        key = (repr(self.cond_), tuple(float(a) for a in self.plane_))
        kept = self._nominal_cache
        for cfg, k, run in kept:
            if cfg is self.cfg_run_ and k == key:
                return run
        run = run_terms(self.cfg_run_, self.cond_, self.plane_, terms, n)
        self._nominal_cache = [(self.cfg_run_, key, run)] + kept[:2]  # the coarse and the fine step's
        return run

    def _pred(self, run: SimRun, k: int) -> dict[str, tuple[FloatArray, FloatArray]]:
        """Predicted signals of sample k, step-corrected: + (fine-step - coarse-step nominal)."""
        pred = predicted_signals(run, k, self.recording_.profile, self.plane_, self.pre_s_)
        corr = getattr(self, "correction_", None)
        if corr:
            pred = {n: (t, v + corr[n]) if n in corr and corr[n].shape == v.shape else (t, v)
                    for n, (t, v) in pred.items()}
        return pred

    def _step_uncertainty(self) -> None:
        """The model's own uncertainty: numerics (step halving) and touchdown conditions
        (uncertainty.step_uncertainty: the step correction, sigma_model_grid_, the batches)."""
        step_uncertainty(self)

    def _sigma_model_at(self, rec: Recording) -> dict[str, FloatArray]:
        return sigma_model_at(self, rec)  # the model's sigma on a recording's samples

    def _zvec(self, pred: dict[str, tuple[FloatArray, FloatArray]], rec: Recording | None = None) -> FloatArray:
        return zvector.zvec(self, pred, rec)  # the normalised residual vector of a prediction

    def _window_mask(self) -> FloatArray:
        return zvector.window_mask(self)

    def _zblocks(self) -> FloatArray:
        return zvector.zblocks(self)

    def _zbasis(self) -> FloatArray:
        return zvector.zbasis(self)

    def _zsignals(self) -> list[tuple[str, str]]:
        return zvector.zsignals(self)

    def _batch_z(self, rows: list[tuple[str, FloatArray]]) -> list[FloatArray]:
        """Normalised residual vectors for rows (candidate name, theta), all in one simulation;
        rows of sensor-only terms (plugins.is_sensor_only) are read off the nominal simulation.

        A row already simulated in this fit (same name, the same parameters to the bit, the same
        form: extension or exact config, configfit.py) is not simulated again: its vector is a
        copy of the first one's. Exact: a sample is integrated alone (the kernel, and the terms,
        row by row) and a chunk's shared prefix is the nominal's to the last bit (prefix.py), so
        a row's trajectory does not depend on the batch it is in; everything else the vector
        depends on (config, conditions, plane, step correction, alignment, noise) is fixed
        before the first row (docs/diagnose.md, "Session 8: diagnosis speed")."""
        cache = self._zcache
        if cache is None:
            return self._batch_z_sim(rows)
        exact: set[str] = getattr(self, "config_form_", set())
        keys = [(nm, nm in exact, np.asarray(th, dtype=float).tobytes()) for nm, th in rows]
        todo: dict[Any, int] = {}
        for i, key in enumerate(keys):
            if key not in cache and key not in todo:
                todo[key] = i
        if todo:
            for key, z in zip(todo, self._batch_z_sim([rows[i] for i in todo.values()])):
                cache[key] = z
        return [cache[key].copy() for key in keys]

    def _screen_z(self, rows: list[tuple[str, FloatArray]]) -> list[FloatArray]:
        """_batch_z on the screening model (grid.screen_z), or _batch_z with screen_dt 0."""
        return screen_z(self, rows) if self.screen_dt else self._batch_z(rows)

    def _batch_z_sim(self, rows: list[tuple[str, FloatArray]]) -> list[FloatArray]:
        """_batch_z's simulation (no cache)."""
        out: list[FloatArray | None] = [None] * len(rows)
        exact: set[str] = getattr(self, "config_form_", set())  # candidates refitted as config changes
        if exact and any(nm in exact for nm, _ in rows):  # simulated one by one (configfit.py)
            from mars_lander_sim.diagnose import configfit
            ex = [i for i, (nm, _) in enumerate(rows) if nm in exact]
            for i, z in zip(ex, configfit.config_z(self, [rows[i] for i in ex])):
                out[i] = z
            rest = [i for i in range(len(rows)) if i not in ex]
            for i, z in zip(rest, self._batch_z_sim([rows[i] for i in rest]) if rest else []):
                out[i] = z
            return out  # type: ignore[return-value]
        phys = [i for i, (nm, _) in enumerate(rows) if not is_sensor_only(self.library_[nm])]
        for i, (nm, theta) in enumerate(rows):
            if i not in phys:
                nom = self.nominal_run_
                ctx = make_context(self.cfg_run_, self.plane_, 1)
                term = self.library_[nm](np.asarray(theta, dtype=float)[None, :], ctx)
                out[i] = self._zvec(self._pred(SimRun(traj=nom.traj, terms=[term], ctx=ctx, t_touch=nom.t_touch), 0))
        if phys:
            n = len(phys)
            terms = []
            for name in sorted({rows[i][0] for i in phys}):
                cls = self.library_[name]
                th = np.tile([p.null for p in cls.params], (n, 1)).astype(float)
                for q, i in enumerate(phys):
                    if rows[i][0] == name:
                        th[q] = rows[i][1]
                terms.append((cls, th))
            run = self._run(terms, n)
            for q, i in enumerate(phys):
                out[i] = self._zvec(self._pred(run, q))
        return out  # type: ignore[return-value]

    # ------------------------------------------------------------------ fit
    def fit(self, recording: Recording | str | Path) -> Diagnoser:
        """Diagnose one recording (a Recording or a bag path); returns self. One BLAS thread:
        OpenBLAS' two on the shared 2-core machine took 22 ms per 5e4-long dot, not 0.03 ms."""
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1, user_api="blas"):
            return self._fit(recording)

    def _fit(self, recording: Recording | str | Path) -> Diagnoser:
        from mars_lander_sim.core.config import load_lander_config

        rec = recording if isinstance(recording, Recording) else read_bag(recording)
        self.recording_ = rec
        self.correction_ = {}  # a previous fit's step correction must not enter this one
        self.config_form_ = set()  # nor its exact config forms (configfit.py)
        self._zcache = None  # nor its residual vectors (_batch_z; on once the fit's inputs are fixed)
        self._nominal_cache = []  # nor its nominal runs (_run)
        self.velocity_std_: dict[str, float] = {}  # nor its IMU velocity estimate (flightvel.py)
        cfg = self.cfg if self.cfg is not None else load_lander_config()
        self.cfg_base_ = cfg
        self._check_lander(rec, cfg)
        self.library_ = self._library()
        self.plane_ = rec.plane()
        self.pre_s_ = rec.profile.pre_s + 0.05
        planned = dict(rec.setup.get("planned_conditions", {}) or {})
        planned.update(self.conditions or {})
        terr = rec.setup.get("terrain", {}) or {}
        planned["alpha_s_deg"] = float(terr.get("alpha_s_deg", 0.0))
        planned["beta_s_deg"] = float(terr.get("beta_s_deg", 0.0))
        if "v_x" not in planned:
            raise DiagnoseError("no touchdown conditions: the bag's setup has none; pass --conditions")
        # rough touchdown on the recording to size the simulation
        det = next(n for n in al.DETECT_ORDER if n in rec.channels)
        d = rec.channels[det]
        sig = rec.signals(det)
        n_head = max(10, len(d.t) // 5)
        s0 = None if det == "touchdown" else float(al.noise_floor(
            (al._detect_signal(det, sig)[:n_head, None] if det != "pose" else sig[:n_head, 2:3]))[0])
        t_td = al.detect_touchdown(det, d.t, sig, s0, d.t[0] + 0.8 * (d.t[-1] - d.t[0]))
        t_last = max(float(c.t[-1]) for c in rec.channels.values())
        t_end = math.ceil((t_last - t_td + 0.03) / 0.01) * 0.01
        self.cfg_run_ = rig_config(cfg, rec.setup, self.dt, self.output_dt, t_end, self._dt_after(cfg))
        self.cond_ = LandingConditions(**planned)
        run = self._run([], 1)
        pred = self._pred(run, 0)
        self.alignment_ = al.align(rec, pred)
        g = float(self.cfg_run_.planet.gravity)
        t_start = self.alignment_.offset_detect
        if self.conditions is None and ("pose" in rec.channels or "imu" in rec.channels):
            # The simulator's initial state is read off the recording where its free flight
            # passes the simulator's initial height (al.start_at_height), which depends on the
            # estimated attitude: iterate. (The clock offset is the wrong anchor: detected, it is
            # quantised by the 1 kHz sampling phase, 0.6 ms = 6 mm/s of v_x, a false alarm in
            # H_M on a clean recording; refined against the contact, a missing effect pulls it,
            # 5 mm/s on a pad-friction recording, which then fitted strut friction better.)
            # Without a pose channel the start stays at the clock and one pass is all there is.
            for _ in range(3 if "pose" in rec.channels else 1):
                t_h = None
                if "pose" in pred:
                    ts, ps = pred["pose"]
                    t_h = al.start_at_height(rec, self.alignment_.t_touch_rec, g, float(np.interp(0.0, ts, ps[:, 2])))
                t_start = self.alignment_.offset_detect if t_h is None else t_h
                est = al.estimate_conditions(rec, t_start, self.alignment_.t_touch_rec, planned, g)
                self.cond_ = LandingConditions(**est)
                pred = self._pred(self._run([], 1), 0)
            if "pose" not in rec.channels and self.imu_velocity:  # flight: the IMU's integral (flightvel.py)
                from mars_lander_sim.diagnose import flightvel
                flightvel.refine(self, planned, est)
        self.conditions_std_ = (dict(al.PLANNED_STD) if self.conditions is not None else
                                al.conditions_std(rec, t_start, self.alignment_.t_touch_rec,
                                                  {k: float(getattr(self.cond_, k)) for k in ("v_h", "v_x")}, g))
        self.conditions_std_.update(getattr(self, "velocity_std_", {}) or {})
        self._step_uncertainty()
        run = self._run([], 1)
        self.nominal_run_ = run
        self.alignment_ = al.align(rec, self._pred(run, 0))
        self.sigma_model_ = self._sigma_model_at(rec)
        self.conditions_ = {k: float(getattr(self.cond_, k)) for k in planned}
        self.nominal_pred_ = self._pred(run, 0)
        self.residuals_before_ = al.residuals(rec, self.nominal_pred_, self.alignment_.offset, self.alignment_.t_touch_rec)
        preds, n_fields, coarse, step_batch = self._perturbed
        self.interp_var_ = interpolation_variance(self.nominal_pred_, {n: rec.channels[n].t - self.alignment_.offset
                                                                       for n in self.residuals_before_})
        self.basis_ = uncertainty_basis(rec, self.alignment_.offset, self.alignment_.t_touch_rec, self.nominal_pred_,
                                        preds, n_fields, self.ensemble, coarse, step_batch)
        self.interp_var_ = add_floor(self, self.interp_var_)  # the chaotic landing's unpredictable spread (chaosfloor.py)
        self.scan_before_ = self._scan(self.residuals_before_)
        found = merge_scan(self._locate(self.residuals_before_), self.scan_before_, self.alignment_.t_touch_rec,
                           rec.profile.scan_threshold)
        from mars_lander_sim.diagnose.forcescan import detect as force_detect
        found = force_detect(self, found)  # the matched body-force filter (forcescan.py)
        from mars_lander_sim.diagnose.padforce import detect as pad_detect
        found = pad_detect(self, found)  # a late ground-tangent force at one pad (padforce.py)
        from mars_lander_sim.diagnose import sensorscan
        found = sensorscan.detect(self, found)  # a short glitch confined to one recorded signal (sensorscan.py)
        self.weak_mismatches_ = [] if corroborated(found, self.threshold) else found
        self.mismatches_ = found if corroborated(found, self.threshold) else []
        self.window_ = mismatch_window(self.mismatches_)
        # the effect's start: a change point on the whitened residual (onset.py), not a crossing
        self.onset_ = None if self.window_ is None else effect_onset(self, self.mismatches_)
        self.onset_located_: float | None = self.onset_
        #: what onset_ is: the effect's start located from the residual, or the named term's own
        #: start (onset.py); never the touchdown instant as such (that is alignment.t_touch_rec)
        self.onset_kind_: str | None = None if self.onset_ is None else "effect, located from the residual"
        self.onset_term_: float | None = None
        z0 = self._zvec(self.nominal_pred_)
        self._z_nominal = z0
        self._zcache = {}  # from here on every residual vector depends on its row only (_batch_z)
        self._zscreen, self._screen_cfg, self._screen_shift = {}, None, None  # (grid.screen_z)
        self.n_resid_ = int(z0.size)
        self.chi2_nominal_ = float(z0 @ z0)
        self.ranking_: list[dict[str, Any]] = []
        self.alternatives_: list[str] = []
        self.ambiguous_ = []  # verdict "ambiguous": the terms it cannot tell apart
        self.best_: dict[str, Any] | None = None
        self.residuals_after_: dict[str, FloatArray] | None = None
        self.sparse_: dict[str, Any] | None = None
        self.acceptance_: dict[str, Any] | None = None
        self.reason_: str | None = None  # why the verdict (decide.reason)
        if not self.mismatches_:
            self.verdict_ = "none"
            return self
        if sensorscan.verdict_if_only(self):  # the sensor-local scan alone: unexplained, sensor-side
            return self
        if getattr(self, "_locate_only", False):
            self.verdict_ = "located"
            return self
        legs = legs_involved(self.mismatches_)
        if legs:  # leg-local candidates for the leg whose strokes mismatch most (sensors.py)
            self.library_.update({c.name: c for c in LEG_CANDIDATES[legs[0]]})
        self._fit_candidates()
        self._decide()
        return self

    def _locate(self, res: dict[str, FloatArray]) -> list[SignalMismatch]:
        rec = self.recording_
        return locate(res, {n: rec.channels[n].t for n in res}, self.alignment_.sigma,
                      {n: rec.profile.channels[n].signals for n in res}, threshold=self.threshold,
                      window_s=self.window_s, t_from=self.alignment_.t_touch_rec - 0.02,
                      sigma_model=self.sigma_model_)

    def _scan(self, res: dict[str, FloatArray]) -> list[BoxHit]:
        """The whitened box scan (detect.py) of a residual, from 20 ms before touchdown."""
        t_td = self.alignment_.t_touch_rec
        ser = series_of(res, {n: self.recording_.channels[n].t for n in res}, self.alignment_.sigma, self.basis_,
                        {n: self.recording_.profile.channels[n].signals for n in res}, t_td - 0.05,
                        self.interp_var_)
        return scan(ser, t_td - 0.02, threshold=self.scan_threshold)

    def _record_after_touchdown(self) -> float:
        """Length of the recording after touchdown, s (the slosh frequency grid: grid.py)."""
        t_last = max(float(c.t[-1]) for c in self.recording_.channels.values())
        return t_last - float(self.alignment_.t_touch_rec)

    def _fit_candidates(self) -> None:
        self.insensitive_: list[str] = []  # set by linear_starts: terms the recording cannot see
        starts = linear_starts(self)
        rows: list[tuple[str, FloatArray]] = []
        probes: list[tuple[str, FloatArray, int, list[int]]] = []  # (name, shape point, first row, amp idx)
        for name, cls in self.library_.items():
            if name in self.insensitive_:
                continue
            vp = shape_points(cls, self._record_after_touchdown())
            if vp is None:
                rows += [(name, x) for x in grid_points(cls, self.grid)]
            else:  # one probe per amplitude at each shape point: z(a) ~ z0 + J (a - null)
                pts, amp = vp
                for x in pts:
                    probes.append((name, x, len(rows), amp))
                    for j in amp:
                        xp = x.copy()
                        xp[j] += cls.params[j].scale
                        rows.append((name, xp))
            rows.append((name, starts[name]))
        zs = self._screen_z(rows)
        chi = np.array([float(z @ z) for z in zs])
        best_pt: dict[str, tuple[float, FloatArray]] = {}
        cand = list(zip(rows, chi))
        z0 = self._z_nominal
        profiles: dict[str, list[tuple[float, FloatArray]]] = {}  # variable projection, in grid order
        zlin: list[tuple[str, FloatArray]] = []  # the projected points' linearised residuals
        for name, x, i0, amp in probes:
            cls = self.library_[name]
            J = np.column_stack([(zs[i0 + q] - z0) / cls.params[j].scale for q, j in enumerate(amp)])
            da = -np.linalg.lstsq(J, z0, rcond=None)[0]
            xa = x.copy()
            for q, j in enumerate(amp):
                xa[j] = float(np.clip(x[j] + da[q], cls.params[j].lo, cls.params[j].hi))
            zl = z0 + J @ (xa[amp] - x[amp])
            cand.append(((name, xa), float(zl @ zl)))
            zlin.append((name, zl))
            profiles.setdefault(name, []).append((float(zl @ zl), xa))
        for (name, x), c in cand:
            if name not in best_pt or c < best_pt[name][0]:
                best_pt[name] = (c, x)
        order = sorted(best_pt, key=lambda k: best_pt[k][0])
        order = decide.joint_grid_order(self, order, [(nm, z) for (nm, _x), z in zip(rows, zs)] + zlin)  # (session 11)
        # local stage: least_squares from the best grid point and from the best other start
        # (grid point, linear start or projected point) of each of the top_k candidates
        problems = []
        c_top = best_pt[order[0]][0] if order else 0.0
        for name in order[: self.top_k] + [nm for nm in order[self.top_k: 2 * self.top_k]
                                           if best_pt[nm][0] <= REFINE_RATIO * c_top]:
            cls = self.library_[name]
            lo = np.array([p.lo for p in cls.params])
            hi = np.array([p.hi for p in cls.params])
            h = np.array([0.01 * p.scale for p in cls.params])
            ranked = sorted(((c, x) for (nm, x), c in cand if nm == name), key=lambda cx: cx[0])
            x0s = [ranked[0][1]]
            shape = [j for j, p in enumerate(cls.params) if int(getattr(p, "grid", 0) or 0) > 1]
            x2 = other_basin(profiles[name], shape[0], x0s[0]) if len(shape) == 1 and name in profiles else None
            if x2 is not None:  # one shape parameter: the second start in another basin of its profile
                x0s.append(x2)
            for _c, x in ranked[1:] if x2 is None else []:
                if np.max(np.abs(x - x0s[0]) / (hi - lo)) > 0.15:
                    x0s.append(x)
                    break
            n_st = self.n_starts if name == order[0] else 1  # a second start for the leading candidate
            problems += [Problem(name, np.asarray(x, dtype=float).copy(), lo, hi, h) for x in x0s[:n_st]]
        scales = {name: np.array([p.scale for p in self.library_[name].params]) for name in order}
        run_problems(problems, self._batch_z, scales, max_nfev=self.max_iter + 1)
        simulate_linear_starts(best_pt, cand[len(rows):], {pr.name for pr in problems}, self._batch_z)
        for name in {pr.name for pr in problems} if self.screen_dt else ():  # a simulated grid
            c, x = best_pt[name]  # point's chi^2 on the full model (least_squares' first row)
            if (name, np.asarray(x, dtype=float).tobytes()) in self._zscreen:
                z = self._batch_z([(name, x)])[0]
                best_pt[name] = (float(z @ z), x)
        state: dict[str, Problem] = {}
        self.fit_state_ = state
        for pr in problems:
            if pr.x is not None and (pr.name not in state or pr.chi2 < state[pr.name].chi2):
                state[pr.name] = pr
        self.starts_ = {name: [(pr.x0.tolist(), None if pr.x is None else pr.x.tolist(), pr.chi2)
                               for pr in problems if pr.name == name] for name in state}
        blocks = self._zblocks()
        U, groups = self._zbasis(), zvector.zgroups(self)
        n = self.n_resid_
        for name in self.insensitive_:
            cls = self.library_[name]
            self.ranking_.append({
                "name": name, "refined": False, "insensitive": True, "chi2": self.chi2_nominal_, "k": len(cls.params),
                "bic": float(self.chi2_nominal_ + len(cls.params) * math.log(n)), "aic": float(self.chi2_nominal_ + 2 * len(cls.params)),
                "params": {p.name: p.null for p in cls.params}, "param_std": {p.name: float("nan") for p in cls.params},
                "units": {p.name: p.unit for p in cls.params}, "equation": (cls.__doc__ or "").strip()})
        for name in order:
            cls = self.library_[name]
            k = len(cls.params)
            if name in state and state[name].chi2 <= best_pt[name][0]:
                st = state[name]
                assert st.x is not None and st.J is not None and st.z is not None
                theta, chi2 = st.x, st.chi2
                cov = robust_cov(st.J, st.z, blocks, U, groups)
            elif name in state:  # the local stage did not improve on its start: keep the start
                chi2, theta = best_pt[name]
                Jk, zk = state[name].J, state[name].z
                assert Jk is not None and zk is not None
                cov = robust_cov(Jk, zk, blocks, U, groups)
            else:
                chi2, theta = best_pt[name]
                cov = np.full((k, k), np.nan)
            std = np.sqrt(np.maximum(np.diag(cov), 0.0))
            self.ranking_.append({
                "name": name, "refined": name in state, "chi2": float(chi2), "k": k,
                "bic": float(chi2 + k * math.log(n)), "aic": float(chi2 + 2 * k),
                "params": {p.name: float(v) for p, v in zip(cls.params, theta)},
                "param_std": {p.name: float(s) for p, s in zip(cls.params, std)},
                "param_cov": cov.tolist(),
                "units": {p.name: p.unit for p in cls.params},
                "equation": (cls.__doc__ or "").strip(),
            })
        self.ranking_.sort(key=lambda r: r["bic"])

    def _decide(self) -> None:
        decide.decide(self)  # the decision (decide.py): explained, accepted, separated from its rivals

    # ------------------------------------------------------------------ outputs
    def rms_table(self) -> list[dict[str, Any]]:
        """Per signal: RMS residual (signal units) before and after, over the mismatch window."""
        return verdict.rms_table(self)

    def residual_reduction(self) -> float | None:
        """Median over the mismatching signals of 1 - RMS_after / RMS_before (None if not fitted)."""
        return verdict.residual_reduction(self)

    def check(self, recording: Recording | str | Path) -> dict[str, Any]:
        """Fit on one recording, check on another of the same rig: the fitted term's residual there."""
        return decide.check(self, recording)

    def to_dict(self) -> dict[str, Any]:
        """The machine-readable verdict (``diagnose --json``; strict JSON: null, never NaN)."""
        return verdict.to_dict(self)

    def report(self) -> str:
        """A readable report (words and a table)."""
        from mars_lander_sim.diagnose.report import text_report
        return text_report(self)
