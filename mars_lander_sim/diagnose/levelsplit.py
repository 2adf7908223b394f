"""Check 7 before a sensor term is named: its constants are the same at every signal level (issue 16).

A sensor law of the library (an accelerometer scale factor, a bracket resonance, a bias drift) is
linear in the signal it reads, with constant coefficients: a scale factor s_z is the same at the
3.7 m/s^2 of standing as at the 80 m/s^2 of the impact. A sensor that saturates or compresses at
high levels (a range too small for the impact, a nonlinear transducer) reads *less* at the peak
only; fitted over the whole record a scale factor reproduces the peak's deficit with a negative
s_z, and checks 1-6 can pass it: one channel mismatches, so there is no channel to hold out
(acceptance.py), and the deficit starts within 10 ms of touchdown, so there is no time before it
to hold out either (timeholdout.py). Its linearity is what tells it apart: fitted on the
high-level part of the record alone and on the rest alone, a true scale gives one value, a
saturation two. This is the sensor calibration engineer's linearity test, done on the fit.

The split, per parameter j: the elements of the normalised residual vector are ordered by that
parameter's Fisher information J_ij^2 (J the Jacobian of the residual at the fit, fitting.py's fit
state; for a scale factor J_ij is the signal's own level over its noise), and the elements holding
the upper half of it are "high", the others "low". On each part the parameter alone is refitted by
one Gauss-Newton step from the full fit (the others held), d_p = -(J_pj . z_p) / (J_pj . J_pj).
Their difference d_hi - d_lo is judged against its standard deviation: the block sandwich of each
part (its residual after its own step, blocks of zvector.zblocks; never below the white-noise
variance 1 / (J_pj . J_pj), which a part within one or two blocks - an impact's peak - would
otherwise undercut; the parts share no element, so the two are independent) plus the touchdown conditions' error propagated through both,
|g_hi - g_lo|^2 with g_p = (J_pj^T U_p) / (J_pj . J_pj) (the same error acts in both parts:
localfit.robust_cov's second term, taken on the difference). The term fails when some parameter's
|d_hi - d_lo| / sd exceeds LEVEL_Z (module constant below, with its calibration).

No new simulation: it reads the fit's Jacobian and residual.

The second statistic (session 10, :func:`law_check`): the non-linear sensor laws of the term's
flagged accelerometer axes (sensorlaws.py: saturation clip(f, -c, c) and dead band over their grids
of lawpropose.law_specs, cubic and asymmetric gain) as one added column r on top of the fitted
term, each made orthogonal to the term's own Jacobian (its parameters refitted with it: the law
against the linear scale, Frisch-Waugh), its weight's one Gauss-Newton step from the fit judged
by the same variance as a level-split part (:func:`_part`: block sandwich, never below white noise,
plus the touchdown conditions' error |g|^2). A weight of 1 is the law itself; the saturation and the
dead band count only with a positive weight (the law, not its inverse). The largest z over the laws
and their grids is the likelihood-ratio-like statistic; the term fails when it exceeds ``LAW_Z``.
A law may also stand INSTEAD of the term, not beside it (a dead band's offset after touchdown is
fitted by a bias drift's ramp, and what is left is orthogonal to nothing the law adds):
:func:`law_instead` compares the best law alone with the term in the flagged channels' whitened
residual, and the term fails when the law leaves less than ``LAW_RATIO`` of its excess.
It reads the law's columns off the nominal simulation (the sensor hook), no re-simulation.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.diagnose.localfit import robust_cov

#: |z| of a parameter's high-minus-low difference above which a sensor term fails (docs/assumptions.md).
LEVEL_Z = 5.0
#: z of the best non-linear law's weight on top of the fitted term above which a sensor term fails
#: (:func:`law_check`). Calibrated on right linear sensor terms, the term fitted on its own recording
#: (development seed 102 with `--truth-effect true_accel_scale/true_accel_drift/TrueAccelMount`, 8 named):
#: largest 2.54 (docs/diagnose.md, "Session 10: sensor-law proposals"); the level split's 5.
LAW_Z = 5.0
#: The law INSTEAD of the term (:func:`law_instead`): a sensor term fails when the best law alone
#: leaves less than this share of the term's own whitened excess (and that excess is above the
#: noise's spread).
LAW_RATIO = 0.5


def _part(j: np.ndarray, z: np.ndarray, U: np.ndarray | None, blocks: np.ndarray) -> tuple[float, float, np.ndarray | None]:
    """One part's 1-D Gauss-Newton step for a parameter column j, its block-sandwich variance and g_p."""
    a = float(j @ j)
    d = -float(j @ z) / a
    r = z + j * d                                          # the part's residual after its own step
    g = None if U is None or not U.size else (j @ U) / a
    # the block sandwich of the 1-parameter fit, never below the white-noise variance 1 / a (z is in
    # noise floors): a part inside one or two blocks (an impact's peak) has a sandwich of ~0, its
    # residual being orthogonal to j by construction
    return d, max(float(robust_cov(j[:, None], r, blocks)[0, 0]), 1.0 / a), g


def level_check(J: np.ndarray, z: np.ndarray, blocks: np.ndarray, U: np.ndarray | None,
                names: list[str]) -> dict[str, Any]:
    """The rule of the module docstring on arrays (J (n, k), z (n,), blocks (n,), U (n, m) or None,
    names the k parameter names). Returns ``ok``, ``max_abs_z``, ``threshold`` and, per parameter,
    the two parts' steps, the difference's sd and its z."""
    out: dict[str, Any] = {"ok": True, "threshold": LEVEL_Z, "max_abs_z": None, "params": {}}
    if J is None or J.size == 0:
        out["note"] = "no Jacobian"
        return out
    zs = []
    for k, name in enumerate(names):
        col = J[:, k]
        info = col ** 2
        if not np.any(info > 0):
            continue
        order = np.argsort(-info, kind="stable")
        cum = np.cumsum(info[order])
        hi = np.zeros(col.size, dtype=bool)
        hi[order[: int(np.searchsorted(cum, 0.5 * cum[-1])) + 1]] = True
        if hi.all():
            continue
        dh, vh, gh = _part(col[hi], z[hi], None if U is None else U[hi], blocks[hi])
        dl, vl, gl = _part(col[~hi], z[~hi], None if U is None else U[~hi], blocks[~hi])
        var = vh + vl + (0.0 if gh is None or gl is None else float((gh - gl) @ (gh - gl)))
        if not var > 0:
            continue
        sd = float(np.sqrt(var))
        zj = (dh - dl) / sd
        out["params"][name] = {"step_high": dh, "step_low": dl, "sd_difference": sd, "z": zj}
        zs.append(abs(zj))
    if zs:
        out["max_abs_z"] = float(max(zs))
        out["ok"] = bool(max(zs) <= LEVEL_Z)
    else:
        out["note"] = "no parameter is informed"
    return out
def applies(cls: Any) -> bool:
    """Check 7 judges the library's sensor terms (sensors.SENSOR_CANDIDATES)."""
    from mars_lander_sim.diagnose.sensors import SENSOR_CANDIDATES

    return any(cls is c or getattr(cls, "name", None) == c.name for c in SENSOR_CANDIDATES)


def sensor_levels(d: Any, name: str) -> dict[str, Any]:
    """Check 7 for the fitted Diagnoser ``d`` and its sensor term ``name`` (fit state's J and z):
    the level split and, beside it (``law``), the non-linear laws' statistic (:func:`law_check`);
    ``ok`` only when both pass."""
    st = getattr(d, "fit_state_", {}).get(name)
    if st is None or st.J is None or st.z is None:
        return {"ok": True, "note": "no Jacobian: not judged"}
    out = level_check(st.J, st.z, d._zblocks(), d._zbasis(), [p.name for p in d.library_[name].params])
    out["level_ok"] = out["ok"]
    out["law"] = law = law_check(d, name)
    out["ok"] = bool(out["ok"] and law["ok"])
    return out


def law_z(J: np.ndarray, z: np.ndarray, R: np.ndarray, blocks: np.ndarray, U: np.ndarray | None,
          one_sided: bool) -> tuple[float, int, float]:
    """The largest z of a law column of R (n, q) added to a fit (J (n, k), residual z): (z, column,
    step). Each column is made orthogonal to J, then :func:`_part`'s step and variance; one-sided:
    only a positive step counts."""
    Q = np.linalg.qr(J)[0] if J.size else np.zeros((z.size, 0))
    Rp = R - Q @ (Q.T @ R)
    best = (0.0, -1, 0.0)
    for q in range(Rp.shape[1]):
        r = Rp[:, q]
        if not float(r @ r) > 0:
            continue
        d, v, g = _part(r, z, U, blocks)
        sd = float(np.sqrt(v + (0.0 if g is None else float(g @ g))))
        zq = d / sd if sd > 0 else 0.0
        if (zq if one_sided else abs(zq)) > abs(best[0]):
            best = (zq, q, d)
    return best


def law_instead(d: Any, z_fit: np.ndarray) -> dict[str, Any]:
    """The best non-linear law alone against the fitted term (non-nested: a dead band against a bias
    drift, which a nested test cannot judge: the drift's ramp fits the dead band's offset), both in
    the flagged channels' whitened residual (propose.whitened, as lawpropose.propose_sensor_law):
    E = SS - n of the term's residual z_fit and of the law's, fitted on the whole record
    (lawpropose.law_fits). ``ok`` False when E_term > 5 sqrt(2 n) and E_law < LAW_RATIO E_term."""
    from mars_lander_sim.diagnose.lawpropose import law_fits
    from mars_lander_sim.diagnose.propose import whitened

    chan = np.array([c for c, _ in d._zsignals()])
    sel = np.isin(chan, sorted({m.channel for m in getattr(d, "mismatches_", [])}))
    n = int(sel.sum())
    zt = whitened(d, sel, np.asarray(z_fit, dtype=float)[sel], np.zeros((n, 0)))[0]
    e_term = float(zt @ zt) - n
    fits = [f for f in law_fits(d) if f["channel"] in ("accel", "imu")]
    out: dict[str, Any] = {"excess_term": e_term, "ratio": LAW_RATIO, "n": n, "ok": True}
    if not fits:
        return out
    best = min(fits, key=lambda f: f["ss"])
    out.update(excess_law=best["ss"] - n, law=f"{best['kind']} {best['signal']}", value=best["value"])
    out["ok"] = not (e_term > 5.0 * np.sqrt(2.0 * n) and best["ss"] - n < LAW_RATIO * e_term)
    return out


def law_check(d: Any, name: str) -> dict[str, Any]:
    """The second statistic of check 7 (module docstring) for the fitted sensor term ``name``:
    per law kind and flagged accelerometer axis its largest z; ``ok`` False when the largest
    exceeds ``LAW_Z``."""
    from mars_lander_sim.diagnose.lawpropose import _hook_columns, law_specs

    st = getattr(d, "fit_state_", {}).get(name)
    out: dict[str, Any] = {"ok": True, "threshold": LAW_Z, "max_z": None, "laws": {}}
    if st is None or st.J is None or st.z is None:
        out["note"] = "no Jacobian: not judged"
        return out
    J, z = np.asarray(st.J, dtype=float), np.asarray(st.z, dtype=float)
    blocks, U = d._zblocks(), d._zbasis()
    zs = []
    for sp in law_specs(d):
        if sp["channel"] not in ("accel", "imu"):
            continue
        R = _hook_columns(d, sp["cls"], list(sp["rows"]))
        zq, q, step = law_z(J, z, R, blocks, U, one_sided=sp["values"] is not None)
        key = f"{sp['kind']} {sp['signal']}"
        out["laws"][key] = {"z": zq, "step": step,
                            "value": None if sp["values"] is None or q < 0 else float(sp["values"][q])}
        zs.append(zq if sp["values"] is not None else abs(zq))
    if zs:
        out["max_z"] = float(max(zs))
        out["instead"] = ins = law_instead(d, z)
        out["ok"] = bool(max(zs) <= LAW_Z and ins["ok"])
    else:
        out["note"] = "no flagged accelerometer axis"
    return out
