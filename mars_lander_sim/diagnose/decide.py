"""The decision of a fitted Diagnoser: is the best candidate named, and can it be told from its rivals?

``decide(d)`` runs after the candidates are fitted and ranked (fitting.py, ``_fit_candidates``):
the final stage of the leading fits (configfit.refine: polish, exact config forms), the near
rivals re-ordered under the detector's joint covariance (``joint_order``, session 9), the best
candidate's re-simulation, the explained share of the mismatch (``explain_ratio``, the window
score left), the acceptance (acceptance.py: every signal, the channel hold-out, the rival local
forms), the state hold-out of a strut term (stateholdout.py), a sensor law's linearity
(levelsplit.py), no parameter held at the edge of its range (bounds.py), the near alternatives (separated out of
sample, else ``ambiguous``), the onset and, when
nothing is named, the sparse proposal. ``check(d, other)``: the named term, with the parameters
fitted on one recording, simulated for another of the same rig.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from mars_lander_sim.common.errors import DiagnoseError
from mars_lander_sim.diagnose import align as al, zvector
from mars_lander_sim.diagnose.acceptance import JointWhitener, acceptance, joint_chi2, paired_blocks
from mars_lander_sim.diagnose.bounds import SIGNIFICANCE_Z, bound_check  # check 6's level (defined there, shared by check 8)
from mars_lander_sim.diagnose.onset import probed, term_onset
from mars_lander_sim.diagnose.recording import Recording, read_bag
from mars_lander_sim.diagnose.simchannels import SimRun
from mars_lander_sim.diagnose.levelsplit import applies as sensor_term, sensor_levels
from mars_lander_sim.diagnose.stateholdout import applies, stroke_holdout

#: A runner-up whose chi^2 is within this factor of the best's is reported as an alternative.
ALTERNATIVE_RATIO = 1.25


def amplitude_params(cls: Any) -> list[Any]:
    """The parameters whose nulls make the term absent: all but its shape parameters (``Param.grid``
    set: a slosh's f_s, zeta and h_s, a mount's f_n and zeta, a drift's t_d, whose nulls are only
    placeholders), or every parameter of a term that has no other."""
    amp = [p for p in cls.params if int(getattr(p, "grid", 0) or 0) == 0]
    return amp or list(cls.params)


def significance(best: dict[str, Any], cls: Any) -> float | None:
    """Largest |theta - null| / std over the term's amplitude parameters (:func:`amplitude_params`;
    None when no std is finite). Over every parameter, a slosh of m_s 19.7 +- 16.3 kg (1.2 sd from
    absent) passed on its frequency, 5.5 sd from the placeholder 3 Hz: session 15's blind slam (seed
    69 rec_003, a late vertical body force) named propellant_slosh. Over the 35 correctly named
    verdicts of library seeds 1, 42-45 the amplitude-only value is >= 2.8 (session 16)."""
    zs = [abs(best["params"][p.name] - p.null) / best["param_std"][p.name] for p in amplitude_params(cls)
          if np.isfinite(best["param_std"].get(p.name, np.nan)) and best["param_std"][p.name] > 0]
    return max(zs) if zs else None


#: Joint-form polish (:func:`joint_refine`): at most this many leading candidates ...
JOINT_MAX = 3
#: ... those whose chi^2 is within this factor of the best (configfit.POLISH_RATIO's rule).
JOINT_RATIO = 4.0


def floor_hides(d: Any, mask: np.ndarray) -> bool:
    """True when the nominal's diagonal excess chi^2 over the naming window (``mask``, the
    flagged signals inside their windows) is not positive: the fits' floor sigma_m hides the
    mismatch, which only the detector's joint covariance sees (decide.explained_share then judges
    the share in the joint form)."""
    nm = int(mask.sum())
    z0 = d._z_nominal
    return nm > 0 and float(z0[mask] @ z0[mask]) - nm <= 0.0


def joint_refine(d: Any, mask: np.ndarray) -> list[str]:
    """Polish the leading refined candidates under the detector's joint covariance where the
    floor hides the mismatch (:func:`floor_hides`); returns the names refitted.

    Reason: the local stage and the polish minimise the diagonal chi^2 (z = r / sqrt(sigma^2 +
    sigma_m^2)), but where the nominal's diagonal excess over the window is not positive the
    mismatch is seen, and its share judged (decide.explained_share), only in the joint form
    e^T C^-1 e (acceptance.JointWhitener). There the diagonal optimum fits the floor, not the
    effect: benchmark seed 111 rec_002 (a pendulum slosh, 138.2 kg at 3.87 Hz) was fitted at
    142.4 kg, 4.51 Hz (diagonal chi^2 4958, the truth's 5179), leaving 37 % of the joint excess,
    the truth's parameters 27 % (docs/diagnose.md, "Session 11"). Each candidate is polished
    (polish.polish_all, the same wide central differences) on the whitened residual
    C^-1/2 (z w) from its current fit; its entry gets the joint optimum (``form`` unchanged,
    ``fit_metric`` "joint", ``chi2_joint``, ``chi2_diagonal_fit`` the diagonal fit's chi^2, and
    ``chi2`` the diagonal chi^2 at the new point), and the covariance is the block-robust one in
    the whitened metric (localfit.robust_cov on the whitened Jacobian, residual and basis: the
    GLS estimator's)."""
    from mars_lander_sim.diagnose import acceptance as acc
    from mars_lander_sim.diagnose.localfit import Problem, robust_cov
    from mars_lander_sim.diagnose.polish import polish_all

    if not d.ranking_ or not floor_hides(d, mask):
        return []
    best = min(r["chi2"] for r in d.ranking_)
    st = getattr(d, "fit_state_", {})
    lead = [r for r in sorted(d.ranking_, key=lambda r: r["chi2"])
            if r.get("refined") and r["name"] in st and r["chi2"] <= JOINT_RATIO * max(best, 1e-12)][:JOINT_MAX]
    if not lead:
        return []
    jw = acc.JointWhitener(d)
    starts = [(r["name"], d.library_[r["name"]], np.array([r["params"][p.name] for p in d.library_[r["name"]].params]))
              for r in lead]
    res = polish_all(starts, lambda rows: [jw.white(z) for z in d._batch_z(rows)])
    blocks, groups = d._zblocks(), zvector.zgroups(d)
    Uw = jw.white(d._zbasis())
    n = d.n_resid_
    out = []
    for r, (name, cls, x0), (x, w, Jw, cw) in zip(lead, starts, res):
        if np.allclose(x, x0) or Jw.size == 0:
            continue
        z = d._batch_z([(name, x)])[0]
        J = jw.unwhite(Jw)
        cov = robust_cov(Jw, w, blocks, Uw, groups, J_raw=J)
        std = np.sqrt(np.maximum(np.diag(cov), 0.0))
        k = len(cls.params)
        c = float(z @ z)
        r.update(chi2_diagonal_fit=float(r["chi2"]), chi2=c, bic=float(c + k * math.log(n)), aic=float(c + 2 * k),
                 chi2_joint=float(cw), fit_metric="joint",
                 params={p.name: float(v) for p, v in zip(cls.params, x)},
                 param_std={p.name: float(s) for p, s in zip(cls.params, std)}, param_cov=cov.tolist())
        pr = Problem(name, x.copy(), np.array([p.lo for p in cls.params]), np.array([p.hi for p in cls.params]),
                     np.array([0.01 * p.scale for p in cls.params]))
        pr.x, pr.z, pr.J, pr.chi2 = x.copy(), z, J, c
        st[name] = pr
        out.append(name)
    d.ranking_.sort(key=lambda r: r["bic"])
    return out


def joint_order(d: Any) -> dict[str, Any] | None:
    """Re-order the refined candidates by the joint covariance (:class:`JointWhitener`).

    Every candidate the local stage refined (with its residual and Jacobian) gets its joint
    chi^2 (:func:`joint_chi2`). When another than the diagonal best has the lowest, and the
    diagonal best is worse than it out of sample under the joint form (whitened blocked
    cross-validation, acceptance.cv_blocks, by more than ``SEPARATION_Z`` standard errors of the
    paired block difference), it moves to the front of ``d.ranking_``: the decision then judges
    it (every acceptance check as before). Its parameters stay its own fit's (diagonal form).
    Not only the near ones (within ``ALTERNATIVE_RATIO``): dev seed 92 rec_005, a soil friction,
    had pad_friction at 1.55x soil_stiffness's diagonal chi^2 (35 437 against 22 803) and named
    soil_stiffness; joint 67 358 against 147 773, 4.7 standard errors. Returns what was compared
    (None: fewer than two refined candidates)."""
    from mars_lander_sim.diagnose.acceptance import SEPARATION_Z, cv_blocks

    if not d.ranking_:
        return None
    best = d.ranking_[0]
    st = getattr(d, "fit_state_", {})

    def usable(r: dict[str, Any]) -> bool:
        s = st.get(r["name"])
        return bool(r.get("refined")) and s is not None and s.z is not None and s.J is not None

    near = [r for r in d.ranking_ if usable(r)]
    if near and not usable(best) and getattr(d, "mismatches_", None) and floor_hides(d, zvector.window_mask(d)):
        return _joint_over_unrefined(d, best, near)
    if len(near) < 2 or not usable(best):
        return None
    jw = JointWhitener(d)
    chi = {r["name"]: joint_chi2(jw, st[r["name"]].z, st[r["name"]].J) for r in near}
    out: dict[str, Any] = {"joint_chi2": chi, "joint_chi2_nominal": joint_chi2(jw, d._z_nominal, None),
                           "diagonal_best": best["name"]}
    top = min(near, key=lambda r: chi[r["name"]])
    if top is best:
        return out
    blocks = d._zblocks()

    def cvj(name: str) -> dict[float, float]:
        return cv_blocks(jw.white(st[name].J), jw.white(st[name].z), blocks)

    delta, se = paired_blocks(cvj(top["name"]), cvj(best["name"]))
    out.update(joint_best=top["name"], delta_cv=delta, se=se, moved=bool(delta > SEPARATION_Z * se))
    if out["moved"]:
        d.ranking_.remove(top)
        d.ranking_.insert(0, top)
    return out


def _joint_over_unrefined(d: Any, best: dict[str, Any], near: list[dict[str, Any]]) -> dict[str, Any]:
    """joint_order where the diagonal best was never refined (its grid point leads the BIC) and the
    floor hides the mismatch: the refined candidate of lowest joint chi^2 (one Gauss-Newton step
    under C, :func:`joint_chi2`) moves to the front when it beats the unrefined best's grid point
    under C by more than the noise's spread 5 sqrt(2 n) (no cross-validation: the grid point has
    no Jacobian). Found on generate(9, 1) rec_008 (an accelerometer drift): pad_friction's grid
    point (diagonal 2722, never refined) led the ranking after the joint grid order refined
    accel_bias_drift (docs/diagnose.md, "Session 11")."""
    st = d.fit_state_
    jw = JointWhitener(d)
    chi = {r["name"]: joint_chi2(jw, st[r["name"]].z, st[r["name"]].J) for r in near}
    cls = d.library_[best["name"]]
    zb = d._batch_z([(best["name"], np.array([best["params"][p.name] for p in cls.params], dtype=float))])[0]
    c_best = joint_chi2(jw, zb, None)
    top = min(near, key=lambda r: chi[r["name"]])
    moved = bool(chi[top["name"]] < c_best - 5.0 * np.sqrt(2.0 * zb.size))
    if moved:
        d.ranking_.remove(top)
        d.ranking_.insert(0, top)
    return {"joint_chi2": chi, "joint_chi2_nominal": joint_chi2(jw, d._z_nominal, None), "diagonal_best": best["name"],
            "diagonal_best_unrefined_joint_chi2": c_best, "joint_best": top["name"], "moved": moved}


def explained_share(d: Any, zb: np.ndarray, mask: np.ndarray) -> tuple[float, float | None]:
    """(share of the mismatch's excess chi^2 a term leaves, the joint form's share or None), 1.

    Over the flagged signals inside their windows (``mask``, n elements), excess = chi^2 - n of
    the fits' diagonal z, the term's over the nominal's. When the nominal's excess there is not
    positive - the diagonal floor sigma_m hides the whole mismatch, as for a late accelerometer
    drift (dev seed 91 rec_008: flagged by the box scan at |Z| 81 on the accelerometer from
    358 ms, no diagonal excess) - the share is taken under the detector's joint covariance
    (:class:`JointWhitener`), the form the mismatch was seen in; 1.0 when neither sees one."""
    nm = int(mask.sum())
    e0 = float(d._z_nominal[mask] @ d._z_nominal[mask]) - nm
    eb = float(zb[mask] @ zb[mask]) - nm
    if e0 > 0:
        return eb / e0, None
    jw = JointWhitener(d)
    w0, wb = jw.white(d._z_nominal)[mask], jw.white(zb)[mask]
    e0j, ebj = float(w0 @ w0) - nm, float(wb @ wb) - nm
    return (ebj / e0j, ebj / e0j) if e0j > 0 else (1.0, None)


def decide(d: Any) -> None:
    from mars_lander_sim.diagnose import configfit

    d.config_form_ = set()
    configfit.refine(d)  # the leading config-equivalent terms in their exact form
    mask = d._window_mask()  # the flagged signals inside their windows (the naming rule's excess)
    # where the fits' floor hides the mismatch (only the joint form sees it), the leading fits
    # polished in that form too (joint_refine)
    d.joint_refined_ = joint_refine(d, mask)
    d.joint_order_ = joint_order(d)  # the near rivals under the detector's joint covariance
    best = d.ranking_[0]
    cls = d.library_[best["name"]]
    theta = np.array([best["params"][p.name] for p in cls.params])
    exact = best["name"] in d.config_form_
    run = configfit.config_run(d, best["name"], theta) if exact else d._run([(probed(cls), theta[None, :])], 1)
    pred = d._pred(run, 0)
    d.best_pred_ = pred
    d.residuals_after_ = al.residuals(d.recording_, pred, d.alignment_.offset, d.alignment_.t_touch_rec)
    left = d._locate(d.residuals_after_)
    # the excess chi^2 over the mismatch itself (flagged signals inside their windows: mask)
    zb = d._zvec(pred)
    ratio, d.explained_ratio_joint_ = explained_share(d, zb, mask)
    worst_left = max((m.peak_score for m in left), default=0.0)
    d.explained_ratio_ = float(ratio)
    d.remaining_mismatches_ = left
    worst_before = max((m.peak_score for m in d.mismatches_  # a leg's box-scan-only |Z| is no window score
                        if not (getattr(m, "source", "window") == "scan" and m.leg is not None)), default=0.0)
    d.peak_before_, d.peak_after_ = float(worst_before), float(worst_left)
    ok = ratio <= d.explain_ratio and worst_left <= max(d.residual_threshold * d.threshold, 1.25 * worst_before)
    d.best_ = best
    d.acceptance_ = acceptance(d, zb, best["name"], theta)
    ok = ok and d.acceptance_["ok"]
    if ok and applies(cls):  # check 5: a strut term's force held out in state (stateholdout.py)
        d.acceptance_["state_holdout"] = sh = stroke_holdout(d, best["name"], theta, zb, run)
        ok = bool(sh["ok"])
    zmax = significance(best, cls)
    d.acceptance_["significance"] = {"max_abs_z": zmax, "threshold": SIGNIFICANCE_Z}
    if ok and zmax is not None and zmax < SIGNIFICANCE_Z:  # check 6: indistinguishable from absent
        ok = False
    d.acceptance_["bounds"] = bc = bound_check(d, best, cls)  # check 8: no parameter held at its range's edge
    if ok and not bc["ok"]:
        ok = False
    if ok and sensor_term(cls):  # check 7: a sensor law's constants alike at high and low levels (levelsplit.py)
        d.acceptance_["level_split"] = ls = sensor_levels(d, best["name"])
        ok = bool(ls["ok"])
    d.verdict_ = "named" if ok else "unexplained"
    # candidates the recording hardly tells apart from the best: their chi^2 within
    # ALTERNATIVE_RATIO of its own (measured: pad_friction and soil_stiffness both scale the
    # pad forces, and on 4 benchmark seeds 9 of their pairings were within 1.2, in both orders)
    d.alternatives_ = [r["name"] for r in d.ranking_[1:] if r.get("refined")
                       and r["chi2"] <= ALTERNATIVE_RATIO * max(best["chi2"], 1e-12)]
    # ... and whether it can tell them apart out of sample (acceptance.separation): if not,
    # the verdict names them all as possible ("ambiguous"), never one of them confidently
    d.ambiguous_ = []
    if ok and d.alternatives_:
        from mars_lander_sim.diagnose.acceptance import separation
        d.acceptance_["separation"] = sep = separation(d, best["name"], zb, d.alternatives_)
        if sep["tied"]:
            d.ambiguous_ = [best["name"], *sep["tied"]]
            d.verdict_ = "ambiguous"
            ok = False
    d.reason_ = reason(d, best["name"], ratio, worst_left, worst_before)
    # a config change acts from first contact; an extension from when its hooks start to act
    d.onset_term_ = float(d.alignment_.t_touch_rec) if exact and d.onset_ is not None else term_onset_rec(d, run)
    if ok and d.onset_term_ is not None:
        d.onset_ = d.onset_term_
        d.onset_kind_ = "effect, when the named term starts to act"
    if not ok and d.verdict_ != "ambiguous":
        from mars_lander_sim.diagnose.padlocal import refine as pad_local  # a pad's leg and onset (session 15)
        pad_local(d)
        from mars_lander_sim.diagnose.sparse import propose_term
        from mars_lander_sim.diagnose.boxpropose import with_box  # a late body-force box (session 11, box11)
        d.sparse_ = with_box(d, propose_term(d))
        from mars_lander_sim.diagnose.padnormal import refine as pad_normal  # a pad's ground-normal force (session 18)
        pad_normal(d)  # the leg order, onset and reason only, after the proposal (which stays the located one's)


def reason(d: Any, name: str, ratio: float, worst_left: float, worst_before: float) -> str:
    """Why the verdict is what it is, in words (the verdict's ``reason``)."""
    if d.verdict_ == "named":
        return f"{name} explains the mismatch (leaves {100 * ratio:.0f} % of its excess) and holds out of sample"
    if d.verdict_ == "ambiguous":
        return (f"{', '.join(d.ambiguous_)} fit alike and are not separated out of sample (blocked cross-validation): "
                "none of them is named")
    why = []
    if ratio > d.explain_ratio:
        why.append(f"leaves {100 * ratio:.0f} % of the mismatch's excess (at most {100 * d.explain_ratio:.0f} %)")
    if worst_left > max(d.residual_threshold * d.threshold, 1.25 * worst_before):
        why.append(f"a window score of {worst_left:.1f} is left")
    a = d.acceptance_ or {}
    if not a.get("supported", True):
        why.append("the whole residual's chi^2 falls by less than its noise")
    if a.get("worse_signals"):
        why.append("makes " + ", ".join(w["signal"] for w in a["worse_signals"]) + " worse than their noise allows"
                   + (" (also with the touchdown conditions re-estimated)"
                      if any(w.get("rule") == "conditions re-estimated" for w in a["worse_signals"]) else ""))
    failed = [h["held_out"] for h in a.get("holdout", []) if h.get("failed")]
    if failed:
        why.append("fitted without " + ", ".join(failed) + " it predicts them worse than the nominal model")
    th = a.get("time_holdout") or {}
    if th.get("worse"):
        why.append(f"acts before the mismatch starts ({1e3 * th['t_split_after_touchdown_s']:.0f} ms after touchdown): "
                   "it makes the time before it worse on " + ", ".join(w["group"] for w in th["worse"])
                   + " than the noise allows (also with the touchdown conditions re-estimated)")
    sh = a.get("state_holdout") or {}
    if not sh.get("ok", True):
        why.append("held out in state it fails: " + str(sh.get("why", "a stroke range")) + " (stateholdout.py)")
    sg = a.get("significance") or {}
    if sg.get("max_abs_z") is not None and sg["max_abs_z"] < sg["threshold"]:
        why.append(f"is fitted within {sg['threshold']:.0f} standard deviations of absent on every amplitude parameter "
                   f"(at most {sg['max_abs_z']:.2f})")
    for b in [b for b in (a.get("bounds") or {}).get("at_bound", []) if b.get("held")]:
        sd = "" if b.get("sd") is None or not math.isfinite(b["sd"]) else f" +- {b['sd']:.2g}"
        why.append(f"is held at the bound of its range on {b['param']} ({b['value']:.4g}{sd} at {b['bound']:.4g}): "
                   "the data want what the term cannot express (bounds.py)")
    ls = a.get("level_split") or {}
    if not ls.get("level_ok", ls.get("ok", True)) and ls.get("params"):
        worst = max(ls["params"].items(), key=lambda kv: abs(kv[1]["z"]))
        why.append(f"is a sensor law whose {worst[0]} fitted on the high-level half of its information differs "
                   f"from the low-level half by {abs(worst[1]['z']):.1f} sd (more than {ls['threshold']:.0f}): "
                   "the sensor is not linear (levelsplit.py)")
    lw = ls.get("law") or {}
    if not lw.get("ok", True) and (lw.get("max_z") or 0.0) > lw["threshold"]:
        key, top = max(lw["laws"].items(), key=lambda kv: kv[1]["z"] if kv[1]["value"] is not None else abs(kv[1]["z"]))
        at = "" if top["value"] is None else f" at {top['value']:.3g}"
        why.append(f"is a linear sensor law, but a non-linear one ({key}{at}) added to it is {abs(top['z']):.1f} sd "
                   f"from absent (more than {lw['threshold']:.0f}): the sensor is not linear (levelsplit.law_check)")
    ins = lw.get("instead") or {}
    if not ins.get("ok", True):
        why.append(f"is a linear sensor law, but a non-linear one alone ({ins['law']}, {ins['value']:.4g}) leaves "
                   f"{ins['excess_law']:.0f} of the flagged channels' whitened excess against its {ins['excess_term']:.0f} "
                   f"(less than {100 * ins['ratio']:.0f} %): the sensor is not linear (levelsplit.law_instead)")
    rv = [r for r in (a.get("rival_forms") or {}).get("rivals", []) if r.get("as_good_or_better")]
    if rv:
        why.append("a form outside the library (" + ", ".join(r["name"] for r in rv) + ") holds out as well or better")
    for r in [r for r in rv if r.get("at_library_limit")]:
        why.append(f"{r['name']} does so at the library limit of its {r['at_library_limit']} (rivalfit."
                   "rival_at_library_limit): the data cannot tell it from the library's own form")
    return f"the best candidate, {name}, " + ("; ".join(why) if why else "is not accepted")


def term_onset_rec(d: Any, run: SimRun) -> float | None:
    """Recording time at which the fitted (probed) term of ``run`` starts to act (onset.py).

    Only an onset up to 10 ms before touchdown and not after the located one is taken: the
    term acts before the residual can show it, never after; otherwise None."""
    t_sim = term_onset(run.terms[0], 0) if run.terms else None
    after = getattr(type(run.terms[0]), "onset_after_contact", None) if run.terms else None
    if after is not None:  # a sensor term says itself when, after first contact, it acts: a
        # slow drift builds up long after its start, so no located onset bounds it
        t_on = float(d.alignment_.t_touch_rec) + float(after(run.terms[0].theta[0]))
        return t_on if d.onset_ is not None else None
    if t_sim is None or d.onset_ is None:
        return None
    t_rec = t_sim + d.alignment_.offset
    if t_rec < d.alignment_.t_touch_rec - 0.010 or t_rec > d.onset_:
        return None
    return float(t_rec)


def check(d: Any, recording: Recording | str | Path) -> dict[str, Any]:
    """Fit on one recording, check on another of the same rig: the fitted term's residual there."""
    if d.best_ is None:
        raise DiagnoseError("nothing to check: the fit named no candidate (verdict none)")
    other = type(d)(cfg=d.cfg, candidates=[d.best_["name"]], extra_candidates=d.extra_candidates,
                    conditions=d.conditions, dt=d.dt, dt_after=d.dt_after, output_dt=d.output_dt,
                    threshold=d.threshold, window_s=d.window_s)
    rec = recording if isinstance(recording, Recording) else read_bag(recording)
    other._locate_only = True  # align and locate there; the term keeps the parameters fitted here
    other.fit(rec)
    cls = d.library_[d.best_["name"]]
    theta = np.array([d.best_["params"][p.name] for p in cls.params])
    if d.best_["name"] in getattr(d, "config_form_", set()):  # the exact config form
        from mars_lander_sim.diagnose import configfit
        run = configfit.config_run(other, d.best_["name"], theta)
    else:
        run = other._run([(cls, theta[None, :])], 1)
    z_fixed = other._zvec(other._pred(run, 0))
    return {"recording": rec.source, "candidate": d.best_["name"], "params": d.best_["params"],
            "chi2_nominal": other.chi2_nominal_, "chi2_with_term": float(z_fixed @ z_fixed),
            "n": other.n_resid_, "mismatch_nominal": [m.signal for m in other.mismatches_],
            "improvement": 1.0 - (float(z_fixed @ z_fixed) - other.n_resid_) / max(other.chi2_nominal_ - other.n_resid_, 1e-9)}


def joint_grid_order(d: Any, order: list[str], zcand: list[tuple[str, np.ndarray]]) -> list[str]:
    """The candidates' order for the local stage: by their best grid chi^2 (``order``), unless
    the fits' floor hides the mismatch (:func:`floor_hides`: the nominal's diagonal excess over
    the naming window is not positive), then by the joint chi^2 (acceptance.JointWhitener) of
    each candidate's best grid point (``zcand``: (name, residual vector) of every grid row and
    projected point), the form the mismatch is seen and judged in; the joint values are kept in
    ``d.joint_grid_``. Reason: generate(9, 1) rec_008 (an accelerometer drift) never refined
    accel_bias_drift - its best diagonal grid chi^2, 3552, was about the nominal's, above six
    physical terms fitting the floor (docs/diagnose.md, "Session 11"; session 9's open point)."""
    if not order or not floor_hides(d, zvector.window_mask(d)):
        return order
    jw = JointWhitener(d)
    best: dict[str, float] = {}
    for name, z in zcand:
        w = jw.white(z)
        best[name] = min(best.get(name, np.inf), float(w @ w))
    d.joint_grid_ = dict(best)
    return sorted(order, key=lambda k: best.get(k, np.inf))
