"""The unpredictable part of the conditions' ensemble: a full-rank floor where a landing is chaotic.

The diagnosis' model uncertainty from the estimated touchdown conditions (uncertainty.py) is a
low-rank linear covariance U U^T: the +-1 sigma response of each condition and the joint ensemble
draws' deviations. Where the landing responds smoothly to its conditions, a joint draw
c = c_0 + sum_i z_i sigma_i e_i is predicted by the single-axis pairs (a second-order Taylor
expansion without the cross terms, every term from the batch itself):

    D_lin(z) = sum_i z_i (D_i^+ - D_i^-) / 2  +  sum_i z_i^2 (D_i^+ + D_i^-) / 2,

D_i^+- the residual change for c_i +- sigma_i, D(z) the draw's own. Where the landing is chaotic
(an 8-degree slope landing that rocks while its footpads slide: a relative 1e-6 change of v_x
moves the CoM by > 0.3 mm from ~0.7 s on, docs/diagnose.md "Predictability, session 18") every
draw departs in its own direction: E(z) = D(z) - D_lin(z) is no longer small, and the recording,
one more such draw, has a residual outside the span of the K draws. Its per-sample variance

    v_u(t) = min(mean_j E(z_j)^2, mean_j D(z_j)^2)     (per signal, signal unit^2)

is the spread the linear basis does not explain. From the first time the landing stops being
predictable (``horizon``: the unexplained share of the ensemble's whitened spread over
``FloorConfig.frac`` *and* its whitened size over ``noise_units`` noise variances, held for
``hold_s`` on at least one channel) it is added, times the calibrated ``scale``, to every signal's
noise variance (an uncorrelated direction per sample, as the interpolation error is: every
detector that reads the covariance through detect.series_of gets it). Before the horizon, and on
a landing whose ensemble stays linear, the floor is exactly zero.

Config: config/diagnose_chaos_floor.yaml (calibrated by scripts/calibrate_chaosfloor.py).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from mars_lander_sim.common.errors import ConfigError, DiagnoseError
from mars_lander_sim.common.paths import config_file
from mars_lander_sim.common.yamlconfig import read_mapping, validate
from mars_lander_sim.core.extensions.plugins import FloatArray

FLOOR_FILE = "diagnose_chaos_floor.yaml"


class FloorConfig(BaseModel):
    """The chaotic floor's settings (config/diagnose_chaos_floor.yaml)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    #: the floor variance is scale x v_u (1: the ensemble's own unexplained spread); 0 disables it
    scale: float = Field(ge=0)
    #: add the floor to the detectors' noise (False: the horizon and the floor's size are still computed and
    #: reported in the verdict, the detectors see no floor; docs/diagnose.md "Chaotic landings, session 19")
    enabled: bool = True
    #: the unexplained share of the ensemble's whitened spread above which a sample is unpredictable, 1
    frac: float = Field(gt=0, lt=1)
    #: and the unexplained spread's whitened size (mean over a channel's signals of v_u / sigma^2) above it
    noise_units: float = Field(gt=0)
    #: how long both must hold (on some channel, each sample) for the horizon, s
    hold_s: float = Field(gt=0)
    #: the moving mean the shares are smoothed over, s
    smooth_s: float = Field(gt=0)
    calibration: str = ""


def load_floor(path: str | Path | None = None) -> FloorConfig:
    """The shipped floor settings (default config/diagnose_chaos_floor.yaml)."""
    p = Path(path) if path is not None else config_file(FLOOR_FILE)
    return validate(FloorConfig, read_mapping(p, ConfigError, "chaotic floor"), str(p), ConfigError)


def split_spread(plus: FloatArray, minus: FloatArray, draws: FloatArray, z: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(v_u, v_d): the ensemble's unexplained and total mean-square deviation per sample.

    plus, minus: (n_fields, ...) the deviations for c_i +- sigma_i; draws: (K, ...) the joint draws'
    deviations; z: (K, n_fields) their coefficients. v_d = mean_j D_j^2, v_u = min(mean_j (D_j - D_lin_j)^2, v_d)
    with D_lin the pairs' second-order prediction without cross terms (module docstring): where the pairs are
    chaotic too, D_lin is itself a random combination of ~2 n_fields chaotic responses and mean E^2 ~ (1 + 2
    n_fields) v_d; the draws' own spread is the most the recording can be unpredictably off by."""
    if plus.shape != minus.shape or plus.shape[0] != z.shape[1] or draws.shape[0] != z.shape[0]:
        raise DiagnoseError(f"split_spread: pairs {plus.shape}/{minus.shape}, draws {draws.shape}, coefficients {z.shape} differ")
    if z.shape[0] == 0:
        zero = np.zeros(plus.shape[1:])
        return zero, zero
    odd, even = (plus - minus) / 2.0, (plus + minus) / 2.0
    lin = np.tensordot(z, odd, axes=(1, 0)) + np.tensordot(z ** 2, even, axes=(1, 0))
    v_d = np.mean(draws ** 2, axis=0)
    # where the pairs are themselves chaotic their "prediction" adds its own spread (about 2 n_fields
    # times the draws' in the limit): the unpredictable part is never more than the spread itself
    return np.minimum(np.mean((draws - lin) ** 2, axis=0), v_d), v_d


def _moving_mean(x: FloatArray, n: int) -> FloatArray:
    if n <= 1:
        return x
    c = np.cumsum(np.concatenate([[0.0], x]))
    half = n // 2
    lo = np.clip(np.arange(len(x)) - half, 0, len(x))
    hi = np.clip(np.arange(len(x)) + half + 1, 0, len(x))
    return (c[hi] - c[lo]) / np.maximum(hi - lo, 1)


def horizon(t: FloatArray, u: dict[str, FloatArray], dtot: dict[str, FloatArray], t_from: float,
            cfg: FloorConfig) -> tuple[float | None, FloatArray]:
    """The first time >= t_from (s, the grid t's clock) from which the landing is unpredictable for
    ``cfg.hold_s`` on at least one channel, or None; and the per-sample unpredictable mask.

    u, dtot: channel -> whitened unexplained / total spread on t (mean over the channel's signals of
    v_u / sigma^2 and v_d / sigma^2). A sample is unpredictable on a channel where the moving means
    (``smooth_s``) give u > ``noise_units`` and u / dtot > ``frac``."""
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    n_s = max(1, int(round(cfg.smooth_s / dt)))
    bad = np.zeros(len(t), dtype=bool)
    for name in u:
        us, ds = _moving_mean(u[name], n_s), _moving_mean(dtot[name], n_s)
        bad |= (us > cfg.noise_units) & (us > cfg.frac * np.maximum(ds, 1e-300))
    bad &= t >= t_from
    n_h = max(1, int(round(cfg.hold_s / dt)))
    run = np.convolve(bad.astype(float), np.ones(n_h), mode="full")[n_h - 1:]  # run[k] = sum bad[k:k+n_h]
    ok = np.flatnonzero(run[: max(len(t) - n_h + 1, 0)] >= n_h - 0.5)
    return (float(t[ok[0]]) if len(ok) else None), bad


def chaos_floor(d: Any, cfg: FloorConfig | None = None) -> dict[str, FloatArray]:
    """Channel -> (T, n) floor variance at the recording's samples for a Diagnoser ``d`` after its
    model uncertainty (``d._perturbed``, ``d.alignment_``, ``d.conditions_std_``, ``d.ensemble``);
    sets ``d.predictability_`` (the horizon and the floor's size, for the verdict) and
    ``d.chaos_spread_`` (v_u, v_d per channel, for calibration). ``d.chaos_scale`` (if set) overrides
    the config's scale."""
    from mars_lander_sim.diagnose.align import residuals
    from mars_lander_sim.diagnose.uncertainty import ensemble_coefficients, local_max

    cfg = cfg or load_floor()
    override = getattr(d, "chaos_scale", None)
    scale = float((cfg.scale if cfg.enabled else 0.0) if override is None else override)
    preds, n_fields = d._perturbed[0], d._perturbed[1]
    rec, al = d.recording_, d.alignment_
    K = len(preds) - 1 - 2 * n_fields
    z = ensemble_coefficients(n_fields, K)
    res = [residuals(rec, p, al.offset, al.t_touch_rec) for p in preds]
    t_grid = np.arange(al.t_touch_rec - 0.01, max(float(rec.channels[n].t[-1]) for n in res[0]), 1e-3)
    spread, u, dtot = {}, {}, {}
    for n in res[0]:
        dev = np.nan_to_num(np.stack([r[n] - res[0][n] for r in res[1:]]))
        v_u, v_d = split_spread(dev[0:2 * n_fields:2], dev[1:2 * n_fields:2], dev[2 * n_fields:], z)
        spread[n] = (v_u, v_d)
        s2 = np.maximum(np.asarray(al.sigma[n], dtype=float) ** 2, 1e-300)
        tn = rec.channels[n].t
        u[n] = np.interp(t_grid, tn, np.mean(v_u / s2, axis=1))
        dtot[n] = np.interp(t_grid, tn, np.mean(v_d / s2, axis=1))
    t_h, _bad = horizon(t_grid, u, dtot, al.t_touch_rec, cfg)
    floor = {}
    for n, (v_u, _v_d) in spread.items():
        tn = rec.channels[n].t
        on = (tn >= t_h) if t_h is not None else np.zeros(len(tn), dtype=bool)
        floor[n] = scale * local_max(tn, v_u) * on[:, None] if len(tn) > 1 else np.zeros_like(v_u)
    d.chaos_spread_ = spread
    d.predictability_ = {
        "nonlinear_from_s": t_h,
        "nonlinear_after_touchdown_s": None if t_h is None else t_h - al.t_touch_rec,
        "floor_scale": scale, "calibrated_scale": cfg.scale, "draws": K,
        "floor_noise_units_max": {n: float(np.max(f / np.maximum(np.asarray(al.sigma[n], dtype=float) ** 2, 1e-300)))
                                  for n, f in floor.items()} if t_h is not None else {},
    }
    return floor


def add_floor(d: Any, extra_var: dict[str, FloatArray]) -> dict[str, FloatArray]:
    """``extra_var`` (channel -> (T, n) variance added to the noise, e.g. the interpolation error)
    plus the chaotic floor of ``d`` (:func:`chaos_floor`)."""
    return plus_floor(extra_var, chaos_floor(d))


def plus_floor(extra_var: dict[str, FloatArray], floor: dict[str, FloatArray], k: float = 1.0) -> dict[str, FloatArray]:
    """``extra_var`` plus k x ``floor`` on every channel where both are (T, n) of one shape."""
    return {n: (v + k * floor[n] if n in floor and floor[n].shape == v.shape else v) for n, v in extra_var.items()}
