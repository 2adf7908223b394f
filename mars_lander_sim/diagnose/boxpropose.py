"""A force-box proposal for an unexplained, body-level, late mismatch (issue 16, session 11).

A tank vent, a plume reflection or a cable snag on the body is a box of force on the main body,
possibly off the CoM (a moment too). The other proposal families express it only as runs of the
force scan's 10 ms horizontal elements (propose.py) or as a regression of the accelerometer residual
(sparse.accel_law); here it is fitted as what it is, by re-simulation, a parametric term

    F_W(t) = (F_x, F_y, F_z) w(t - t_0; T)   (world axes, N)
    M_B(t) = (M_x, M_y, M_z) w(t - t_0; T)   (body axes, N m: the moment about the CoM of a force
                                              applied at r_B, M = r_B x R^T F, Newton-Euler, Eq. 7-8)
    w(tau; T) = clip(min(tau, T - tau) / EDGE_S, 0, 1)   (1 on the box, linear EDGE_S edges)

(``BodyForceBoxTerm``), fitted on the fits' normalised residual vector z (zvector.zvec):
1. a start: the box start of the accelerometer's own change point (accelbox.accel_box) when there is
   one, else the force scan's; the length by variable projection over ``T_GRID_S`` (for each length
   the six amplitudes (F, M) by linear least squares from unit-amplitude runs; one batch of 36);
2. scipy.optimize.least_squares over all eight parameters (localfit.run_problems: trust-region
   reflective, bounds, the batched forward-difference rows), from that start;
3. out of sample, **each channel held out** (the accelerometer, the pose, the strokes): the six
   amplitudes refitted without it (one Gauss-Newton step from the optimum with the other channels'
   Jacobian rows, a ridge of prior sd ``PRIOR_SD``; the box's start and length kept: they are
   fitted on every channel, a leak of two parameters), that row re-simulated, and the held-out
   channel's residual compared with the nominal's on the scoring window [t_0 - 50 ms, t_0 + T +
   ``AFTER_S``]:
       share = 1 - sum_c (SS_c(held-out fit) - n_c) / sum_c (SS_c(nominal) - n_c),
   SS_c in noise units under the detector's covariance I + U U^T restricted to the window's samples of
   channel c (``gls_ss``; the fits' z divides by the model's marginal uncertainty as well, and there a
   525 N pulse's window held less than its noise),
   computed only where the window's excess exceeds 5 sqrt(2 n) (a chi^2's spread). Time blocks
   cannot judge a time-local box (its column lives in one block), so channels are held out, as in
   propose.py.
Proposed only when the share reaches lasso.MIN_SHARE (50 %); the parameters and their block-robust
standard deviations (localfit.robust_cov with the model-uncertainty basis) go into the verdict, with
the application point r_perp = (F_B x M_B) / |F_B|^2 (the point on the force's line nearest the CoM,
body axes, m) and the moment's part along the force (0 for a force at a point).
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mars_lander_sim.diagnose.boxterm import EDGE_S as EDGE_S  # re-exported: the term lives in boxterm.py
from mars_lander_sim.diagnose.boxterm import NAME, BodyForceBoxTerm, not_proposed, wrench_label
from mars_lander_sim.diagnose.propose import noise_ratio

FloatArray = NDArray[np.float64]

#: The scoring window runs this long after the box's end, s (the pose's displacement lingers).
AFTER_S = 0.25
#: least_squares evaluations of the box fit (each one batch of 9 rows).
MAX_NFEV = 6
#: Box lengths of the start's variable projection, s (geometric, ~1.5x apart), and the longest box, s.
T_GRID_S = (0.03, 0.05, 0.08, 0.12, 0.18, 0.27)
T_MAX_S = 0.30
#: Amplitude of the unit runs (N, N m) and the prior sd of the amplitudes in the held-out refits
#: (N, N m: a ridge that keeps a channel-less refit from extrapolating along a direction only the
#: held-out channel constrains).
UNIT = 400.0
PRIOR_SD = 2000.0
#: Whether with_box also fits a force that holds to the end of the record (holdpropose.py, session 17).
HOLD_ENABLED = True


def channel_groups(d: Any) -> FloatArray:
    """Held-out group of every element of z (zvec order): 0 accelerometer / IMU, 1 pose, 2 strokes,
    3 anything else."""
    ids = {"accel": 0, "imu": 0, "pose": 1, "strokes": 2}
    return np.array([ids.get(c, 3) for c, _ in d._zsignals()], dtype=float)


def _row(F: FloatArray, M: FloatArray, t0: float, T: float) -> FloatArray:
    return np.array([*F, *M, t0, T], dtype=float)


def start_box(d: Any) -> tuple[float, float] | None:
    """The start box (t_0, t_1) on the recording clock, s: the accelerometer change point's box
    (accelbox.accel_box, ``d.accel_box_``), else the force scan's detected box, else the pad scan's box
    where it placed the mismatch (padforce.detect; seed 105 rec_009, a 361 N box off the CoM: pad scan,
    no leg), else None."""
    ab = getattr(d, "accel_box_", None)
    if ab and ab.get("detected"):
        return float(ab["t0_s"]), float(ab["t1_s"])
    fs = getattr(d, "force_scan_", None) or {}
    if fs.get("detected") and fs.get("box_s"):
        return float(fs.get("onset_s", fs["box_s"][0])), float(fs["box_s"][1])
    pad = getattr(d, "pad_scan_", None) or {}
    if pad.get("used") and pad.get("box_s"):  # the pad scan placed it (no leg: is_body_level)
        return float(pad["box_s"][0]), float(pad["box_s"][1])
    return None


def is_body_level(d: Any) -> bool:
    """The located mismatch is the body's: no pad scan leg (padforce.detect), and no stroke signal among
    the signals of the located onset's change point unless the onset took the accelerometer box's start
    there (onset.body_level: the strokes of two or more legs, or a box that starts after them)."""
    pad = getattr(d, "pad_scan_", None) or {}
    if pad.get("used") and pad.get("leg") is not None:
        return False
    cp = getattr(d, "onset_changepoint_", None) or {}
    if cp.get("accel_box_s") is not None:
        return True
    return not any(str(s).startswith("strokes.") for s in cp.get("signals") or [])


def propose_box(d: Any) -> dict[str, Any]:
    """The force-box proposal of an unexplained Diagnoser ``d`` (module doc), or why there is none. A late
    body force found behind a leg's alarm (latebody.revise, ``d.late_body_``) brings its own fit."""
    none: dict[str, Any] = {"status": "", "share_out_of_sample": None, "terms": []}
    lb = getattr(d, "late_body_", None) or {}
    if lb.get("accepted") and lb.get("_fit") is not None:
        return dict(lb["_fit"])
    if not is_body_level(d):
        return {**none, "status": "not body-level: the located mismatch starts on a leg's strokes or at a pad"}
    box = start_box(d)
    if box is None:
        return {**none, "status": "no body-force box located (accelerometer change point, force scan)"}
    return fit_box(d, box)


def fit_box(d: Any, box: tuple[float, float], keep_z: bool = False) -> dict[str, Any]:
    """The force-box fit and its out-of-sample score (module doc, steps 1-3) from a start box (t_0, t_1)
    (recording clock, s). With ``keep_z`` the fitted residual vector (zvector order) is kept under "_z"
    (not JSON: latebody.py pops it)."""
    from mars_lander_sim.diagnose.lasso import MIN_SHARE
    from mars_lander_sim.diagnose.localfit import Problem, run_problems

    none: dict[str, Any] = {"status": "", "share_out_of_sample": None, "terms": []}
    off = float(d.alignment_.offset)
    t_td = float(d.alignment_.t_touch_rec)
    t0s, T0 = box[0] - off, float(np.clip(box[1] - box[0], 0.02, T_MAX_S))
    d.library_[NAME] = BodyForceBoxTerm
    try:
        z0 = d._z_nominal
        Ts = [T for T in T_GRID_S if T <= T_MAX_S] or [T0]
        rows = [(NAME, _row(u[:3], u[3:], t0s, T)) for T in Ts for u in np.eye(6) * UNIT]
        zs = d._batch_z(rows)
        fits = []
        for i, T in enumerate(Ts):  # variable projection: the amplitudes linear for each length
            Jt = np.column_stack([(z - z0) / UNIT for z in zs[6 * i: 6 * i + 6]])
            a = np.linalg.lstsq(Jt, -z0, rcond=None)[0]
            fits.append((float(np.sum((z0 + Jt @ a) ** 2)), T, a))
        _, T1, a1 = min(fits, key=lambda f: f[0])
        x0 = _row(a1[:3], a1[3:], t0s, T1)
        lo = np.array([p.lo for p in BodyForceBoxTerm.params])
        hi = np.array([p.hi for p in BodyForceBoxTerm.params])
        lo[6], hi[6] = t0s - 0.03, t0s + 0.03
        lo[7], hi[7] = 0.01, T_MAX_S
        scale = np.array([p.scale for p in BodyForceBoxTerm.params])
        prob = Problem(NAME, x0, lo, hi, 0.01 * scale)
        run_problems([prob], d._batch_z, {NAME: scale}, max_nfev=MAX_NFEV)
        if prob.x is None or prob.J is None or prob.z is None:
            return {**none, "status": "the box fit failed (least_squares)"}
        x, J, z = prob.x, prob.J, prob.z
        t_el = _ztimes(d)
        win = (t_el >= x[6] + off - 0.05) & (t_el <= x[6] + off + x[7] + AFTER_S)
        share, share_in, excess, n, per, sd = score_held_out(d, NAME, x, J, z, z0, lo, hi, win)
    finally:
        d.library_.pop(NAME, None)
    out = _result(d, x, sd, share, share_in, excess, n, per, MIN_SHARE, t_td, off)
    if keep_z:
        out["_z"] = z
    return out


def score_held_out(d: Any, name: str, x: FloatArray, J: FloatArray, z: FloatArray, z0: FloatArray, lo: FloatArray,
                   hi: FloatArray, win: FloatArray) -> tuple[float | None, float | None, float, float, dict[str, Any],
                                                          FloatArray]:
    """Step 3 of the module doc for a fitted body-force row ``x`` of term ``name`` (six amplitudes F, M
    first, then its timing; ``J``, ``z`` the fit's Jacobian and residual, ``z0`` the nominal's, zvec
    order) on the scoring window ``win`` (a mask over z): each channel held out, the amplitudes refitted
    without it (the timing kept), re-simulated, its SS in noise units (``gls_ss``). Returns (share out
    of sample or None where the window's excess is within the noise's spread, share in sample, the
    excess, n, per channel, the block-robust sd of x)."""
    from mars_lander_sim.diagnose.localfit import robust_cov

    grp = channel_groups(d)
    rows, held = [], []
    ridge = np.diag(1.0 / np.full(6, PRIOR_SD))
    for g in np.unique(grp[win]):  # the amplitudes refitted without channel g (the box's timing kept)
        keep = grp != g
        A = np.vstack([J[keep, :6], ridge])
        step = -np.linalg.lstsq(A, np.concatenate([z[keep], np.zeros(6)]), rcond=None)[0]
        rows.append((name, np.clip(x + np.concatenate([step, [0.0, 0.0]]), lo, hi)))
        held.append(g)
    zh = d._batch_z(rows) if rows else []
    ratio = noise_ratio(d)                       # z -> noise units, per element (the fits' z divides by
    # the model's marginal uncertainty too, which hid a 525 N pulse: seed 31 rec_001 of
    # test_diagnose_outside's late_pulse, window excess -2689 over n = 8271)
    Ub = d._zbasis() * ratio[:, None]            # the model-uncertainty basis in noise units
    ss_cv = ss0 = n = 0.0
    per = {}
    for g, zc in zip(held, zh):
        sel = win & (grp == g)
        a0, ac = gls_ss(z0[sel] * ratio[sel], Ub[sel]), gls_ss(zc[sel] * ratio[sel], Ub[sel])
        ss_cv += ac
        ss0 += a0
        n += float(sel.sum())
        per[["accelerometer", "pose", "strokes", "other"][int(g)]] = {
            "ss_nominal": a0, "ss_held_out_fit": ac, "n": int(sel.sum()),
            "ss_nominal_z": float(z0[sel] @ z0[sel]), "ss_held_out_fit_z": float(zc[sel] @ zc[sel])}
    excess = ss0 - n
    share = None if excess <= 5.0 * np.sqrt(2.0 * max(n, 1.0)) else min(1.0, 1.0 - (ss_cv - n) / excess)
    in_win = sum(gls_ss(z[win & (grp == g)] * ratio[win & (grp == g)], Ub[win & (grp == g)]) for g in held)
    share_in = None if excess <= 0 else min(1.0, 1.0 - (in_win - n) / excess)
    from mars_lander_sim.diagnose.zvector import zgroups
    C = robust_cov(J, z, d._zblocks(), d._zbasis(), groups=zgroups(d))  # with the form error (group jackknife)
    sd = np.sqrt(np.clip(np.diag(C), 0.0, None))
    return share, share_in, excess, n, per, sd


def gls_ss(e: FloatArray, U: FloatArray) -> float:
    """e^T (I + U U^T)^-1 e (Woodbury): the sum of squares of a residual e in noise units under the
    detector's covariance (white noise plus the model's own uncertainty basis U in noise units,
    detect.py), whose expectation is about len(e) where the model is right."""
    if not U.size:
        return float(e @ e)
    b = U.T @ e
    return float(e @ e - b @ np.linalg.solve(np.eye(U.shape[1]) + U.T @ U, b))


def _ztimes(d: Any) -> FloatArray:
    from mars_lander_sim.diagnose.zvector import ztimes
    return ztimes(d)


def application_point(Fb: FloatArray, M: FloatArray) -> tuple[FloatArray, float]:
    """The point r_perp (body axes, m) on the line of a force Fb (body axes, N) nearest the CoM whose
    moment r x Fb is the part of M (N m) normal to Fb, r_perp = (Fb x M) / |Fb|^2, and the part of M
    along Fb (N m; 0 for a force applied at a point). (0, 0) for Fb = 0."""
    f2 = float(Fb @ Fb)
    if f2 <= 0.0:
        return np.zeros(3), 0.0
    return np.cross(Fb, M) / f2, float(M @ Fb) / np.sqrt(f2)


def _result(d: Any, x: FloatArray, sd: FloatArray, share: float | None, share_in: float | None, excess: float,
            n: float, per: dict[str, Any], min_share: float, t_td: float, off: float) -> dict[str, Any]:
    """The proposal's JSON (strict: no NaN): parameters, uncertainties, the application point."""
    t_mid = x[6] + 0.5 * x[7]
    run = d.nominal_run_
    q = np.array([np.interp(t_mid, np.asarray(run.traj.t), np.asarray(run.traj.quat[0])[:, j]) for j in range(4)])
    R = Rotation.from_quat(q / np.linalg.norm(q)).as_matrix()
    Fb = R.T @ x[:3]
    r_perp, m_par = application_point(Fb, x[3:6])
    names = [p.name for p in BodyForceBoxTerm.params]
    vals = {k: float(v) for k, v in zip(names, x)}
    vals["t_0"] = float(x[6] + off - t_td)
    stds = {k: (float(v) if np.isfinite(v) else None) for k, v in zip(names, sd)}
    a, b = vals["t_0"], vals["t_0"] + vals["T"]
    base = {"space": "fitted on the fits' normalised residual (zvector.zvec); scored in noise units under the "
                     "detector's covariance I + U U^T (gls_ss)", "held_out": "channels", "bases": 8,
            "params": vals, "param_std": stds, "param_units": {p.name: p.unit for p in BodyForceBoxTerm.params},
            "t_0_meaning": "box start after touchdown, s (recording's touchdown)",
            "force_body_n": [float(v) for v in Fb], "application_point_body_m": [float(v) for v in r_perp],
            "moment_along_force_n_m": m_par, "window_excess": float(excess), "window_n": int(n),
            "share_out_of_sample": share, "share_in_sample": share_in, "per_channel": per,
            "box_after_touchdown_s": [float(a), float(b)],
            "note": "a box of force on the main body (world axes) with a moment (body axes), fitted by "
                    "re-simulation (least_squares); share = out-of-sample fraction of the scoring window's "
                    "excess over its noise, each channel held out"}
    stop = not_proposed(base, share, excess, n, min_share, "a body-force box")
    if stop is not None:
        return stop
    label = f"{wrench_label(vals)} on [{1e3 * a:.0f}, {1e3 * b:.0f}] ms after touchdown"
    term = {"kind": "body_force_box", "label": label, "equation": label, "unit": "N",
            "weight": float(np.linalg.norm(x[:3])), "rms_force_N": float(np.linalg.norm(x[:3])),  # |F| on the box
            "t0_after_touchdown_s": float(a), "t1_after_touchdown_s": float(b),
            "share_out_of_sample": share}
    return {**base, "status": "proposed", "terms": [term]}


def with_box(d: Any, sparse: dict[str, Any]) -> dict[str, Any]:
    """The sparse proposal ``sparse`` (sparse.propose_term) with the force-box family added: it becomes
    the proposal when it is proposed with a larger out-of-sample share than the one there, else it is
    listed under ``also``. Any failure of the box fit is reported in its entry, never raised."""
    from mars_lander_sim.common.errors import LanderError

    import time

    c0 = time.process_time()
    lb = None
    if getattr(d, "alignment_", None) is not None:  # a late body force behind a leg's alarm (latebody.py)
        from mars_lander_sim.diagnose.latebody import public, revise
        try:
            lb = public(revise(d, fit_box))
        except (LanderError, np.linalg.LinAlgError, ValueError) as e:
            d.late_body_ = lb = {"accepted": False, "why": f"the late body check failed: {e}"}
    try:
        box = propose_box(d)
    except (LanderError, np.linalg.LinAlgError, ValueError) as e:
        box = {"status": f"the box fit failed: {e}", "share_out_of_sample": None, "terms": []}
    box["cpu_s"] = time.process_time() - c0
    if lb is not None:
        box["late_body"] = lb
    out = _better(sparse, {**box, "family": "body force box"})
    if HOLD_ENABLED and getattr(d, "alignment_", None) is not None:  # a force that holds (holdpropose.py, s17)
        from mars_lander_sim.diagnose.holdpropose import fit_hold, take_onset
        c1 = time.process_time()
        try:
            hold = fit_hold(d, score_held_out)
        except (LanderError, np.linalg.LinAlgError, ValueError) as e:
            hold = {"family": "held body force", "status": f"the held-force fit failed: {e}",
                    "share_out_of_sample": None, "terms": []}
        hold["cpu_s"] = time.process_time() - c1
        out = _better(out, hold)
        if out.get("family") == "held body force":
            out["onset_taken"] = take_onset(d, out)
    return out


def _better(sparse: dict[str, Any], fam: dict[str, Any]) -> dict[str, Any]:
    """The proposal ``sparse`` with a family's result ``fam`` (its "family" named) added: ``fam`` becomes
    the proposal when it is proposed with a larger out-of-sample share than the one there, else it is
    listed under ``also``."""
    entry = {"family": fam.get("family"), **{k: v for k, v in fam.items() if k != "terms"}}
    cur = float(sparse.get("share_out_of_sample") or -np.inf) if sparse.get("status") == "proposed" else -np.inf
    if fam.get("status") == "proposed" and float(fam["share_out_of_sample"]) > cur:
        # the previous answer first (a proposed family's entry, or the "nothing sensible" summary, whose
        # fields are the response-space law's, sparse.propose_term)
        prev = {"family": sparse.get("family") or "local forms",
                **{k: v for k, v in sparse.items() if k not in ("terms", "also", "family")}}
        return {**fam, "also": [prev] + list(sparse.get("also") or [])}
    return {**sparse, "also": list(sparse.get("also") or []) + [entry]}
