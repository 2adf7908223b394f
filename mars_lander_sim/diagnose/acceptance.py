"""Before a term is named: it must not make any signal worse, and it must hold out of sample.

(Check 4, the time before the residual's own onset held out, is timeholdout.py.)

0. **Supported at all**: the term must lower the whole residual's chi^2 by more than
   5 sqrt(2 n) (n residuals), the spread of a chi^2 of n. (Measured: a late 448 N pulse seen
   on the pose alone was "explained" by pad_friction at d_mu = -0.001, a gain of 746 against
   838, because the flagged window's excess was itself within the noise.)
1. **Every signal** (not only the flagged ones). Per signal s, over the fitted span (from 10 ms
   before touchdown), chi^2_s = sum z^2 with z the residual over its noise-and-model floor. A
   term is rejected when, on any signal, both
       chi^2_s(term) - chi^2_s(nominal) > 5 sqrt(2 n_s)      and
       sqrt(chi^2_s(term) / n_s) - sqrt(chi^2_s(nominal) / n_s) > ``RMS_WORSE``,
   n_s the signal's sample count: more than 5 standard deviations of a chi^2 of n_s degrees of
   freedom, and the RMS residual up by more than 3 noise-and-model floors. (Issue 16: a one-leg
   gear change was named soil_stiffness while the term made two other legs' strokes 3-12 mm
   worse, ~220 noise floors. The correct library terms approximate the truth's form and do
   cost a little elsewhere; measured on a development corpus, `generate(6, 0)`: pad_friction on
   a soil-friction recording raises H_M from RMS 1.3 to 3.1 floors, com_offset on a CoM
   recording a stroke from 0.65 to 1.37; so a chi^2 rule alone, or a margin under 2, rejects
   right answers.) Since session 6 a signal whose chi^2 rises by more than 5 sqrt(2 n_s) is also
   rejected when the rise stays with the touchdown conditions re-estimated within their
   uncertainty (:func:`conditions_adjusted`: the residual under the covariance I + U U^T the
   model-uncertainty basis U leaves, jointly over every signal, for the term and for the
   nominal alike): a rise the conditions' own error explains is the model's uncertainty, one
   they cannot explain is the term bending physics. (Measured: a true CoM offset, benchmark
   seed 4 rec_003, makes the pose worse in sample, 6357 -> 8117 at n = 3012, with every pose
   signal better once the conditions are re-estimated, 13 382 -> 1354 for the channel; the
   tether snag of test_diagnose_slow, outside the library, named com_offset in session 5,
   makes stroke_3_2 worse 393 -> 7964 at n = 1003 (RMS +2.2 floors, below the RMS rule) and
   still worse re-estimated, +453 against 5 sqrt(2 n) = 224, with stroke_2_1 +3905 and
   stroke_4_1 +624: rejected.)
2. **Held out.** When the mismatch shows on two or more channels, each of them in turn is held
   out: the term is refitted on the other channels (one Gauss-Newton step from the fitted
   parameters with the fit's own Jacobian, clipped to the bounds) and re-simulated. A channel c
   judges the term only when the full fit explains part of it in sample (chi^2_c falls by more
   than 5 sqrt(2 n_c)); the term fails when the refit without c predicts c worse than the
   nominal model by more than c's allowance,
       chi^2_c(held out) - chi^2_c(nominal) > 5 sqrt(2 n_c) + tr(J_c C_-c J_c^T),
   the noise's spread of a chi^2 of n_c plus the rise the parameters' uncertainty allows when
   they are fitted without c (C_-c the block-robust covariance with the model uncertainty,
   localfit.robust_cov, on the other channels). (Before: any rise over the nominal failed, a
   fraction of the channel's excess; measured on benchmark seed 4's CoM offset, rec_003, after
   the polish: the true offset itself makes the pose 54 % worse than the nominal, 9787 against
   6357 at n = 3012, so the pose cannot judge that term, and the rule rejected it.) A term that
   fits one channel by bending another's physics still fails here, or in check 1.
3. **Rival local forms** (:func:`rivals`). When the named term acts on the legs or pads (a
   strut_force or pad_force hook) and strokes mismatch, the competing local forms of the leg it
   acts on (its own leg, else the leg whose strokes mismatch most; sensors.LEG_RIVALS: a gear
   spring k D, a force proportional to stroke, and that pad's soil scale (1 + s) F_n, a normal
   force) are fitted too (Gauss-Newton from absent and the class's further ``starts``, two
   iterations, re-simulated, the best start kept, then the
   candidates' own least_squares stage, ``rivalfit.RIVAL_NFEV`` evaluations, then polished as the named
   term is, rivalfit.polish_rivals), and every
   model - the named term, each rival - is scored **out of sample** by blocked cross-validation
   (5 folds of 50 ms time blocks over every signal; per fold one Gauss-Newton step from the
   full fit on the other folds, linearised with its Jacobian, scored on the held-out blocks)
   and holding out each channel in turn (the step fitted on the other channels, re-simulated:
   :func:`channel_cv`; the force box, linear in its force, exactly by its Jacobian).
   The term is named only when every rival's held-out excess chi^2 (over the sample count) is
   larger than ``RIVAL_RATIO`` times its own and by more than 5 sqrt(2 n): otherwise the data
   cannot tell the local forms apart (or the rival is better), and the answer is unexplained
   with that leg. Since session 16 a leg rival that holds out as well under the fits' diagonal floor
   must also do so under the joint covariance D + U U^T (the noise and the model-uncertainty basis:
   the touchdown conditions' error; rivalfit.joint_rival_scores, both hold-outs): a static offset
   the conditions' error makes is not evidence for one local form over another (fresh seed 43
   rec_006, a one-leg Stribeck refused by a binding whose whole advantage was a pose/h_m offset).
   Rivals are never named: they stand for forms outside the library. A rival
   fitted at the edge of its range where it becomes the library's own form (its ``library_limit``:
   strut_bind_past at D_b = 2 mm is a strut friction with c_v = 0) is reported
   (``at_library_limit``, rivalfit.rival_at_library_limit) and said in the reason, and still
   refuses: a binding on a short stroke fits there too (session 15, seed 80 rec_001).
"""
from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from mars_lander_sim.diagnose.boxsums import box_fit
from mars_lander_sim.diagnose.rivalfit import (fit_rivals, joint_rival_scores, library_limit_z, polish_rivals,
                                               refine_rivals, rival_at_library_limit)
from mars_lander_sim.diagnose.zvector import conditions_adjusted

__all__ = ["conditions_adjusted"]  # re-exported: it lives in zvector.py (timeholdout.py uses it too)

#: Largest rise of a signal's RMS residual (in noise-and-model floors) a named term may cause.
RMS_WORSE = 3.0
#: A rival local form must leave at least this many times the named term's held-out excess.
RIVAL_RATIO = 1.25
#: Cross-validation folds (contiguous time blocks, localfit.BLOCK_S) of the rival comparison.
CV_FOLDS = 5


def per_signal_chi2(z: np.ndarray, labels: list[tuple[str, str]]) -> dict[tuple[str, str], tuple[float, int]]:
    """(channel, signal) -> (chi^2, n) of a residual vector with one label per element."""
    out: dict[tuple[str, str], list[float]] = {}
    lab = np.array([f"{c}\x00{s}" for c, s in labels])
    for key in np.unique(lab):
        sel = lab == key
        c, s = str(key).split("\x00")
        out[(c, s)] = [float(z[sel] @ z[sel]), int(sel.sum())]
    return {k: (v[0], int(v[1])) for k, v in out.items()}


def worse_signals(d: Any, z_term: np.ndarray) -> list[dict[str, Any]]:
    """Check 1 of the module docstring: the signals a term makes worse than their noise allows."""
    labels = d._zsignals()
    before = per_signal_chi2(d._z_nominal, labels)
    after = per_signal_chi2(z_term, labels)
    U = d._zbasis()
    adj0 = per_signal_chi2(conditions_adjusted(d._z_nominal, U), labels)
    adj1 = per_signal_chi2(conditions_adjusted(z_term, U), labels)
    worse = []
    for key, (c0, n) in before.items():
        c1 = after[key][0]
        noise = 5.0 * np.sqrt(2.0 * n)
        a0, a1 = adj0[key][0], adj1[key][0]
        rms = np.sqrt(c1 / n) - np.sqrt(c0 / n) > RMS_WORSE
        adjusted = a1 - a0 > noise
        if c1 - c0 > noise and (rms or adjusted):
            worse.append({"channel": key[0], "signal": key[1], "chi2_nominal": c0, "chi2_term": c1, "n": n,
                          "chi2_nominal_adjusted": a0, "chi2_term_adjusted": a1,
                          "rule": "rms" if rms else "conditions re-estimated"})
    return worse


def acceptance(d: Any, z_term: np.ndarray, name: str, theta: np.ndarray) -> dict[str, Any]:
    """The three checks of the module docstring for the fitted Diagnoser ``d``; ``ok`` and why."""
    labels = d._zsignals()
    n_all = int(z_term.size)
    gain = float(d._z_nominal @ d._z_nominal) - float(z_term @ z_term)
    supported = gain > 5.0 * np.sqrt(2.0 * n_all)
    gain_joint = None
    if not supported and getattr(d, "explained_ratio_joint_", None) is not None:
        # the fits' diagonal floor hid the mismatch, whose share was judged in the joint form
        # (decide.explained_share): the gain is judged in the form it was seen in too (session 16:
        # generate(9, 1) rec_008 and fresh seed 44 rec_008, accelerometer drifts, were refused at a
        # diagonal gain of 33 / 27 against 838 while their signature's SNR is 89 noise units)
        jw = JointWhitener(d)
        w0, wb = jw.white(d._z_nominal), jw.white(z_term)
        gain_joint = float(w0 @ w0) - float(wb @ wb)
        supported = gain_joint > 5.0 * np.sqrt(2.0 * n_all)
    worse = worse_signals(d, z_term)
    out: dict[str, Any] = {"ok": not worse and supported, "worse_signals": worse, "holdout": [],
                           "chi2_gain": gain, "chi2_gain_joint": gain_joint, "supported": bool(supported)}
    from mars_lander_sim.diagnose.timeholdout import before_onset
    out["time_holdout"] = before_onset(d, z_term, name, theta)  # check 4: the time before the onset
    from mars_lander_sim.diagnose import hookstep  # ... a rise its hook interval makes, re-judged (session 20)
    hookstep.rejudge_holdout(d, out["time_holdout"], name, theta)
    out["ok"] = out["ok"] and out["time_holdout"]["ok"]
    flagged = sorted({m.channel for m in d.mismatches_})
    st = getattr(d, "fit_state_", {}).get(name)
    out["rival_forms"] = rivals(d, z_term, name, theta)  # reported even when check 1 has already failed
    out["ok"] = out["ok"] and out["rival_forms"]["ok"]
    if len(flagged) < 2 or st is None or st.J is None:
        out["holdout_note"] = "one channel mismatches (or no Jacobian): no channel to hold out"
        return out
    chan = np.array([c for c, _ in labels])
    cls = d.library_[name]
    lo = np.array([p.lo for p in cls.params])
    hi = np.array([p.hi for p in cls.params])
    rows = []
    for c in flagged:
        keep = chan != c
        J, z = st.J[keep], st.z[keep]
        step = -np.linalg.lstsq(J, z, rcond=None)[0]
        rows.append((name, np.clip(np.asarray(theta, dtype=float) + step, lo, hi)))
    zs = d._batch_z(rows)
    blocks, U = d._zblocks(), d._zbasis()
    for c, (_, th), zh in zip(flagged, rows, zs):
        sel = chan == c
        n = int(sel.sum())
        c0 = float(d._z_nominal[sel] @ d._z_nominal[sel])
        cf = float(z_term[sel] @ z_term[sel])
        ch = float(zh[sel] @ zh[sel])
        e0 = c0 - n
        noise = 5.0 * np.sqrt(2.0 * n)
        # the rise of chi^2_c that the parameters' own uncertainty, fitted without c, allows:
        # tr(J_c C_-c J_c^T), C_-c the block-robust covariance with the model uncertainty
        from mars_lander_sim.diagnose.localfit import robust_cov
        keep = ~sel
        C = robust_cov(st.J[keep], st.z[keep], blocks[keep], U[keep])
        Jc = st.J[sel]  # tr(J_c C J_c^T) without forming the n_c x n_c matrix (2.5 s of a diagnosis)
        q = float(np.einsum("ij,ij->", Jc @ C, Jc)) if np.all(np.isfinite(C)) else 0.0
        informative = c0 - cf > noise  # the term explains part of c in sample: c can judge it
        gain = 1.0 - (ch - n) / e0 if e0 > 0 else 0.0
        failed = informative and ch - c0 > noise + q
        out["holdout"].append({"held_out": c, "params": [float(v) for v in th], "gain": gain,
                               "informative": bool(informative), "chi2_nominal": c0, "chi2_fit": cf,
                               "chi2_held_out": ch, "allowance": noise + q, "failed": bool(failed)})
        if failed:
            out["ok"] = False
    return out


def _leg_of_term(d: Any, cls: Any) -> int | None:
    """The leg a leg/pad-acting term is judged on: its own, else the leading mismatching leg."""
    from mars_lander_sim.diagnose.locate import legs_involved

    if not (hasattr(cls, "strut_force") or hasattr(cls, "pad_force")):
        return None
    if getattr(cls, "leg", None) is not None:
        return int(cls.leg)
    legs = legs_involved(d.mismatches_)
    return legs[0] if legs else None


def _cv_folds(J: np.ndarray, z: np.ndarray, blocks: np.ndarray, folds: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Per fold of time blocks (block ids assigned to folds in turn): the fold's mask and its
    linearised residual after one Gauss-Newton step fitted on the other folds."""
    ub = np.unique(blocks)
    fold = np.searchsorted(ub, blocks) % folds
    for k in range(folds):
        tr, te = fold != k, fold == k
        if not te.any():
            continue
        step = -np.linalg.lstsq(J[tr], z[tr], rcond=None)[0]
        yield te, z[te] + J[te] @ step


def cv_chi2(J: np.ndarray, z: np.ndarray, blocks: np.ndarray, folds: int = CV_FOLDS) -> float:
    """Held-out chi^2 of a fitted model (residual z at the fit, Jacobian J): per fold of time
    blocks, one Gauss-Newton step fitted on the other folds, the linearised residual on the fold."""
    total = 0.0
    for _te, zt in _cv_folds(J, z, blocks, folds):
        total += float(zt @ zt)
    return total


def box_rival(d: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The force scan's own answer as a rival (forcescan.py): a free force (world x, y) over the
    box it detected, linear in its two components (the elementary responses summed over the box):
    (F N, z at the least-squares F, J (n, 2)); None unless the scan's box is what made the mismatch.
    When the scan's detection is its vertical branch (forcevert.py, session 16): a free F_z over its box
    (F (1,), J (n, 1)), whoever found the mismatch (forcevert.box_rival)."""
    fs_ = getattr(d, "force_scan_", None)
    if fs_ and fs_.get("branch") == "vertical":
        from mars_lander_sim.diagnose.forcevert import box_rival as vertical_rival
        return vertical_rival(d)
    tz = getattr(d, "force_templates_z_", None)
    if not fs_ or not fs_.get("added") or tz is None:
        return None
    zk, t_elem, elem_n = tz
    return box_fit(zk, t_elem, elem_n, fs_["box_s"], d._z_nominal, axes=2)


def rival_as_good(c: float, c_ref: float, n: int) -> bool:
    """True when a rival's held-out chi^2 c is not clearly worse than the named term's c_ref
    (n residuals): clearly worse = its excess over the floor min(n, c_ref) above ``RIVAL_RATIO``
    times the named term's, and by more than 5 sqrt(2 n).

    The floor: with the model uncertainty in the weights a good fit's chi^2 is below n, and
    excesses over n alone were then both 0, so any rival "tied" (found on fresh benchmark seed
    19 rec_006: a one-leg friction held out at 3921, the gear-spring rival at 9097, n = 14031,
    and the verdict was unexplained)."""
    floor = min(float(n), c_ref)
    return not (c - floor > RIVAL_RATIO * (c_ref - floor) and c - c_ref > 5.0 * np.sqrt(2.0 * n))


def channel_cv(d: Any, items: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]],
               parts: list[list[np.ndarray]] | None = None) -> list[float]:
    """Held-out chi^2 over channels, **re-simulated**, per model (name, theta, J, z at theta): per
    channel c, one Gauss-Newton step fitted on the other channels (clipped to the bounds), the
    model re-simulated there (all models and channels in one batch, ``d._batch_z``), chi^2 on c;
    summed over the channels.

    Not the linearised residual z_c + J_c step of :func:`cv_chi2`: without a channel the
    parameters of a two-parameter friction are hardly determined (F_c against c_v), the step is
    large and the linearisation is wrong. Measured on fresh seed 20 rec_006 (one-leg friction):
    linearised, the accelerometer held out was predicted at 15 505 (in sample 1936), the named
    term's channel hold-out at 23 636 against the gear-spring rival's 20 652, a "tie"; re-simulated
    it is 1940 (in sample 1936) and 10 009 in all.

    The touchdown conditions are fitted with the step (session 11), as nuisances of the training
    channels only: the estimated conditions' error is shared by every channel (U, the
    model-uncertainty basis in z units, Diagnoser._zbasis, with its unit prior), so the step on the
    other channels is min ||z_k + J_k d + U_k a||^2 + ||a||^2 over (d, a); the held-out channel is
    then predicted by the term alone, z_c(theta + d). Without a the term's parameters absorb the
    training channels' conditions error: benchmark seed 111 rec_006 (a one-leg Stribeck friction),
    fitted on the accelerometer and the pose alone, strut_friction_leg2 took c_v +1088 N s/m to fit
    the pose's own structure and predicted the strokes at 122 296 (in sample 3115), so the rival
    binding (13 846) "held out as well"; with a, 9457, in all 15 069 against the rival's 19 774.
    Predicting the held-out channel with U_c a as well was tried and rejected: the fitted a
    (|a| 9-11 prior sd) does not carry over between channels (generate(9, 1) rec_002, a slosh:
    the strokes held out 2364 without it, 18 806 with it; docs/diagnose.md, "Session 11")."""
    chan = np.array([c for c, _ in d._zsignals()])
    cnames = list(np.unique(chan))
    U = np.asarray(d._zbasis(), dtype=float)
    U = np.where(np.isfinite(U), U, 0.0)
    m = U.shape[1]
    rows: list[tuple[str, np.ndarray]] = []
    where: list[int] = []
    for name, theta, J, z in items:
        cls = d.library_[name]
        lo = np.array([p.lo for p in cls.params])
        hi = np.array([p.hi for p in cls.params])
        k = J.shape[1]
        for c in cnames:
            keep = chan != c
            A = np.vstack([np.hstack([J[keep], U[keep]]), np.hstack([np.zeros((m, k)), np.eye(m)])])
            sol = np.linalg.lstsq(A, -np.concatenate([z[keep], np.zeros(m)]), rcond=None)[0]
            where.append(len(rows))
            rows.append((name, np.clip(np.asarray(theta, dtype=float) + sol[:k], lo, hi)))
    zs = d._batch_z(rows) if rows else []
    out, i = [], 0
    for _item in items:
        tot = 0.0
        held = []
        for c in cnames:
            sel = chan == c
            zh = zs[where[i]][sel]
            tot += float(zh @ zh)
            held.append(zh)
            i += 1
        out.append(tot)
        if parts is not None:  # each model's held-out residual per channel (rivalfit.joint_rival_scores)
            parts.append(held)
    return out


def rivals(d: Any, z_term: np.ndarray, name: str, theta: np.ndarray | None = None) -> dict[str, Any]:
    """Check 3 of the module docstring: ``ok`` (no rival as good), the leg and each rival's fit."""
    from mars_lander_sim.diagnose.sensors import LEG_RIVALS

    cls = d.library_[name]
    leg = _leg_of_term(d, cls)
    st = getattr(d, "fit_state_", {}).get(name)
    box = box_rival(d)
    if (leg is None and box is None) or st is None or st.J is None:
        return {"ok": True, "note": "no rival form (no leg-local question, no force-scan box) or no Jacobian"}
    theta = np.asarray(st.x if theta is None else theta, dtype=float)
    blocks = d._zblocks()
    chan = np.array([c for c, _ in d._zsignals()])
    cnames, cfold = np.unique(chan, return_inverse=True)
    n = int(z_term.size)
    c_named = cv_chi2(st.J, z_term, blocks)
    c_nom = float(d._z_nominal @ d._z_nominal)
    out: dict[str, Any] = {"ok": True, "leg": leg, "cv_chi2_named": c_named, "cv_chi2_nominal": c_nom,
                           "n": n, "rivals": []}

    def judge(c: float, c_ref: float) -> bool:
        return rival_as_good(c, c_ref, n)

    rival_fits: list[tuple[Any, tuple[np.ndarray, np.ndarray, np.ndarray]]] = []
    held: list[list[np.ndarray]] = []
    if leg is not None:
        added = {r.name: r for r in LEG_RIVALS[leg]}
        d.library_.update(added)
        try:
            fits = refine_rivals(d, list(LEG_RIVALS[leg]), fit_rivals(d, list(LEG_RIVALS[leg])))
            fits = polish_rivals(d, list(LEG_RIVALS[leg]), fits)
            rival_fits = list(zip(LEG_RIVALS[leg], fits))
            # the channel hold-out of the named term and of every leg rival, one batch
            ccv = channel_cv(d, [(name, theta, st.J, z_term)] + [(rc.name, th, J, z) for rc, (th, z, J) in rival_fits],
                             parts=held)
        finally:
            for k in added:
                d.library_.pop(k, None)
    else:
        ccv = channel_cv(d, [(name, theta, st.J, z_term)])
    c_named_c = ccv[0]
    out["cv_chi2_named_channels"] = c_named_c
    diag = [(cv_chi2(J, z, blocks), c_c) for (_rc, (_th, z, J)), c_c in zip(rival_fits, ccv[1:])]
    # the same two hold-outs under the joint covariance D + U U^T (rivalfit.joint_rival_scores, session 16),
    # computed only when some rival holds out as well under the diagonal floor (~4 CPU s at n = 14 000)
    as_good = any(judge(c, c_named) or judge(c_c, c_named_c) for c, c_c in diag)
    jw = (JointWhitener(d) if as_good and all(hasattr(d, a) for a in ("recording_", "sigma_model_", "_zbasis"))
          else None)
    joint = (joint_rival_scores(jw, np.asarray(d._zbasis(), dtype=float), chan, blocks, cv_chi2,
                                [(st.J, z_term)] + [(J, z) for _rc, (_th, z, J) in rival_fits], held)
             if jw is not None and len(held) == len(rival_fits) + 1 else [])
    if joint:
        out["cv_chi2_named_joint"], out["cv_chi2_named_channels_joint"] = joint[0]
    for i, ((rc, (th, z, J)), (c, c_c)) in enumerate(zip(rival_fits, diag)):
        beats_diag = judge(c, c_named) or judge(c_c, c_named_c)
        # as good under the fits' diagonal floor: it must hold out as well under the joint covariance too
        beats = beats_diag and (not joint or judge(joint[i + 1][0], joint[0][0]) or judge(joint[i + 1][1], joint[0][1]))
        at_lim = rival_at_library_limit(rc, th, J)
        out["rivals"].append({"name": rc.name, "params": {p.name: float(v) for p, v in zip(rc.params, th)},
                              "chi2": float(z @ z), "cv_chi2": c, "cv_chi2_channels": c_c,
                              "cv_chi2_joint": joint[i + 1][0] if joint else None,
                              "cv_chi2_channels_joint": joint[i + 1][1] if joint else None,
                              "as_good_diagonal": bool(beats_diag),
                              "as_good_or_better": bool(beats), "at_library_limit": at_lim,
                              "library_limit_z": library_limit_z(rc, th, J)})
        out["ok"] = out["ok"] and not beats
    if box is not None:  # a time-local force: judged holding out time blocks and holding out channels
        F, z, J = box  # linear in F: the linearised hold-out is exact
        c_t = cv_chi2(J, z, blocks)
        c_c = cv_chi2(J, z, cfold.astype(float), folds=len(cnames))
        beats = judge(c_t, c_named) or judge(c_c, c_named_c)
        out["rivals"].append({"name": "force_box", "params": dict(zip(("F_z",) if F.size == 1 else ("F_x", "F_y"),
                                                                      (float(v) for v in F))),
                              "box_s": d.force_scan_["box_s"], "chi2": float(z @ z), "cv_chi2": c_t,
                              "cv_chi2_channels": c_c, "cv_chi2_named_channels": c_named_c,
                              "as_good_or_better": bool(beats)})
        out["ok"] = out["ok"] and not beats
    return out


#: Near alternatives are separated when their held-out chi^2 is worse than the named term's by
#: more than this many standard errors of the paired block-wise difference.
SEPARATION_Z = 2.0


def cv_blocks(J: np.ndarray, z: np.ndarray, blocks: np.ndarray, folds: int = CV_FOLDS) -> dict[float, float]:
    """Held-out chi^2 per time block (the folds of :func:`cv_chi2`): block id -> chi^2."""
    out: dict[float, float] = {}
    for te, zt in _cv_folds(J, z, blocks, folds):
        for b in np.unique(blocks[te]):
            sel = blocks[te] == b
            out[float(b)] = float(zt[sel] @ zt[sel])
    return out


def separation(d: Any, name: str, z_term: np.ndarray, alternatives: list[str]) -> dict[str, Any]:
    """Can the recording tell the named term from its near alternatives, out of sample?

    Each model (the named term at its fit, each alternative at its own) is scored by blocked
    cross-validation (:func:`cv_blocks`: 5 folds of 50 ms time blocks, one Gauss-Newton step per
    fold fitted on the others). Per block b the paired difference
    delta_b = chi^2_b(alternative) - chi^2_b(named); the alternative is *separated* when
    sum delta_b > ``SEPARATION_Z`` x sqrt(B) sd(delta_b) (B blocks): clearly worse out of sample,
    beyond the block-to-block spread. (In sample the two can be within 1 %: pad_friction and
    soil_stiffness, both scaling the pad forces, came within 1.25x of each other 9 times on four
    benchmark seeds, in both orders, and once the wrong one was named.) Since session 9 the same
    test runs on the residuals whitened by the detector's joint covariance D + U U^T as well
    (:class:`JointWhitener`); an alternative separated in either form is separated: under the
    fits' diagonal floor a late accelerometer drift weighs ~0.45 per sample and com_offset tied
    with it (benchmark seed 34; dev seed 92 rec_008: diagonal delta 1875 +- 1612, joint
    6421 +- 1477). ``tied``: the alternatives not separated in either form; the verdict is then
    ``ambiguous`` (both named as possible, neither confidently)."""
    st = getattr(d, "fit_state_", {})
    blocks = d._zblocks()
    if name not in st or st[name].J is None:
        return {"tied": [], "note": "no Jacobian for the named term"}
    base = cv_blocks(st[name].J, z_term, blocks)
    # the joint form needs the recording's noise and basis (a bare fit state: the diagonal form only)
    jw = JointWhitener(d) if all(hasattr(d, a) for a in ("recording_", "sigma_model_", "_zbasis")) else None
    base_j = cv_blocks(jw.white(st[name].J), jw.white(z_term), blocks) if jw is not None else {}
    out: dict[str, Any] = {"cv_chi2_named": float(sum(base.values())),
                           "cv_chi2_named_joint": float(sum(base_j.values())) if jw is not None else None,
                           "alternatives": [], "tied": []}
    for alt in alternatives:
        sa = st.get(alt)
        if sa is None or sa.J is None or sa.z is None:
            continue
        cb = cv_blocks(sa.J, sa.z, blocks)
        total, se = paired_blocks(base, cb)
        cj = cv_blocks(jw.white(sa.J), jw.white(sa.z), blocks) if jw is not None else {}
        total_j, se_j = paired_blocks(base_j, cj) if jw is not None else (float("nan"), float("nan"))
        sep = bool(total > SEPARATION_Z * se) or (jw is not None and bool(total_j > SEPARATION_Z * se_j))
        out["alternatives"].append({"name": alt, "cv_chi2": float(sum(cb.values())), "delta": total,
                                    "se": se, "cv_chi2_joint": float(sum(cj.values())) if jw is not None else None,
                                    "delta_joint": total_j if jw is not None else None,
                                    "se_joint": se_j if jw is not None else None, "separated": sep})
        if not sep:
            out["tied"].append(alt)
    return out


def noise_weights(d: Any) -> np.ndarray:
    """Per element of the residual vector (zvector.zvec order): s / sigma (1), s = sqrt(sigma^2 +
    sigma_m^2) the fits' per-sample floor, sigma the channel's noise alone; z * w is the residual
    over the noise alone."""
    rec, t0 = d.recording_, d.alignment_.t_touch_rec - 0.01
    parts = []
    for name in sorted(d.residuals_before_):
        w = rec.channels[name].t >= t0
        sg = np.asarray(d.alignment_.sigma[name], dtype=float)
        sm = d.sigma_model_.get(name)
        s = np.sqrt(sg ** 2 + (sm[w] ** 2 if sm is not None else 0.0))
        parts.append(np.nan_to_num(s / sg, nan=1.0).ravel())
    return np.concatenate(parts)


class JointWhitener:
    """The residual under the detector's joint covariance C = D + U U^T (detect.py's box scan:
    D the noise, U the model-uncertainty basis, uncertainty.uncertainty_basis), instead of the
    fits' diagonal floor diag(sigma^2 + sigma_m^2).

    With e = z w the residual over the noise (``noise_weights``) and V = U / sigma the basis in
    the same units, thin SVD V = Q S P^T: C^-1/2 = I + Q ((1 + S^2)^-1/2 - 1) Q^T (symmetric), so
    ``white(z) = C^-1/2 e`` has identity covariance where the model (nominal or with a term) is
    right, its square sum is e^T C^-1 e, and element k stays the sample k up to a low-rank mix:
    the time blocks of the cross-validation still apply. The fits' diagonal floor sigma_m is the
    conditions' marginal spread, 4-12 noise floors on the accelerometer late (docs/diagnose.md,
    "Session 8: late changes"): it weighs a slow drift at ~0.45 per sample, where the joint form
    charges only the part of a residual the conditions' correlated responses cannot make."""

    def __init__(self, d: Any) -> None:
        self.w = noise_weights(d)
        V = d._zbasis() * self.w[:, None]
        keep = np.isfinite(V).all(axis=0) & (np.abs(V).sum(axis=0) > 0)
        Q, S, _ = np.linalg.svd(V[:, keep], full_matrices=False) if keep.any() else (np.zeros((len(self.w), 0)), np.zeros(0), None)
        self.Q, self.f = Q, 1.0 / np.sqrt(1.0 + S ** 2) - 1.0

    def unwhite(self, e: np.ndarray) -> np.ndarray:
        """The inverse of :meth:`white`: z (n,) or (n, k) in z units from C^-1/2 (z w);
        (I + Q diag(f) Q^T)^-1 = I + Q diag(1 / (1 + f) - 1) Q^T (Q orthonormal, 1 + f > 0)."""
        g = 1.0 / (1.0 + self.f) - 1.0
        y = (e + self.Q @ (g[:, None] * (self.Q.T @ e))) if e.ndim == 2 else e + self.Q @ (g * (self.Q.T @ e))
        with np.errstate(divide="ignore", invalid="ignore"):
            out = y / (self.w if y.ndim == 1 else self.w[:, None])
        return np.asarray(np.where(np.isfinite(out), out, 0.0), dtype=np.float64)

    def white(self, z: np.ndarray) -> np.ndarray:
        """C^-1/2 (z w) for a residual vector (n,) or a Jacobian (n, k) in z units."""
        e = z * (self.w if z.ndim == 1 else self.w[:, None])
        return np.asarray(e + self.Q @ (self.f[:, None] * (self.Q.T @ e)) if e.ndim == 2
                          else e + self.Q @ (self.f * (self.Q.T @ e)), dtype=np.float64)


def joint_chi2(jw: JointWhitener, z: np.ndarray, J: np.ndarray | None) -> float:
    """e^T C^-1 e of a candidate's residual z (zvec units) after one Gauss-Newton step under C
    (its Jacobian J, z units; the fit minimised the diagonal form), 1."""
    ew = jw.white(z)
    if J is None or not np.all(np.isfinite(J)):
        return float(ew @ ew)
    Jw = jw.white(np.asarray(J, dtype=float))
    step = np.linalg.lstsq(Jw, ew, rcond=None)[0]
    r = ew - Jw @ step
    return float(r @ r)


def paired_blocks(base: dict[float, float], other: dict[float, float]) -> tuple[float, float]:
    """(sum over the common blocks of other_b - base_b, its standard error sqrt(B) sd), 1."""
    keys = sorted(set(base) & set(other))
    delta = np.array([other[k] - base[k] for k in keys])
    se = float(np.sqrt(len(delta)) * delta.std(ddof=1)) if len(delta) > 1 else float("inf")
    return float(delta.sum()), se
