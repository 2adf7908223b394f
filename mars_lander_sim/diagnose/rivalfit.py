"""The rival local forms' fits (check 3 of acceptance.py): where each rival starts, its Gauss-Newton
from absent, the candidates' least_squares stage and polish, and where a fitted rival sits at the
limit at which it becomes the library's own form. acceptance.rivals scores them out of sample, also
under the joint covariance (joint_rival_scores, session 16). Moved out of acceptance.py in session 15."""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.diagnose.grid import within_range_tol

#: A rival parameter fewer than this many of its sd from its library limit is at it: the two-sided
#: 95 % level of checks 6 and 8 (bounds.SIGNIFICANCE_Z, not imported: bounds.py uses acceptance.py,
#: which uses this module; test_diagnose_rival_limit15 keeps the two equal).
LIMIT_Z = 2.0

#: Residual evaluations of the rivals' local stage (after two Gauss-Newton steps from absent).
RIVAL_NFEV = 8


def rival_starts(c: Any) -> list[np.ndarray]:
    """Where rival class ``c``'s Gauss-Newton starts: absent (every ``Param.null``), and absent with
    one parameter moved to each value of the class's ``starts`` (name -> values), for a parameter
    the law's derivative vanishes beyond: a binding past a stroke D_b deeper than the leg's strokes
    has no force and no Jacobian, so from D_b = 6 mm alone it never moved on a leg whose strokes
    reached 4.4 mm (seed 80 rec_001, a binding from 3.5 mm, named strut_friction_leg3). A start
    must keep the term absent (its amplitude at null): the first step's base residual is the
    nominal's."""
    th0 = np.array([p.null for p in c.params], dtype=float)
    out = [th0]
    names = [p.name for p in c.params]
    for name, vals in (getattr(c, "starts", None) or {}).items():
        for v in vals:
            t = th0.copy()
            t[names.index(name)] = float(v)
            out.append(t)
    return out


def fit_rivals(d: Any, classes: list[Any], iters: int = 2) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(theta, z, J) per rival term: Gauss-Newton from each of its starts (:func:`rival_starts`),
    ``iters`` re-simulated steps with forward differences of 0.1 scale, parameters clipped to the
    bounds, the start of least chi^2 kept; all rivals and starts in one batch per iteration
    (``d._batch_z``)."""
    starts = [rival_starts(c) for c in classes]
    owner = [i for i, st in enumerate(starts) for _ in st]
    fits = _gauss_newton_rivals(d, [classes[i] for i in owner], [t for st in starts for t in st], iters)
    best: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for i, f in zip(owner, fits):
        if i not in best or float(f[1] @ f[1]) < float(best[i][1] @ best[i][1]):
            best[i] = f
    return [best[i] for i in range(len(classes))]


def _gauss_newton_rivals(d: Any, classes: list[Any], theta: list[np.ndarray], iters: int
                         ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """fit_rivals' Gauss-Newton, one item per (class, start ``theta``)."""
    lo = [np.array([p.lo for p in c.params]) for c in classes]
    hi = [np.array([p.hi for p in c.params]) for c in classes]
    h = [np.array([0.1 * p.scale for p in c.params]) for c in classes]
    theta = [np.asarray(t, dtype=float).copy() for t in theta]
    z = [d._z_nominal for _ in classes]
    J = [np.zeros((d._z_nominal.size, len(t))) for t in theta]
    for it in range(iters + 1):
        rows, where = [], []
        for i, c in enumerate(classes):
            k = len(theta[i])
            if it > 0:
                rows.append((c.name, theta[i]))
            rows += [(c.name, theta[i] + h[i][j] * np.eye(k)[j]) for j in range(k)]
            where.append((len(rows) - k - (1 if it > 0 else 0), k))
        zs = d._batch_z(rows)
        for i, (i0, k) in enumerate(where):
            if it > 0:
                z[i] = zs[i0]
                i0 += 1
            J[i] = np.column_stack([(zs[i0 + j] - z[i]) / h[i][j] for j in range(k)])
            if it < iters:
                theta[i] = np.clip(theta[i] - np.linalg.lstsq(J[i], z[i], rcond=None)[0], lo[i], hi[i])
    return list(zip(theta, z, J))


def refine_rivals(d: Any, classes: list[Any], fits: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
                  max_nfev: int = RIVAL_NFEV) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The rivals' Gauss-Newton fits refined by the candidates' own local stage (localfit:
    least_squares, trust-region reflective within the bounds, all rivals batched), kept where
    they improve. Two Gauss-Newton steps from absent are not enough for a large effect: a one-pad
    soil change (s = -0.40) stopped at s_K = -0.29 with 4x the chi^2 of the wrong-form named term."""
    from mars_lander_sim.diagnose.localfit import Problem, run_problems

    probs = [Problem(c.name, np.asarray(th, dtype=float).copy(), np.array([p.lo for p in c.params]),
                     np.array([p.hi for p in c.params]), np.array([0.01 * p.scale for p in c.params]))
             for c, (th, _z, _J) in zip(classes, fits)]
    run_problems(probs, d._batch_z, {c.name: np.array([p.scale for p in c.params]) for c in classes}, max_nfev=max_nfev)
    out = []
    for pr, (th, z, J) in zip(probs, fits):
        if pr.x is not None and pr.z is not None and pr.J is not None and pr.chi2 < float(z @ z):
            out.append((pr.x, pr.z, pr.J))
        else:
            out.append((th, z, J))
    return out


def polish_rivals(d: Any, classes: list[Any], fits: list[tuple[np.ndarray, np.ndarray, np.ndarray]]
                  ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The rivals polished as the named term was (polish.py: wide central differences, the
    final stage of configfit.refine), kept where they improve: a named term polished against
    rivals that are not would be favoured by the fit's numerics, not by the data."""
    from mars_lander_sim.diagnose.polish import polish_all

    res = polish_all([(c.name, c, np.asarray(th, dtype=float)) for c, (th, _z, _J) in zip(classes, fits)], d._batch_z)
    return [(x, z, J) if c < float(z0 @ z0) else (th, z0, J0)
            for (x, z, J, c), (th, z0, J0) in zip(res, fits)]


def rival_at_library_limit(rc: Any, theta: np.ndarray, J: np.ndarray | None = None) -> str | None:
    """The parameter of rival class ``rc`` fitted at the edge of its range where the rival becomes
    the library form it stands against (the class's ``library_limit``, name -> value), None if
    none: within grid.BOUND_TOL of the range from it (grid metric), or, given the rival's
    Jacobian ``J`` at ``theta`` (of its whitened residual), fewer than ``LIMIT_Z`` of its
    standard deviations from it ((J^T J)^-1: the white-noise sd, smaller than the block-robust one,
    so this side errs towards refusing). Such a fit is not a form outside the library - the data
    do not place it away from the library's form -: reported with the rival and in the verdict's
    reason, not a decision.

    Found on three one-leg Stribeck frictions (the answer strut_friction_legN), each answered
    unexplained because strut_bind_past_legN "holds out as well or better" with D_b at its 2 mm
    lower bound: blind library seed 42 rec_006 (D_b 2.000 mm), development seeds 161 rec_006
    (2.000 mm) and 1 rec_006 (2.03 mm). Letting such a rival refuse nothing named those three, but
    also named strut_friction_leg3 for an outside binding from 3.5 mm on a leg whose strokes reach
    4.4 mm (seed 80 rec_001: the rival, fitted from its further starts, at D_b = 2.000 mm, F_b 656 N),
    a wrong name; and the one-leg Stribeck of fresh seed 43 rec_006 was refused by a rival at
    2.27 mm, 22.6 sd from the limit, which no such rule reaches. So the limit decides nothing: the
    data cannot tell the two forms apart there, and the answer stays unexplained (docs/diagnose.md,
    "Rival forms at the library's limit, session 15")."""
    lim = getattr(rc, "library_limit", None) or {}
    zs = library_limit_z(rc, theta, J)
    for j, p in enumerate(rc.params):
        if p.name in lim and (within_range_tol(p, float(theta[j]), float(lim[p.name]))
                              or zs.get(p.name, np.inf) < LIMIT_Z):
            return str(p.name)
    return None


def library_limit_z(rc: Any, theta: np.ndarray, J: np.ndarray | None) -> dict[str, float]:
    """|x - limit| / sd per ``library_limit`` parameter of rival class ``rc`` (sd from (J^T J)^-1,
    the white-noise one); empty without a usable ``J``."""
    lim = getattr(rc, "library_limit", None) or {}
    if not lim or J is None or not np.size(J) or not np.all(np.isfinite(J)):
        return {}
    sd = np.sqrt(np.abs(np.diag(np.linalg.pinv(J.T @ J))))
    return {p.name: (float(abs(float(theta[j]) - float(lim[p.name])) / sd[j]) if sd[j] > 0 else float("inf"))
            for j, p in enumerate(rc.params) if p.name in lim}


def joint_rival_scores(jw: Any, U: np.ndarray, chan: np.ndarray, blocks: np.ndarray, cv: Any,
                       items: list[tuple[np.ndarray, np.ndarray]], held: list[list[np.ndarray]]) -> list[tuple[float, float]]:
    """The rival comparison's two hold-outs under the joint covariance C = D + U U^T (acceptance.JointWhitener:
    D the noise, U the model-uncertainty basis: the estimated touchdown conditions, the step, the clock),
    per model: (time-block cross-validation ``cv`` of the whitened z and J, the held-out channels'
    chi^2 each under its own C_c = D_c + U_c U_c^T), 1. ``items``: (J, z) per model; ``held``: per model
    the re-simulated held-out residual (z units) of each channel in ``np.unique(chan)`` order
    (acceptance.channel_cv). The channel is scored under its own block of C (Woodbury:
    e^T e - b^T (I + V^T V)^-1 b, e = z w, V = U_c w, b = V^T e): the conditions' error is not
    carried from the training channels (measured not to carry, docs/diagnose.md "Session 11"), only
    its spread on the held-out channel is allowed for.

    Why: under the fits' diagonal floor a static offset the conditions' error makes counts as every
    sample's own evidence. Fresh seed 43 rec_006 (a one-leg Stribeck, leg 4): the rival binding's whole
    in-sample advantage, 22 422 against 19 950 at n = 14 028, is pose/h_m (16 214 against 13 181), a
    height offset of +6 noise-and-model floors from 40 ms after touchdown to the end that neither form,
    nor the truth's own law at the key's parameters (16 326), explains; with the conditions re-estimated
    within their uncertainty (zvector.conditions_adjusted) the named friction leaves 3758 and the
    binding 5070 (docs/diagnose.md, "The one-leg friction, session 16")."""
    cnames = list(np.unique(chan))
    w = jw.w
    out = []
    for (J, z), hz in zip(items, held):
        c_t = float(cv(jw.white(J), jw.white(z), blocks))
        c_c = 0.0
        for c, zh in zip(cnames, hz):
            sel = chan == c
            e = zh * w[sel]
            V = np.where(np.isfinite(U[sel]), U[sel], 0.0) * w[sel][:, None]
            b = V.T @ e
            c_c += float(e @ e - b @ np.linalg.solve(np.eye(V.shape[1]) + V.T @ V, b))
        out.append((c_t, c_c))
    return out
