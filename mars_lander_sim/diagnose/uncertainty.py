"""The model's own uncertainty from the estimated touchdown conditions (docs/diagnose.md, step 2).

Each estimated condition c_i is perturbed by +1 and -1 sigma, and ``ensemble`` joint draws of all
of them (fixed seed: a diagnosis is repeatable) are added, all simulated in one batch. Per
signal, the variance is sum_i max_+- (pred(c_i +- sigma_i) - pred)^2 or, where larger, the
ensemble's mean square deviation. The response is not smooth everywhere: a footpad's micro-slip
burst (the tangential force jumping from ~60 to 400-800 N for ~30 ms while the normal load
oscillates) happens or not depending on the conditions to within their 1 sigma. Measured on a
clean recording (benchmark seed 1, rec_000): the recording has such a burst 0.27 s after
touchdown (1 m/s^2 in f_x, f_y), the simulation at the estimated conditions has none and neither
has any of the 18 single-axis +-1 sigma perturbations, while 3 of 16 joint draws do; without the
ensemble that burst was called a mismatch.
"""
from __future__ import annotations

from dataclasses import asdict
from typing import Any

import numpy as np

from mars_lander_sim.common.errors import DiagnoseError
from mars_lander_sim.core.conditions import LandingConditions
from mars_lander_sim.core.extensions.plugins import FloatArray

#: Seed of the conditions ensemble (fixed: a diagnosis is repeatable).
ENSEMBLE_SEED = 20261212

Preds = dict[str, tuple[FloatArray, FloatArray]]


def perturbed_conditions(cond: LandingConditions, std: dict[str, float],
                         ensemble: int) -> tuple[list[LandingConditions], int]:
    """[cond, +-1 sigma per field (pairs), ensemble draws] and the number of perturbed fields."""
    fields = [f for f in std if std[f] > 0]
    base = asdict(cond)
    conds = [cond] + [LandingConditions(**{**base, f: base[f] + sgn * std[f]})
                      for f in fields for sgn in (1.0, -1.0)]
    z = ensemble_coefficients(len(fields), ensemble)
    conds += [LandingConditions(**{**base, **{f: base[f] + std[f] * z[j, i] for i, f in enumerate(fields)}})
              for j in range(ensemble)]
    return conds, len(fields)


def ensemble_coefficients(n_fields: int, ensemble: int, seed: int = ENSEMBLE_SEED) -> FloatArray:
    """(ensemble, n_fields) standard-normal coefficients of the joint draws of :func:`perturbed_conditions`
    (one generator, draw by draw, field by field; chaosfloor.py predicts each draw from the pairs with them)."""
    rng = np.random.default_rng(seed)
    return np.array([[rng.standard_normal() for _ in range(n_fields)] for _ in range(ensemble)]).reshape(ensemble, n_fields)


def fine_step_config(cfg: Any) -> Any:
    """The config at half the physics steps (``sim.dt`` and ``sim.dt_impact``, s): the step the
    diagnosis' nominal prediction is corrected to (:func:`step_uncertainty`)."""
    half = {"sim.dt": float(cfg.sim.dt) / 2}
    if hasattr(cfg.sim, "dt_impact"):
        half["sim.dt_impact"] = float(cfg.sim.dt_impact) / 2
    return cfg.with_updates(**half)


def conditions_batch(d: Any, nominal_fine: Preds | None = None) -> tuple[list[Preds], int]:
    """The predictions of :func:`perturbed_conditions` (``d.cond_``, ``d.conditions_std_``,
    ``d.ensemble``) for a Diagnoser ``d``, simulated at the nominal's own corrected step
    (:func:`fine_step_config` of ``d.cfg_run_``), and the number of perturbed fields.

    Why not at the coarse step with the nominal's correction added: at the crush the step error
    is not asymptotic (a strut's final stroke off by 0.35 mm at 5e-5 s and -0.006 mm at
    2.5e-5 s, against the truth's 1.25e-5 s), so each coarse-step draw carries its own step
    error of the size of its response to the conditions, and the basis' directions were
    (partly) numerical noise the recording does not have (docs/diagnose.md, "Session 7: false
    alarms from the model's own step"). preds[0] is the step-corrected nominal itself: given as
    ``nominal_fine`` (the nominal's prediction at that step, already simulated) it is not
    simulated again (a sample of a batch is integrated alone: the same prediction to the bit)."""
    from mars_lander_sim.diagnose.simchannels import predicted_signals, run_terms

    conds, n_fields = perturbed_conditions(d.cond_, d.conditions_std_, d.ensemble)
    todo = conds if nominal_fine is None else conds[1:]
    preds = [] if nominal_fine is None else [nominal_fine]
    if todo:
        run = run_terms(fine_step_config(d.cfg_run_), todo, d.plane_, [], len(todo))
        preds += [predicted_signals(run, i, d.recording_.profile, d.plane_, d.pre_s_) for i in range(len(todo))]
    return preds, n_fields


def conditions_variance(preds: list[Preds], n_fields: int, ensemble: int) -> dict[str, FloatArray]:
    """Signal -> variance (T, n) from the predictions of the batch of :func:`perturbed_conditions`."""
    p0 = preds[0]
    var = {n: np.zeros_like(v) for n, (_t, v) in p0.items()}
    for i in range(n_fields):
        pp, pm = preds[1 + 2 * i], preds[2 + 2 * i]
        for n in var:
            var[n] += np.maximum((pp[n][1] - p0[n][1]) ** 2, (pm[n][1] - p0[n][1]) ** 2)
    if ensemble:
        ens = {n: np.zeros_like(v) for n, v in var.items()}
        for pi in preds[1 + 2 * n_fields:]:
            for n in ens:
                ens[n] += (pi[n][1] - p0[n][1]) ** 2 / ensemble
        var = {n: np.maximum(v, ens[n]) for n, v in var.items()}
    return var


def local_max(t: FloatArray, a: FloatArray, half_s: float = 0.010) -> FloatArray:
    """Per column of a (T, n), the maximum over +-half_s around each sample of the grid t."""
    half = max(1, int(round(half_s / float(t[1] - t[0]))))
    pad = np.pad(a, ((half, half), (0, 0)), mode="edge")
    return np.max(np.lib.stride_tricks.sliding_window_view(pad, 2 * half + 1, axis=0), axis=-1)


#: 1-sigma uncertainty of the clock offset after its refinement, s (align.py: a +-1.5 ms search
#: on a 33-point grid with a parabolic refinement; the detected touchdown is quantised by the
#: 1 kHz sampling phase, a 0.29 ms standard deviation before the refinement).
CLOCK_STD_S = 2.5e-4


def uncertainty_basis(rec: Any, offset: float, t_touch_rec: float, nominal: Preds, perturbed: list[Preds],
                      n_fields: int, ensemble: int, uncorrected: Preds | None,
                      step_batch: list[Preds] | None = None) -> dict[str, FloatArray]:
    """The model's own uncertainty as a low-rank basis U (detect.py) on the recording's samples.

    Channel -> (T, n_signals, m): the residual change for +1 and -1 sigma of each estimated
    condition (each over sqrt 2, so that U U^T is the linearised covariance), every ensemble
    draw's deviation over sqrt(ensemble), the step-halving correction (its own size: the error
    of the dt/2 solution is about |delta|) and the clock offset's 1 sigma (``CLOCK_STD_S``).
    Differences of residuals, so the free-flight bias removal is applied to them alike.

    ``step_batch``: the same conditions as ``perturbed`` (which is then :func:`conditions_batch`,
    at the corrected nominal's own step) simulated at the coarse step with the nominal's
    step correction added (:func:`step_uncertainty`'s batch). Each of its draws i >= 1
    adds the column (pred_fine_i - pred_coarse_i - delta_0) / sqrt(K), K the number of draws,
    delta_0 the nominal's step-halving difference: the ensemble of the step error's departures
    from the nominal's own Richardson estimate over the conditions' uncertainty. At the crush the
    step error is not asymptotic (a strut's final stroke off by +0.35 mm at 5e-5 s and
    -0.006 mm at 2.5e-5 s; docs/diagnose.md, "Session 7: false alarms from the model's own
    step"), so one rigid column ``uncorrected`` cannot carry it; the spread of delta over nearby
    conditions measures how erratic it is.
    """
    from mars_lander_sim.diagnose.align import residuals

    if step_batch is not None and len(step_batch) != len(perturbed):
        raise DiagnoseError(f"step_batch has {len(step_batch)} predictions, the conditions batch {len(perturbed)}")
    r0 = residuals(rec, nominal, offset, t_touch_rec)
    cols: list[dict[str, FloatArray]] = []
    for i in range(n_fields):
        for p in (perturbed[1 + 2 * i], perturbed[2 + 2 * i]):
            cols.append({n: v / np.sqrt(2.0) for n, v in _diff(residuals(rec, p, offset, t_touch_rec), r0).items()})
    for p in perturbed[1 + 2 * n_fields:]:
        cols.append({n: v / np.sqrt(max(ensemble, 1)) for n, v in _diff(residuals(rec, p, offset, t_touch_rec), r0).items()})
    if uncorrected is not None:
        cols.append(_diff(residuals(rec, uncorrected, offset, t_touch_rec), r0))
    cols.append(_diff(residuals(rec, nominal, offset + CLOCK_STD_S, t_touch_rec), r0))
    if step_batch is not None:
        k = max(len(perturbed) - 1, 1)
        for pc, pf in zip(step_batch[1:], perturbed[1:]):
            cols.append({n: v / np.sqrt(k) for n, v in _diff(residuals(rec, pc, offset, t_touch_rec),
                                                             residuals(rec, pf, offset, t_touch_rec)).items()})
    return {n: np.nan_to_num(np.stack([c[n] for c in cols], axis=-1)) for n in r0}


def _diff(a: dict[str, FloatArray], b: dict[str, FloatArray]) -> dict[str, FloatArray]:
    return {n: a[n] - b[n] for n in b}


def interpolation_variance(pred: Preds, t_sim: dict[str, FloatArray]) -> dict[str, FloatArray]:
    """Channel -> (T, n) variance of the prediction's error between its output samples.

    The prediction is linearly interpolated between output samples h apart (and the truth's
    between its own); the error of linear interpolation is at most h^2 |p''| / 8 = |Delta^2 p| / 8
    (Delta^2 the second difference on the output grid). Taken as 1/4 of the larger neighbouring
    second difference (twice the bound: the recording's own sampling of a sharp transient, the
    touchdown's ~300 m/s^2 jump in f_z, errs alike), at the recording's times ``t_sim`` (sim clock).
    """
    out = {}
    for n, ts in t_sim.items():
        if n not in pred:
            continue
        t, v = pred[n]
        d2 = np.abs(np.diff(v, n=2, axis=0))
        d2 = np.vstack([d2[:1], d2, d2[-1:]])
        env = np.maximum(d2, np.vstack([d2[1:], d2[-1:]]))
        idx = np.clip(np.searchsorted(t, ts), 0, len(t) - 1)
        out[n] = (0.25 * np.maximum(env[idx], env[np.maximum(idx - 1, 0)])) ** 2
    return out


def step_uncertainty(d: Any) -> None:
    """The model's own uncertainty for a Diagnoser ``d`` (fitting.Diagnoser._step_uncertainty):
    numerics (step halving) and touchdown conditions.

    delta(t) = pred(dt/2) - pred(dt) is added to every prediction (defect correction,
    ``d.correction_``); sigma_m(t) = max over +-10 ms of sqrt(delta^2 + var_c), var_c the
    conditions' variance (+-1 sigma per condition and a joint ensemble, one batch:
    :func:`conditions_variance`), kept as ``d.sigma_model_grid_``. For a first-order scheme the
    error of the dt/2 solution is about |delta|. ``d._perturbed``: the detector's inputs
    (:func:`conditions_batch` at the corrected step, the number of fields, the uncorrected
    nominal, the coarse batch).
    """
    from mars_lander_sim.diagnose.simchannels import run_terms

    d.correction_ = {}
    coarse = d._pred(d._run([], 1), 0)
    cfg_c = d.cfg_run_
    d.cfg_run_ = fine_step_config(cfg_c)
    fine = d._pred(d._run([], 1), 0)
    d.cfg_run_ = cfg_c
    d.correction_ = {n: fine[n][1] - coarse[n][1] for n in coarse if fine[n][1].shape == coarse[n][1].shape}
    conds, n_fields = perturbed_conditions(d.cond_, d.conditions_std_, d.ensemble)
    # conds[0] is the nominal: its coarse run is the one above (a sample of a batch is
    # integrated alone, so the batch's first row would be that run to the bit)
    preds = [d._pred(d._run([], 1), 0)]
    if len(conds) > 1:
        run = run_terms(d.cfg_run_, conds[1:], d.plane_, [], len(conds) - 1)
        preds += [d._pred(run, i) for i in range(len(conds) - 1)]
    # the detector's basis (detect.py): the conditions at the corrected nominal's own step, and
    # the coarse batch's step-error ensemble (conditions_batch, uncertainty_basis)
    d._perturbed = (conditions_batch(d, fine)[0], n_fields, coarse, preds)
    cond_var = conditions_variance(preds, n_fields, d.ensemble)
    d.sigma_model_grid_ = {n: (coarse[n][0], local_max(coarse[n][0], np.sqrt(dl ** 2 + cond_var.get(n, 0.0))))
                           for n, dl in d.correction_.items()}


def sigma_model_at(d: Any, rec: Any) -> dict[str, FloatArray]:
    """Channel -> the model's sigma (T, n) of a Diagnoser ``d`` at a recording's samples
    (``d.sigma_model_grid_`` interpolated at the recording's times on the sim clock)."""
    out = {}
    for n, (t, m) in getattr(d, "sigma_model_grid_", {}).items():
        if n in rec.channels:
            ts = rec.channels[n].t - d.alignment_.offset
            out[n] = np.column_stack([np.interp(ts, t, m[:, j]) for j in range(m.shape[1])])
    return out
