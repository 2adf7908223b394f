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
by re-simulation (``fit_hold``):

1. The timing, searched in the detector's own metric (noise units under I + U U^T, the one the score
   uses, ``_Gls``; the fits' z divides by the model's uncertainty too and there the linear projection
   chose t_0 5 ms after touchdown for a gust from 278 ms, seed 252 rec_001): t_0 every
   ``COARSE_STEP_S`` from ``FROM_S`` to ``TO_S`` after touchdown with a rise of ``COARSE_T_S``, the
   horizontal amplitudes (``SEARCH_COLS``) by ``COARSE_ITERS`` damped Gauss-Newton steps each
   (``_gauss_newton``: the response is not linear in the force - a 217 N gust at half its size removed
   13 % of the excess, at full size 75 %); then t_0 + ``FINE_DT_S`` x rises ``T_GRID_S``
   (``FINE_ITERS`` steps); then all six amplitudes (F, M) at the best timing (``FULL_ITERS`` steps).
2. The Jacobian at that optimum by forward differences (eight columns).
3. Out of sample exactly as the box (boxpropose.score_held_out: each channel held out, the amplitudes
   refitted without it by one step from the optimum, the timing kept - a leak of two parameters, as the
   box's - re-simulated, scored in noise units on the window [t_0 - 50 ms, end of record]).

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

from mars_lander_sim.diagnose.boxterm import HOLD_NAME, BodyForceHoldTerm, not_proposed, wrench_label

FloatArray = NDArray[np.float64]

#: The coarse t_0 pass: from FROM_S to TO_S after touchdown every COARSE_STEP_S, rise COARSE_T_S (s).
FROM_S = 0.02
TO_S = 0.47
COARSE_STEP_S = 0.04
COARSE_T_S = 0.03
#: The amplitudes searched over t_0 and T: the horizontal force (world x, y); the last pass adds F_z and
#: the moment at the found timing. With F_z in the search a 217 N horizontal gust from 278 ms (seed 252
#: rec_001) was fitted as 323 N up plus 156 N horizontal from 160 ms, within 2 % of the truth's metric.
SEARCH_COLS = (0, 1)
#: Shifts of t_0 (s) and rises (s) of the second pass.
FINE_DT_S = (-0.02, -0.01, 0.0, 0.01, 0.02)
T_GRID_S = (0.005, 0.03, 0.1, 0.25)
#: Gauss-Newton re-linearisations of the coarse pass, the fine pass (forces) and the last (forces and
#: moments); the forward-difference step and the largest step, N (N m).
COARSE_ITERS = 5
FINE_ITERS = 2
FULL_ITERS = 2
STEP_N = 50.0
MAX_STEP_N = 300.0
#: The onset is taken from the term when its 5 % point is this late after touchdown, s.
LATE_ONSET_S = 0.02
ONSET_KIND = "effect, the 5 % point of the proposed held body force (holdpropose.py)"


def _row(a: FloatArray, t0: float, T: float) -> FloatArray:
    return np.array([*a, t0, T], dtype=float)


class _Gls:
    """The detector's metric in noise units: r = ratio z, ||r||^2 under I + U U^T (boxpropose.gls_ss)."""

    def __init__(self, d: Any) -> None:
        from mars_lander_sim.diagnose.propose import noise_ratio
        self.ratio = noise_ratio(d)
        self.U = d._zbasis() * self.ratio[:, None]
        self.Minv = np.linalg.inv(np.eye(self.U.shape[1]) + self.U.T @ self.U)

    def solve(self, V: FloatArray) -> FloatArray:
        """(I + U U^T)^-1 V (Woodbury)."""
        return V - self.U @ (self.Minv @ (self.U.T @ V))

    def ss(self, z: FloatArray) -> float:
        r = z * self.ratio
        return float(r @ self.solve(r))


def _gauss_newton(d: Any, W: _Gls, starts: list[tuple[FloatArray, float, float]], cols: tuple[int, ...],
                  iters: int) -> list[tuple[float, FloatArray, float, float, FloatArray]]:
    """Damped Gauss-Newton in the detector's metric (``_Gls``) on the amplitudes ``cols`` (of F_x..M_z)
    of each start (amplitudes, t_0 sim clock s, T s), all starts in one batch per iteration (forward
    differences of STEP_N N / N m). The response of a held force is not linear in it (a 217 N gust
    reduced the window's excess 13 % at half its size and 75 % at full: seed 252 rec_001; the pads'
    friction), so the amplitudes are re-linearised ``iters`` times; a step is at most MAX_STEP_N.
    Returns per start the best (gls SS, amplitudes, t_0, T, its z) seen."""
    cur = [np.array(a, dtype=float) for a, _, _ in starts]
    best: list[Any] = [None] * len(starts)
    for it in range(iters + 1):
        rows = []
        for a, (_, t0, T) in zip(cur, starts):
            rows.append((HOLD_NAME, _row(a, t0, T)))
            if it < iters:
                rows += [(HOLD_NAME, _row(a + STEP_N * np.eye(6)[j], t0, T)) for j in cols]
        zs = d._batch_z(rows)
        k = 0
        for i, (a, (_, t0, T)) in enumerate(zip(cur, starts)):
            z = zs[k]
            g = W.ss(z)
            if best[i] is None or g < best[i][0]:
                best[i] = (g, a.copy(), t0, T, z)
            if it < iters:
                J = np.column_stack([(zs[k + 1 + q] - z) / STEP_N for q in range(len(cols))]) * W.ratio[:, None]
                r = z * W.ratio
                SJ = W.solve(J)
                A = J.T @ SJ
                step = np.linalg.solve(A + 1e-6 * np.trace(A) / len(cols) * np.eye(len(cols)), -SJ.T @ r)
                step *= min(1.0, MAX_STEP_N / max(float(np.linalg.norm(step)), 1e-12))
                a0 = best[i][1]                                   # from the best point seen
                cur[i] = a0.copy()
                cur[i][list(cols)] += step
                k += 1 + len(cols)
            else:
                k += 1
    return best


def fit_hold(d: Any, score_held_out: Any) -> dict[str, Any]:
    """The held-force fit of an unexplained Diagnoser ``d`` and its out-of-sample score (module doc);
    ``score_held_out`` is boxpropose.score_held_out (passed in: boxpropose calls this module)."""
    from mars_lander_sim.diagnose.lasso import MIN_SHARE
    from mars_lander_sim.diagnose.zvector import ztimes

    off = float(d.alignment_.offset)
    t_td = float(d.alignment_.t_touch_rec)
    d.library_[HOLD_NAME] = BodyForceHoldTerm
    try:
        z0 = d._z_nominal
        W = _Gls(d)
        td_sim = t_td - off
        zero = np.zeros(6)
        coarse = [(zero, td_sim + s, COARSE_T_S) for s in np.arange(FROM_S, TO_S + 1e-9, COARSE_STEP_S)]
        b = min(_gauss_newton(d, W, coarse, SEARCH_COLS, COARSE_ITERS), key=lambda f: f[0])
        fine = [(b[1], b[2] + dt, T) for dt in FINE_DT_S for T in T_GRID_S]
        b = min([b, *_gauss_newton(d, W, fine, SEARCH_COLS, FINE_ITERS)], key=lambda f: f[0])
        b = min([b, *_gauss_newton(d, W, [(b[1], b[2], b[3])], tuple(range(6)), FULL_ITERS)], key=lambda f: f[0])
        x = _row(b[1], b[2], b[3])
        z = b[4]
        lo = np.array([p.lo for p in BodyForceHoldTerm.params])
        hi = np.array([p.hi for p in BodyForceHoldTerm.params])
        # the Jacobian at the optimum (forward differences; the timing's too, for the robust covariance)
        hs = np.array([STEP_N] * 6 + [0.002, 0.005])
        zs = d._batch_z([(HOLD_NAME, x + hs[j] * np.eye(8)[j]) for j in range(8)])
        J = np.column_stack([(zj - z) / hs[j] for j, zj in enumerate(zs)])
        win = ztimes(d) >= x[6] + off - 0.05
        share, share_in, excess, n, per, sd = score_held_out(d, HOLD_NAME, x, J, z, z0, lo, hi, win)
    finally:
        d.library_.pop(HOLD_NAME, None)
    out = result(x, sd, share, share_in, excess, n, per, MIN_SHARE, t_td, off)
    out["gls_nominal"], out["gls_fit"] = W.ss(z0), float(b[0])
    return out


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
    stop = not_proposed(base, share, excess, n, min_share, "a held body force")
    if stop is not None:
        return stop
    label = (f"{wrench_label(vals)}, rising over {1e3 * vals['T']:.0f} ms from {1e3 * vals['t_0']:.0f} ms after "
             "touchdown, then held")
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
