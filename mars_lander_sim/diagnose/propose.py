"""Propose a missing term in the model's own response space: a sparse law over local forms, scored
out of sample (issue 16).

The residual z (every signal, normalised by its noise-and-model floor, from 10 ms before
touchdown) is regressed on the responses of a library of *local* basis terms, each simulated
once at its scale (forward differences, one batch): z(w) ~ z0 + J w, w the basis weights.
The bases are
  * per leg whose strokes mismatch (the two leading legs, locate.legs_involved): Coulomb
    friction F_c tanh(v / v_e) and viscous c_v v along its struts, an elastic k D along its
    struts (sensors.GearSpring), its pad's normal force scaled s F_n, its pad's friction
    d_mu F_n against sliding (candidates.StrutFriction, SoilStiffnessScale, PadFrictionOffset,
    each confined to that leg);
  * time-local body forces: the force scan's elementary 10 ms boxes along world x and y
    (forcescan.py), when the scan has run: a pulse, a window or a step is a run of them.
The sparsity path is scikit-learn's lasso (lasso.blocked_lasso: standardised columns,
30 alphas, the sparsest law whose cross-validated error is within ``SPARSER`` of the excess of
the least). The folds are the recorded **channels** (accelerometer, pose, strokes): the law
fitted on the other channels must predict each one. Time blocks would not do for time-local
bases: a 10 ms box's column lives in one block, so holding that block out leaves its weight
unfitted and the out-of-sample score of a real pulse near 0 (with one channel only, 5 folds of
50 ms blocks are used). A real force shows consistently on every channel; a basis that only
bends one channel's fit does not. The score is **out of sample**: the share of the residual's
excess over its noise (z is in noise units, so the noise's expected sum of squares is n) that
the held-out predictions reproduce,
    q = min(1, 1 - (SS(z0 + J w_cv) - n) / (SS(z0) - n)),
computed only when the excess SS(z0) - n exceeds 5 sqrt(2 n), the spread of a chi^2 of n
(below it the share is noise: measured, a 150 N pulse recording with an excess of 764 over
n = 14025 gave q = 1.53).
The law is proposed only when q >= lasso.MIN_SHARE (0.5), q the smaller of the lasso path point's
held-out share and that of the reported law alone (its kept terms refitted per fold by least
squares, ``kept_law_share``); its linearised in-sample share is reported beside. No intercept: a constant over every signal is no physics.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray


FloatArray = NDArray[np.float64]

#: The proposal's basis weights smaller than this share of the largest standardised weight are dropped.
KEEP = 0.05
#: The sparsest law of the path whose cross-validated error is within this share of the excess
#: residual of the least is taken (the lasso's least-error alpha keeps many small weights: on a
#: one-pad soil recording 5 terms at 99.4 %, each leg form a little).
SPARSER = 0.02


#: Stroke windows of the per-leg stroke-windowed strut force bases (m; sensors.StrokeWindowForce):
#: geometric edges, the first from below zero (the struts' motion before the pad loads them).
STROKE_EDGES_M = (-1.0, 0.002, 0.004, 0.007, 0.011, 0.017, 0.027, 0.045, 1.0)


def _leg_bases(leg: int, d_max: float = np.inf) -> list[dict[str, Any]]:
    """The leg-local bases of one leg, each {cls, x (its parameters: null plus one at its scale),
    scale, label, unit}: friction, viscous, spring, pad soil and pad friction, and the strut force
    over each stroke window of ``STROKE_EDGES_M`` that the leg's struts reach (d_max, m)."""
    from mars_lander_sim.diagnose.sensors import (
        GEAR_SPRING_LEG, PAD_FRICTION_LEG, PAD_SOIL_LEG, STRUT_FRICTION_LEG, StrokeWindowForce,
    )
    i = leg - 1
    out = []
    for cls, j, label, unit in ((STRUT_FRICTION_LEG[i], 0, f"strut force leg {leg} = F_c tanh(v/v_e)", "N"),
                                (STRUT_FRICTION_LEG[i], 1, f"strut force leg {leg} = c_v v", "N s/m"),
                                (GEAR_SPRING_LEG[i], 0, f"strut force leg {leg} = k D", "N/m"),
                                (PAD_SOIL_LEG[i], 0, f"pad {leg} normal force x (1 + s)", "1"),
                                (PAD_FRICTION_LEG[i], 0, f"pad {leg} friction + d_mu F_n", "1")):
        x = np.array([p.null for p in cls.params], dtype=float)
        x[j] += cls.params[j].scale
        out.append({"cls": cls, "x": x, "scale": cls.params[j].scale, "label": label, "unit": unit, "param": j})
    sc = StrokeWindowForce.params[0].scale
    for lo, hi in zip(STROKE_EDGES_M[:-1], STROKE_EDGES_M[1:]):
        if lo >= d_max:
            break
        a, b = max(lo, 0.0), min(hi, d_max)
        out.append({"cls": StrokeWindowForce, "x": np.array([sc, lo, hi, float(leg)]), "scale": sc, "unit": "N",
                    "label": f"strut force leg {leg} = F tanh(v/v_e) for D in [{1e3 * a:.0f}, {1e3 * b:.0f}] mm",
                    "stroke_window_m": [a, b], "leg": leg, "param": 0})
    return out


def _leg_max_stroke(d: Any, leg: int) -> float:
    """The nominal run's largest stroke of a leg's struts (m); inf when unknown."""
    try:
        return float(np.nanmax(np.asarray(d.nominal_run_.traj.stroke[0], dtype=float)[:, leg - 1]))
    except (AttributeError, IndexError, TypeError, ValueError):
        return float("inf")


def _responses(d: Any, bases: list[dict[str, Any]]) -> list[FloatArray]:
    """Response columns (z(base at its scale) - z_nominal) / scale of bases, one batch (sensor-only
    bases read off the nominal simulation: fitting._batch_z)."""
    if not bases:
        return []
    rows = [(b["cls"].name, b["x"]) for b in bases]
    lib_before = dict(d.library_)
    d.library_.update({b["cls"].name: b["cls"] for b in bases})
    try:
        zs = d._batch_z(rows)
    finally:
        d.library_.clear()
        d.library_.update(lib_before)
    return [(z - d._z_nominal) / b["scale"] for z, b in zip(zs, bases)]


def response_columns(d: Any, legs: list[int]) -> tuple[FloatArray, list[dict[str, Any]]]:
    """(J (n, p) responses per unit weight, basis descriptions): the leg bases (stroke windows
    included) by one batch of forward differences, the force scan's body-force boxes from its
    stored responses."""
    bases = [b for leg in legs for b in _leg_bases(leg, _leg_max_stroke(d, leg))]
    cols = _responses(d, bases)
    info = [{"kind": "leg", "label": b["label"], "unit": b["unit"], "class": b["cls"].name, "param": b["param"],
             "scale": b["scale"], **({"stroke_window_m": b["stroke_window_m"], "leg": b["leg"]}
                                     if "stroke_window_m" in b else {})} for b in bases]
    fz = getattr(d, "force_templates_z_", None)
    if fz is not None:
        zt, t_elem, elem_n = fz
        E = len(t_elem)
        for k, z in enumerate(zt):
            axis = "xy"[k // E]
            t0 = float(t_elem[k % E] - d.alignment_.t_touch_rec)
            cols.append((z - d._z_nominal) / elem_n)
            info.append({"kind": "box", "label": f"body force {axis} on [{1e3 * t0:.0f}, {1e3 * (t0 + 0.01):.0f}] ms",
                         "unit": "N", "axis": axis, "t0_after_touchdown_s": t0})
    J = np.column_stack(cols) if cols else np.zeros((d._z_nominal.size, 0))
    return J, info


def _merge_boxes(terms: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Runs of adjacent body-force boxes on one axis (10 ms apart) reported as one window with
    their mean force."""
    legs = [t for t in terms if t["kind"] != "box"]
    out = []
    for axis in "xy":
        bx = sorted((t for t in terms if t["kind"] == "box" and t["axis"] == axis), key=lambda t: t["t0_after_touchdown_s"])
        run: list[dict[str, Any]] = []
        for t in [*bx, None]:
            if t is not None and run and abs(t["t0_after_touchdown_s"] - run[-1]["t0_after_touchdown_s"] - 0.01) < 1e-6 \
                    and np.sign(t["weight"]) == np.sign(run[-1]["weight"]):
                run.append(t)
                continue
            if run:
                t0 = run[0]["t0_after_touchdown_s"]
                t1 = run[-1]["t0_after_touchdown_s"] + 0.01
                w = float(np.mean([r["weight"] for r in run]))
                out.append({"kind": "window", "axis": axis, "weight": w, "unit": "N",
                            "label": f"body force {axis} = {w:.4g} N on [{1e3 * t0:.0f}, {1e3 * t1:.0f}] ms after touchdown",
                            "t0_after_touchdown_s": t0, "t1_after_touchdown_s": t1})
            run = [] if t is None else [t]
    return legs + out


def kept_law_share(Jk: FloatArray, z0: FloatArray, folds: FloatArray, n: int, alpha: float) -> float:
    """Out-of-sample share of the excess residual reproduced by the reported law, its kept columns
    Jk (n, p) alone: per fold (a channel, or a time block) its weights by the same lasso (the
    chosen ``alpha``, standardised columns, no intercept) on the other folds, its prediction on the
    fold; share = 1 - (SS(z0 + J w_cv) - n) / (SS(z0) - n), at most 1. (The path point's share
    scores every weight, small ones included; the terms below ``KEEP`` are dropped from what is
    reported, so the reported law is scored by itself.)"""
    import warnings

    from sklearn.exceptions import ConvergenceWarning
    from sklearn.linear_model import Lasso

    pred = np.zeros_like(z0)
    for f in np.unique(folds):
        te = folds == f
        sd = Jk[~te].std(axis=0)
        sd[sd == 0] = 1.0
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            m = Lasso(alpha=alpha, fit_intercept=False, max_iter=3000).fit(Jk[~te] / sd, -z0[~te])
        pred[te] = (Jk[te] / sd) @ m.coef_
    excess = float(z0 @ z0) - n
    res = z0 + pred
    return min(1.0, 1.0 - (float(res @ res) - n) / excess)


def propose(d: Any) -> dict[str, Any]:
    """The response-space proposal of a Diagnoser whose best term was not accepted (module doc):
    the lasso law over the leg forms and boxes, and over the same with the stroke-windowed strut
    forces (a richer basis can lose out of sample: its kept terms, refitted per held-out channel,
    are less stable); the one with the larger out-of-sample share is reported, the other's share
    beside it (``share_other_basis``)."""
    from mars_lander_sim.diagnose.locate import legs_involved

    legs = legs_involved(d.mismatches_)[:2]
    J, info = response_columns(d, legs)
    if J.shape[1] == 0:
        return {"status": "no local bases (no mismatching leg, no force scan)", "share_out_of_sample": None, "terms": []}
    win = np.array(["stroke_window_m" in i for i in info])
    plain = _law(d, J[:, ~win], [i for i, w in zip(info, win) if not w], legs, "leg-local forms and 10 ms body-force boxes")
    if not win.any():
        return plain
    rich = _law(d, J, info, legs, "leg-local forms, stroke-windowed strut forces and 10 ms body-force boxes")
    sp, sr = plain.get("share_out_of_sample"), rich.get("share_out_of_sample")
    if sr is not None and (sp is None or sr > sp):
        return {**rich, "share_other_basis": sp}
    return {**plain, "share_other_basis": sr}


def _law(d: Any, J: FloatArray, info: list[dict[str, Any]], legs: list[int], what: str) -> dict[str, Any]:
    """The lasso law of :func:`propose` over the columns J (described by info), scored out of sample."""
    from mars_lander_sim.diagnose.lasso import MIN_SHARE, blocked_lasso

    z0 = d._z_nominal
    n = z0.size
    excess = float(z0 @ z0) - n
    base = {"space": "response: every signal in noise units", "bases": len(info), "legs": legs,
            "note": f"lasso path over {what}, sparsity by cross-validation "
                    "holding out each channel; share = out-of-sample fraction of the residual's excess over its noise"}
    if excess <= 5.0 * np.sqrt(2.0 * n):  # within the spread of a chi^2 of n: a share of it means nothing
        return {**base, "status": f"the residual's excess over its noise ({excess:.0f}) is within the noise's own "
                                  f"spread (5 sqrt(2n) = {5.0 * np.sqrt(2.0 * n):.0f}): nothing to regress",
                "share_out_of_sample": None, "terms": []}
    if J.shape[1] == 0:
        return {**base, "status": "no bases", "share_out_of_sample": None, "terms": []}
    chan = np.array([c for c, _ in d._zsignals()])
    names, folds = np.unique(chan, return_inverse=True)
    if len(names) >= 2:  # hold out channels: the law fitted on the others must predict each
        w, z_cv, alpha = blocked_lasso(J, -z0, folds.astype(float), n_folds=len(names), intercept=False,
                                       tol=SPARSER * excess)
        held = "channels (" + ", ".join(str(c) for c in names) + ")"
    else:
        w, z_cv, alpha = blocked_lasso(J, -z0, d._zblocks(), intercept=False, tol=SPARSER * excess)
        held = "5 folds of 50 ms time blocks"
    share = min(1.0, 1.0 - (float((z0 + z_cv) @ (z0 + z_cv)) - n) / excess)  # below the noise: all of it
    sd = J.std(axis=0) * np.abs(w)
    keep = np.flatnonzero(sd > KEEP * sd.max()) if sd.max() > 0 else np.array([], dtype=int)
    terms = [{**info[i], "weight": float(w[i])} for i in keep]
    if keep.size:  # the law reported is the law scored: its kept terms alone, refitted per fold
        fold_ids = folds.astype(float) if len(names) >= 2 else d._zblocks()
        share_kept = kept_law_share(J[:, keep], z0, fold_ids, n, alpha)
        share_lasso, share = share, min(share, share_kept)
    else:
        share_lasso = share
    out = {**base, "share_out_of_sample": share, "share_out_of_sample_lasso": share_lasso, "held_out": held,
           "alpha": alpha, "n_terms": int(keep.size)}
    if share < MIN_SHARE or keep.size == 0:
        return {**out, "status": f"nothing sensible found: the best sparse law over local forms reproduces "
                                 f"{100 * share:.0f} % of the excess residual out of sample (< {100 * MIN_SHARE:.0f} %)",
                "terms": []}
    z_lin = z0 + J[:, keep] @ w[keep]
    out["share_in_sample_linear"] = min(1.0, 1.0 - (float(z_lin @ z_lin) - n) / excess)
    for t in _merge_boxes(terms):
        t["equation"] = t["label"] if t["kind"] == "window" else f"{t['label']}, weight {t['weight']:.4g} {t['unit']}"
        t["share_out_of_sample"] = share
        t["rms_force_N"] = float("nan")
        out.setdefault("terms", []).append(t)
    out["status"] = "proposed"
    return out


def sensor_bases() -> list[dict[str, Any]]:
    """The sensor-side bases on the accelerometer channel itself (sensors.py, sensor-only terms read
    off the nominal simulation): its delay (first order -tau df/dt: the channel's own derivative),
    each axis' scale (the channel itself), each axis reading part of another (misalignment,
    cross-coupling: the other axes)."""
    from mars_lander_sim.diagnose.sensors import CROSS_PAIRS, AccelCrossAxis, AccelDelay, AccelScale, ClockShift
    out = [{"cls": AccelDelay, "x": np.array([AccelDelay.params[0].scale]), "scale": AccelDelay.params[0].scale,
            "label": "accelerometer reads late against the other channels: f(t - tau)", "unit": "s", "param": 0},
           {"cls": ClockShift, "x": np.array([ClockShift.params[0].scale]), "scale": ClockShift.params[0].scale,
            "label": "every channel reads late (the clock offset): y(t - tau)", "unit": "s", "param": 0}]
    for q, p in enumerate(AccelScale.params):
        x = np.zeros(len(AccelScale.params))
        x[q] = p.scale
        out.append({"cls": AccelScale, "x": x, "scale": p.scale, "param": q, "unit": "1",
                    "label": f"accelerometer f_{'xyz'[q]} reads (1 + s) f_{'xyz'[q]}"})
    for q, (i, j) in enumerate(CROSS_PAIRS):
        x = np.zeros(len(CROSS_PAIRS))
        x[q] = AccelCrossAxis.params[q].scale
        out.append({"cls": AccelCrossAxis, "x": x, "scale": AccelCrossAxis.params[q].scale, "param": q, "unit": "1",
                    "label": f"accelerometer f_{'xyz'[i]} reads + m f_{'xyz'[j]} (misalignment)"})
    return out


def propose_sensor(d: Any) -> dict[str, Any]:
    """A sensor-side law for an unexplained recording: the residual regressed on the accelerometer's
    own sensor bases (:func:`sensor_bases`: its delay against the other channels with the clock
    offset, its axes' scales and cross-axis terms; read off the nominal simulation), lasso path,
    sparsity and score by **5 folds of 50 ms time blocks** (a delay, a scale or a misalignment acts
    over the whole record, so time blocks can judge it; holding out a channel could not: most bases
    are zero on every other channel). Regressed and scored on the **mismatching channels** (the
    residual to explain; the whole record's excess is mostly the other channels' noise), the share
    that of their excess over the noise, the kept law scored by itself (``kept_law_share``); and
    the kept law may not make another channel worse in sample by more than 5 sqrt(2 n_c) (a clock
    shift acts on every channel). Proposed at >= lasso.MIN_SHARE."""
    from mars_lander_sim.diagnose.lasso import MIN_SHARE, blocked_lasso

    chan = np.array([c for c, _ in d._zsignals()])
    base: dict[str, Any] = {"space": "sensor: the accelerometer's delay against the other channels, the clock offset, its axes' "
                     "scales and cross-axis terms",
            "note": "lasso path, sparsity and score by 5 folds of 50 ms time blocks over the mismatching channels; "
                    "share = out-of-sample fraction of their excess over the noise"}
    if not np.isin(chan, ("accel", "imu")).any():
        return {**base, "status": "no accelerometer channel", "share_out_of_sample": None, "terms": []}
    flagged = sorted({m.channel for m in getattr(d, "mismatches_", [])}) or sorted(set(chan))
    sel = np.isin(chan, flagged)
    z0 = d._z_nominal[sel]
    n = int(sel.sum())
    excess = float(z0 @ z0) - n
    base["channels"] = flagged
    if excess <= 5.0 * np.sqrt(2.0 * n):
        return {**base, "status": "the mismatching channels' excess is within the noise's own spread",
                "share_out_of_sample": None, "terms": []}
    bases = sensor_bases()
    Jall = np.column_stack(_responses(d, bases))
    J = Jall[sel]
    blocks = d._zblocks()[sel]
    w, z_cv, alpha = blocked_lasso(J, -z0, blocks, n_folds=5, intercept=False, tol=SPARSER * excess)
    share = min(1.0, 1.0 - (float((z0 + z_cv) @ (z0 + z_cv)) - n) / excess)
    sd = J.std(axis=0) * np.abs(w)
    keep = np.flatnonzero(sd > KEEP * sd.max()) if sd.max() > 0 else np.array([], dtype=int)
    share_lasso = share
    if keep.size:
        share = min(share, kept_law_share(J[:, keep], z0, blocks, n, alpha))
    out = {**base, "bases": len(bases), "share_out_of_sample": share, "share_out_of_sample_lasso": share_lasso,
           "held_out": "5 folds of 50 ms time blocks", "alpha": alpha, "n_terms": int(keep.size)}
    worse = []
    if keep.size:  # the kept law on the channels it was not fitted on: no worse than their noise allows
        zf = d._z_nominal + Jall[:, keep] @ w[keep]
        for c in sorted(set(chan) - set(flagged)):
            m = chan == c
            rise = float(zf[m] @ zf[m] - d._z_nominal[m] @ d._z_nominal[m])
            if rise > 5.0 * np.sqrt(2.0 * m.sum()):
                worse.append(c)
    out["worse_elsewhere"] = worse
    if share < MIN_SHARE or keep.size == 0 or worse:
        why = f"makes {', '.join(worse)} worse than their noise allows" if worse and share >= MIN_SHARE else (
            f"reproduces {100 * share:.0f} % of the excess residual out of sample (< {100 * MIN_SHARE:.0f} %)")
        return {**out, "status": f"nothing sensible found: the best sparse sensor-side law {why}", "terms": []}
    # the reported values: the kept terms refitted by least squares (the lasso's weights are shrunk)
    w = np.zeros_like(w)
    w[keep] = np.linalg.lstsq(J[:, keep], -z0, rcond=None)[0]
    z_lin = z0 + J[:, keep] @ w[keep]
    out["share_in_sample_linear"] = min(1.0, 1.0 - (float(z_lin @ z_lin) - n) / excess)
    out["terms"] = [{"kind": "sensor", "label": bases[i]["label"], "unit": bases[i]["unit"], "weight": float(w[i]),
                     "class": bases[i]["cls"].name, "param": bases[i]["param"],
                     "equation": f"{bases[i]['label']}, {'tau' if bases[i]['unit'] == 's' else 's' if bases[i]['cls'].name == 'accel_scale' else 'm'}"
                                 f" = {w[i]:.4g} {bases[i]['unit']}",
                     "share_out_of_sample": share, "rms_force_N": float("nan")} for i in keep]
    out["status"] = "proposed"
    return out
