"""Propose a missing term from the residual itself: sparse regression (SINDy-style STLSQ).

The accelerometer residual is a missing specific force: in world axes the missing force on the
main body is dF_W = m R df_B (m the main-body mass, kg; R body->world; df_B the accelerometer
residual, m/s^2). Each component of dF_W is regressed on physically meaningful features of the
nominal simulation, sampled at the accelerometer's instants: per leg the footpad penetration
delta_i (m), its rate (m/s), the footpad sliding speed |v_t,i| (m/s), the leg's stroke D_i (m)
and its rate (m/s), plus the tilt angles (rad), the CoM velocity v_z (m/s) and a constant.
Sequential thresholded least squares (Brunton et al. 2016): fit, zero every coefficient whose
standardised magnitude is below ``threshold`` times the largest, refit on the rest, repeat.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mars_lander_sim.diagnose.recording import plane_normal

FloatArray = NDArray[np.float64]


def stlsq(X: FloatArray, y: FloatArray, threshold: float = 0.1, n_iter: int = 10,
          ridge: float = 1e-6) -> FloatArray:
    """Sparse coefficients w (p,) with y ~ X w; X columns are standardised inside."""
    scale = X.std(axis=0)
    scale[scale == 0] = 1.0
    Xs = X / scale
    active = np.ones(X.shape[1], dtype=bool)
    w = np.zeros(X.shape[1])
    for _ in range(n_iter):
        if not active.any():
            break
        A = Xs[:, active]
        w_a = np.linalg.solve(A.T @ A + ridge * len(y) * np.eye(A.shape[1]), A.T @ y)
        w = np.zeros(X.shape[1])
        w[active] = w_a
        big = np.abs(w).max()
        new = np.abs(w) >= threshold * big
        if (new == active).all():
            break
        active = new
    return w / scale


def features(traj: Any, k: int, t_sim: FloatArray, normal: FloatArray) -> tuple[FloatArray, list[str], list[str]]:
    """Feature matrix (T, p), names and units from sample k of a trajectory at sim times t_sim."""
    t = np.asarray(traj.t)
    def at(a: FloatArray) -> FloatArray:
        a = np.asarray(a).reshape(len(t), -1)
        return np.column_stack([np.interp(t_sim, t, a[:, j]) for j in range(a.shape[1])])
    pad = np.asarray(traj.pad_pos[k])                                 # (T,4,3)
    h = pad @ normal
    pen = np.maximum(-h, 0.0)
    pv = np.gradient(pad, t, axis=0)
    pen_rate = np.where(pen > 0, -(pv @ normal), 0.0)
    vt = pv - (pv @ normal)[..., None] * normal
    slide = np.where(pen > 0, np.linalg.norm(vt, axis=-1), 0.0)
    stroke = np.asarray(traj.stroke[k]).sum(axis=-1)                  # (T,4)
    srate = np.gradient(stroke, t, axis=0)
    ang = Rotation.from_quat(np.asarray(traj.quat[k])).as_rotvec()
    cols, names, units = [], [], []
    for i in range(4):
        for arr, nm, u in ((pen, "delta", "m"), (pen_rate, "delta_dot", "m/s"), (slide, "v_slide", "m/s"),
                           (stroke, "D", "m"), (srate, "D_dot", "m/s")):
            cols.append(arr[:, i]); names.append(f"{nm}_{i + 1}"); units.append(u)
    for j, ax in enumerate("xyz"):
        cols.append(ang[:, j]); names.append(f"tilt_{ax}"); units.append("rad")
    cols.append(np.asarray(traj.vel[k])[:, 2]); names.append("v_z"); units.append("m/s")
    F = at(np.column_stack(cols))
    F = np.column_stack([F, np.ones(len(t_sim))])
    return F, names + ["1"], units + ["1"]


def propose_term(diag: Any, threshold: float = 0.15) -> dict[str, Any]:
    """A sparse missing-force law from a Diagnoser's accelerometer residual (or why there is none)."""
    rec = diag.recording_
    name = "accel" if "accel" in diag.residuals_before_ else ("imu" if "imu" in diag.residuals_before_ else None)
    if name is None:
        return {"status": "no accelerometer channel: cannot turn the residual into a force"}
    d = rec.channels[name]
    r = diag.residuals_before_[name]
    df = r[:, -3:]
    win = diag.window_ or (diag.alignment_.t_touch_rec, d.t[-1])
    sel = (d.t >= win[0]) & (d.t <= win[1]) & np.isfinite(df).all(axis=1)
    if sel.sum() < 20:
        return {"status": "too few residual samples in the mismatch window for a regression"}
    t_sim = d.t[sel] - diag.alignment_.offset
    from mars_lander_sim.diagnose.simchannels import run_terms
    run = run_terms(diag.cfg_run_, diag.cond_, diag.plane_, [], 1)
    q = np.column_stack([np.interp(t_sim, np.asarray(run.traj.t), np.asarray(run.traj.quat[0])[:, j]) for j in range(4)])
    R = Rotation.from_quat(q / np.linalg.norm(q, axis=1, keepdims=True)).as_matrix()
    m = float(diag.cfg_run_.mass.main_body)
    dF = m * np.einsum("nij,nj->ni", R, df[sel])
    X, names, units = features(run.traj, 0, t_sim, plane_normal(*diag.plane_))
    terms = []
    for j, ax in enumerate("xyz"):
        y = dF[:, j]
        w = stlsq(X, y, threshold)
        fit = X @ w
        r2 = 1.0 - float(np.sum((y - fit) ** 2) / max(np.sum((y - y.mean()) ** 2), 1e-12))
        parts = [(float(c), n, u) for c, n, u in zip(w, names, units) if c != 0.0]
        eq = " + ".join(f"{c:.4g}*{n}" if n != "1" else f"{c:.4g}" for c, n, _u in parts) or "0"
        terms.append({"component": f"dF_{ax}", "unit": "N", "equation": f"dF_{ax} = {eq}", "r2": r2,
                      "coefficients": {n: c for c, n, _u in parts},
                      "rms_force_N": float(np.sqrt(np.mean(y ** 2)))})
    return {"status": "proposed", "window_s": list(win), "terms": terms,
            "note": "missing force on the main body, world axes, regressed on nominal-simulation features (STLSQ)"}
