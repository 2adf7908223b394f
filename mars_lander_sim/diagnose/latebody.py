"""A late body force behind a leg's alarm: its body-level mismatch and its own onset (issue 16, session 12).

A force on the main body (a thrust blip, a vent, a cable) loads every leg, so one leg's strokes can
alarm first - often at touchdown, from the model's own structure during the crush - and the located
mismatch is then taken for that leg's: the onset is the strokes' change point, box11's accelerometer
box (accelbox.py) is not used and the force-box proposal (boxpropose.py) does not run ("not
body-level"). Seen on the lead's blind set of session 11 (docs/diagnose.md): a late thrust pulse of
8.8 m/s^2 on the accelerometer answered ``unexplained`` with its onset at touchdown, 130 ms early.

``revise(d)`` runs on an unexplained verdict only (from boxpropose.with_box, after the decision), so it
can never change a verdict, a name or a parameter - only the reported onset and the proposal:

1. ``late_scan``: the accelerometer's own box of free specific force per axis (accelbox.accel_box_glr,
   against the detector's Sigma = D + U U^T), starts every 1 ms from ``FROM_S`` after touchdown,
   lengths 20-300 ms; independent of the force scan (world x, y only: a mostly vertical thrust is
   outside it). Its start is refined by a change point with a step and a ramp (onset.glr_curve) on the
   axes projected on the box's direction (a force that ramps up is placed at its ramp's start, not
   inside it). Its candidates are the earliest boxes reaching ``LATE_Z`` (normal-equivalent |Z|;
   measured on clean recordings, docs/diagnose.md "Late body forces, session 12"), in time order, at
   most ``MAX_CANDIDATES`` (the earliest, not the largest: an effect's consequences can outgrow it).
2. The force box (boxpropose.fit_box: 8 parameters by re-simulation, each channel held out) from each
   candidate's start in turn; the first one taken is the mismatch's explanation, and a candidate is
   taken only when every one of these holds (the crush's own model structure, where one leg's strokes
   alarm, fails them):
   (a) it reproduces at least lasso.MIN_SHARE of the scoring window's excess out of sample;
   (b) the strokes, held out, are reproduced by the box fitted on the other channels (their own
       out-of-sample share >= MIN_SHARE, where their window excess exceeds the noise's spread
       5 sqrt(2 n)): the leg's alarm is the legs' answer to the body force, not a leg's own change;
   (c) it makes no signal worse than its noise allows (acceptance.worse_signals, check 1);
   (d) its BIC (chi^2 + 8 ln n of the fits' z) is below that of the best library candidate, leg-local
       ones included: a body force explains the recording better than the leg.
   Then the reported onset is the accelerometer box's start (``onset_kind`` says so), the proposal is
   the box, and ``d.late_body_`` keeps every figure (the onset it replaced included).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: The late scan's starts: from FROM_S after touchdown to TAIL_S before the record's end, s.
FROM_S = 0.02
TAIL_S = 0.05
#: Normal-equivalent |Z| (3 degrees of freedom) the late accelerometer box must reach (see module doc).
LATE_Z = 8.0
#: The change point's search before the box's start, s, and its grid, s.
CP_BACK_S = 0.12
CP_STEP_S = 0.0005
ONSET_KIND = "effect, a late body force's start on the accelerometer (latebody.py)"


def accel_series(d: Any) -> list[Any]:
    """The accelerometer's three residual series (detect.SignalSeries, with the drift terms) of ``d``."""
    from mars_lander_sim.diagnose.detect import series_of
    from mars_lander_sim.diagnose.forcescan import accel_channel

    acc = accel_channel(d)
    if acc is None:
        return []
    res = {acc: d.residuals_before_[acc]}
    rec = d.recording_
    t_td = float(d.alignment_.t_touch_rec)
    return [s for s in series_of(res, {acc: rec.channels[acc].t}, d.alignment_.sigma, d.basis_,
                                 {acc: rec.profile.channels[acc].signals}, t_td - 0.05, d.interp_var_)]


def project(acc: list[Any], u: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(t, r, var, U) of the axes' combination sum_a u_a s_a (u a unit vector): the residual along u."""
    t = acc[0].t
    r = sum(ua * np.nan_to_num(s.r) for ua, s in zip(u, acc))
    var = sum(ua ** 2 * s.var for ua, s in zip(u, acc))
    U = sum(ua * np.nan_to_num(s.U) for ua, s in zip(u, acc))
    return t, np.asarray(r), np.asarray(var), np.asarray(U)


def late_scan(acc: list[Any], t_td: float, from_s: float = FROM_S,
              starts: tuple[float, float] | None = None, threshold: float | None = None) -> dict[str, Any] | None:
    """The late accelerometer box (module doc, step 1) on the series ``acc`` (the three axes, one clock;
    t_td touchdown, recording clock, s), its starts from ``from_s`` after touchdown to ``TAIL_S`` before the
    end (or only within ``starts``, recording clock, s: scripts/latebody_eval.py's injections):
    {"t0_s", "t1_s", "z", "c" (m/s^2 per axis), "t_box_s" (the box's own start), "t_cp_s" (the change
    point), "candidates": [the same for each candidate, time order]}; the top level is the box of largest
    |Z|. Candidates (with ``threshold``, default LATE_Z): the starts whose best box reaches it and is the
    largest within +-``PEAK_S`` (local maxima over the starts: a box starting before a strong force still
    reaches the threshold, diluted, up to the longest length ahead of it), the earliest
    ``MAX_CANDIDATES``. The earliest, not the largest: an effect's consequences can outgrow its direct part (seed 141
    rec_009: a 478 N thrust pulse from 289 ms, its direct part |Z| 6.8, the accelerometer residual 0.55-1 s
    later up to 4 m/s^2, |Z| 54). None without data."""
    from mars_lander_sim.diagnose.accelbox import ACC_L_S, ACC_L_STEP_S, ACC_T0_STEP_S, accel_box_glr

    if len(acc) != 3 or acc[0].t.size < 50:
        return None
    t = acc[0].t
    lo, hi = t_td + from_s, t[-1] - TAIL_S
    if starts is not None:
        lo, hi = max(lo, starts[0]), min(hi, starts[1])
    grid = np.arange(lo, hi, ACC_T0_STEP_S)
    if grid.size < 2:
        return None
    lengths = np.arange(ACC_L_S[0], ACC_L_S[1] + 1e-9, ACC_L_STEP_S)
    _, z = accel_box_glr(acc, grid, lengths)
    i, j = np.unravel_index(int(np.argmax(z)), z.shape)
    out = _located(acc, t_td + from_s, float(grid[i]), float(lengths[j]), float(z[i, j]))
    thr = LATE_Z if threshold is None else threshold
    zm, jm = z.max(axis=1), z.argmax(axis=1)
    w = max(1, int(round(PEAK_S / ACC_T0_STEP_S)))
    cands = []
    for b in range(grid.size):  # local maxima of the best |Z| over the starts (+-PEAK_S), in time order
        if zm[b] >= thr and zm[b] >= zm[max(0, b - w): b + w + 1].max() and \
                not (b > 0 and zm[b - 1] == zm[b]):
            cands.append(_located(acc, t_td + from_s, float(grid[b]), float(lengths[jm[b]]), float(zm[b])))
            if len(cands) == MAX_CANDIDATES:
                break
    out["candidates"] = cands
    return out


#: Candidates of the late scan (``late_scan``): at most this many, local maxima over +-PEAK_S of starts, s.
MAX_CANDIDATES = 3
PEAK_S = 0.05


def _located(acc: list[Any], t_lo: float, t0: float, L: float, z: float) -> dict[str, Any]:
    """A box [t0, t0 + L) (s) of |Z| z with its specific force (m/s^2 per axis) and its start refined by a
    step-and-ramp change point (onset.glr_curve) on the axes projected on the box's direction, searched
    from CP_BACK_S before t0 (never before t_lo) to half the box."""
    from mars_lander_sim.diagnose.accelbox import _amp
    from mars_lander_sim.diagnose.onset import glr_curve

    c = _amp(acc, t0, L)
    u = c / max(float(np.linalg.norm(c)), 1e-12)
    tt, r, var, U = project(acc, u if c @ c > 0 else np.array([1.0, 0.0, 0.0]))
    cgrid = np.arange(max(t_lo, t0 - CP_BACK_S), t0 + 0.5 * L + 1e-9, CP_STEP_S)
    g = glr_curve(tt, r, var, U, cgrid, t0 + L, powers=(0, 1), sets=((0,), (1,), (0, 1)))
    t_cp = float(cgrid[int(np.argmax(g))])
    return {"t0_s": min(t_cp, t0), "t1_s": t0 + L, "z": z, "c": [float(v) for v in c], "t_box_s": t0, "t_cp_s": t_cp}


def applies(d: Any) -> bool:
    """Whether the revision is looked for: the located mismatch is taken for a leg's (one leg's strokes
    among the onset's change-point signals, no accelerometer box there), or it is body-level but had no
    accelerometer box (the force scan did not detect it: a mostly vertical force). Never where the pad
    scan or the late pad template gave the mismatch a pad's leg (a pad's own tangent force is a force
    and a moment on the body too: not told apart here)."""
    pad = getattr(d, "pad_scan_", None) or {}
    if pad.get("used") and pad.get("leg") is not None:
        return False
    if (getattr(d, "onset_pad_", None) or {}).get("leg") is not None:
        return False
    cp = getattr(d, "onset_changepoint_", None) or {}
    if cp.get("accel_box_s") is not None:
        return False
    return True


def revise(d: Any, fit_box: Any) -> dict[str, Any]:
    """The late body force's check of an unexplained Diagnoser ``d`` (module doc) with the box fit
    ``fit_box`` (boxpropose.fit_box, passed in: boxpropose calls this module); sets ``d.late_body_`` and,
    when accepted, ``d.onset_`` and ``d.onset_kind_``. When it is not accepted and lateonset.ENABLED
    (shipped off), the late change's onset fitted with the model's own response (lateonset.refine,
    session 14) may set them instead; its entry is ``d.late_onset_``. Returns ``d.late_body_``."""
    out = _revise(d, fit_box)
    from mars_lander_sim.diagnose import lateonset
    if not out.get("accepted") and lateonset.ENABLED:  # off: not better held out (lateonset.ENABLED)
        from mars_lander_sim.common.errors import LanderError
        from mars_lander_sim.diagnose.lateonset import refine
        try:
            refine(d)
        except (LanderError, np.linalg.LinAlgError, ValueError) as e:
            d.late_onset_ = {"taken": False, "why": f"the late onset fit failed: {e}"}
    return out


def _revise(d: Any, fit_box: Any) -> dict[str, Any]:
    """``revise`` without the late onset's fit."""
    from mars_lander_sim.diagnose.acceptance import worse_signals
    from mars_lander_sim.diagnose.lasso import MIN_SHARE

    out: dict[str, Any] = {"accepted": False, "onset_before_s": d.onset_, "_fit": None}
    d.late_body_ = out
    if not applies(d):
        out["why"] = "not looked for: the mismatch is body-level with its accelerometer box, or a pad's"
        return out
    t_td = float(d.alignment_.t_touch_rec)
    ls = late_scan(accel_series(d), t_td)
    if ls is None:
        out["why"] = "no accelerometer"
        return out
    out["scan"] = {**{k: v for k, v in ls.items() if k != "candidates"}, "threshold": LATE_Z,
                   "candidates": ls["candidates"]}
    if not ls["candidates"]:
        out["why"] = f"no late accelerometer box above |Z| {LATE_Z:g} (at most {ls['z']:.1f})"
        return out
    tries = []
    for cand in ls["candidates"]:  # the earliest first: the first that every check accepts is the effect's
        r = _judge(d, cand, MIN_SHARE, fit_box, worse_signals)
        tries.append({k: v for k, v in r.items() if k != "_fit"})
        if all(r["checks"].values()):
            out.update(r)
            out["accepted"] = True
            cp = getattr(d, "onset_changepoint_", None) or {}
            leg_first = any(str(s).startswith("strokes.") for s in cp.get("signals") or [])
            # behind a leg's alarm the scan's start replaces the leg's change point; on a body-level mismatch
            # (no stroke first) it only moves the onset earlier (accelbox's rule: a change point lags)
            t0 = float(cand["t0_s"])
            moved = leg_first or d.onset_ is None or t0 < float(d.onset_)
            if moved:  # the kind names where the reported number comes from: only when it moved
                d.onset_, d.onset_kind_ = t0, ONSET_KIND
            out["replaced"] = ("the strokes' change point" if leg_first else
                               "the located change point, when later" if moved else "nothing (the located onset is earlier)")
            out["why"] = "a late body force explains the mismatch better than the leg (every check held)"
            break
    out["tries"] = tries
    if not out["accepted"]:
        out["why"] = "kept the located onset: no candidate passed every check (tries)"
    return out


def _judge(d: Any, cand: dict[str, Any], min_share: float, fit_box: Any, worse_signals: Any) -> dict[str, Any]:
    """The checks (a)-(d) of the module doc for the force box fitted from one late-scan candidate."""
    fit = fit_box(d, (cand["t0_s"], cand["t1_s"]), keep_z=True)
    z = fit.pop("_z", None)
    share = fit.get("share_out_of_sample")
    st = (fit.get("per_channel") or {}).get("strokes")
    s_share = None
    if st is not None:
        e0 = st["ss_nominal"] - st["n"]
        if e0 > 5.0 * math.sqrt(2.0 * max(st["n"], 1)):
            s_share = 1.0 - (st["ss_held_out_fit"] - st["n"]) / e0
    worse = [] if z is None else worse_signals(d, z)
    n = int(d.n_resid_)
    bic_box = None if z is None else float(z @ z) + 8 * math.log(n)
    best = (d.ranking_ or [{}])[0]
    bic_best = best.get("bic")
    checks = {"share": share is not None and share >= min_share,
              "strokes_held_out": st is None or s_share is None or s_share >= min_share,
              "no_worse_signal": z is not None and not worse,
              "beats_best_candidate": bic_box is not None and (bic_best is None or bic_box < float(bic_best))}
    return {"candidate": cand, "share_out_of_sample": share, "strokes_share_out_of_sample": s_share,
            "worse_signals": worse, "bic_box": bic_box, "bic_best_candidate": bic_best,
            "best_candidate": best.get("name"), "checks": checks, "_fit": fit}


def public(lb: dict[str, Any] | None) -> dict[str, Any] | None:
    """``d.late_body_`` for the verdict JSON (without the fit, which is the proposal's entry)."""
    if lb is None:
        return None
    return {k: v for k, v in lb.items() if k != "_fit"}
