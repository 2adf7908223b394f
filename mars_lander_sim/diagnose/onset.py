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

from mars_lander_sim.core.extensions.plugins import FloatArray, Param, Term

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
    recording whose effect, a stroke sensor's lag, starts at 104 ms); one only a late shape flagged
    (detect.scan_flags) takes that shape's start as its alarm, but only while the window score's own
    alarms among ``found`` are not corroborated (session 9: a pose y ramp from 23 ms after touchdown
    over the late-shape threshold, model structure on a recording whose effect is a stroke sensor's
    lag from 99 ms, set the onset 76.6 ms early although leg 4's strokes alarmed at 98 ms with a
    window score of 18.4); one only the force scan flagged (forcescan.detect) keeps the onset of its
    template's start, and the earlier of the two is the onset - unless strokes are among the
    earliest-alarmed signals: the effect is then a leg's, the body-force template's start means
    nothing (a rock face under one pad from 79 ms: the force scan's box from 20 ms, the change
    point on that leg's strokes at 82 ms). When the pad scan made or placed the mismatch
    (padforce.detect, ``d.pad_scan_["used"]``), its box's start is the onset. ``d.onset_changepoint_``
    keeps the change point, its signals and the earliest alarm. None when nothing mismatches."""
    from mars_lander_sim.diagnose.accelbox import accel_box
    from mars_lander_sim.diagnose.detect import series_of

    d.onset_changepoint_ = None
    d.onset_pad_ = None
    d.accel_box_ = None
    if not found:
        return None
    pad = getattr(d, "pad_scan_", None)
    if pad and pad.get("used"):  # the pad scan's box made (or placed) the mismatch: its start (padforce.detect)
        d.onset_changepoint_ = {"t0_s": None, "first_alarm_s": None, "signals": ["pad scan"]}
        return float(pad["box_s"][0])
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
    strong = 2.0 * float(getattr(d, "threshold", 7.0))
    evidence = others + [m.onset for m in scan_only]
    windowed = [m for m in found if (m.channel, m.signal) in {(w.channel, w.signal) for w in located}]
    if _first_corroborated(windowed, alarm, peak, evidence, strong) is None:
        for m in found:  # a signal only a late shape flagged (detect.scan_flags): its start is its alarm,
            # unless the window score's own alarms are corroborated (late_alarms_count)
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
    first = _first_corroborated(cands, alarm, peak, evidence, strong)
    ab = d.accel_box_ = accel_box(d)  # a detected body force's start on the accelerometer (session 11),
    if ab is not None and ab["t0_s"] < t_td + LATE_BODY_S:  # used for a late one only (LATE_BODY_S)
        ab = None
    if first is None:  # no alarm is corroborated: the force scan's calibrated detection, else the earliest
        if others:
            d.onset_changepoint_ = {"t0_s": None, "first_alarm_s": None, "signals": ["force scan"]}
            if ab is not None:
                d.onset_changepoint_["signals"] = ["force scan", "accelerometer box"]
            return float(max(min(others + ([] if ab is None else [ab["t0_s"]])), t_td - 0.005))
        first = min(alarm[(m.channel, m.signal)] for m in cands)
    group = [m for m in cands if alarm[(m.channel, m.signal)] <= first + CP_GROUP_S and (m.channel, m.signal) in ser]
    t0, _, _ = changepoint([ser[(m.channel, m.signal)] for m in group], t_td - 0.02,
                           [alarm[(m.channel, m.signal)] for m in group])
    t0 = max(min(t0, first), t_td - 0.005)
    d.onset_changepoint_ = {"t0_s": t0, "first_alarm_s": first, "signals": [f"{m.channel}.{m.signal}" for m in group]}
    if any(m.signal.startswith("stroke_") for m in group):  # a leg's strokes alarm first: not a body force,
        if ab is not None and body_level(group):  # unless the legs' strokes answer a body force
            d.onset_changepoint_["accel_box_s"] = ab["t0_s"]
            return float(max(min(t0, ab["t0_s"]), t_td - 0.005))
        return t0
    late = _late_pad_onset(d, found, first, t_td)
    if late is not None:
        return late
    if ab is not None:  # no stroke among the first alarms, no pad: the body force's own start, when earlier
        d.onset_changepoint_["accel_box_s"] = ab["t0_s"]
        return float(max(min(t0, ab["t0_s"]), t_td - 0.005))
    return float(min([t0] + others))


#: The accelerometer box's start replaces the located change point only when it is earlier (a change
#: point on the alarms lags a late body force: the threshold's crossing, the pose's double integral; an
#: effect from first contact that the force scan also sees had its box at 72 ms, generate(9, 1) rec_004's
#: mass error, located at 0 ms) and comes this long after touchdown, s: within
#: the first 20 ms of the crush the library's changes from first contact act on every leg at once (a
#: Stribeck friction on all four legs, generate(9, 1) rec_001: the box from 8 ms moved the located onset
#: from -5.0 to +8.0 ms), and the accelerometer's model structure is largest there.
LATE_BODY_S = 0.02


def body_level(group: list[Any]) -> bool:
    """Whether stroke alarms among the earliest ``group`` (locate.SignalMismatch) may still be a body
    force's answer: the strokes of two or more legs alarm (a force on the body loads every leg; a leg's
    own change alarms on its own struts: a rock face under one pad from 79 ms, the force scan's box from
    20 ms, that leg's strokes at 82 ms)."""
    return len({m.signal.split("_")[1] for m in group if m.signal.startswith("stroke_")}) >= 2


def _late_pad_onset(d: Any, found: list[Any], first: float, t_td: float) -> float | None:
    """The onset from the late pad template (``late_pad``) when no stroke mismatches (no leg from
    the strokes: after the crush a pad's change hardly moves them), the pose does (a pad's change
    tilts the body; the accelerometer reads it at 1.5 noise floors at most, session 8) and the
    earliest corroborated alarm ``first`` (s) comes ``PAD_LATE_S`` or more after touchdown ``t_td``
    (s); used only when a pad beats the body's horizontal force (``late_pad``'s leg): then the pad's
    leg is given to every signal of ``found`` (locate.legs_involved names it) and its change point
    is the onset. ``d.onset_pad_`` keeps the result. None when it does not apply (a late body push
    kept -37.5 ms instead of -132.6 ms on seed 80 rec_002)."""
    d.onset_pad_ = None
    if any(m.signal.startswith("stroke_") for m in found) or first < t_td + PAD_LATE_S or \
            not any(m.channel == "pose" for m in found):  # a pad's change tilts the body: the pose sees it
        return None
    r = late_pad(pad_templates(d), first, t_td)
    d.onset_pad_ = {k: v for k, v in r.items()}
    d.onset_pad_["kind"] = str(r["kind"])
    if r["leg"] is None:  # the body's horizontal force reads higher: not a pad's change, the onset stands
        return None
    for m in found:
        m.leg = r["leg"]
    return float(max(r["t0"], t_td - 0.005))


# ---------------------------------------------------------------------------------------------
# A late change at one pad: its leg and onset from the body's response (issue 16, session 9)
# ---------------------------------------------------------------------------------------------

#: Force of the template steps, N (small against a pad's ~800 N static share, large against
#: round-off), and the spacing of their reference starts after the simulated touchdown, s.
PAD_STEP_N = 200.0
#: The pad template's step is a fraction of that pad's own normal force (a change of its soil's
#: bearing: nothing while the pad is off the ground), 1.
PAD_STEP_FRAC = 0.2
PAD_REF_S = (0.05, 0.15, 0.25, 0.35, 0.45, 0.55, 0.7)
#: Change-point grid of the pad template, s: from PAD_FROM_S after touchdown to PAD_TAIL_S before
#: the record's end, every PAD_GRID_S.
PAD_FROM_S = 0.03
PAD_TAIL_S = 0.08
PAD_GRID_S = 0.002


class PadStep(Term):
    """A template step (not a candidate): an extra force F at pad ``leg`` from t0 on (sim clock, s),
    along the plane's normal (``dir`` 0) or world x / y on the body (``dir`` 1 / 2: the rival
    body-force template), N."""

    name = "pad_step"
    params = (Param("t0", "s", -1.0, 100.0, 1.0, null=-1.0), Param("leg", "1", 0.0, 4.0, 1.0),
              Param("F", "N", -1e4, 1e4, 100.0), Param("dir", "1", 0.0, 2.0, 1.0))

    def _on(self, t: float) -> FloatArray:
        return np.where(t >= self.theta[:, 0], self.theta[:, 2], 0.0)

    def pad_force(self, t: float, s: dict[str, Any]) -> FloatArray:
        F = np.zeros((self.ctx.n_samples, 4, 3))
        leg = self.theta[:, 1].astype(int)
        pad = (self.theta[:, 3] == 0) & (leg >= 1)
        idx = np.flatnonzero(pad)
        fn = np.maximum(np.asarray(s["pad_force"], dtype=float) @ self.ctx.normal, 0.0)   # (N, 4) N
        F[idx, leg[idx] - 1, :] = ((self._on(t)[idx] * fn[idx, leg[idx] - 1])[:, None] * self.ctx.normal[None, :])
        return F

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[FloatArray, FloatArray]:
        F = np.zeros((self.ctx.n_samples, 3))
        on = self._on(t)
        for j in (1, 2):
            sel = self.theta[:, 3] == j
            F[sel, j - 1] = on[sel]
        return F, np.zeros_like(F)


def pad_templates(d: Any) -> dict[str, Any]:
    """The template responses of a Diagnoser ``d`` (after its model uncertainty), one batch: per
    pad (legs 1-4) and reference start (``PAD_REF_S`` after the simulated touchdown) the residual
    change per newton of a step of normal force at that pad, and the same for a horizontal step on
    the body (world x, y: the rival). Returns {"series": detect.series_of of the residual, "H":
    {(kind, ref index): channel -> (T, n) per newton}, "refs": reference starts (recording clock,
    s), "times", "names"}; kind is 1-4 (a pad) or "x", "y"."""
    from mars_lander_sim.diagnose import align as al
    from mars_lander_sim.diagnose.detect import series_of

    rec = d.recording_
    t_sim = float(d.nominal_run_.t_touch[0])
    kinds: list[Any] = [1, 2, 3, 4, "x", "y"]
    rows, labels = [], []
    for j, dt in enumerate(PAD_REF_S):
        for kd in kinds:
            leg, direction = (kd, 0) if isinstance(kd, int) else (0, 1 if kd == "x" else 2)
            rows.append([t_sim + dt, leg, PAD_STEP_FRAC if direction == 0 else PAD_STEP_N, direction])
            labels.append((kd, j))
    run = d._run([(PadStep, np.array(rows, dtype=float))], len(rows))
    r0 = d.residuals_before_
    H = {}
    for k, lab in enumerate(labels):
        rk = al.residuals(rec, d._pred(run, k), d.alignment_.offset, d.alignment_.t_touch_rec)
        H[lab] = {n: np.nan_to_num(r0[n] - rk[n]) / (PAD_STEP_FRAC if isinstance(lab[0], int) else PAD_STEP_N) for n in r0}
    times = {n: rec.channels[n].t for n in r0}
    names = {n: rec.profile.channels[n].signals for n in r0}
    ser = series_of(r0, times, d.alignment_.sigma, d.basis_, names, d.alignment_.t_touch_rec - 0.05, d.interp_var_)
    refs = np.array([t_sim + dt for dt in PAD_REF_S]) + d.alignment_.offset
    return {"series": ser, "H": H, "refs": refs, "times": times, "names": names}


def _shifted(h: FloatArray, t: FloatArray, delta: float, ramp: bool) -> FloatArray:
    """A template (T,) on sample times t (s) delayed by ``delta`` s; with ``ramp`` its running
    integral (the response to a force ramp of 1 N/s, from the step's: superposition in time)."""
    if ramp:
        h = np.concatenate([[0.0], np.cumsum(0.5 * (h[1:] + h[:-1]) * np.diff(t))])
    return np.interp(t - delta, t, h, left=0.0)


def pad_scan(tm: dict[str, Any], t_lo: float, t_hi: float, step_s: float = PAD_GRID_S,
             window: tuple[float, float] | None = None) -> dict[str, Any]:
    """The change point of a force at one pad (or on the body) in the whitened residual: for every
    t0 of a grid on [t_lo, t_hi] (s, recording clock) and every kind (pads 1-4; the body's world
    x, y jointly), the GLR of the templates of a step of force from t0, alone and jointly with a
    ramp of force from t0 (``pad_templates``, the nearest earlier reference start delayed to t0),
    against Sigma = D + U U^T (detect.py), each as the normal-equivalent |Z| of its chi^2 (1 and 2
    degrees of freedom for a pad, 2 and 4 for the body), the larger kept (as glr_curve's sets: the
    joint set alone let a ramp from earlier mimic a step's rise, 10 ms early at |Z| 27 on a
    synthetic step response). Returns {"grid", "z": kind -> (G,) |Z|, "best": (kind, t0, |Z|)}."""
    from mars_lander_sim.diagnose.detect import SignalSeries, _z_equivalent
    from mars_lander_sim.diagnose.forcescan import Stacked

    ser = tm["series"]
    if window is not None:  # the data in the window only: the marginal of Sigma there is exact
        ser = [SignalSeries(s.channel, s.signal, s.t[w], s.r[w], s.var[w], s.U[w], s.ramp_col)
               for s in ser for w in [(s.t >= window[0]) & (s.t <= window[1])] if w.any()]
    st = Stacked.of(ser)
    Sr = st.solve(st.r)
    refs = tm["refs"]
    grid = np.arange(t_lo, max(t_hi, t_lo + step_s) + step_s / 2, step_s)
    sel = [(s, np.isin(tm["times"][s.channel], s.t), tm["names"][s.channel].index(s.signal)) for s in ser]
    per_sig = {lab: [h[s.channel][w, c] for s, w, c in sel] for lab, h in tm["H"].items()}
    zs: dict[Any, FloatArray] = {}
    for kd in (1, 2, 3, 4, "xy"):
        parts = ["x", "y"] if kd == "xy" else [kd]
        z = np.zeros(grid.size)
        for g0 in range(0, grid.size, 40):
            cols = []
            for t0 in grid[g0:g0 + 40]:
                j = max(0, int(np.searchsorted(refs, t0, side="right")) - 1)
                delta = float(t0 - refs[j])
                for part in parts:
                    for ramp in (False, True):
                        cols.append(np.concatenate([_shifted(h, s.t, delta, ramp)
                                                    for h, s in zip(per_sig[(part, j)], ser)]))
            Hm = np.column_stack(cols)
            SH = st.solve(Hm)
            k = 2 * len(parts)
            n_t = Hm.shape[1] // k
            for q in range(n_t):
                best = 0.0
                for cols_q in (list(range(q * k, (q + 1) * k, 2)), list(range(q * k, (q + 1) * k))):
                    A = Hm[:, cols_q].T @ SH[:, cols_q]    # the step alone (a step of force), then with the ramp
                    b = Hm[:, cols_q].T @ Sr
                    A = A + 1e-10 * np.abs(A).max() * np.eye(len(cols_q)) if np.abs(A).max() > 0 else np.eye(len(cols_q))
                    best = max(best, float(_z_equivalent(np.array([b @ np.linalg.solve(A, b)]), len(cols_q))[0]))
                z[g0 + q] = best
        zs[kd] = z
    kbest = max((1, 2, 3, 4), key=lambda kd: float(zs[kd].max()))
    i = int(np.argmax(zs[kbest]))
    return {"grid": grid, "z": zs, "best": (kbest, float(grid[i]), float(zs[kbest][i]))}



#: The late pad template's search (``late_pad``), s: change points from PAD_LO_S before to PAD_HI_S
#: after the earliest corroborated alarm (never earlier than PAD_FROM_S after touchdown: the crush's
#: own model structure reads high on every template), on the data from PAD_WIN_S[0] before that
#: alarm to PAD_WIN_S[1] after it; the leg from the data PAD_LEG_WIN_S[0] before to PAD_LEG_WIN_S[1]
#: after the located change point.
PAD_LO_S = 0.15
PAD_HI_S = 0.15
PAD_WIN_S = (0.2, 0.35)
PAD_LEG_WIN_S = (0.1, 0.2)
#: The earliest corroborated alarm must come this long after touchdown for the late pad template to
#: run, s (an effect that alarms within the crush has its own change point and, at a leg, strokes).
PAD_LATE_S = 0.03


def late_pad(tm: dict[str, Any], t_alarm: float, t_touch: float) -> dict[str, Any]:
    """Onset and leg of a late change at one pad from the body's response (``pad_templates``,
    ``pad_scan``): (1) the change point t0 of the best pad (1-4) on the window around the earliest
    corroborated alarm ``t_alarm`` (s, recording clock; ``PAD_LO_S``, ``PAD_HI_S``, ``PAD_WIN_S``),
    4 ms grid refined at 0.5 ms (the body's horizontal force is not a candidate here: on the wide
    window it out-scored every pad on 4 of 4 development recordings of late pad changes - the truth's
    response holds horizontal motion the model's pad step does not - and its t0 was 44-320 ms off);
    (2) the leg: the pad of largest |Z| on the data just around t0 (``PAD_LEG_WIN_S``), given only
    when it beats the body's horizontal force there (at equal tail probability, 2 against 4 degrees
    of freedom). Returns {"t0", "kind", "z", "leg", "z_leg": kind -> |Z|}."""
    lo = max(t_alarm - PAD_LO_S, t_touch + PAD_FROM_S)
    win = (t_alarm - PAD_WIN_S[0], t_alarm + PAD_WIN_S[1])
    ps = pad_scan(tm, lo, max(lo, t_alarm + PAD_HI_S), 4 * PAD_GRID_S, window=win)
    kind = max((1, 2, 3, 4), key=lambda k: float(ps["z"][k].max()))
    t0 = float(ps["grid"][int(np.argmax(ps["z"][kind]))])
    ps = pad_scan(tm, max(lo, t0 - 4 * PAD_GRID_S), t0 + 4 * PAD_GRID_S, 5e-4, window=win)
    z = ps["z"][kind]
    t0, zb = float(ps["grid"][int(np.argmax(z))]), float(z.max())
    ps = pad_scan(tm, t0, t0, 5e-4, window=(t0 - PAD_LEG_WIN_S[0], t0 + PAD_LEG_WIN_S[1]))
    per = {k: float(v.max()) for k, v in ps["z"].items()}
    leg = max((1, 2, 3, 4), key=lambda k: per[k])
    return {"t0": t0, "kind": kind, "z": zb, "leg": leg if per[leg] > per["xy"] else None,
            "z_leg": {str(k): v for k, v in per.items()}}
