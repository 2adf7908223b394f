"""A late body force located on the accelerometer, which reads it directly (issue 16, session 11).

The force scan (forcescan.py) detects a missing force on the main body against its calibrated clean
floor and places a box made of its 10 ms elements on every channel at once; the pose, a double
integral of the force, places such a box only to tens of ms, and the scan's refinement
(forcescan.refine_onset) looks one element either side of it. Measured on the development corpus
``generate(12, 105, effects=NEW11B)`` (test/outside_dev_effects11b.py): boxes located 42 ms late
(a 150 N pulse from 118 ms: box from 160 ms, refined start 150 ms). While a force F acts, the
accelerometer reads its direct part R^T F / m (Newton, Eq. 7) before the legs answer, so the box
of free specific force on the accelerometer alone (``accel_box_glr``), searched around the scan's
box (``accel_box``), places the start at the instrument's own sample rate. It is a location, not a
detector: it runs only where the force scan detected a body force.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Box lengths of the accelerometer change point, s (ACC_L_STEP_S apart), and its start grid, s.
ACC_L_S = (0.02, 0.30)
ACC_L_STEP_S = 0.002
ACC_T0_STEP_S = 0.001


def accel_box_glr(acc: list[Any], t0_grid: FloatArray, lengths: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The GLR of a box of free specific force c (one amplitude per accelerometer axis, m/s^2) on
    [t0, t0 + L) in the accelerometer's residual (detect.SignalSeries of its axes, recording clock,
    one sample clock), against Sigma = D + U U^T (the detector's covariance: white noise and the
    model's own uncertainty basis, every axis jointly),
        q(t0, L) = b^T A^-1 b,  b = H^T Sigma^-1 r,  A = H^T Sigma^-1 H,   H = [1_box e_a, a = x, y, z],
    the direct part of a body force F: the accelerometer reads R^T F / m while it acts (Newton, Eq. 7),
    before the legs answer. By cumulative sums (Woodbury: A = diag(sum_box 1/var_a) - P^T P with
    P = sum_box (D^-1 U)_a L, L L^T = (I + U^T D^-1 U)^-1). Returns (q (G, nL), its |Z| with 3 degrees
    of freedom); boxes past the data are 0."""
    from mars_lander_sim.diagnose.detect import _z_equivalent

    t = acc[0].t
    good = np.all([np.isfinite(s.r) for s in acc], axis=0)
    var = np.stack([np.where(good, s.var, 1e30) for s in acc])                    # (3, T)
    r = np.stack([np.where(good, s.r, 0.0) for s in acc])
    U = np.stack([np.where(good[:, None], np.nan_to_num(s.U), 0.0) for s in acc])  # (3, T, m)
    DU = U / var[..., None]
    M = np.eye(U.shape[2]) + np.einsum("atm,atn->mn", U, DU)
    Lc = np.linalg.cholesky(np.linalg.inv(M))                                     # (m, m)
    y = r / var - np.einsum("atm,m->at", DU, np.linalg.solve(M, np.einsum("atm,at->m", DU, r)))  # Sigma^-1 r
    cy = np.concatenate([np.zeros((3, 1)), np.cumsum(y, axis=1)], axis=1)            # (3, T + 1)
    cd = np.concatenate([np.zeros((3, 1)), np.cumsum(1.0 / var, axis=1)], axis=1)
    W = np.concatenate([np.zeros((3, 1, Lc.shape[1])), np.cumsum(DU @ Lc, axis=1)], axis=1)  # (3, T + 1, m)
    i0 = np.searchsorted(t, t0_grid)
    q = np.zeros((t0_grid.size, lengths.size))
    dt = float(np.median(np.diff(t)))
    for j, L in enumerate(lengths):
        i1 = np.searchsorted(t, t0_grid + L - 0.5 * dt)
        ok = (i1 > i0) & (t0_grid + L <= t[-1])
        if not ok.any():
            continue
        a, e = i0[ok], i1[ok]
        b = (cy[:, e] - cy[:, a]).T                                                   # (S, 3)
        P = (W[:, e] - W[:, a]).transpose(1, 2, 0)                                    # (S, m, 3)
        A = np.einsum("ab,sa->sab", np.eye(3), (cd[:, e] - cd[:, a]).T) - np.einsum("sma,smb->sab", P, P)
        A = A + 1e-12 * np.abs(A).max() * np.eye(3)
        q[ok, j] = np.einsum("si,si->s", b, np.linalg.solve(A, b[..., None])[..., 0])
    return q, _z_equivalent(q.ravel(), 3).reshape(q.shape)


#: The accelerometer box's search around the force scan's detected box [b_0, b_1] (s): starts from
#: ACC_BACK_S before b_0 to ACC_AHEAD_S after it (never earlier than ACC_FROM_S after touchdown),
#: lengths up to b_1 - b_0 + ACC_LONGER_S, on the data from ACC_MARGIN_S before the first start to
#: ACC_MARGIN_S after b_1.
ACC_BACK_S = 0.05
ACC_AHEAD_S = 0.02
ACC_LONGER_S = 0.05
ACC_MARGIN_S = 0.05
ACC_FROM_S = 0.005


def accel_box(d: Any) -> dict[str, Any] | None:
    """The start of a body force the force scan detected (forcescan.detect, ``d.force_scan_``), located on
    the accelerometer, which reads it directly (``accel_box_glr``: a box of free specific force per axis
    against the detector's Sigma on a window around the scan's box, 1 ms starts, 2 ms lengths). The
    scan's own location is coarse: its box is a run of 10 ms elements chosen on every channel (the pose,
    a double integral of the force, places a box to tens of ms), and its refinement (forcescan.refine_onset)
    looks only one element either side of it - a 150 N pulse from 118 ms had its box located from 160 ms
    and its start refined to 150 ms. Returns {"t0_s", "t1_s" (recording clock), "z", "c" (m/s^2 per axis),
    "detected": True}, or None when the scan did not detect a box or has no templates."""
    fs = getattr(d, "force_scan_", None) or {}
    ft = getattr(d, "force_templates_", None)
    if not fs.get("detected") or not ft or not fs.get("box_s"):
        return None
    from mars_lander_sim.diagnose.detect import SignalSeries
    from mars_lander_sim.diagnose.forcescan import accel_channel

    acc_name = accel_channel(d)
    b0, b1 = (float(x) for x in fs["box_s"])
    t_td = float(d.alignment_.t_touch_rec)
    lo = max(b0 - ACC_BACK_S, t_td + ACC_FROM_S)
    w0, w1 = lo - ACC_MARGIN_S, b1 + ACC_MARGIN_S
    acc = [SignalSeries(s.channel, s.signal, s.t[m], s.r[m], s.var[m], s.U[m], s.ramp_col)
           for s in ft[0] if s.channel == acc_name for m in [(s.t >= w0) & (s.t <= w1)]]
    if len(acc) != 3 or acc[0].t.size < 10:
        return None
    grid = np.arange(lo, b0 + ACC_AHEAD_S + 1e-9, ACC_T0_STEP_S)
    lengths = np.arange(ACC_L_S[0], min(ACC_L_S[1], b1 - b0 + ACC_LONGER_S) + 1e-9, ACC_L_STEP_S)
    q, z = accel_box_glr(acc, grid, lengths)
    i, j = np.unravel_index(int(np.argmax(z)), z.shape)
    t0, L = float(grid[i]), float(lengths[j])
    return {"t0_s": t0, "t1_s": t0 + L, "z": float(z[i, j]), "detected": True, "c": [float(v) for v in _amp(acc, t0, L)],
            "search_s": [float(grid[0]), float(grid[-1])]}


def _amp(acc: list[Any], t0: float, L: float) -> FloatArray:
    """The box's specific force per axis (m/s^2): the residual's mean over [t0, t0 + L) (the white-noise
    estimate; the GLS one differs by the model-uncertainty part)."""
    return np.array([float(np.nanmean(s.r[(s.t >= t0) & (s.t < t0 + L)])) for s in acc])
