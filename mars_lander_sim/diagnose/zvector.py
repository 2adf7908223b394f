"""The normalised residual vector of a fitted Diagnoser and what goes with it, element by element.

z = (recording - prediction) / sqrt(noise^2 + sigma_model^2) over every fitted signal from 10 ms
before touchdown to the end, channels in sorted order, each (T, n_signals) raveled row-major;
here also its mismatch-window mask, its time blocks (localfit.BLOCK_S), the model-uncertainty
basis in the same order and weights, and the (channel, signal) label of each element.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from mars_lander_sim.diagnose import align as al
from mars_lander_sim.diagnose.localfit import BLOCK_S
from mars_lander_sim.diagnose.recording import Recording

FloatArray = NDArray[np.float64]


def zvec(d: Any, pred: dict[str, tuple[FloatArray, FloatArray]], rec: Recording | None = None) -> FloatArray:
    """z of a prediction (channel -> (t sim clock, signals)) against the diagnosed recording or
    another one of the same rig (``check``: its model uncertainty interpolated there), 1."""
    rec = rec or d.recording_
    res = al.residuals(rec, pred, d.alignment_.offset, d.alignment_.t_touch_rec)
    sm = d.sigma_model_ if rec is d.recording_ else d._sigma_model_at(rec)
    parts = []
    for name in sorted(res):
        w = rec.channels[name].t >= d.alignment_.t_touch_rec - 0.01
        sd = np.sqrt(d.alignment_.sigma[name] ** 2 + (sm[name][w] ** 2 if name in sm else 0.0))
        z = res[name][w] / sd
        parts.append(np.nan_to_num(z, nan=0.0).ravel())
    return np.concatenate(parts)


def window_mask(d: Any) -> FloatArray:
    """Boolean mask over the residual vector: the mismatching signals inside their windows, except
    a leg's *strokes* only the whitened box scan flagged (``source`` "scan"): they locate the leg
    and the onset, but their window (to the end of the scan's last box over 6) is no measure of the
    mismatch a term must explain. (Once a leg group's |Z| no longer saturated, strut_break rec_004
    of seed 53 gained its leg 4 strokes from 20 ms to the end and a 6 mm com_offset then "explained"
    the window: ambiguous with mass_error, where it had been unexplained.) The strokes are told by
    channel (session 11): the rule was ``leg is not None``, but since session 9 the late pad
    template (onset._late_pad_onset) writes its pad's leg on every non-stroke mismatch too, and then
    every scan-flagged pose and accelerometer signal fell out: benchmark seed 111 rec_002 (a slosh;
    pose x and the accelerometer flagged by the box scan, leg 3 from the pad template) had an empty
    window, so its explained share was the "no excess seen" fallback 1.0 whatever the fit ("leaves
    100 %")."""
    rec = d.recording_
    parts = []
    for name in sorted(d.residuals_before_):
        t = rec.channels[name].t
        t = t[t >= d.alignment_.t_touch_rec - 0.01]
        sigs = rec.profile.channels[name].signals
        m = np.zeros((len(t), len(sigs)), dtype=bool)
        for mm in d.mismatches_:
            if mm.channel == name and not (getattr(mm, "source", "window") == "scan" and mm.channel == "strokes"):
                m[:, sigs.index(mm.signal)] = (t >= mm.onset) & (t <= mm.end)
        parts.append(m.ravel())
    return np.concatenate(parts)


def ztimes(d: Any) -> FloatArray:
    """Recording time (s) of every element of the residual vector (_zvec order)."""
    rec, t0 = d.recording_, d.alignment_.t_touch_rec - 0.01
    parts = []
    for name in sorted(d.residuals_before_):
        t = rec.channels[name].t
        t = t[t >= t0]
        parts.append(np.repeat(t, len(rec.profile.channels[name].signals)))
    return np.concatenate(parts)


def zblocks(d: Any) -> FloatArray:
    """Time-block index (localfit.BLOCK_S) of every element of the residual vector (_zvec order)."""
    return np.floor((ztimes(d) - (d.alignment_.t_touch_rec - 0.01)) / BLOCK_S)


def zbasis(d: Any) -> FloatArray:
    """The model-uncertainty basis (uncertainty.uncertainty_basis) normalised as the residual
    vector (_zvec order and weights): (n_resid, m), so that U U^T is the covariance of z that
    the estimated conditions, the step and the clock leave."""
    rec, t0 = d.recording_, d.alignment_.t_touch_rec - 0.01
    sm = d.sigma_model_
    parts = []
    for name in sorted(d.residuals_before_):
        w = rec.channels[name].t >= t0
        sd = np.sqrt(d.alignment_.sigma[name] ** 2 + (sm[name][w] ** 2 if name in sm else 0.0))
        u = d.basis_[name][w] / sd[..., None]
        parts.append(np.nan_to_num(u).reshape(-1, u.shape[-1]))
    return np.concatenate(parts, axis=0)


def zsignals(d: Any) -> list[tuple[str, str]]:
    """(channel, signal) of every element of the residual vector (_zvec order), as indices
    into the returned list's order: returns the labels, one per element."""
    rec, t0 = d.recording_, d.alignment_.t_touch_rec - 0.01
    out: list[tuple[str, str]] = []
    for name in sorted(d.residuals_before_):
        n_t = int((rec.channels[name].t >= t0).sum())
        sigs = rec.profile.channels[name].signals
        out += [(name, sg) for _ in range(n_t) for sg in sigs]
    return out


def zgroups(d: Any) -> FloatArray:
    """Signal-group index of every element of the residual vector (zvec order): one group per
    channel, the strokes one per leg (localfit.group_jackknife_cov)."""
    keys = [c if c != "strokes" else f"strokes_leg{sg.split('_')[1]}" for c, sg in zsignals(d)]
    ids = {k: i for i, k in enumerate(dict.fromkeys(keys))}
    return np.array([ids[k] for k in keys], dtype=float)


def conditions_adjusted(z: FloatArray, U: FloatArray | None) -> FloatArray:
    """The residual left once the estimated touchdown conditions (and the step and clock) are
    re-estimated within their uncertainty, jointly over every signal: r = z - U eta with
    eta = (I + U^T U)^-1 U^T z, the maximum a posteriori shift of the model-uncertainty basis U
    (zbasis, 1-sigma columns, prior eta ~ N(0, I)). Then z^T (I + U U^T)^-1 z =
    r^T r + eta^T eta (Woodbury): r is the residual under the covariance the model uncertainty
    leaves, per element."""
    if U is None or not U.size:
        return z
    M = np.eye(U.shape[1]) + U.T @ U
    return np.asarray(z - U @ np.linalg.solve(M, U.T @ z), dtype=np.float64)
