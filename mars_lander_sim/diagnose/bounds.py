"""Check 8 of the decision: a named term may not have a parameter held at the edge of its range.

Every candidate parameter has a physical range [lo, hi] (``Param.lo``, ``Param.hi``: a slosh
frequency 0.5-12 Hz, a friction force 0-3000 N, a fraction 0-1). The fits are bounded there
(localfit.py, polish.py clip to it). A fit that ends *on* a bound and is held there by the data
is telling that the recording wants something the term cannot express: the value it takes is
the bound's, not the data's, and its residual, its uncertainty (tiny for a parameter pinned to a
bound: seed 141 rec_003's f_s 0.500 +- 0.016 Hz) and its hold-outs describe another model than
the term's physics. (Found by late12 on development
seed 141 rec_003: a late 24 Hz oscillating body force of 1.3 kN was named propellant_slosh with
f_s at its 0.5 Hz lower bound, m_s 7.4 kg; docs/diagnose.md, "Late body forces, session 12".)

The rule, for every parameter j of the best term with a finite range:

* **at the bound**: the fitted value x_j lies within ``BOUND_TOL`` of the range from a bound b
  (measured in the parameter's own grid metric, grid.axis_values: the logarithm for a positive
  scale parameter whose range spans more than 5x, e.g. a frequency; linear otherwise), and
  b is not the parameter's ``null`` (a parameter at its null bound is that part of the term
  absent - c_v = 0 for a pure Coulomb friction, m_s = 0 -, which check 6, decide.significance,
  judges);
* **held there** by the data, either of:
  - *determined at the bound*: its standard deviation (the block-robust sd the verdict reports)
    is small against the bound's distance from the parameter's null, |b - null| > ``SIGNIFICANCE_Z``
    sd (the same two-sided 95 % level as check 6): the data exclude the term's reference value, so
    the range, not the data's uncertainty, ended the fit;
  - *pulled out*: the data's own optimum lies beyond b. Linearised at the fit (its residual z and
    Jacobian J in the metric it was fitted in, the diagonal z or, after decide.joint_refine, the
    whitened one), the unconstrained Gauss-Newton step delta = -(J^T J)^+ J^T z over all the
    term's parameters moves x_j past b by more than ``SIGNIFICANCE_Z`` sd (a one-sided score test
    of the bound's constraint).
  A parameter resting on a bound without either (a flat direction of the fit that ended there, sd
  comparable to the range: a slosh height the data hardly see) does not fail the check.

Why not the score test alone (the first version): on seed 141 rec_003 the slosh at f_s = 0.5 Hz is
near the mode's degenerate limit (a mass that does not follow the body horizontally over the
~1 s record, F_B ~ m_s (R^T f)_xy), and its linearised optimum sat on the bound itself: the
unconstrained step went 0.0016 Hz past it (z_past 0.10, sd 0.016 Hz, joint metric), so "pulled
out" did not fire, while |0.5 - 3.0| Hz is 150 sd: determined at the bound. A truth exactly at an
edge the physics can reach (an accelerometer mount the whole reading passes through, accel_mount
a = 1; truth.TrueAccelMount) would be determined there too and answered unexplained, a miss: such
an edge is declared ``Param.attainable`` and not checked (session 14; a range is never extended
past its physics to get round the check).

When J is not available at the fitted point (an unrefined grid point) only the first test is
made; without a finite sd the parameter counts as determined. The term is then not named: the
verdict is ``unexplained`` (with the proposal of the unexplained path), and the reason names
the parameter and its bound.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.diagnose.grid import BOUND_TOL, geometric, within_range_tol

#: re-exported: they live in grid.py, below acceptance.py, so rivalfit.py takes them without a cycle
__all__ = ["BOUND_TOL", "within_range_tol"]

#: Check 6: a term is named only if some parameter is at least this many of its standard
#: deviations (the block-robust ones the verdict reports) from the value that means "absent"
#: (Param.null): the two-sided 95 % level. Found on the lead's blind outside corpus of session 8
#: (a hard soil layer under one pad named com_offset with d_x -6.4 +- 5.7 mm, d_y 4.9 +- 3.6 mm,
#: largest 1.36); over the 211 named verdicts on record then, the next lowest was 2.04 (a right
#: strut_friction_leg3), so the level is close to right terms too: a miss, never a wrong name.
#: Check 8 uses the same level for "held there": the bound this many sd from the null, or the
#: unconstrained optimum this many sd past it. Defined here, the lower module, and imported by decide.py.
SIGNIFICANCE_Z = 2.0


def near_bound(p: Any, x: float, tol: float = BOUND_TOL) -> float | None:
    """The bound of parameter ``p`` (lo or hi) that ``x`` lies within ``tol`` of its range from,
    None if neither (or the range is not finite); a bound equal to ``p.null`` or one of
    ``p.attainable`` (a value the physics takes exactly, Param) does not count."""
    reachable = tuple(float(v) for v in getattr(p, "attainable", ()))
    lo, hi = float(p.lo), float(p.hi)
    if not (np.isfinite(lo) and np.isfinite(hi)) or hi <= lo:
        return None
    if geometric(p):
        u, ulo, uhi = np.log(max(x, lo)), np.log(lo), np.log(hi)
    else:
        u, ulo, uhi = x, lo, hi
    span = uhi - ulo
    for b, ub in ((lo, ulo), (hi, uhi)):
        if abs(u - ub) <= tol * span and not np.isclose(b, float(p.null)) and not any(np.isclose(b, v) for v in reachable):
            return b
    return None


def unconstrained_step(J: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Gauss-Newton step -(J^T J)^+ J^T z (pseudo-inverse: a zero column moves nothing)."""
    return -np.linalg.lstsq(J, z, rcond=None)[0]


def _fit_linearisation(d: Any, best: dict[str, Any], theta: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(J, z) of the best term at its fitted point, in the metric it was fitted in; None when the
    fit's state is not at ``theta`` (or has no Jacobian)."""
    st = getattr(d, "fit_state_", {}).get(best["name"])
    if st is None or st.J is None or st.z is None or st.x is None or np.size(st.J) == 0:
        return None
    if not np.allclose(np.asarray(st.x, dtype=float), theta, rtol=1e-9, atol=1e-12):
        return None
    J, z = np.asarray(st.J, dtype=float), np.asarray(st.z, dtype=float)
    if best.get("fit_metric") == "joint":  # decide.joint_refine's optimum is the whitened one
        from mars_lander_sim.diagnose.acceptance import JointWhitener
        jw = JointWhitener(d)
        J, z = jw.white(J), jw.white(z)
    return J, z


def bound_check(d: Any, best: dict[str, Any], cls: Any,
                lin: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, Any]:
    """Check 8 (module doc) of the best term's fit ``best`` (a ranking entry) of class ``cls``;
    ``lin`` = (J, z) overrides the fit's own linearisation (tests). Returns ``ok`` and, per
    parameter at a bound, its value, bound, sd, |bound - null| in sd (``z_null``, ``determined``), the
    unconstrained value and its z past the bound (``pulled_out``), and ``held`` (either)."""
    theta = np.array([float(best["params"][p.name]) for p in cls.params])
    lin = lin if lin is not None else _fit_linearisation(d, best, theta)
    step = unconstrained_step(*lin) if lin is not None else None
    out: list[dict[str, Any]] = []
    for j, p in enumerate(cls.params):
        b = near_bound(p, float(theta[j]))
        if b is None:
            continue
        sd_raw = (best.get("param_std") or {}).get(p.name)
        sd = np.nan if sd_raw is None else float(sd_raw)
        # |b - null| in sd: inf where the sd is unknown (never a name resting on a bound unmeasured)
        z_null = abs(b - float(p.null)) / sd if np.isfinite(sd) and sd > 0 else np.inf
        row: dict[str, Any] = {"param": p.name, "value": float(theta[j]), "bound": float(b), "sd": sd,
                               "z_null": float(z_null), "determined": bool(z_null > SIGNIFICANCE_Z),
                               "unconstrained": None, "z_past": None, "pulled_out": False}
        if step is not None:
            x_free = float(theta[j] + step[j])
            past = (b - x_free) if b == float(p.lo) else (x_free - b)  # > 0: beyond the bound
            z = past / sd if np.isfinite(sd) and sd > 0 else (np.inf if past > 0 else -np.inf)
            row.update(unconstrained=x_free, z_past=float(z), pulled_out=bool(z > SIGNIFICANCE_Z))
        row["held"] = bool(row["determined"] or row["pulled_out"])
        out.append(row)
    return {"ok": not any(r["held"] for r in out), "at_bound": out, "tol": BOUND_TOL,
            "threshold": SIGNIFICANCE_Z, "linearised": lin is not None}
