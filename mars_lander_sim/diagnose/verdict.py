"""The verdict of a fitted Diagnoser as data: the RMS table and the strict-JSON dictionary.

Strict JSON (RFC 8259): NaN and infinities become null; ``params`` and ``param_std`` are in
every verdict (empty unless a term is named); ``alternatives`` lists only refined candidates;
``window_s`` runs from the earliest onset to the latest end of the mismatching signals;
``ambiguous`` lists the terms (with their fits) when the verdict is "ambiguous".
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from mars_lander_sim.diagnose import align as al
from mars_lander_sim.diagnose.locate import legs_involved


def strict_json(obj: Any) -> Any:
    """A copy of obj that strict JSON takes: NaN and +-inf become None, numpy scalars floats."""
    if isinstance(obj, dict):
        return {str(k): strict_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict_json(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(float(obj)) else None
    if isinstance(obj, np.ndarray):
        return strict_json(obj.tolist())
    return obj


def rms_table(d: Any) -> list[dict[str, Any]]:
    """Per signal: RMS residual (signal units) before and after, over the mismatch window."""
    rows = []
    if d.window_ is None:
        t0, t1 = d.alignment_.t_touch_rec, np.inf
    else:
        t0, t1 = d.window_
    for name, r in d.residuals_before_.items():
        t = d.recording_.channels[name].t
        w = (t >= t0) & (t <= t1)
        ra = None if d.residuals_after_ is None else d.residuals_after_[name]
        for j, sname in enumerate(d.recording_.profile.channels[name].signals):
            before = float(np.sqrt(np.nanmean(r[w, j] ** 2))) if w.any() else float("nan")
            after = None if ra is None or not w.any() else float(np.sqrt(np.nanmean(ra[w, j] ** 2)))
            flagged = any(m.channel == name and m.signal == sname for m in d.mismatches_)
            rows.append({"channel": name, "signal": sname, "unit": d.recording_.profile.channels[name].units[j],
                         "noise": float(d.alignment_.sigma[name][j]), "rms_before": before,
                         "rms_after": after, "mismatch": flagged})
    return rows

def residual_reduction(d: Any) -> float | None:
    """Median over the mismatching signals of 1 - RMS_after / RMS_before (None if not fitted)."""
    if d.residuals_after_ is None:
        return None
    red = [1 - r["rms_after"] / r["rms_before"] for r in d.rms_table() if r["mismatch"] and r["rms_before"] > 0]
    return float(np.median(red)) if red else None


def late_onset_public(lo: dict[str, Any] | None) -> dict[str, Any] | None:
    """``d.late_onset_`` (lateonset.refine) for the verdict JSON: its summary, without the coarse pass."""
    if lo is None:
        return None
    return {k: v for k, v in lo.items() if k != "coarse"}


def to_dict(d: Any) -> dict[str, Any]:
    """The machine-readable verdict (``diagnose --json``)."""
    t_td = d.alignment_.t_touch_rec
    out: dict[str, Any] = {
        "recording": d.recording_.source, "profile": d.recording_.profile.name,
        "verdict": d.verdict_ if d.verdict_ != "named" else d.best_["name"],
        "named": d.best_["name"] if d.verdict_ == "named" else None,
        "alignment": al.summary(d.alignment_), "conditions": d.conditions_,
        "onset_s": d.onset_, "onset_after_touchdown_s": None if d.onset_ is None else d.onset_ - t_td,
        "onset_located_s": d.onset_located_, "onset_term_s": d.onset_term_,
        "window_s": d.window_, "legs": getattr(d, "legs_", None) or legs_involved(d.mismatches_),
        "mismatches": [m.as_dict(t_td) for m in d.mismatches_],
        "uncorroborated": [m.as_dict(t_td) for m in getattr(d, "weak_mismatches_", [])],
        "chi2_nominal": d.chi2_nominal_, "n_residuals": d.n_resid_,
        "ranking": [{k: v for k, v in r.items() if k != "equation"} for r in d.ranking_],
        "residuals": d.rms_table(), "residual_reduction": d.residual_reduction(),
        "sparse_proposal": d.sparse_, "alternatives": d.alternatives_,
        "params": {}, "param_std": {}, "explained_ratio": None, "best_candidate": None,
        "acceptance": d.acceptance_, "onset_kind": d.onset_kind_,
        # the late change's onset fitted with the model's response (lateonset.py, unexplained verdicts):
        # its model, shape, |Z|, the 68 % interval of the 5 % point and whether it was taken
        "onset_late": late_onset_public(getattr(d, "late_onset_", None)),
        # why the verdict (decide.reason): what the best candidate explains, or which check it failed
        "reason": getattr(d, "reason_", None),
        "force_scan": getattr(d, "force_scan_", None),
        # the conditions' ensemble against its single-axis pairs (chaosfloor.py, session 19): the recording-clock
        # time from which the draws depart in directions the pairs do not predict (null: never within the record),
        # and the floor added to the noise from then on (0 while the floor is off). Not specific to chaos yet:
        # level landings get one in the crush too (docs/diagnose.md "Chaotic landings, session 19")
        "predictability": getattr(d, "predictability_", None),
        # the sensor-local glitch scan (sensorscan.py, session 17): the strongest one-signal glitch, its score
        # against the clean floor and, when detected, whether a body wrench over its window explains it
        "sensor_scan": getattr(d, "sensor_scan_", None),
        # an unexplained verdict's pad-local leg and onset (padlocal.refine, session 15): the pad scan's evidence
        "pad_local": getattr(d, "pad_local_", None),
        # an unexplained verdict's ground-normal pad evidence (padnormal.refine, session 18): per model its q, the best
        # pad, its margin over the CoM / moment / other pads and whether it took the leg order and onset
        "pad_normal": getattr(d, "pad_normal_", None),
        # the near rivals under the detector's joint covariance (decide.joint_order): their joint
        # chi^2 and whether the diagonal best was moved behind the joint one
        "joint_order": getattr(d, "joint_order_", None),
        # verdict "ambiguous": the near-degenerate terms the recording cannot tell apart out of
        # sample (acceptance.separation), each with its fit; none of them is named
        "ambiguous": [{"name": r["name"], "params": r["params"], "param_std": r["param_std"]}
                      for nm in getattr(d, "ambiguous_", []) for r in d.ranking_ if r["name"] == nm],
    }
    if d.best_ is not None:
        out["best_candidate"] = d.best_["name"]
        out["explained_ratio"] = d.explained_ratio_
        if d.verdict_ == "named":
            out["params"] = d.best_["params"]
            out["param_std"] = d.best_["param_std"]
    return strict_json(out)
