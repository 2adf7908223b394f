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
BoolArray = NDArray[np.bool_]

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
    chan = np.array([c for c, _ in d._zsignals()])
    base: dict[str, Any] = {"space": "sensor: the accelerometer's delay against the other channels, the clock offset, its axes' "
                     "scales and cross-axis terms",
            "note": "lasso path, sparsity and score by 5 folds of 50 ms time blocks over the mismatching channels; "
                    "share = out-of-sample fraction of their excess over the noise"}
    if not np.isin(chan, ("accel", "imu")).any():
        return {**base, "status": "no accelerometer channel", "share_out_of_sample": None, "terms": []}
    bases = sensor_bases()
    return sensor_law(d, bases, lambda: np.column_stack(_responses(d, bases)), base)


def noise_ratio(d: Any) -> FloatArray:
    """Per element of the residual vector (zvector order) sqrt(noise^2 + sigma_model^2) / noise: z
    times it is the residual in units of the sensor noise alone (zvector.zvec's normalisation)."""
    rec, t0 = d.recording_, d.alignment_.t_touch_rec - 0.01
    sm = d.sigma_model_
    parts = []
    for name in sorted(d.residuals_before_):
        w = rec.channels[name].t >= t0
        sig = np.asarray(d.alignment_.sigma[name], dtype=float)
        sd = np.sqrt(sig ** 2 + (sm[name][w] ** 2 if name in sm else 0.0)) * np.ones((int(w.sum()), sig.size))
        parts.append((sd / np.where(sig > 0, sig, 1.0)).ravel())  # (a noiseless signal: no scaling)
    return np.concatenate(parts)


def whitened(d: Any, sel: BoolArray, z: FloatArray, J: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(z, J) over the elements ``sel`` whitened by the residual's covariance where the model is right,
    Sigma = D + U U^T (D the white sensor noise, U the model's own correlated uncertainty: the touchdown
    conditions, the step, the clock; zvector.zbasis, the detector's covariance, detect.py):
    x -> Sigma^-1/2 x in noise units, Sigma^-1/2 = D^-1/2 (I + Q ((1 + S^2)^-1/2 - 1) Q^T) with
    Q S the thin SVD of D^-1/2 U. Under the model the whitened noise is N(0, I): its expected sum of
    squares is the number of elements. (z normalised by sqrt(noise^2 + sigma_model^2) alone counts
    the model's uncertainty as noise: a stroke lag's 1.5 mm over ~10 ms against sigma_model 0.3 mm
    left the stroke channel's sum of squares below its count, seed 88 rec_002.)"""
    import hashlib

    key = hashlib.sha1(np.packbits(sel).tobytes() + np.asarray(d._z_nominal).tobytes()).hexdigest()
    ops = d.__dict__.setdefault("_whiten_ops", {})
    cached = ops.get(key)
    if cached is None:  # (r, Q, f) once per fitted recording and selection
        r = noise_ratio(d)[sel]
        U = d._zbasis()[sel] * r[:, None]
        if U.size:  # Q S from the eigenvectors of U^T U (m x m; an SVD of the n x m U took 4.5 s)
            S2, V = np.linalg.eigh(U.T @ U)
            ok = S2 > 1e-12 * max(float(S2.max()), 1e-300)
            Q = (U @ V[:, ok]) / np.sqrt(S2[ok])
            f = 1.0 / np.sqrt(1.0 + S2[ok]) - 1.0
        else:
            Q, f = np.zeros((int(sel.sum()), 0)), np.zeros(0)
        cached = ops[key] = (r, Q, f)
    r, Q, f = cached
    zn, Jn = z * r, J * r[:, None]
    return zn + Q @ (f * (Q.T @ zn)), Jn + Q @ (f[:, None] * (Q.T @ Jn))


def sensor_law(d: Any, bases: list[dict[str, Any]], columns: Any, base: dict[str, Any],
               whiten: bool = False) -> dict[str, Any]:
    """The sensor-side lasso law of :func:`propose_sensor` and :func:`propose_stroke_sensor` over
    ``bases`` (their response columns (n, p) over the whole residual vector from ``columns()``),
    fitted and scored on the mismatching channels; ``whiten``: in the whitened residual
    (:func:`whitened`), else in z (noise and model uncertainty per element)."""
    from mars_lander_sim.diagnose.lasso import MIN_SHARE, blocked_lasso

    chan = np.array([c for c, _ in d._zsignals()])
    flagged = sorted({m.channel for m in getattr(d, "mismatches_", [])}) or sorted(set(chan))
    sel = np.isin(chan, flagged)
    base = {**base, "channels": flagged}
    Jall = None
    if whiten:
        Jall = columns()
        z0, J = whitened(d, sel, d._z_nominal[sel], Jall[sel])
    else:
        z0 = d._z_nominal[sel]
    n = int(sel.sum())
    excess = float(z0 @ z0) - n
    if excess <= 5.0 * np.sqrt(2.0 * n):
        return {**base, "status": "the mismatching channels' excess is within the noise's own spread",
                "share_out_of_sample": None, "terms": []}
    if Jall is None:
        Jall = columns()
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
                     **{k: bases[i][k] for k in ("strut", "leg", "t_s_after_touchdown", "lag_tau_s") if k in bases[i]},
                     "equation": f"{bases[i]['label']}, {bases[i].get('symbol', _symbol(bases[i]))} = {w[i]:.4g} {bases[i]['unit']}",
                     "share_out_of_sample": share, "rms_force_N": float("nan")} for i in keep]
    out["status"] = "proposed"
    return out


def _symbol(b: dict[str, Any]) -> str:
    """The accelerometer bases' parameter symbol (tau, s or m)."""
    return "tau" if b["unit"] == "s" else "s" if b["cls"].name == "accel_scale" else "m"


#: Step times of the stroke offset-step bases (s after touchdown): every STEP_DT_S from touchdown
#: to STEP_END_S before the record's end.
STEP_DT_S = 0.01
STEP_END_S = 0.05


#: Whitened excess per element (each channel alone, :func:`whitened`) above which a channel other than
#: the strokes "mismatches by itself" and rules out a stroke-transducer law: twice the largest of 9
#: clean development recordings (seeds 88, 89 rec_000/005, session 8's 80 rec_000/005/010, 81 and 82
#: rec_000: accelerometer 7281 / 3012 elements, pose 722 / 3006; docs/diagnose.md, session 9). Any
#: other channel: 5 sqrt(2 n_c), the spread of a chi^2 of n_c.
OTHER_CHANNEL_EXCESS = {"accel": 2.0 * 7281.0 / 3012.0, "pose": 2.0 * 722.0 / 3006.0}

#: First-order lag time constants tried per flagged strut (s; :func:`lag_taus`), geometric.
LAG_GRID_S = tuple(float(x) for x in np.geomspace(0.0005, 0.016, 11))


def lag_taus(d: Any, struts: list[int], sel: BoolArray) -> dict[int, float]:
    """Per strut of ``struts`` (1-8) the time constant tau (s) of the first-order lag
    (sensors.StrokeLag, the exact filter) whose response alone best removes the whitened residual
    over the elements ``sel`` (:func:`whitened`): least sum of squares over ``LAG_GRID_S``, refined by
    a parabola in log tau through the best grid point and its neighbours. (The lag's response is
    not linear in tau once tau is comparable with the stroke's rise: with the first-order basis
    -tau dD/dt alone seed 88 rec_002's 4.9 ms lag came out 2.4 ms plus four offset steps.) One
    sensor-hook evaluation per grid value: a strut's lag changes that strut's signal only."""
    from mars_lander_sim.diagnose.profiles import STROKE_SIGNALS
    from mars_lander_sim.diagnose.sensors import StrokeLag

    if not struts:
        return {}
    sig = np.array([f"{c}/{s}" for c, s in d._zsignals()])
    masks = [sig == f"strokes/{STROKE_SIGNALS[j - 1]}" for j in struts]
    ss = np.zeros((len(LAG_GRID_S), len(struts)))
    z0 = d._z_nominal
    for g, tau in enumerate(LAG_GRID_S):
        x = np.zeros(8)
        x[np.asarray(struts) - 1] = tau
        col = _responses(d, [{"cls": StrokeLag, "x": x, "scale": 1.0}])[0]
        C = np.column_stack([col * m for m in masks])
        zw, Cw = whitened(d, sel, z0[sel], C[sel])
        ss[g] = ((zw[:, None] + Cw) ** 2).sum(axis=0)
    out = {}
    lg = np.log(LAG_GRID_S)
    for q, j in enumerate(struts):
        b = int(np.argmin(ss[:, q]))
        tau = LAG_GRID_S[b]
        if 0 < b < len(LAG_GRID_S) - 1:
            y0, y1, y2 = ss[b - 1:b + 2, q]
            den = y0 - 2.0 * y1 + y2
            if den > 0:
                h = lg[b] - lg[b - 1]
                tau = float(np.exp(lg[b] + 0.5 * h * (y0 - y2) / den))
        out[j] = tau
    return out


def stroke_sensor_bases(step_struts: list[int], t_steps: FloatArray,
                        lag_tau: dict[int, float] | None = None) -> list[dict[str, Any]]:
    """The stroke transducers' sensor-side bases (sensors.py; read off the nominal simulation): per
    strut j = 1-8 its gain (StrokeScale: s D_j) and its lag (for a strut of ``lag_tau`` the exact
    first-order lag at its tau, StrokeLag, weight a tau: a = 1 is that lag; otherwise StrokeDelay, to
    first order -tau dD_j/dt), and for the struts ``step_struts`` an offset step b at each time of
    ``t_steps`` (s after touchdown; StrokeStep, its column derived from the step at touchdown,
    :func:`stroke_columns`)."""
    from mars_lander_sim.diagnose.sensors import StrokeDelay, StrokeLag, StrokeScale, StrokeStep
    lag_tau = lag_tau or {}
    out: list[dict[str, Any]] = []
    for j in range(1, 9):
        leg, k = (j - 1) // 2 + 1, (j - 1) % 2 + 1
        x = np.zeros(8)
        x[j - 1] = StrokeScale.params[j - 1].scale
        out.append({"cls": StrokeScale, "x": x, "scale": StrokeScale.params[j - 1].scale, "param": j - 1, "unit": "1",
                    "symbol": "s", "strut": j, "leg": leg, "label": f"stroke transducer {leg}_{k} reads (1 + s) D_{leg}_{k} (gain)"})
        x = np.zeros(8)
        if j in lag_tau:
            x[j - 1] = tau = lag_tau[j]
            out.append({"cls": StrokeLag, "x": x, "scale": tau, "param": j - 1, "unit": "s", "symbol": "a tau",
                        "strut": j, "leg": leg, "lag_tau_s": tau,
                        "label": f"stroke transducer {leg}_{k} reads D_{leg}_{k} through a first-order lag "
                                 f"tau dy/dt + y = D, tau = {1e3 * tau:.2f} ms (response x a)"})
        else:
            x[j - 1] = StrokeDelay.params[j - 1].scale
            out.append({"cls": StrokeDelay, "x": x, "scale": StrokeDelay.params[j - 1].scale, "param": j - 1,
                        "unit": "s", "symbol": "tau", "strut": j, "leg": leg,
                        "label": f"stroke transducer {leg}_{k} reads D_{leg}_{k}(t - tau) (lag, first order)"})
    for j in step_struts:
        leg, k = (j - 1) // 2 + 1, (j - 1) % 2 + 1
        x = np.zeros(len(StrokeStep.params))
        x[j - 1] = StrokeStep.params[j - 1].scale
        for t_s in t_steps:
            out.append({"cls": StrokeStep, "x": x, "scale": StrokeStep.params[j - 1].scale, "param": j - 1,
                        "unit": "m", "symbol": "b", "strut": j, "leg": leg, "t_s_after_touchdown": float(t_s),
                        "label": f"stroke transducer {leg}_{k} reads D + b from {1e3 * t_s:.0f} ms after touchdown (offset step)"})
    return out


def stroke_columns(d: Any, bases: list[dict[str, Any]]) -> FloatArray:
    """Response columns (n, p) of :func:`stroke_sensor_bases`: the gains and lags by the sensor hook on
    the nominal simulation; each strut's offset steps from its step at touchdown, zeroed on the
    residual's elements before touchdown + t_s (the step's column is b / sd on that strut's
    elements from then on: exact up to the sim grid's interpolation at the edge)."""
    from mars_lander_sim.diagnose.zvector import ztimes

    direct = [i for i, b in enumerate(bases) if "t_s_after_touchdown" not in b]
    steps = [i for i, b in enumerate(bases) if "t_s_after_touchdown" in b]
    first: dict[int, int] = {}
    for i in steps:
        first.setdefault(bases[i]["strut"], i)
    hooked = direct + list(first.values())
    cols = dict(zip(hooked, _responses(d, [bases[i] for i in hooked])))
    if steps:
        t_after = ztimes(d) - d.alignment_.t_touch_rec
        for i in steps:
            cols[i] = cols[first[bases[i]["strut"]]] * (t_after >= bases[i]["t_s_after_touchdown"] - 1e-9)
    return np.column_stack([cols[i] for i in range(len(bases))])


def propose_stroke_sensor(d: Any) -> dict[str, Any]:
    """A sensor-side law on the stroke transducers for an unexplained recording (the lander is right,
    the stroke reading is not). A stroke transducer moves no other channel: when another mismatching
    channel's own whitened residual (that channel alone, :func:`whitened`) exceeds its noise by more
    than ``OTHER_CHANNEL_EXCESS`` per element, nothing is proposed (a physical change moves the
    accelerometer and the pose too).
    Otherwise the whitened residual of the mismatching channels (:func:`whitened`) is regressed on
    :func:`stroke_sensor_bases`: every strut's gain and first-order lag; on the two struts of the
    leading leg (locate.legs_involved) the exact first-order lag at its fitted tau (:func:`lag_taus`)
    and an offset step every STEP_DT_S; lasso path, sparsity and score by 5 folds of 50 ms time blocks
    (``sensor_law``: the share of the mismatching channels' excess over the noise reproduced out of
    sample, the kept law by itself)."""
    from mars_lander_sim.diagnose.locate import legs_involved

    chan = np.array([c for c, _ in d._zsignals()])
    base: dict[str, Any] = {"space": "stroke sensor: per strut its transducer's gain, lag and offset steps",
                            "note": "lasso path, sparsity and score by 5 folds of 50 ms time blocks over the mismatching "
                                    "channels; share = out-of-sample fraction of their excess over the noise"}
    if "strokes" not in chan:
        return {**base, "status": "no stroke channel", "share_out_of_sample": None, "terms": []}
    chans = sorted({m.channel for m in getattr(d, "mismatches_", [])}) or sorted(set(chan))
    if "strokes" not in chans:
        return {**base, "status": "the strokes do not mismatch", "share_out_of_sample": None, "terms": []}
    by_itself, excess_other = {}, {}
    for c in chans:  # a stroke transducer cannot move another channel: one that mismatches by itself rules it out
        if c == "strokes":
            continue
        m = chan == c
        n_c = int(m.sum())
        zc = whitened(d, m, d._z_nominal[m], np.zeros((n_c, 0)))[0]
        ex = float(zc @ zc) - n_c
        lim = OTHER_CHANNEL_EXCESS[c] * n_c if c in OTHER_CHANNEL_EXCESS else 5.0 * np.sqrt(2.0 * n_c)
        excess_other[c] = ex
        if ex > lim:
            by_itself[c] = (ex, lim)
    base["excess_other_channels"] = excess_other
    if by_itself:
        return {**base, "channels": chans, "share_out_of_sample": None, "terms": [],
                "status": "nothing sensible found: the " + ", ".join(f"{c} (whitened excess {ex:.0f} over its noise, "
                          f"> {lim:.0f})" for c, (ex, lim) in by_itself.items())
                          + " mismatch by themselves: a stroke transducer cannot move them (a physical change?)"}
    legs = [leg for leg in legs_involved(d.mismatches_) if 1 <= leg <= 4][:1]
    local = [2 * leg - 1 for leg in legs] + [2 * leg for leg in legs]
    t_after = d.recording_.channels["strokes"].t[-1] - d.alignment_.t_touch_rec
    t_steps = np.arange(0.0, max(t_after - STEP_END_S, 0.0) + 1e-9, STEP_DT_S)
    taus = lag_taus(d, local, np.isin(chan, chans))
    bases = stroke_sensor_bases(local, t_steps, taus)
    out = sensor_law(d, bases, lambda: stroke_columns(d, bases), base, whiten=True)
    return {**out, "step_struts": local}


