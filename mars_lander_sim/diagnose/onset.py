"""When a fitted term acts: its onset, measured by probing its hooks during one re-simulation.

The located mismatch (locate.py) starts where the residual rises above the noise, which lags
the physics by the time an effect needs to build up a detectable signal (measured on the
benchmark's config-change effects: 20-40 ms). Once a term is named, the model itself says when
its contribution begins: ``probed(cls)`` wraps every model-extension hook of any term class
(built-in or plug-in, unchanged) and records the magnitude of what it returns per time instant:

* ``body_wrench``: |F| (N) and |M| (N m) as two components;
* ``pad_force``: sum over the legs of |dF| (N); ``strut_force``: sum of |dF| (N);
* ``engine_thrust``: |T - T_nominal| (N).

The onset is the first instant at which any component exceeds ``fraction`` (5 %) of its own
peak: the same rule the answer key uses for the truth effects (truth.TruthEffect.onset). A
term that only changes what is tracked (``tracked_point``) or a config change has no hook to
probe; its onset is then unknown (None) and the located onset stands.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import FloatArray, Term

HOOKS = ("body_wrench", "pad_force", "strut_force", "engine_thrust")


def _magnitudes(hook: str, out: Any, args: tuple[Any, ...]) -> FloatArray:
    """Components (N, c) of the magnitude of one hook's return value."""
    if hook == "body_wrench":
        F, M = out
        return np.column_stack([np.linalg.norm(np.asarray(F, dtype=float), axis=-1),
                                np.linalg.norm(np.asarray(M, dtype=float), axis=-1)])
    if hook == "engine_thrust":
        return np.abs(np.asarray(out, dtype=float) - np.asarray(args[-1], dtype=float))[:, None]
    a = np.abs(np.asarray(out, dtype=float))
    if hook == "pad_force":
        a = np.linalg.norm(a, axis=-1)
    return a.reshape(a.shape[0], -1).sum(axis=1)[:, None]


def probed(cls: type[Term]) -> type[Term]:
    """A subclass of ``cls`` whose hooks log their magnitudes in ``self.probe_log``."""

    def wrap(hook: str) -> Any:
        inner = getattr(cls, hook)

        def method(self: Any, t: float, *args: Any) -> Any:
            out = inner(self, t, *args)
            log = self.__dict__.setdefault("probe_log", {}).setdefault(hook, [])
            mag = _magnitudes(hook, out, args)
            if log and log[-1][0] >= t:
                log[-1] = (t, np.maximum(log[-1][1], mag))
            else:
                log.append((t, mag))
            return out

        method.__name__ = hook
        return method

    body = {h: wrap(h) for h in HOOKS if callable(getattr(cls, h, None))}
    return type(f"Probed{cls.__name__}", (cls,), body)


def term_onset(term: Any, k: int = 0, fraction: float = 0.05) -> float | None:
    """First time (s, sim clock) any logged component of sample k exceeds ``fraction`` of its peak."""
    best: float | None = None
    for rows in getattr(term, "probe_log", {}).values():
        t = np.array([r[0] for r in rows])
        m = np.stack([r[1][k] for r in rows])  # (T, c)
        for j in range(m.shape[1]):
            peak = float(m[:, j].max())
            if peak <= 0.0 or not np.isfinite(peak):
                continue
            t0 = float(t[np.argmax(m[:, j] > fraction * peak)])
            best = t0 if best is None else min(best, t0)
    return best


# ---------------------------------------------------------------------------------------------
# The effect's onset from the residual itself: a change point on the whitened residual (issue 16)
# ---------------------------------------------------------------------------------------------

#: Shapes of the change-point template, h(t) = ((t - t0) / W)^p for t >= t0, 0 before: a step
#: (p = 0: a force seen directly, an accelerometer), a ramp (p = 1: a rate, a stroke that an extra
#: force slows) and a parabola (p = 2: a position that an extra force displaces).
POWERS = (0, 1, 2)
#: Resolution of the change-point grid, s (the fastest channels are sampled at 1 kHz).
CP_STEP_S = 5e-4
#: Data used after each signal's alarm (its located onset), s: enough to see the template's shape,
#: short enough that the polynomial still describes the growth.
CP_AFTER_S = 0.05
#: Signals whose alarms lie within this of the earliest alarm share one change point, s.
CP_GROUP_S = 0.03


def _woodbury_solver(var: FloatArray, U: FloatArray) -> Any:
    """X -> Sigma^-1 X for Sigma = diag(var) + U U^T (Woodbury; X (T,) or (T, c))."""
    Ud = U / var[:, None]
    M = np.eye(U.shape[1]) + U.T @ Ud

    def solve(X: FloatArray) -> FloatArray:
        Dx = X / (var if X.ndim == 1 else var[:, None])
        return Dx - Ud @ np.linalg.solve(M, U.T @ Dx)

    return solve


#: Shape sets of the change point (onset.glr_curve): each single shape, and all of them jointly.
SHAPE_SETS = ((0,), (1,), (2,), (0, 1, 2))


def glr_curve(t: FloatArray, r: FloatArray, var: FloatArray, U: FloatArray, grid: FloatArray,
              t_end: float, powers: tuple[int, ...] = POWERS,
              sets: tuple[tuple[int, ...], ...] | None = None) -> FloatArray:
    """The generalised likelihood ratio of a change at each t0 of ``grid`` (s) on one signal, for a
    set S of shapes fitted jointly,
        GLR_S(t0) = b^T A^-1 b,   b = H^T Sigma^-1 r,   A = H^T Sigma^-1 H,   H = [h_p, p in S],
        h_p = ((t - t0)_+ / W)^p,
    over the samples t <= t_end (s), Sigma = diag(var) + U U^T (the white noise and the model's own
    uncertainty basis, detect.py); NaN residual samples carry no weight. The sets are ``sets``
    (default ``SHAPE_SETS`` restricted to ``powers``: each single shape - a step for a force the
    accelerometer reads, a ramp, a parabola - and all jointly, a polynomial of free coefficients in
    (t - t0)_+); each set's GLR is converted to the squared normal equivalent of its chi^2 with |S|
    degrees of freedom (detect._z_equivalent), so that sets of different sizes compare at equal
    tail probability, and the largest is returned. (Until session 6 only the single shapes: where
    the residual grows far above the noise, neither a pure ramp nor a pure parabola follows it over
    the fitted span and the misfit moved t0 to the alarm - a crust collapse under one pad from
    60.7 ms located at 78.5 ms on its strokes; the joint set alone, without the single shapes,
    misplaced weak ramps by 30-80 ms.)"""
    from mars_lander_sim.diagnose.detect import _z_equivalent

    w = t <= t_end
    t, r, var, U = t[w], r[w], var[w], U[w]
    good = np.isfinite(r)
    r, var, U = np.where(good, r, 0.0), np.where(good, var, 1e30), np.where(good[:, None], np.nan_to_num(U), 0.0)
    solve = _woodbury_solver(var, U)
    Sr = solve(r)
    W = max(float(t_end - grid.min()), 1e-3)
    tau = t[:, None] - grid[None, :]                                     # (T, G)
    Hs = {p: np.where(tau >= 0.0, np.clip(tau, 0.0, None) / W, 0.0) ** p * (tau >= 0.0) for p in powers}
    SH = {p: solve(H) for p, H in Hs.items()}
    A = {(p, q): np.einsum("tg,tg->g", Hs[p], SH[q]) for p in powers for q in powers}
    b = {p: Hs[p].T @ Sr for p in powers}
    use = [S for S in (SHAPE_SETS if sets is None else sets) if all(p in powers for p in S)] or [(p,) for p in powers]
    out = np.zeros(grid.size)
    for S in use:
        AS = np.stack([np.stack([A[(p, q)] for q in S], axis=-1) for p in S], axis=-2)   # (G, k, k)
        bS = np.stack([b[p] for p in S], axis=-1)                                         # (G, k)
        ok = np.all(np.diagonal(AS, axis1=1, axis2=2) > 0.0, axis=1)
        g = np.zeros(grid.size)
        if ok.any():
            Ak = AS[ok] + 1e-10 * np.abs(AS[ok]).max() * np.eye(len(S))
            g[ok] = np.einsum("gp,gp->g", bS[ok], np.linalg.solve(Ak, bS[ok][..., None])[..., 0])
        out = np.maximum(out, _z_equivalent(g, len(S)) ** 2)
    return out


def changepoint(series: list[Any], t_lo: float, t_alarm: list[float], after_s: float = CP_AFTER_S,
                step_s: float = CP_STEP_S) -> tuple[float, FloatArray, FloatArray]:
    """One change point shared by several signals (detect.SignalSeries, recording clock): t0 in
    [t_lo, min(alarm) + 5 ms] maximising the sum over the signals of ``glr_curve`` (each signal its
    own amplitude and shape, fitted on its samples up to its alarm + ``after_s``). The matched
    template's start, not a threshold crossing: a crossing lags the start by the time the effect
    needs to grow over the threshold. Returns (t0, grid, summed GLR)."""
    hi = min(t_alarm) + 0.005
    grid = np.arange(t_lo, max(hi, t_lo + step_s) + step_s / 2, step_s)
    total = np.zeros(grid.size)
    for s, ta in zip(series, t_alarm):
        total += glr_curve(s.t, s.r, s.var, s.U, grid, ta + after_s)
    return float(grid[int(np.argmax(total))]), grid, total


def _first_corroborated(cands: list[Any], alarm: dict[tuple[str, str], float], peak: dict[tuple[str, str], float],
                        evidence: list[float], strong: float) -> float | None:
    """The earliest alarm (s) that is corroborated on its own: its window score reached ``strong``
    (twice the threshold, locate.corroborated), or another signal's alarm, or a detector's onset
    in ``evidence`` (the force scan's, the box scan's), lies within ``CP_GROUP_S`` of it. A lone weak
    alarm far ahead of the rest is the clean residual's structure, not the effect's start (a late
    side jet from 235 ms: pose theta_z alone at a window score of 7.6 from 50 ms). None if none."""
    keys = sorted(((m.channel, m.signal) for m in cands), key=lambda k: alarm[k])
    for k in keys:
        ta = alarm[k]
        near = any(abs(alarm[j] - ta) <= CP_GROUP_S for j in keys if j != k) or \
            any(abs(e - ta) <= CP_GROUP_S for e in evidence)
        if peak.get(k, strong) >= strong or near:
            return ta
    return None


def effect_onset(d: Any, found: list[Any]) -> float | None:
    """The effect's onset (s, recording clock) from change points on the whitened residual of a
    Diagnoser ``d`` (after its model uncertainty; ``found`` its corroborated mismatches,
    locate.SignalMismatch, left unchanged): the signals whose window-score alarms (locate.py) lie
    within ``CP_GROUP_S`` of the earliest share one change point (``changepoint``), searched from
    20 ms before touchdown to the earliest alarm + 5 ms, and never reported before 5 ms ahead of
    touchdown; the earliest alarm is the earliest *corroborated* one (``_first_corroborated``: a lone
    weak alarm far ahead of the rest is skipped; with none corroborated, the force scan's onset,
    else the earliest alarm). A signal only the whitened box scan flagged (detect.merge_scan) takes
    its box's start as its alarm when no window score alarms at all (the box scan's strongest box
    often starts at the earliest instant allowed: a pose h_m box from 5 ms before touchdown on a
    recording whose effect, a stroke sensor's lag, starts at 104 ms); one only the force scan flagged (forcescan.detect) keeps the onset of its
    template's start, and the earlier of the two is the onset - unless strokes are among the
    earliest-alarmed signals: the effect is then a leg's, the body-force template's start means
    nothing (a rock face under one pad from 79 ms: the force scan's box from 20 ms, the change
    point on that leg's strokes at 82 ms). ``d.onset_changepoint_`` keeps the change point, its signals
    and the earliest alarm. None when nothing mismatches."""
    from mars_lander_sim.diagnose.detect import series_of

    d.onset_changepoint_ = None
    if not found:
        return None
    rec = d.recording_
    res = d.residuals_before_
    t_td = float(d.alignment_.t_touch_rec)
    located = d._locate(res)
    alarm = {(m.channel, m.signal): m.onset for m in located}
    peak = {(m.channel, m.signal): m.peak_score for m in located}
    fs_added = bool((getattr(d, "force_scan_", None) or {}).get("added"))
    by_force = [m for m in found if (m.channel, m.signal) not in alarm and m.channel in ("accel", "imu")
                and m.rms_over_noise == 0.0 and fs_added]
    others = [m.onset for m in by_force]
    scan_only = [m for m in found if (m.channel, m.signal) not in alarm and all(m is not f for f in by_force)]
    if not any((m.channel, m.signal) in alarm for m in found):
        for m in scan_only:  # only the whitened box scan flagged: its box's start is the alarm (a step's
            # start where the ramp from the first instant won only against a Sigma without the own ramp)
            t_step = getattr(m, "scan_t_step", None)
            alarm[(m.channel, m.signal)] = m.onset if t_step is None else t_step
    for m in found:  # a signal only a late shape flagged (detect.scan_flags): its start is its alarm
        t_late = getattr(m, "scan_late_t", None)
        if t_late is not None and (m.channel, m.signal) not in alarm:
            alarm[(m.channel, m.signal)] = t_late
            peak[(m.channel, m.signal)] = m.peak_score
    cands = [m for m in found if (m.channel, m.signal) in alarm]
    if not cands:
        return min(m.onset for m in found)
    times = {n: rec.channels[n].t for n in res}
    names = {n: rec.profile.channels[n].signals for n in res}
    ser = {(s.channel, s.signal): s for s in series_of(res, times, d.alignment_.sigma, d.basis_, names,
                                                        t_td - 0.05, d.interp_var_)}
    first = _first_corroborated(cands, alarm, peak, others + [m.onset for m in scan_only],
                               2.0 * float(getattr(d, "threshold", 7.0)))
    if first is None:  # no alarm is corroborated: the force scan's calibrated detection, else the earliest
        if others:
            d.onset_changepoint_ = {"t0_s": None, "first_alarm_s": None, "signals": ["force scan"]}
            return float(max(min(others), t_td - 0.005))
        first = min(alarm[(m.channel, m.signal)] for m in cands)
    group = [m for m in cands if alarm[(m.channel, m.signal)] <= first + CP_GROUP_S and (m.channel, m.signal) in ser]
    t0, _, _ = changepoint([ser[(m.channel, m.signal)] for m in group], t_td - 0.02,
                           [alarm[(m.channel, m.signal)] for m in group])
    t0 = max(min(t0, first), t_td - 0.005)
    d.onset_changepoint_ = {"t0_s": t0, "first_alarm_s": first, "signals": [f"{m.channel}.{m.signal}" for m in group]}
    if any(m.signal.startswith("stroke_") for m in group):  # a leg's strokes alarm first: not a body force
        return t0
    return float(min([t0] + others))
