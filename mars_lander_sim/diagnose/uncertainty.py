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
import numpy as np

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
    rng = np.random.default_rng(ENSEMBLE_SEED)
    conds += [LandingConditions(**{**base, **{f: base[f] + std[f] * rng.standard_normal() for f in fields}})
              for _ in range(ensemble)]
    return conds, len(fields)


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
