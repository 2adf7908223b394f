"""Check 5 before a strut term is named: its force held out in **state**, below and above a stroke (issue 16).

A library strut term (strut_friction, strut_friction_leg<i>: F_c tanh(v / v_e) + c_v v along the
struts, Eq. (1)'s crush force plus friction) acts over the whole stroke. An effect outside the
library may act only over part of it: a strut that binds once its stroke passes a few mm, a denser
crush layer over a stroke range, rods that stick only over the first millimetres. The time hold-out
(timeholdout.py) cannot always see this: the stroke passes a few mm within milliseconds of the
leg's contact, so the time before the residual's onset holds little of the term's action (measured
on development recordings: the onset located 4 ms after touchdown, or the leg landing after the
onset). The stroke itself is the better split: a right strut term must be right over the whole
stroke range, so its force restricted to the range below a stroke D_s, and the part above it, must
each be what the recording asks for.

For a named term T with the strut_force hook, fitted at theta, the stroke is cut into bins at the
split strokes of ``SPLITS_M`` that the term's own run crosses clearly (max stroke of its struts >=
``MIN_OVER`` D_s), the first bin from below zero (the struts' motion before their pad loads them),
the last to any stroke; the term is simulated once without each bin's part of its force
(:func:`bin_class`, the strut's own stroke D in the hook, 0.5 mm ramps; one batch), and the
residual is written, to first order about the fit, as
    z(a) = z_T + sum_k (a_k - 1) J_k,   J_k = z_T - z(T without bin k),
(z the residual over the noise-and-model floors, zvector): a_k = 1 is the term as fitted over bin k,
0 nothing there. At each split D_s the **part below** is one common factor a_l for the bins under
D_s with the bins above it free (so a wrong shape above cannot lend itself to the part below), and
the **part above** alike (a_h common above, the bins below free). The factors are estimated by
generalised least squares with the touchdown conditions re-estimated jointly (weight
(I + U U^T)^-1, U the model-uncertainty basis: the residual part of check 1), their standard errors
by the block-robust sandwich over 50 ms time blocks (the residual is correlated in time;
localfit.BLOCK_S).

The term **fails** when, at some split, one part is measured (sigma <= ``MAX_SIGMA``) and is
significantly less than half of what the term puts there: a + ``K_SIGMA`` sigma < ``A_MIN``.
The recording then says the force is absent over that stroke range while the term puts it there:
the right physics in the wrong *state*. A part the recording cannot measure (sigma large: the range
is crossed in a few ms, or the term does little there) cannot judge. A right term whose form differs
from the truth's (a Coulomb + viscous fit to a Stribeck friction, whose force grows 1.6x at low
speed) gives factors near 1 in both parts, never near 0; measured on the library's one-leg and
all-leg Stribeck recordings ("Session 8: naming and proposals" in docs/diagnose.md).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import FloatArray, Param, Term

#: Split strokes (m), geometric: a binding or a crush layer within the first few cm of stroke.
SPLITS_M = (0.002, 0.0035, 0.006, 0.010, 0.017)
#: A split is used only when the term's struts reach at least this multiple of it.
MIN_OVER = 1.5
#: Width of the smooth cut (m): w falls from 1 to 0 over it, centred on D_s.
RAMP_M = 0.0005
#: A part fails when its factor plus K_SIGMA standard errors stays below A_MIN ...
A_MIN = 0.5
K_SIGMA = 3.0
#: ... and it is measured to this standard error at least (else it cannot judge).
MAX_SIGMA = 0.25


def applies(cls: type) -> bool:
    """True for a term with a strut_force hook (the strut terms the state hold-out judges)."""
    return callable(getattr(cls, "strut_force", None))


def bin_class(cls: type[Term]) -> type[Term]:
    """``cls`` with two more parameters, D_lo and D_hi (m): its strut force with the part over the
    stroke bin [D_lo, D_hi) removed, F_T (1 - b(D)), b(D) = clip((D - D_lo) / RAMP_M + 1/2, 0, 1)
    clip((D_hi - D) / RAMP_M + 1/2, 0, 1), per strut by its own stroke."""
    k = len(cls.params)

    def strut_force(self: Any, t: float, s: dict[str, Any]) -> FloatArray:
        F = cls.strut_force(self, t, s)  # type: ignore[attr-defined]
        D = np.asarray(s["stroke"], dtype=float)                          # (N, 4, 2) m
        lo, hi = self.theta[:, k][:, None, None], self.theta[:, k + 1][:, None, None]
        b = np.clip((D - lo) / RAMP_M + 0.5, 0.0, 1.0) * np.clip((hi - D) / RAMP_M + 0.5, 0.0, 1.0)
        return F * (1.0 - b)

    return type(f"StrokeBin{cls.__name__}", (cls,), {
        "name": f"{cls.name}__stroke_bin", "strut_force": strut_force, "config_equivalent": None,
        "params": (*cls.params, Param("D_lo", "m", -1.0, 1.0, 0.005), Param("D_hi", "m", -1.0, 1.0, 0.005)),
        "__module__": __name__})


def _gls(J: FloatArray, z: FloatArray, U: FloatArray | None, blocks: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(b, cov) of min (z + J b)^T W (z + J b), W = (I + U U^T)^-1 (Woodbury), with the block-robust
    sandwich covariance (k, k) over the ``blocks`` (time blocks), B/(B - k) corrected."""
    def w(x: FloatArray) -> FloatArray:
        if U is None or not U.size:
            return x
        return x - U @ np.linalg.solve(np.eye(U.shape[1]) + U.T @ U, U.T @ x)
    WJ = w(J)
    A = J.T @ WJ
    k = J.shape[1]
    try:
        Ainv = np.linalg.inv(A)
    except np.linalg.LinAlgError:
        return np.zeros(k), np.full((k, k), np.inf)
    b = -Ainv @ (WJ.T @ z)
    Wr = w(z + J @ b)
    S = np.zeros((k, k))
    ids = np.unique(blocks)
    for blk in ids:
        sel = blocks == blk
        g = J[sel].T @ Wr[sel]
        S += np.outer(g, g)
    B = len(ids)
    return b, Ainv @ S @ Ainv * (B / max(B - k, 1))


def _wchi2(z: FloatArray, U: FloatArray | None) -> float:
    """z^T (I + U U^T)^-1 z (Woodbury): chi^2 with the conditions re-estimated, their prior included."""
    if U is None or not U.size:
        return float(z @ z)
    return float(z @ z - (U.T @ z) @ np.linalg.solve(np.eye(U.shape[1]) + U.T @ U, U.T @ z))


def judge_split(a: FloatArray, sd: FloatArray) -> list[str]:
    """The parts ("below", "above") whose factor fails the rule of the module docstring."""
    return [part for part, ai, si in zip(("below", "above"), a, sd)
            if si <= MAX_SIGMA and ai + K_SIGMA * si < A_MIN]


def stroke_holdout(d: Any, name: str, theta: FloatArray, z_term: FloatArray, run: Any) -> dict[str, Any]:
    """Check 5 (module docstring) for the fitted Diagnoser ``d`` and its strut term ``name`` at
    ``theta`` (z_term its residual vector, run its simulation): ``ok``, per split ``D_s_m``, the
    factors ``a`` (below, above), their ``sd``, ``failed`` (the parts that fail) and why."""
    cls = d.library_[name]
    if not applies(cls):
        return {"ok": True, "note": "no strut force: nothing to hold out in stroke"}
    try:
        D = np.asarray(run.traj.stroke[0], dtype=float)                   # (T, 4, 2) m
    except (AttributeError, IndexError, TypeError):
        return {"ok": True, "note": "no stroke history in the term's run"}
    leg = getattr(cls, "leg", None)
    d_max = float(np.nanmax(D[:, int(leg) - 1] if leg is not None else D))
    splits = [s for s in SPLITS_M if d_max >= MIN_OVER * s]
    if not splits:
        return {"ok": True, "note": f"the struts reach {1e3 * d_max:.1f} mm only: no stroke to split", "max_stroke_m": d_max}
    edges = [-1.0, *splits, 1.0]  # bins [e_k, e_k+1): the first from below zero, the last to any stroke
    bc = bin_class(cls)
    rows = [(bc.name, np.r_[np.asarray(theta, dtype=float), lo, hi]) for lo, hi in zip(edges[:-1], edges[1:])]
    before = dict(d.library_)
    d.library_[bc.name] = bc
    try:
        zs = d._batch_z(rows)
    finally:
        d.library_.clear()
        d.library_.update(before)
    U, blocks = d._zbasis(), d._zblocks()
    Jb = np.column_stack([z_term - z for z in zs])  # the term's part over each bin, to first order
    c_t = _wchi2(z_term, U)
    out: dict[str, Any] = {"ok": True, "max_stroke_m": d_max, "splits": [], "bins_m": edges, "rule": (
        f"a part fails when measured (sd <= {MAX_SIGMA}) and a + {K_SIGMA:g} sd < {A_MIN}"),
        "chi2_gain_dropping_bin": [float(c_t - _wchi2(z, U)) for z in zs]}
    K = Jb.shape[1]
    for j, s in enumerate(splits, start=1):
        # below: one common factor for the bins under D_s, the bins over it free (their shape is
        # the recording's, so a wrong shape above cannot lend itself to the part below); above: alike
        Jlo = np.column_stack([Jb[:, :j].sum(axis=1), Jb[:, j:]])
        Jhi = np.column_stack([Jb[:, :j], Jb[:, j:].sum(axis=1)])
        b_lo, C_lo = _gls(Jlo, z_term, U, blocks)
        b_hi, C_hi = _gls(Jhi, z_term, U, blocks)
        a = 1.0 + np.array([b_lo[0], b_hi[-1]])
        sd = np.sqrt(np.clip([C_lo[0, 0], C_hi[-1, -1]], 0.0, None))
        failed = judge_split(a, sd)
        out["splits"].append({"D_s_m": s, "a": [float(x) for x in a], "sd": [float(x) for x in sd],
                              "size": [float(np.linalg.norm(Jb[:, :j].sum(axis=1))), float(np.linalg.norm(Jb[:, j:].sum(axis=1)))],
                              "bins_free": K - 1, "failed": failed})
        if failed:
            out["ok"] = False
    bad = [sp for sp in out["splits"] if sp["failed"]]
    if bad:
        sp = bad[0]
        j = 0 if "below" in sp["failed"] else 1
        out["why"] = (f"the recording puts {100 * sp['a'][j]:.0f} +- {100 * sp['sd'][j]:.0f} % of the term's strut force "
                      f"{sp['failed'][0]} {1e3 * sp['D_s_m']:.1f} mm of stroke")
    return out
