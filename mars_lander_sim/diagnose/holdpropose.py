"""A late body force that holds (a gust) as a proposal, and its onset (issue 16, session 17, late17).

Why the existing families said "nothing sensible" for a gust held to the end of the record (the lead's
blind set of session 16, generate(12, 70/71): 5 of 6 at an out-of-sample share ~0.0006): the force-box
family (boxpropose.py) is a *box* of at most ``boxpropose.T_MAX_S`` = 0.30 s that returns to zero, started
at the accelerometer change point or the force scan's box (the blind rec_001: 30 ms after touchdown, well
before the force), with t_0 free by +-30 ms only; a force that holds for the remaining 0.6-0.9 s is outside
that form, and the lasso's 10 ms boxes (propose.py) need one coefficient per 10 ms for a step (no sparse
law). A held force is one simple term:

    F_W(t) = F h(t - t_0; T),  M_B(t) = M h(t - t_0; T),  h(tau; T) = clip(tau / T, 0, 1)   (N, N m)

(boxterm.BodyForceHoldTerm: a linear rise over T, then held; Newton-Euler, the paper's Eq. 7-8), fitted
on the fits' normalised residual z by re-simulation:

1. t_0 by variable projection (the six amplitudes linear for each (t_0, T), unit runs of
   boxpropose.UNIT): a coarse pass, t_0 every ``COARSE_STEP_S`` from ``FROM_S`` to ``TO_S`` after
   touchdown with a rise of ``COARSE_T_S``; then rises ``T_GRID_S`` at the best t_0 and its neighbours
   (+-``COARSE_STEP_S`` / 2).
2. scipy.optimize.least_squares over all eight parameters from that start (t_0 within +-``T0_BOUND_S``).
3. Out of sample exactly as the box (boxpropose.score_held_out: each channel held out, the amplitudes
   refitted without it, re-simulated, scored in noise units on the window [t_0 - 50 ms, end of record]).

Proposed when its share reaches lasso.MIN_SHARE (50 %, the project's rule), and then it becomes the
proposal if its share beats the one there (boxpropose.with_box). Only then the reported onset becomes the
fitted term's 5 % point, t_0 + 0.05 T (truth.TruthEffect.onset's rule; ``onset_kind`` says so), when that
lies ``LATE_ONSET_S`` or more after touchdown. It runs on an unexplained verdict, after the decision:
no verdict, name or parameter can change.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from mars_lander_sim.diagnose.boxterm import HOLD_NAME, BodyForceHoldTerm

FloatArray = NDArray[np.float64]

#: The coarse t_0 pass: from FROM_S to TO_S after touchdown every COARSE_STEP_S, rise COARSE_T_S (s).
FROM_S = 0.02
TO_S = 0.47
COARSE_STEP_S = 0.03
COARSE_T_S = 0.03
#: Rises of the second pass (s) and the least-squares bound on t_0 about the start (s).
T_GRID_S = (0.005, 0.03, 0.1, 0.25)
T0_BOUND_S = 0.03
#: least_squares evaluations (each one batch of 9 rows).
MAX_NFEV = 6
#: The onset is taken from the term when its 5 % point is this late after touchdown, s.
LATE_ONSET_S = 0.02
ONSET_KIND = "effect, the 5 % point of the proposed held body force (holdpropose.py)"


def _row(a: FloatArray, t0: float, T: float) -> FloatArray:
    return np.array([*a, t0, T], dtype=float)


def _project(d: Any, z0: FloatArray, starts: list[tuple[float, float]], unit: float) -> list[tuple[float, float, float, FloatArray]]:
    """Variable projection at each (t_0 sim clock s, T s): (SS of z, t_0, T, the six amplitudes)."""
    rows = [(HOLD_NAME, _row(u, t0, T)) for t0, T in starts for u in np.eye(6) * unit]
    zs = d._batch_z(rows)
    out = []
    for i, (t0, T) in enumerate(starts):
        Jt = np.column_stack([(z - z0) / unit for z in zs[6 * i: 6 * i + 6]])
        a = np.linalg.lstsq(Jt, -z0, rcond=None)[0]
        out.append((float(np.sum((z0 + Jt @ a) ** 2)), t0, T, a))
    return out


def fit_hold(d: Any) -> dict[str, Any]:
    """The held-force fit of an unexplained Diagnoser ``d`` and its out-of-sample score (module doc)."""
    from mars_lander_sim.diagnose.boxpropose import UNIT, _ztimes, score_held_out
    from mars_lander_sim.diagnose.lasso import MIN_SHARE
    from mars_lander_sim.diagnose.localfit import Problem, run_problems

    off = float(d.alignment_.offset)
    t_td = float(d.alignment_.t_touch_rec)
    d.library_[HOLD_NAME] = BodyForceHoldTerm
    try:
        z0 = d._z_nominal
        td_sim = t_td - off
        coarse = [(td_sim + s, COARSE_T_S) for s in np.arange(FROM_S, TO_S + 1e-9, COARSE_STEP_S)]
        best = min(_project(d, z0, coarse, UNIT), key=lambda f: f[0])
        fine = [(best[1] + dt, T) for dt in (-0.5 * COARSE_STEP_S, 0.0, 0.5 * COARSE_STEP_S) for T in T_GRID_S]
        _, t0s, T1, a1 = min([best, *_project(d, z0, fine, UNIT)], key=lambda f: f[0])
        lo = np.array([p.lo for p in BodyForceHoldTerm.params])
        hi = np.array([p.hi for p in BodyForceHoldTerm.params])
        lo[6], hi[6] = t0s - T0_BOUND_S, t0s + T0_BOUND_S
        scale = np.array([p.scale for p in BodyForceHoldTerm.params])
        prob = Problem(HOLD_NAME, _row(a1, t0s, T1), lo, hi, 0.01 * scale)
        run_problems([prob], d._batch_z, {HOLD_NAME: scale}, max_nfev=MAX_NFEV)
        if prob.x is None or prob.J is None or prob.z is None:
            return {"status": "the held-force fit failed (least_squares)", "share_out_of_sample": None, "terms": []}
        x, J, z = prob.x, prob.J, prob.z
        win = _ztimes(d) >= x[6] + off - 0.05
        share, share_in, excess, n, per, sd = score_held_out(d, HOLD_NAME, x, J, z, z0, lo, hi, win)
    finally:
        d.library_.pop(HOLD_NAME, None)
    return result(x, sd, share, share_in, excess, n, per, MIN_SHARE, t_td, off)


def result(x: FloatArray, sd: FloatArray, share: float | None, share_in: float | None, excess: float, n: float,
           per: dict[str, Any], min_share: float, t_td: float, off: float) -> dict[str, Any]:
    """The hold family's JSON (strict: no NaN): parameters (t_0 after touchdown), uncertainties, status."""
    names = [p.name for p in BodyForceHoldTerm.params]
    vals = {k: float(v) for k, v in zip(names, x)}
    vals["t_0"] = float(x[6] + off - t_td)
    stds = {k: (float(v) if np.isfinite(v) else None) for k, v in zip(names, sd)}
    onset = vals["t_0"] + 0.05 * vals["T"]
    base = {"family": "held body force", "space": "fitted on the fits' normalised residual (zvector.zvec); scored "
            "in noise units under the detector's covariance I + U U^T (boxpropose.gls_ss)", "held_out": "channels",
            "bases": 8, "params": vals, "param_std": stds,
            "param_units": {p.name: p.unit for p in BodyForceHoldTerm.params},
            "t_0_meaning": "start of the rise after touchdown, s (recording's touchdown)",
            "onset_after_touchdown_s": onset, "window_excess": float(excess), "window_n": int(n),
            "share_out_of_sample": share, "share_in_sample": share_in, "per_channel": per,
            "note": "a body force (world axes) with a moment (body axes) rising linearly over T from t_0, then "
                    "held to the end of the record, fitted by re-simulation; share = out-of-sample fraction of "
                    "the window's excess [t_0 - 50 ms, end] over its noise, each channel held out"}
    if share is None:
        return {**base, "status": f"the window's excess over its noise ({excess:.0f} over n = {n:.0f}) is within the "
                                  "noise's own spread: nothing to regress", "terms": []}
    label = (f"body force ({vals['F_x']:.4g}, {vals['F_y']:.4g}, {vals['F_z']:.4g}) N (world) with moment "
             f"({vals['M_x']:.4g}, {vals['M_y']:.4g}, {vals['M_z']:.4g}) N m (body), rising over "
             f"{1e3 * vals['T']:.0f} ms from {1e3 * vals['t_0']:.0f} ms after touchdown, then held")
    if share < min_share:
        return {**base, "status": f"nothing sensible found: a held body force reproduces {100 * share:.0f} % of the "
                                  f"window's excess out of sample (< {100 * min_share:.0f} %)", "terms": []}
    term = {"kind": "body_force_hold", "label": label, "equation": label, "unit": "N",
            "weight": float(np.linalg.norm(x[:3])), "rms_force_N": float(np.linalg.norm(x[:3])),
            "t0_after_touchdown_s": vals["t_0"], "onset_after_touchdown_s": onset, "share_out_of_sample": share}
    return {**base, "status": "proposed", "terms": [term]}


def take_onset(d: Any, hold: dict[str, Any]) -> bool:
    """Set ``d.onset_`` (recording clock, s) and ``d.onset_kind_`` to the proposed held force's 5 % point
    (module doc) when it is proposed and late enough; the replaced onset is kept in ``hold``. True if taken."""
    if hold.get("status") != "proposed" or hold.get("onset_after_touchdown_s") is None:
        return False
    if float(hold["onset_after_touchdown_s"]) < LATE_ONSET_S:
        return False
    hold["onset_before_s"], hold["kind_before"] = d.onset_, d.onset_kind_
    d.onset_ = float(d.alignment_.t_touch_rec) + float(hold["onset_after_touchdown_s"])
    d.onset_kind_ = ONSET_KIND
    return True
