"""The onset of a change that starts after contact, fitted with the model's own response (issue 16, session 14).

Why the located onset (onset.effect_onset) is tens of ms off for a slowly growing or a late change: it is
a change point of polynomial shapes ((t - t0)_+^p, p = 0, 1, 2) fitted to each alarmed signal up to its
alarm + 50 ms, searched no later than the earliest alarm + 5 ms. For a force that ramps up over 0.1-0.3 s
the alarm itself comes late, the pose's response is a cubic (a ramp of force integrated twice) that no
p <= 2 follows, and after the crush the legs take part of the force, so the accelerometer's reading is not
the force's shape either. And the earliest alarm is often not the effect's at all: on development seed
191 it came 75 ms *before* a late step (model structure), at touchdown for a pad sag 144 ms later, and
280 ms after a slow ramp's start; a search tied to it cannot reach the change (docs/diagnose.md, "Late
onsets, session 14").

Here the model itself says how a late change shows in every channel. One batch of re-simulations
(``templates``) gives the residual change per unit of a step at ``REF_S`` reference starts after the
simulated touchdown: of one pad's normal force (a fraction of it: a bearing change, nothing while the pad
is off the ground; pads 1-4), of a body force (world x, y, z) and of a body moment (body x, y, z). By
superposition in time the response to a change of shape g (piecewise linear in time, g(s) = sum_k c_k
(s - s_k)_+) starting at t0 is sum_k c_k I(t - t0 - s_k), I the running integral of the step response
(the nearest earlier reference start delayed to t0). The shapes (``SHAPES``): a step, ramps to a hold of
25-350 ms (a gust building up), boxes of 30-100 ms (a pulse), sin^2 bumps of 30-120 ms (a soil pocket
giving way, then bearing again), each duration refined by x 0.7-1.4 (``FINE_T``). ``fit`` is the GLR of each model (one pad: 1 amplitude; the body: a
horizontal force, 2; any force, 3; a force and a moment, 6) against Sigma = D + U U^T (the detector's
white noise and the model's own uncertainty basis, all channels jointly: the combination across channels
is the joint likelihood), over a grid of t0 and the shapes; sets of different sizes are compared at equal
tail probability (detect._z_equivalent). The onset reported is the fitted shape's **5 % point**
(t0 + the time g needs to reach 5 % of its peak: the rule of the answer key and of the named term's onset,
truth.TruthEffect.onset, onset.term_onset), and its 68 % interval is the profile likelihood's
(every t0 whose best GLR is within 1 x the dispersion of the residual left of the maximum; still far too
narrow where the residual holds model structure: 0-5 ms wide against errors of 20-55 ms on seed 191).

Where: ``local_crossing`` first finds the earliest t0 at which a change from t0 (a pad, or a horizontal
body force; a step, a 100 ms ramp, a 60 ms bump) reaches |Z| ``Z_LOCAL`` on only the 150 ms of data around
it - where the change becomes visible, before its later consequences (contact events shifted in time,
not linear in the force: a pad's re-landing 430 ms after touchdown on seed 191 rec_001) dominate a wide
window. The change point is then searched from ``BACK_S`` before to ``LOCAL_S`` after that crossing, on
the data of that span only.

``refine(d)`` runs after the decision on an unexplained verdict only (from latebody.revise, itself from
boxpropose.with_box, when ``ENABLED``: shipped off, see there), so it can change neither a verdict, a name nor a parameter - only ``onset_``,
``onset_kind_`` and the verdict's ``late_onset`` entry. It is taken when the change becomes visible late
(its local crossing ``LATE_CROSS_S`` or more after touchdown, ``local_crossing``) and the best model's 5 % point
lies ``LATE_ONSET_S`` or more after touchdown and its |Z| reaches ``MIN_Z``.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from mars_lander_sim.core.extensions.plugins import Param, Term

FloatArray = NDArray[np.float64]

#: Reference starts of the template steps after the simulated touchdown, s.
REF_S = (0.02, 0.08, 0.15, 0.25, 0.35, 0.5, 0.7)
#: Template sizes: a fraction of a pad's normal force (1), a force (N), a moment (N m).
STEP_FRAC = 0.2
STEP_N = 200.0
STEP_NM = 100.0
#: Template kinds: pads 1-4, world force x, y, z, body moment x, y, z.
KINDS = (1, 2, 3, 4, "Fx", "Fy", "Fz", "Mx", "My", "Mz")
#: The largest physical size of each kind's amplitude: a fraction of a pad's bearing (1), a force (N),
#: a moment (N m); a fit beyond it is not that model (``fit``).
AMP_MAX = np.array([1.0] * 4 + [5000.0] * 3 + [5000.0] * 3)
#: The models compared (the columns of KINDS fitted jointly) and their names.
MODELS = {"pad 1": (0,), "pad 2": (1,), "pad 3": (2,), "pad 4": (3,), "body horizontal force": (4, 5),
          "body force": (4, 5, 6), "body force and moment": (4, 5, 6, 7, 8, 9)}
#: Grid of t0 (s) and its refinement (s).
GRID_S = 0.004
FINE_S = 0.0005
#: The local scan (``local_crossing``): t0 from SEARCH_FROM_S to LOCAL_END_S after touchdown every
#: LOCAL_STEP_S, on the data from DATA_BEFORE_S before to LOCAL_S after t0 (s), its models and shapes and
#: its level Z_LOCAL (normal-equivalent |Z|); the change point is then searched from BACK_S before the
#: crossing to LOCAL_S after it (s).
SEARCH_FROM_S = 0.015
LOCAL_END_S = 0.6
LOCAL_STEP_S = 0.006
LOCAL_S = 0.12
DATA_BEFORE_S = 0.03
BACK_S = 0.15
#: The change point's data end this long after its search's end, s.
DATA_AFTER_S = 0.03
Z_LOCAL = 6.0
LOCAL_MODELS = ("body horizontal force", "pad 1", "pad 2", "pad 3", "pad 4")
LOCAL_SHAPES: tuple[tuple[str, float], ...] = (("step", 0.0), ("ramp", 0.1), ("bump", 0.06))
#: refine's gates (module doc): the local crossing and the fitted 5 % point after touchdown, s; |Z|.
LATE_CROSS_S = 0.03
LATE_ONSET_S = 0.02
MIN_Z = 6.0
#: Whether latebody.revise calls ``refine`` in a diagnosis. Shipped **off**: on development seed 191 it
#: brought the onset error of five late changes from a median |error| of 132.8 to 19.3 ms, but on the
#: held-out seed 201 (run once) it did not improve: 1 of 4 within 10 ms before and after, median |error|
#: 32.3 -> 34.5 ms on the gust steps, one step moved from +29.5 to -46.9 ms (docs/diagnose.md, "Late
#: onsets, session 14"). scripts/late_onset_eval.py runs the rule on stored stages regardless.
ENABLED = False
ONSET_KIND = "effect, the 5 % point of a late change fitted with the model's response (lateonset.py)"


def _ramp_hold(T: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    return (0.0, T), (1.0 / T, -1.0 / T)


def _box(L: float, e: float = 0.003) -> tuple[tuple[float, ...], tuple[float, ...]]:
    return (0.0, e, L, L + e), (1.0 / e, -1.0 / e, -1.0 / e, 1.0 / e)


def _bump(T: float, n: int = 8) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """sin^2(pi s / T) on [0, T] as a piecewise-linear g through n + 1 knots: slope changes c_k."""
    s = np.linspace(0.0, T, n + 1)
    g = np.sin(np.pi * s / T) ** 2
    m = np.diff(g) / np.diff(s)
    c = np.diff(np.concatenate([[0.0], m, [0.0]]))
    return tuple(float(x) for x in s), tuple(float(x) for x in c)


def _five_pct(knots: tuple[float, ...], c: tuple[float, ...]) -> float:
    """The time (s) after t0 at which |g| first exceeds 5 % of its peak (truth.TruthEffect.onset's rule)."""
    s = np.linspace(0.0, knots[-1] + 1e-3, 4001)
    g = np.abs(sum(ck * np.clip(s - sk, 0.0, None) for sk, ck in zip(knots, c)))
    return float(s[int(np.argmax(g > 0.05 * g.max()))])


def shape(family: str, T: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The force shape g of a family ("step", "ramp", "box", "bump") and duration T (s): its knots s_k
    (s) and slope changes c_k (1/s), peak 1."""
    if family == "step":
        return _ramp_hold(0.002)
    if family == "ramp":
        return _ramp_hold(T)
    return _box(T) if family == "box" else _bump(T)


def five_pct(family: str, T: float) -> float:
    """The shape's 5 % point after t0, s (a bump's from the exact sin^2: T asin(sqrt(0.05)) / pi)."""
    if family == "bump":
        return float(T * np.arcsin(np.sqrt(0.05)) / np.pi)
    return _five_pct(*shape(family, T))


#: The coarse pass's shapes (family, duration s); the fine pass varies the best one's duration (FINE_T).
SHAPES: tuple[tuple[str, float], ...] = (
    ("step", 0.0), *(("ramp", T) for T in (0.025, 0.05, 0.1, 0.2, 0.35)),
    *(("box", L) for L in (0.03, 0.1)), *(("bump", T) for T in (0.03, 0.06, 0.12)))
FINE_T = (0.7, 0.8, 0.9, 1.0, 1.12, 1.25, 1.4)


def _name(sh: tuple[str, float]) -> str:
    return sh[0] if sh[0] == "step" else f"{sh[0]} {1e3 * sh[1]:.0f} ms"


class LateStep(Term):
    """A template step (not a candidate) from t0 on (sim clock, s): ``kind`` 1-4 a fraction ``a`` of that
    pad's normal force along the plane's normal (a bearing change), 5-7 a world force (N) along x, y, z,
    8-10 a body moment (N m) about body x, y, z; kind 0 nothing."""

    name = "late_step"
    params = (Param("t0", "s", -1.0, 100.0, 1.0, null=-1.0), Param("kind", "1", 0.0, 10.0, 1.0),
              Param("a", "1", -1e4, 1e4, 100.0))

    def _on(self, t: float) -> FloatArray:
        return np.where(t >= self.theta[:, 0], self.theta[:, 2], 0.0)

    def pad_force(self, t: float, s: dict[str, Any]) -> FloatArray:
        F = np.zeros((self.ctx.n_samples, 4, 3))
        kind = self.theta[:, 1].astype(int)
        idx = np.flatnonzero((kind >= 1) & (kind <= 4))
        fn = np.maximum(np.asarray(s["pad_force"], dtype=float) @ self.ctx.normal, 0.0)   # (N, 4) N
        F[idx, kind[idx] - 1, :] = (self._on(t)[idx] * fn[idx, kind[idx] - 1])[:, None] * self.ctx.normal[None, :]
        return F

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[FloatArray, FloatArray]:
        F = np.zeros((self.ctx.n_samples, 3))
        M = np.zeros_like(F)
        kind = self.theta[:, 1].astype(int)
        on = self._on(t)
        for j in range(3):
            F[kind == 5 + j, j] = on[kind == 5 + j]
            M[kind == 8 + j, j] = on[kind == 8 + j]
        return F, M


def templates(d: Any) -> dict[str, Any]:
    """The step responses of a Diagnoser ``d`` (after its model uncertainty), one batch of
    len(REF_S) x len(KINDS) re-simulations, as their running integrals on each residual series' own
    samples. Returns {"series": detect.series_of of the residual (t >= touchdown - 50 ms), "I": {(kind
    index, ref index): [per series (T,) the integral of the response per unit, unit s]}, "refs": the
    reference starts (recording clock, s), "t_td": touchdown (recording clock, s)}. Picklable: the onset
    stage can be re-run from it alone (scripts/late_onset_eval.py)."""
    from mars_lander_sim.diagnose import align as al
    from mars_lander_sim.diagnose.detect import series_of

    rec = d.recording_
    t_sim = float(d.nominal_run_.t_touch[0])
    unit = [STEP_FRAC] * 4 + [STEP_N] * 3 + [STEP_NM] * 3
    rows = [[t_sim + dt, 1 + i, unit[i]] for dt in REF_S for i in range(len(KINDS))]
    run = d._run([(LateStep, np.array(rows, dtype=float))], len(rows))
    r0 = d.residuals_before_
    times = {n: rec.channels[n].t for n in r0}
    names = {n: rec.profile.channels[n].signals for n in r0}
    t_td = float(d.alignment_.t_touch_rec)
    ser = series_of(r0, times, d.alignment_.sigma, d.basis_, names, t_td - 0.05, d.interp_var_)
    sel = [(np.isin(times[s.channel], s.t), names[s.channel].index(s.signal)) for s in ser]
    out: dict[tuple[int, int], list[FloatArray]] = {}
    for k, row in enumerate(rows):
        i, j = k % len(KINDS), k // len(KINDS)
        rk = al.residuals(rec, d._pred(run, k), d.alignment_.offset, t_td)
        per = []
        for s, (w, c) in zip(ser, sel):
            h = np.nan_to_num(r0[s.channel][w, c] - rk[s.channel][w, c]) / row[2]
            per.append(np.concatenate([[0.0], np.cumsum(0.5 * (h[1:] + h[:-1]) * np.diff(s.t))]))
        out[(i, j)] = per
    refs = np.array([t_sim + dt for dt in REF_S]) + d.alignment_.offset
    return {"series": ser, "I": out, "refs": refs, "t_td": t_td}


def _shape_matrix(shapes: tuple[tuple[str, float], ...]) -> tuple[FloatArray, FloatArray]:
    """(all knots (n_k,) s, C (n_shapes, n_k) 1/s): shape n's g = sum_k C[n, k] (s - knot_k)_+."""
    defs = [shape(*sh) for sh in shapes]
    knots = np.array(sorted({k for kn, _ in defs for k in kn}))
    C = np.zeros((len(shapes), knots.size))
    for a, (kn, c) in enumerate(defs):
        for sk, ck in zip(kn, c):
            C[a, int(np.searchsorted(knots, sk))] += ck
    return knots, C


def _responses(Ic: dict[tuple[int, int], list[FloatArray]], ser: list[Any], full_t: list[FloatArray],
               t0s: FloatArray, ref: float, j: int, knots: FloatArray, C: FloatArray) -> FloatArray:
    """(g, n_shapes, T, len(KINDS)): every kind's response (per unit) to every shape from each t0 of
    ``t0s`` (s; all with the same reference start ``ref`` of index j), stacked over the series."""
    delays = t0s[:, None] + knots[None, :] - ref                                       # (g, n_k) s
    out = np.zeros((t0s.size, C.shape[0], sum(s.t.size for s in ser), len(KINDS)))
    o = 0
    for q, s in enumerate(ser):
        x = s.t[None, None, :] - delays[..., None]                                    # (g, n_k, T_q)
        for i in range(len(KINDS)):
            v = np.interp(x, full_t[q], Ic[(i, j)][q], left=0.0)
            out[:, :, o:o + s.t.size, i] = np.einsum("ak,gkt->gat", C, v)
        o += s.t.size
    return out


def fit(tm: dict[str, Any], t_lo: float, t_hi: float, window: tuple[float, float],
        step_s: float = GRID_S, shapes: tuple[tuple[str, float], ...] = SHAPES, chunk: int = 4) -> dict[str, Any]:
    """The GLR of every model (``MODELS``) and shape (``SHAPES``) for t0 on a grid over [t_lo, t_hi]
    (s, recording clock) on the data in ``window`` (s), against Sigma = D + U U^T restricted to it (the
    exact marginal; Woodbury: A = H^T D^-1 H - P^T M^-1 P, P = U^T D^-1 H, M = I + U^T D^-1 U).
    Returns {"grid", "shapes", "z": model -> (G, n_shapes) normal-equivalent |Z|, "q": the same as
    chi^2 (the GLR, b^T A^-1 b)}."""
    from mars_lander_sim.diagnose.detect import SignalSeries, _z_equivalent
    from mars_lander_sim.diagnose.forcescan import Stacked

    ser0 = tm["series"]
    keep = [(q, (s.t >= window[0]) & (s.t <= window[1])) for q, s in enumerate(ser0)]
    keep = [(q, w) for q, w in keep if w.any()]
    ser = [SignalSeries(ser0[q].channel, ser0[q].signal, ser0[q].t[w], ser0[q].r[w], ser0[q].var[w], ser0[q].U[w])
           for q, w in keep]
    Ic = {k: [v[q] for q, _ in keep] for k, v in tm["I"].items()}
    full_t = [ser0[q].t for q, _ in keep]
    st = Stacked.of(ser)
    Sr = st.solve(st.r)
    Ud = st.U / st.var[:, None]
    Minv = np.linalg.inv(np.eye(st.U.shape[1]) + st.U.T @ Ud)
    names = tuple(shapes)
    knots, C = _shape_matrix(names)
    grid = np.arange(t_lo, max(t_hi, t_lo) + step_s / 2, step_s)
    refs = tm["refs"]
    jj = np.maximum(0, np.searchsorted(refs, grid, side="right") - 1)
    q = {m: np.zeros((grid.size, len(names))) for m in MODELS}
    for j in np.unique(jj):
        idx_j = np.flatnonzero(jj == j)
        for c0 in range(0, idx_j.size, chunk):
            ix = idx_j[c0:c0 + chunk]
            H = _responses(Ic, ser, full_t, grid[ix], float(refs[j]), int(j), knots, C)   # (g, a, T, K)
            DH = H / st.var[None, None, :, None]
            P = np.einsum("tm,gatk->gamk", st.U, DH)
            G = np.einsum("gatk,gatl->gakl", H, DH) - np.einsum("gamk,mn,ganl->gakl", P, Minv, P)
            b = np.einsum("t,gatk->gak", Sr, H)
            for m, cols in MODELS.items():
                cl = list(cols)
                A = G[:, :, cl][:, :, :, cl]
                bb = b[:, :, cl]
                ok = np.all(np.diagonal(A, axis1=2, axis2=3) > 0.0, axis=2)
                reg = 1e-10 * np.abs(A).max(axis=(2, 3), keepdims=True) * np.eye(len(cl))
                sol = np.linalg.solve(A + reg + (~ok)[..., None, None] * np.eye(len(cl)), bb[..., None])[..., 0]
                # a physical size only: a pad cannot lose more than its whole bearing, nor a body force
                # exceed AMP_MAX (a template near zero - a pad off the ground - fits noise at any size)
                ok &= np.all(np.abs(sol) <= AMP_MAX[cl][None, None, :], axis=2)
                q[m][ix] = np.where(ok, np.einsum("gak,gak->ga", bb, sol), 0.0)
    z = {m: np.asarray(_z_equivalent(v.ravel(), len(MODELS[m]))).reshape(v.shape) for m, v in q.items()}
    return {"grid": grid, "shapes": names, "z": z, "q": q, "rSr": float(st.r @ Sr), "n": int(st.r.size)}


def best_of(f: dict[str, Any], model: str | None = None) -> dict[str, Any]:
    """The best (model, shape, t0) of a ``fit`` at equal tail probability (or of ``model``), its 5 %
    point (s) and the profile likelihood's 68 % interval of that point: the t0 whose GLR, maximised
    over the shapes, is within 1 of the maximum (chi^2 with 1 degree of freedom), each with its own
    best shape's 5 % point; the drop of 1 is scaled by the dispersion of the residual left (``phi``)."""
    m = model or max(f["z"], key=lambda k: float(f["z"][k].max()))
    z = f["z"][m]
    g, k = np.unravel_index(int(np.argmax(z)), z.shape)
    sh = f["shapes"][k]
    lags = np.array([five_pct(*x) for x in f["shapes"]])
    q = f["q"][m]
    prof, arg = q.max(axis=1), q.argmax(axis=1)
    # the residual left after the best fit, per degree of freedom: > 1 where the window holds model
    # structure; the profile's 1-sd drop is scaled by it (a quasi-likelihood's dispersion)
    phi = max(1.0, (f["rSr"] - float(q[g, k])) / max(f["n"] - len(MODELS[m]) - 1, 1))
    inside = prof >= prof.max() - phi
    pts = f["grid"][inside] + lags[arg[inside]]
    t0 = float(f["grid"][g])
    return {"model": m, "shape": _name(sh), "family": sh[0], "duration_s": float(sh[1]), "t0_s": t0,
            "onset_s": t0 + float(lags[k]), "z": float(z[g, k]), "chi2": float(q[g, k]), "dispersion": phi,
            "interval_s": [float(pts.min()), float(pts.max())],
            "z_models": {mm: float(v.max()) for mm, v in f["z"].items()}}


def local_crossing(tm: dict[str, Any], z_local: float = Z_LOCAL) -> tuple[float | None, float]:
    """The first t0 (s, recording clock; every LOCAL_STEP_S from touchdown + SEARCH_FROM_S to
    touchdown + LOCAL_END_S) at which a change from t0 - a pad's (1 amplitude) or a horizontal body
    force (2) of the ``LOCAL_SHAPES`` - reaches ``z_local`` on the data [t0 - DATA_BEFORE_S, t0 +
    LOCAL_S] alone: where the change becomes visible, before its later consequences (contact events
    shifted in time, not linear in the force) dominate a wide window. Returns (t0 or None, the largest
    local |Z| seen)."""
    t_td = float(tm["t_td"])
    zmax = 0.0
    for t0 in np.arange(t_td + SEARCH_FROM_S, t_td + LOCAL_END_S, LOCAL_STEP_S):
        f = fit(tm, float(t0), float(t0), (float(t0) - DATA_BEFORE_S, float(t0) + LOCAL_S), 1.0, LOCAL_SHAPES)
        z = max(float(f["z"][m].max()) for m in LOCAL_MODELS)
        zmax = max(zmax, z)
        if z >= z_local:
            return float(t0), zmax
    return None, zmax


def locate_late(tm: dict[str, Any]) -> dict[str, Any] | None:
    """The late change's model, shape and onset (``fit``, ``best_of``), anchored at the first local
    crossing (``local_crossing``, t_c): t0 on the coarse grid over [max(touchdown + SEARCH_FROM_S, t_c -
    BACK_S), t_c + LOCAL_S] with every model and the coarse shapes, the data from DATA_BEFORE_S before
    that search to DATA_AFTER_S after it; then, for the best model, its shape's family at the durations
    FINE_T x the best's, t0 at FINE_S within 2 coarse steps. None without a local crossing."""
    t_td = float(tm["t_td"])
    t_c, zmax = local_crossing(tm)
    if t_c is None:
        return None
    lo = max(t_td + SEARCH_FROM_S, t_c - BACK_S)
    hi = t_c + LOCAL_S
    win = (lo - DATA_BEFORE_S, hi + DATA_AFTER_S)
    f1 = fit(tm, lo, hi, win)
    b = best_of(f1)
    fam, T = b["family"], b["duration_s"]
    fine = ((fam, 0.0),) if fam == "step" else tuple((fam, T * x) for x in FINE_T)
    f2 = fit(tm, max(lo, b["t0_s"] - 2 * GRID_S), min(hi, b["t0_s"] + 2 * GRID_S), win, FINE_S, fine)
    b2 = best_of(f2, b["model"])
    b2["coarse"] = b
    b2.update({"local_crossing_s": t_c, "search_s": [lo, hi], "window_s": list(win)})
    return b2


def first_alarm(d: Any) -> float | None:  # kept for the evaluation script
    """The located mismatch's earliest corroborated alarm (onset.effect_onset's), else its onset (s)."""
    cp = getattr(d, "onset_changepoint_", None) or {}
    if cp.get("first_alarm_s") is not None:
        return float(cp["first_alarm_s"])
    return None if d.onset_ is None else float(d.onset_)


def refine(d: Any) -> dict[str, Any]:
    """The late change's onset of an unexplained (or located-only) Diagnoser ``d`` (module doc); sets
    ``d.late_onset_`` and, when taken, ``d.onset_`` and ``d.onset_kind_``. Returns ``d.late_onset_``."""
    out: dict[str, Any] = {"taken": False, "onset_before_s": d.onset_, "kind_before": d.onset_kind_}
    d.late_onset_ = out
    if d.onset_ is None:
        out["why"] = "not looked for: nothing located"
        return out
    b = locate_late(templates(d))
    out.update(judge(b, float(d.alignment_.t_touch_rec)))
    if out["taken"]:
        d.onset_, d.onset_kind_ = out["onset_s"], ONSET_KIND
    return out


def judge(b: dict[str, Any] | None, t_td: float) -> dict[str, Any]:
    """``locate_late``'s result with refine's gates (module doc): {"taken", "why", ...b}."""
    if b is None:
        return {"taken": False, "why": f"kept: no local change reaches |Z| {Z_LOCAL:g}"}
    out = {**b, "taken": False}
    if b["local_crossing_s"] < t_td + LATE_CROSS_S:
        out["why"] = f"kept: the change is visible within {1e3 * LATE_CROSS_S:.0f} ms of touchdown (not late)"
    elif b["z"] < MIN_Z or b["onset_s"] < t_td + LATE_ONSET_S:
        out["why"] = f"kept: |Z| {b['z']:.1f} (at least {MIN_Z:g}) or the 5 % point within {1e3 * LATE_ONSET_S:.0f} ms of touchdown"
    else:
        out["taken"] = True
        out["why"] = f"{b['model']}, {b['shape']}: the 5 % point of the fitted change"
    return out
