"""Propose a non-linear sensor law for an unexplained recording: "the sensor is wrong, the lander is
right" (issue 16; docs/diagnose.md "Session 10: sensor-law proposals").

The laws (sensorlaws.py, read off the nominal simulation through the sensor hook): on every flagged
accelerometer axis its saturation clip(f, -c, c), its dead band sign(f) max(|f| - b, 0), its cubic
gain f + k3 f^3 / 50^2 and its asymmetric gain f + a min(f, 0); on every flagged stroke transducer
its saturation min(D, c). Each law has one parameter: the clip level, the dead band and a stroke
clip are searched on a grid relative to the nominal signal's own peak (m/s^2 or m), k3 and a are
linear. Its rival is the same signal's linear scale (1 + s) f (sensors.AccelScale / StrokeScale),
scored the same way. (A law fitted jointly with a free scale is not identified on a stroke's
plateau: (1 + s) min(D, c) is the same for every (1 + s) c there, and the rise held out fails.)

1. *Rule 1, extended (session 9's stroke-sensor rule):* a sensor law changes its own channel only.
   When any OTHER channel's own whitened residual (that channel alone, propose.whitened) exceeds
   its noise by more than its limit per element (``OTHER_LIMIT``: twice the largest of the clean
   development recordings; docs/assumptions.md), nothing is proposed on that channel's law ("a
   physical change?").
2. *Space:* the flagged channels' residual whitened by the detector's covariance (propose.whitened).
3. *Out of sample:* the elements in time order are cut into ``N_SEGMENTS`` contiguous time segments
   each holding an equal part of the whitened excess (z^2 - 1, its positive part), so every segment
   holds a part of the mismatch (a clip's plateau lasts 10-30 ms: 50 ms blocks would hold all of it
   in one); per segment the law (grid value by least squares, s linear) is fitted on the other
   segments and predicts this one. share = 1 - (SS(z0 + r_cv) - n) / (SS(z0) - n), at most 1.
4. *Proposed* when the best law's share >= lasso.MIN_SHARE and what it leaves out of sample is at
   most ``LEFTOVER_RATIO`` of what the linear scale alone leaves (the same folds): a sensor that is
   linear is not proposed as a non-linear law. Its reported value is fitted on the whole record (the
   grid value refined by a parabola through its neighbours).
"""
from __future__ import annotations

from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Time segments of equal excess for the out-of-sample score.
N_SEGMENTS = 5
#: Grid of the clip levels as a fraction of the nominal signal's peak |f| (accelerometer) or D (stroke).
CLIP_FRACTIONS = tuple(float(x) for x in np.linspace(0.30, 0.99, 47))
#: Grid of the dead band as a fraction of the nominal axis' peak |f|.
DEADBAND_FRACTIONS = tuple(float(x) for x in np.geomspace(0.003, 0.2, 31))
#: The law must leave at most this share of what the linear scale alone leaves out of sample.
LEFTOVER_RATIO = 0.5
#: Whitened excess per element of a channel OTHER than the law's own above which it "mismatches by
#: itself" (rule 1): accelerometer and pose as session 9's (propose.OTHER_CHANNEL_EXCESS); strokes:
#: twice the largest of 10 clean development recordings (seeds 88, 89 rec_000/005, 102 and 103
#: rec_000/004/008: 1049 over 8024 elements, seed 102 rec_004; docs/assumptions.md, session 10).
OTHER_LIMIT: dict[str, float] = {"accel": 2.0 * 7281.0 / 3012.0, "pose": 2.0 * 722.0 / 3006.0, "strokes": 2.0 * 1049.0 / 8024.0}


def _labels(kind: str, sig: str) -> tuple[str, str, str]:
    """(law description, parameter symbol, unit) of a law kind on signal sig."""
    return {"clip": (f"{sig} saturates: reads clip({sig}, -c, c)", "c", "m/s^2"),
            "deadband": (f"{sig} has a dead band: reads sign({sig}) max(|{sig}| - b, 0)", "b", "m/s^2"),
            "cubic": (f"{sig} has a cubic gain: reads {sig} + k3 {sig}^3 / (50 m/s^2)^2", "k3", "1"),
            "asym": (f"{sig} reads (1 + a) {sig} for {sig} < 0", "a", "1"),
            "stroke_clip": (f"{sig} saturates at the end of travel: reads min({sig}, c)", "c", "m")}[kind]


def law_specs(d: Any) -> list[dict[str, Any]]:
    """The laws to try: per flagged accelerometer axis clip, dead band, cubic, asymmetric gain; per
    flagged stroke signal its clip. Each {kind, channel, signal, cls, rows (theta rows of the law's
    term: one per grid value, or one at its scale for a linear law), values, scale_row (the linear
    scale's theta row: sensors.AccelScale or StrokeScale)}."""
    from mars_lander_sim.diagnose.profiles import STROKE_SIGNALS
    from mars_lander_sim.diagnose.sensorlaws import (
        AccelAsymLaw, AccelClipLaw, AccelCubicLaw, AccelDeadbandLaw, StrokeClipLaw,
    )
    from mars_lander_sim.diagnose.sensors import AccelScale, StrokeScale

    flagged = sorted({(m.channel, m.signal) for m in getattr(d, "mismatches_", [])})
    pred = getattr(d, "nominal_pred_", {}) or {}
    t_td = float(d.alignment_.t_touch_rec) - float(d.alignment_.offset)
    out: list[dict[str, Any]] = []
    for ch, sig in flagged:
        if ch in ("accel", "imu") and sig in ("f_x", "f_y", "f_z") and ch in pred:
            ax = "xyz".index(sig[-1])
            t, v = pred[ch]
            v = np.asarray(v, dtype=float).reshape(len(t), -1)[:, -3 + ax]
            peak = float(np.abs(v[np.asarray(t) >= t_td - 0.01]).max()) if v.size else 0.0
            if not peak > 0:
                continue
            srow = np.zeros(3)
            srow[ax] = AccelScale.params[ax].scale
            base = {"channel": ch, "signal": sig, "index": ax, "scale_row": (AccelScale, srow), "peak": peak}
            out.append({**base, "kind": "clip", "cls": AccelClipLaw, "values": [f * peak for f in CLIP_FRACTIONS],
                        "rows": [np.array([f * peak, ax]) for f in CLIP_FRACTIONS]})
            out.append({**base, "kind": "deadband", "cls": AccelDeadbandLaw, "values": [f * peak for f in DEADBAND_FRACTIONS],
                        "rows": [np.array([f * peak, ax]) for f in DEADBAND_FRACTIONS]})
            for kind, cls in (("cubic", AccelCubicLaw), ("asym", AccelAsymLaw)):
                sc = cls.params[0].scale
                out.append({**base, "kind": kind, "cls": cls, "values": None, "linear_scale": sc, "rows": [np.array([sc, ax])]})
        elif ch == "strokes" and sig in STROKE_SIGNALS and ch in pred:
            j = STROKE_SIGNALS.index(sig)
            t, v = pred[ch]
            v = np.asarray(v, dtype=float).reshape(len(t), -1)[:, j]
            peak = float(v.max()) if v.size else 0.0
            if not peak > 0:
                continue
            srow = np.zeros(8)
            srow[j] = StrokeScale.params[j].scale
            out.append({"channel": ch, "signal": sig, "index": j, "scale_row": (StrokeScale, srow), "peak": peak,
                        "kind": "stroke_clip", "cls": StrokeClipLaw, "values": [f * peak for f in CLIP_FRACTIONS],
                        "rows": [np.array([f * peak, j + 1]) for f in CLIP_FRACTIONS]})
    return out


def _hook_columns(d: Any, cls: type, rows: list[FloatArray]) -> FloatArray:
    """Response columns z(row) - z_nominal (n, len(rows)) of a sensor-only class, one batch."""
    from mars_lander_sim.diagnose.propose import _responses

    return np.column_stack(_responses(d, [{"cls": cls, "x": r, "scale": 1.0} for r in rows]))


def equal_excess_segments(t: FloatArray, z: FloatArray, k: int = N_SEGMENTS) -> FloatArray:
    """Segment index 0..k-1 of every element: contiguous in time t (s), each holding 1/k of the
    positive excess max(z^2 - 1, 0) (z whitened, noise units)."""
    order = np.argsort(t, kind="stable")
    e = np.maximum(z[order] ** 2 - 1.0, 0.0)
    c = np.cumsum(e)
    seg = np.minimum((k * c / max(float(c[-1]), 1e-300)).astype(int), k - 1) if c[-1] > 0 else np.zeros(len(t), dtype=int)
    out = np.empty(len(t), dtype=float)
    out[order] = seg
    return out


def _fit(z0: FloatArray, G: FloatArray, m: Any) -> tuple[int, FloatArray]:
    """Over the elements m: the grid column g of G (n, q) minimising SS(z0 + G[:, g]) (the law at
    its grid value exactly); (g, the SS per grid value)."""
    ss = ((z0[m][:, None] + G[m]) ** 2).sum(axis=0)
    return int(np.argmin(ss)), ss


def score_law(z0: FloatArray, G: FloatArray | None, L: FloatArray | None, seg: FloatArray) -> dict[str, Any]:
    """The out-of-sample share of one law (module docstring, step 3) and its whole-record fit.

    z0 (n,) the whitened residual; either G (n, q) the law's columns at its q grid values (a shape
    law: the grid value is its parameter) or L (n,) its column per unit weight (a linear law, the
    weight by least squares). Returns share, share_in_sample and the grid index g (with ss, the
    whole record's SS per grid value) or the weight."""
    n = z0.size
    excess = float(z0 @ z0) - n
    pred = np.zeros(n)
    for f in np.unique(seg):
        te, tr = seg == f, seg != f
        if G is not None:
            pred[te] = G[te, _fit(z0, G, tr)[0]]
        else:
            a = float(L[tr] @ L[tr])  # type: ignore[index]
            pred[te] = (-(L[tr] @ z0[tr]) / a if a > 0 else 0.0) * L[te]  # type: ignore[index]
    r = z0 + pred
    out: dict[str, Any] = {"share": min(1.0, 1.0 - (float(r @ r) - n) / excess)}
    if G is not None:
        g, ss = _fit(z0, G, np.ones(n, dtype=bool))
        out.update(g=g, ss_grid=ss, ss=float(ss[g]))
    else:
        a = float(L @ L)  # type: ignore[operator]
        w = -(L @ z0) / a if a > 0 else 0.0  # type: ignore[operator]
        rr = z0 + w * L  # type: ignore[operator]
        out.update(weight=float(w), ss=float(rr @ rr))
    out["share_in_sample"] = min(1.0, 1.0 - (out["ss"] - n) / excess)
    return out


def _refine(values: list[float], ss: FloatArray, g: int) -> float:
    """The grid value refined by a parabola through g and its neighbours (ss per grid value)."""
    if 0 < g < len(values) - 1:
        y0, y1, y2 = ss[g - 1:g + 2]
        den = y0 - 2.0 * y1 + y2
        if den > 0:
            h = values[g] - values[g - 1]
            return float(values[g] + 0.5 * h * (y0 - y2) / den)
    return float(values[g])


def other_channels(d: Any, law_channel: str) -> tuple[dict[str, float], dict[str, tuple[float, float]]]:
    """Rule 1: every channel other than ``law_channel``, its own whitened excess over its noise and,
    for those above ``OTHER_LIMIT`` per element (else 5 sqrt(2 n_c)), (excess, limit)."""
    from mars_lander_sim.diagnose.propose import whitened

    chan = np.array([c for c, _ in d._zsignals()])
    excess, over = {}, {}
    for c in sorted(set(chan) - {law_channel}):
        m = chan == c
        n_c = int(m.sum())
        zc = whitened(d, m, d._z_nominal[m], np.zeros((n_c, 0)))[0]
        ex = float(zc @ zc) - n_c
        lim = OTHER_LIMIT[c] * n_c if c in OTHER_LIMIT else 5.0 * np.sqrt(2.0 * n_c)
        excess[c] = ex
        if ex > lim:
            over[c] = (ex, lim)
    return excess, over


def _law_columns(d: Any, sel: Any, sp: dict[str, Any],
                 columns: Callable[[Any, type, list[FloatArray]], FloatArray]) -> tuple[FloatArray, Any]:
    """A law's whitened columns over the elements sel, the linear scale's last: (n, q + 1) for a
    shape law at its q grid values, (n, 2) for a linear law (its column per unit weight first)."""
    from mars_lander_sim.diagnose.propose import whitened

    scls, srow = sp["scale_row"]
    s_col = columns(d, scls, [srow])[:, 0] / float(srow[sp["index"]])
    if sp["values"] is None:
        C = columns(d, sp["cls"], sp["rows"])[:, :1] / float(sp["linear_scale"])
    else:
        C = columns(d, sp["cls"], list(sp["rows"]))
    n = int(np.asarray(sel).sum())
    return whitened(d, sel, d._z_nominal[sel], np.column_stack([C[sel], s_col[sel]]))[1], n


def law_fits(d: Any, columns: Callable[[Any, type, list[FloatArray]], FloatArray] = _hook_columns) -> list[dict[str, Any]]:
    """Every law of :func:`law_specs` fitted on the whole record in the flagged channels' whitened
    residual: {kind, channel, signal, value, ss (its whitened sum of squares)}."""
    from mars_lander_sim.diagnose.propose import whitened

    chan = np.array([c for c, _ in d._zsignals()])
    sel = np.isin(chan, sorted({m.channel for m in getattr(d, "mismatches_", [])}))
    z0 = whitened(d, sel, d._z_nominal[sel], np.zeros((int(sel.sum()), 0)))[0]
    out = []
    for sp in law_specs(d):
        W, _ = _law_columns(d, sel, sp, columns)
        if sp["values"] is None:
            L = W[:, 0]
            a = float(L @ L)
            w = -float(L @ z0) / a if a > 0 else 0.0
            zl, value = z0 + w * L, w
        else:
            g, ss = _fit(z0, W[:, :-1], np.ones(z0.size, dtype=bool))
            zl, value = z0 + W[:, g], _refine(sp["values"], ss, g)
        out.append({"kind": sp["kind"], "channel": sp["channel"], "signal": sp["signal"], "value": value, "ss": float(zl @ zl)})
    return out


def propose_sensor_law(d: Any, columns: Callable[[Any, type, list[FloatArray]], FloatArray] = _hook_columns) -> dict[str, Any]:
    """The sensor-law proposal of an unexplained recording (module docstring). ``columns`` gives the
    response columns of a sensor-only class at theta rows (default: the sensor hook on the nominal)."""
    from mars_lander_sim.diagnose.lasso import MIN_SHARE
    from mars_lander_sim.diagnose.propose import whitened
    from mars_lander_sim.diagnose.zvector import ztimes

    base: dict[str, Any] = {"space": "sensor law: one flagged signal's saturation, dead band, cubic or asymmetric gain "
                                     "(with its linear scale), the lander as modelled",
                            "note": f"each law fitted on {N_SEGMENTS - 1} of {N_SEGMENTS} contiguous time segments of equal "
                                    "excess, scored on the fifth; share = out-of-sample fraction of the flagged channels' "
                                    "whitened excess over the noise"}
    specs = law_specs(d)
    if not specs:
        return {**base, "status": "no flagged accelerometer axis or stroke signal", "share_out_of_sample": None, "terms": []}
    chan = np.array([c for c, _ in d._zsignals()])
    flagged = sorted({m.channel for m in getattr(d, "mismatches_", [])})
    sel = np.isin(chan, flagged)
    n = int(sel.sum())
    z0 = whitened(d, sel, d._z_nominal[sel], np.zeros((n, 0)))[0]
    excess = float(z0 @ z0) - n
    base["channels"] = flagged
    if excess <= 5.0 * np.sqrt(2.0 * n):
        return {**base, "status": "the flagged channels' excess is within the noise's own spread",
                "share_out_of_sample": None, "terms": []}
    seg = equal_excess_segments(ztimes(d)[sel], z0)
    ruled: dict[str, Any] = {}
    laws: list[dict[str, Any]] = []
    for sp in specs:
        if sp["channel"] not in ruled:
            ex, over = other_channels(d, sp["channel"])
            ruled[sp["channel"]] = {"excess_other_channels": ex, "by_itself": over}
        if ruled[sp["channel"]]["by_itself"]:
            continue
        W, _ = _law_columns(d, sel, sp, columns)
        if sp["values"] is None:
            r = score_law(z0, None, W[:, 0], seg)
            value = r["weight"]
        else:
            r = score_law(z0, W[:, :-1], None, seg)
            value = _refine(sp["values"], r["ss_grid"], r["g"])
        lin = score_law(z0, None, W[:, -1], seg)  # the linear scale alone, the same folds
        desc, sym, unit = _labels(sp["kind"], sp["signal"])
        laws.append({"kind": sp["kind"], "channel": sp["channel"], "signal": sp["signal"], "value": value, "symbol": sym,
                     "unit": unit, "share_out_of_sample": r["share"], "share_in_sample": r["share_in_sample"],
                     "share_linear_scale": lin["share"], "linear_scale_s": lin["weight"], "label": desc,
                     "nominal_peak": sp["peak"]})
    out = {**base, "laws": [{k: v for k, v in law.items() if k != "label"} for law in laws],
           "rule1": {c: {"excess_other_channels": v["excess_other_channels"],
                         "by_itself": {k: list(x) for k, x in v["by_itself"].items()}} for c, v in ruled.items()}}
    if not laws:
        what = "; ".join(", ".join(f"the {c} (whitened excess {ex:.0f} over its noise, > {lim:.0f})"
                                   for c, (ex, lim) in v["by_itself"].items()) for v in ruled.values())
        return {**out, "status": f"nothing sensible found: {what} mismatch by themselves: a law of one sensor "
                                 "cannot move them (a physical change?)", "share_out_of_sample": None, "terms": []}
    best = max(laws, key=lambda x: x["share_out_of_sample"])
    out["share_out_of_sample"] = best["share_out_of_sample"]
    out["share_linear_scale"] = best["share_linear_scale"]
    left, left_lin = 1.0 - best["share_out_of_sample"], 1.0 - best["share_linear_scale"]
    if best["share_out_of_sample"] < MIN_SHARE or left > LEFTOVER_RATIO * left_lin:
        why = (f"reproduces {100 * best['share_out_of_sample']:.0f} % of the excess out of sample (< {100 * MIN_SHARE:.0f} %)"
               if best["share_out_of_sample"] < MIN_SHARE else
               f"leaves more than {100 * LEFTOVER_RATIO:.0f} % of what the linear scale alone leaves out of sample "
               f"({100 * left:.1f} % against {100 * left_lin:.1f} % of the excess)")
        return {**out, "status": f"nothing sensible found: the best sensor law ({best['kind']} of {best['signal']}) {why}",
                "terms": []}
    unit = best["unit"]
    val = f"{best['value']:.4g} {unit}" if unit != "1" else f"{best['value']:.4g}"
    sensor = "accelerometer" if best["channel"] in ("accel", "imu") else "stroke transducer"
    out["terms"] = [{"kind": "sensor law", "law": best["kind"], "channel": best["channel"], "signal": best["signal"],
                     "value": best["value"], "unit": unit,
                     "label": f"{sensor} {best['label']}",
                     "equation": f"{sensor} {best['label']}, {best['symbol']} = {val}",
                     "share_out_of_sample": best["share_out_of_sample"], "rms_force_N": float("nan")}]
    out["status"] = "proposed"
    return out
