"""Propose a missing term from the residual itself: a sparse law, scored out of sample.

The accelerometer residual is a missing specific force: in world axes the missing force on the
main body is dF_W = m R df_B (m the main-body mass, kg; R body->world; df_B the accelerometer
residual, m/s^2; Newton's law, Eq. 7). Each component of dF_W is regressed on a library of
  * state features of the nominal simulation, per leg: footpad penetration delta_i (m), its rate
    (m/s), sliding speed |v_t,i| (m/s), stroke D_i (m) and its rate (m/s); tilt (rad), v_z (m/s);
  * time-local bases: boxes (windows) of 20, 50, 100 and 200 ms and steps, starting every 10 ms
    from touchdown, and a constant,
with the Lasso path (scikit-learn ``lasso_path``, standardised columns) and the sparsity chosen
by blocked cross-validation: 5 folds of contiguous 50 ms blocks (the residual is correlated in
time; random folds would leak). The reported score is **out of sample**: the share of the
residual's excess over the accelerometer noise that the cross-validated predictions reproduce,
    q = 1 - SS(y - y_cv) / (SS(y) - n sigma_F^2),   sigma_F = m sigma_accel (N).
A law is proposed only when q >= ``MIN_SHARE`` (0.5); otherwise the answer is that nothing
sensible was found, with the best q. STLSQ (Brunton et al. 2016) is kept for small problems.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mars_lander_sim.diagnose.lasso import MIN_SHARE, blocked_lasso
from mars_lander_sim.diagnose.recording import plane_normal

__all__ = ["MIN_SHARE", "accel_law", "blocked_lasso", "features", "propose_term", "stlsq", "time_bases"]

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
            cols.append(arr[:, i])
            names.append(f"{nm}_{i + 1}")
            units.append(u)
    for j, ax in enumerate("xyz"):
        cols.append(ang[:, j])
        names.append(f"tilt_{ax}")
        units.append("rad")
    cols.append(np.asarray(traj.vel[k])[:, 2])
    names.append("v_z")
    units.append("m/s")
    F = at(np.column_stack(cols))
    F = np.column_stack([F, np.ones(len(t_sim))])
    return F, names + ["1"], units + ["1"]


BOX_S = (0.02, 0.05, 0.1, 0.2)


def time_bases(t: FloatArray, t_touch: float, t_end: float) -> tuple[FloatArray, list[str]]:
    """Boxes and steps (T, p) on the sim clock t, starting every 10 ms from touchdown to t_end."""
    cols, names = [], []
    for t0 in np.arange(t_touch, t_end, 0.01):
        for L in BOX_S:
            if t0 + L <= t_end + 1e-9:
                cols.append(((t >= t0) & (t < t0 + L)).astype(float))
                names.append(f"box[{1000 * (t0 - t_touch):.0f}ms+{1000 * L:.0f}ms]")
        cols.append((t >= t0).astype(float))
        names.append(f"step[{1000 * (t0 - t_touch):.0f}ms]")
    return np.column_stack(cols), names


def propose_term(diag: Any) -> dict[str, Any]:
    """The proposal for an unexplained recording, from six families scored out of sample: the
    response-space law over local forms (propose.propose: leg forms, stroke-windowed strut forces,
    body-force boxes; channels held out), the sensor-side law on the accelerometer channel itself
    (propose.propose_sensor: its delay, scale, cross-axis; time blocks held out), the sensor-side
    law on the stroke transducers (propose.propose_stroke_sensor: per strut its gain, lag, offset
    steps; time blocks held out), the accelerometer's missing-force law (:func:`accel_law`;
    time blocks), a ground-tangent force box at one footpad (padforce.propose_pad: only where
    the pad scan detected one) and a non-linear law of one flagged sensor signal (lawpropose.propose_sensor_law:
    saturation, dead band, cubic or asymmetric gain; equal-excess time segments held out). Of those reproducing
    >= MIN_SHARE of the excess residual out of sample the one with the largest share is proposed,
    the others summarised under ``also`` (a list); none: "nothing sensible found" with every share."""
    from mars_lander_sim.diagnose.lawpropose import propose_sensor_law
    from mars_lander_sim.diagnose.padforce import propose_pad
    from mars_lander_sim.diagnose.propose import propose, propose_sensor, propose_stroke_sensor

    fams = [("local forms", propose(diag)), ("sensor", propose_sensor(diag)),
            ("stroke sensor", propose_stroke_sensor(diag)), ("accelerometer force", accel_law(diag)),
            ("pad force", propose_pad(diag)), ("sensor law", propose_sensor_law(diag))]
    def summary(f: str, r: dict[str, Any]) -> dict[str, Any]:
        return {"family": f, **{k: v for k, v in r.items() if k != "terms"}}
    made = sorted((r for r in fams if r[1].get("status") == "proposed"), key=lambda r: -float(r[1]["share_out_of_sample"]))
    if made:
        fam, first = made[0]
        return {**first, "family": fam, "also": [summary(f, r) for f, r in fams if f != fam]}
    shares = [r.get("share_out_of_sample") for _, r in fams]
    best = max((s for s in shares if s is not None), default=None)
    return {**fams[0][1], "family": None,
            "status": "nothing sensible found: out of sample " + ", ".join(
                f"the {f if f.endswith('law') else f + ' law'} reproduces {_pct(s)}" for (f, _), s in zip(fams, shares))
            + f" of the excess residual (< {100 * MIN_SHARE:.0f} %)",
            "share_out_of_sample": best, "also": [summary(f, r) for f, r in fams[1:]], "terms": []}


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.0f} %"


def accel_law(diag: Any) -> dict[str, Any]:
    """A sparse missing-force law from a Diagnoser's accelerometer residual (or why there is none)."""
    rec = diag.recording_
    name = "accel" if "accel" in diag.residuals_before_ else ("imu" if "imu" in diag.residuals_before_ else None)
    if name is None:
        return {"status": "no accelerometer channel: cannot turn the residual into a force"}
    d = rec.channels[name]
    df = diag.residuals_before_[name][:, -3:]
    t_td = diag.alignment_.t_touch_rec
    win = (t_td - 0.01, min(float(d.t[-1]), (diag.window_ or (t_td, d.t[-1]))[1] + 0.05))
    sel = (d.t >= win[0]) & (d.t <= win[1]) & np.isfinite(df).all(axis=1)
    if sel.sum() < 50:
        return {"status": "too few residual samples in the mismatch window for a regression"}
    t_sim = d.t[sel] - diag.alignment_.offset
    run = diag.nominal_run_
    q = np.column_stack([np.interp(t_sim, np.asarray(run.traj.t), np.asarray(run.traj.quat[0])[:, j]) for j in range(4)])
    R = Rotation.from_quat(q / np.linalg.norm(q, axis=1, keepdims=True)).as_matrix()
    m = float(diag.cfg_run_.mass.main_body)
    dF = m * np.einsum("nij,nj->ni", R, df[sel])
    Xs_, names_s, _ = features(run.traj, 0, t_sim, plane_normal(*diag.plane_))
    Xt, names_t = time_bases(t_sim, t_td - diag.alignment_.offset, win[1] - diag.alignment_.offset)
    X = np.column_stack([Xs_[:, :-1], Xt])
    names = names_s[:-1] + names_t
    blocks = np.floor((t_sim - t_sim[0]) / 0.05)
    sig_f = m * float(np.sqrt(np.mean(np.asarray(diag.alignment_.sigma[name][-3:]) ** 2)))
    n = len(t_sim)
    ss_res = ss_tot = 0.0
    terms = []
    for j, ax in enumerate("xyz"):
        y = dF[:, j]
        w, y_cv, alpha = blocked_lasso(X, y, blocks)
        ss_res += float(np.sum((y - y_cv) ** 2))
        ss_tot += float(np.sum(y ** 2)) - n * sig_f ** 2
        nz = np.flatnonzero(np.abs(w) > 0)
        order = nz[np.argsort(-np.abs(w[nz] * X[:, nz].std(axis=0)))][:8]
        eq = " + ".join(f"{w[i]:.4g}*{names[i]}" for i in order) or "0"
        share_j = 1.0 - float(np.sum((y - y_cv) ** 2)) / max(float(np.sum(y ** 2)) - n * sig_f ** 2, 1e-9)
        terms.append({"component": f"dF_{ax}", "unit": "N", "equation": f"dF_{ax} ~ {eq}", "n_terms": int(nz.size),
                      "share_out_of_sample": share_j, "alpha": alpha, "rms_force_N": float(np.sqrt(np.mean(y ** 2)))})
    share = 1.0 - ss_res / ss_tot if ss_tot > 0 else 0.0
    base = {"window_s": list(win), "share_out_of_sample": share, "noise_force_N": sig_f,
            "note": "missing force on the main body, world axes; lasso path on state features and time-local "
                    "bases, sparsity by 5-fold blocked (50 ms) cross-validation; share = out-of-sample fraction "
                    "of the residual's excess over the accelerometer noise"}
    if ss_tot <= 0:
        return {**base, "status": "the accelerometer residual does not exceed its noise: nothing to regress", "terms": []}
    if share < MIN_SHARE:
        return {**base, "status": f"nothing sensible found: the best sparse law reproduces {100 * share:.0f} % of the "
                                  f"excess residual out of sample (< {100 * MIN_SHARE:.0f} %)", "terms": []}
    return {**base, "status": "proposed", "terms": terms}
