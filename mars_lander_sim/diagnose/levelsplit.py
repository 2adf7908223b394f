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
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.diagnose.localfit import robust_cov

#: |z| of a parameter's high-minus-low difference above which a sensor term fails (docs/assumptions.md).
LEVEL_Z = 5.0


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
    """Check 7 for the fitted Diagnoser ``d`` and its sensor term ``name`` (fit state's J and z)."""
    st = getattr(d, "fit_state_", {}).get(name)
    if st is None or st.J is None or st.z is None:
        return {"ok": True, "note": "no Jacobian: not judged"}
    return level_check(st.J, st.z, d._zblocks(), d._zbasis(), [p.name for p in d.library_[name].params])
