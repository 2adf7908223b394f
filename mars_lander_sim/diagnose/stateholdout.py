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

For a named term T with the strut_force hook, fitted at theta, and each split stroke D_s of
``SPLITS_M`` that the term's own run crosses clearly (max stroke of its struts >= ``MIN_OVER`` D_s),
the term is cut in two by the state (:class:`StrokeSplit`, the strut's own stroke D in the hook):
    F_low = F_T w(D),   F_high = F_T (1 - w(D)),   w(D) = clip((D_s - D) / 0.5 mm + 1/2, 0, 1),
and the residual is written, to first order about the fit, as
    z(a_l, a_h) = z_T + (a_l - 1) J_l + (a_h - 1) J_h,
    J_l = z_T - z(T high only),   J_h = z_T - z(T low only)   (one batch of 2 rows per split),
(z the residual over the noise-and-model floors, zvector). The factors a = (a_l, a_h) (1 = the term
as fitted, 0 = nothing there) are estimated by generalised least squares with the touchdown
conditions re-estimated jointly (weight (I + U U^T)^-1, U the model-uncertainty basis: the residual
part of check 1), and their standard errors by the block-robust sandwich over 50 ms time blocks
(the residual is correlated in time; localfit.BLOCK_S).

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


def split_class(cls: type[Term]) -> type[Term]:
    """``cls`` with two more parameters, D_s (m) and part (0: only below D_s, 1: only above it):
    its strut force times w(D) or 1 - w(D) of the module docstring, per strut by its own stroke."""
    k = len(cls.params)

    def strut_force(self: Any, t: float, s: dict[str, Any]) -> FloatArray:
        F = cls.strut_force(self, t, s)  # type: ignore[attr-defined]
        D = np.asarray(s["stroke"], dtype=float)                          # (N, 4, 2) m
        ds = self.theta[:, k][:, None, None]
        w = np.clip((ds - D) / RAMP_M + 0.5, 0.0, 1.0)
        part = self.theta[:, k + 1][:, None, None]
        return F * np.where(part > 0.5, 1.0 - w, w)

    return type(f"StrokeSplit{cls.__name__}", (cls,), {
        "name": f"{cls.name}__stroke_split", "strut_force": strut_force, "config_equivalent": None,
        "params": (*cls.params, Param("D_s", "m", 0.0, 1.0, 0.005), Param("part", "1", 0.0, 1.0, 1.0)),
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
    sc = split_class(cls)
    rows = [(sc.name, np.r_[np.asarray(theta, dtype=float), s, part]) for s in splits for part in (1.0, 0.0)]
    before = dict(d.library_)
    d.library_[sc.name] = sc
    try:
        zs = d._batch_z(rows)
    finally:
        d.library_.clear()
        d.library_.update(before)
    U, blocks = d._zbasis(), d._zblocks()
    out: dict[str, Any] = {"ok": True, "max_stroke_m": d_max, "splits": [], "rule": (
        f"a part fails when measured (sd <= {MAX_SIGMA}) and a + {K_SIGMA:g} sd < {A_MIN}")}
    for i, s in enumerate(splits):
        z_hi, z_lo = zs[2 * i], zs[2 * i + 1]
        J = np.column_stack([z_term - z_hi, z_term - z_lo])
        b, C = _gls(J, z_term, U, blocks)
        a = 1.0 + b
        sd = np.sqrt(np.clip(np.diag(C), 0.0, None))
        failed = judge_split(a, sd)
        # re-simulated, not linearised: the chi^2 (conditions re-estimated) the term gains by dropping
        # its force below (above) D_s; > 0 means the recording prefers no force there
        c_t = _wchi2(z_term, U)
        gain = [c_t - _wchi2(z_hi, U), c_t - _wchi2(z_lo, U)]
        out["splits"].append({"D_s_m": s, "a": [float(x) for x in a], "sd": [float(x) for x in sd],
                              "chi2_gain_dropping": [float(x) for x in gain],
                              "size": [float(np.linalg.norm(J[:, 0])), float(np.linalg.norm(J[:, 1]))],
                              "failed": failed})
        if failed:
            out["ok"] = False
    bad = [sp for sp in out["splits"] if sp["failed"]]
    if bad:
        sp = bad[0]
        j = 0 if "below" in sp["failed"] else 1
        out["why"] = (f"the recording puts {100 * sp['a'][j]:.0f} +- {100 * sp['sd'][j]:.0f} % of the term's strut force "
                      f"{sp['failed'][0]} {1e3 * sp['D_s_m']:.1f} mm of stroke")
    return out
