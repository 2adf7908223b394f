"""Check 4 before a term is named: the time before the residual's own onset, held out (issue 16).

A library term that acts from touchdown (a strut friction, a pad's friction, a soil scale) can
reproduce an effect that starts later - a strut that binds only past some stroke, a pad that
slides onto a slick patch 50 ms after it lands: over the whole record the gain after the effect's
start outweighs what the term spoils before it, so check 1 of acceptance.py (every signal, over
the whole span) passes it. A right term is local in time as well as in space: before the effect
starts there is nothing for it to explain, so it may not move the prediction there by more than
the noise allows.

The split is the located onset t_on (onset.effect_onset: the change point of the residual itself,
found before any term is fitted; never the named term's own onset). An onset located less than
MIN_AFTER_TOUCHDOWN (10 ms, the onset's own precision) after touchdown is not judged: such an
effect cannot be told to start after touchdown. Over the elements of the
residual vector z (zvector: recording minus model over the noise-and-model floor, from 10 ms
before touchdown) with t < t_on, per signal group g (each channel, each leg's two strokes;
zvector.zgroups), the rise
    Delta_g = chi^2_g,pre(term) - chi^2_g,pre(nominal)
is judged against the spread of a chi^2 of n_g,pre degrees of freedom, 5 sqrt(2 n_g,pre), in two
ways, and the term fails when **both** exceed it on some group that is *quiet* before t_on (its
nominal chi^2 there at most n_g,pre + 5 sqrt(2 n_g,pre): the nominal model fits it to its noise, so
nothing acts there yet; a group in excess says the effect has already begun and the located onset
lags it - a friction acting from touchdown on every leg, located 8 ms later, whose right library
term still differs in form from the truth in those 8 ms; such a group cannot judge):

(a) as fitted (the full fit, which already compromises the early time against the late), and
(b) with the touchdown conditions re-estimated within their uncertainty on the time before t_on
    alone (zvector.conditions_adjusted on those elements, jointly over every signal, for the term
    and the nominal alike; the residual part r of z^T (I + U U^T)^-1 z = r^T r + eta^T eta, as in
    check 1): a rise the conditions' own error can produce is the model's uncertainty, one they
    cannot is the term acting where the recording says nothing acts. (Re-estimated over all the
    time instead, the nominal's conditions bend to the late effect itself and its early residual
    grows by thousands: a tapered bore's nominal accelerometer before the onset 244 -> 4929.)

Also reported, not judged (``refit``): the term refitted on t >= t_on alone (one Gauss-Newton
step from the fit with its Jacobian, clipped to the bounds, re-simulated) and its prediction of
the time before t_on, the "fit on one part of the time, check on the rest" form of the hold-out.
"""
from __future__ import annotations

from typing import Any

import numpy as np

#: A pre-onset group judges the term only with at least this many residual elements.
MIN_PRE = 20
#: s: an onset located closer than this to touchdown is not "after touchdown" - it is the onset's
#: own precision (issue 16 asks for the onset within 10 ms), so there is no time to hold out. Found
#: on the lead's blind library seed 34 (rec_006, a one-leg Stribeck strut friction, onset located
#: 5.5 ms after touchdown: the right term spoiled those 5.5 ms of accelerometer by 74 against 49 and
#: was rejected); of every check-4 rejection on record in session 8 it was the only one below 10 ms.
MIN_AFTER_TOUCHDOWN = 0.010


def judge(z0: np.ndarray, z_term: np.ndarray, U: np.ndarray | None, t: np.ndarray, groups: list[str],
          t_on: float) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The rule of the module docstring on arrays: z0, z_term the nominal's and the term's residual
    vectors (noise-and-model floors), U the model-uncertainty basis in the same order (n, m) or
    None, t each element's time (s), groups each element's group name, t_on the split (s).
    Returns (every judged group, the groups that fail), each a dict with n, the nominal chi^2,
    both rises, the allowance 5 sqrt(2 n), ``quiet``, and |Delta| (``change``, how far the term moves
    the prediction there) with the nominal residual's component along it (``support``), both in
    noise-and-model floors."""
    from mars_lander_sim.diagnose.zvector import conditions_adjusted

    pre = t < float(t_on)
    a0, a1 = np.zeros_like(z0), np.zeros_like(z_term)
    prior = 0.0
    if pre.any():  # the conditions re-estimated on the time before the onset alone, per model
        Up = None if U is None or not U.size else U[pre]
        a0[pre], a1[pre] = conditions_adjusted(z0[pre], Up), conditions_adjusted(z_term[pre], Up)
        # the prior's price of the two re-estimates (z^T (I + U U^T)^-1 z = r^T r + eta^T eta,
        # Woodbury): joint over the groups, so reported, not added to any one group's rise
        prior = _prior_cost(z_term[pre], Up) - _prior_cost(z0[pre], Up)
    g = np.asarray(groups)
    rows, worse = [], []
    for name in dict.fromkeys(groups):
        sel = pre & (g == name)
        n = int(sel.sum())
        if n < MIN_PRE:
            continue
        allow = 5.0 * np.sqrt(2.0 * n)
        c0 = float(z0[sel] @ z0[sel])
        dz = z_term[sel] - z0[sel]
        change = float(np.sqrt(dz @ dz))  # |Delta|: how far the term moves the prediction there
        row: dict[str, Any] = {
            "group": name, "n": n, "chi2_nominal": c0, "rise": float(z_term[sel] @ z_term[sel]) - c0,
            "rise_adjusted": float(a1[sel] @ a1[sel] - a0[sel] @ a0[sel]), "prior_rise": prior, "allowance": float(allow),
            "change": change, "support": float(-(dz @ z0[sel]) / max(change, 1e-12)),  # the residual along it
            # the group witnesses "nothing acts before the onset" only where the nominal model fits
            # it to its noise there; an excess means the effect has already begun (the onset lags it)
            "quiet": bool(c0 - n <= allow)}
        rows.append(row)
        if row["quiet"] and row["rise"] > allow and row["rise_adjusted"] > allow:
            worse.append(row)
    return rows, worse


def _prior_cost(z: np.ndarray, U: np.ndarray | None) -> float:
    """eta^T eta of the conditions' re-estimate eta = (I + U^T U)^-1 U^T z (zvector.conditions_adjusted)."""
    if U is None or not U.size:
        return 0.0
    eta = np.linalg.solve(np.eye(U.shape[1]) + U.T @ U, U.T @ z)
    return float(eta @ eta)


def group_names(d: Any) -> list[str]:
    """The group of every element of the residual vector: its channel, a leg's strokes by leg."""
    return [c if c != "strokes" else f"strokes leg {sg.split('_')[1]}" for c, sg in d._zsignals()]


def before_onset(d: Any, z_term: np.ndarray, name: str, theta: np.ndarray) -> dict[str, Any]:
    """Check 4 of the module docstring for the fitted Diagnoser ``d`` and its term ``name`` at
    ``theta`` (z_term its residual vector): ``ok``, ``t_split_s`` (recording clock), ``worse``
    (the groups that fail, with both rises), ``groups`` (every judged group) and ``refit``."""
    from mars_lander_sim.diagnose import zvector

    t_on = getattr(d, "onset_located_", None)
    if t_on is None:
        return {"ok": True, "note": "no located onset: nothing to hold out in time"}
    after = float(t_on) - float(d.alignment_.t_touch_rec)
    out: dict[str, Any] = {"ok": True, "t_split_s": float(t_on), "t_split_after_touchdown_s": after,
                           "worse": [], "groups": []}
    if after < MIN_AFTER_TOUCHDOWN:
        out["note"] = (f"the onset is {after * 1e3:.1f} ms after touchdown, within the onset's own precision "
                       f"({MIN_AFTER_TOUCHDOWN * 1e3:.0f} ms): nothing to hold out in time")
        return out
    t = zvector.ztimes(d)
    pre = t < float(t_on)
    out["n_pre"] = int(pre.sum())
    if pre.sum() < MIN_PRE or (~pre).sum() < MIN_PRE:
        out["note"] = "too few residuals before (or after) the onset"
        return out
    groups = group_names(d)
    out["groups"], out["worse"] = judge(d._z_nominal, z_term, d._zbasis(), t, groups, float(t_on))
    out["ok"] = not out["worse"]
    out["refit"] = _refit_after(d, name, theta, pre, groups)
    return out


def _refit_after(d: Any, name: str, theta: np.ndarray, pre: np.ndarray, groups: list[str]) -> dict[str, Any] | None:
    """The term refitted on t >= t_on only (one Gauss-Newton step from the full fit with its
    Jacobian, clipped to the bounds, re-simulated): per group, its pre-onset chi^2 rise over the
    nominal (reported; see the module docstring)."""
    st = getattr(d, "fit_state_", {}).get(name)
    if st is None or st.J is None or st.z is None:
        return None
    cls = d.library_[name]
    lo = np.array([p.lo for p in cls.params])
    hi = np.array([p.hi for p in cls.params])
    post = ~pre
    step = -np.linalg.lstsq(st.J[post], st.z[post], rcond=None)[0]
    th = np.clip(np.asarray(theta, dtype=float) + step, lo, hi)
    zh = d._batch_z([(name, th)])[0]
    z0 = d._z_nominal
    rows = []
    g = np.asarray(groups)
    for gname in dict.fromkeys(groups):
        sel = pre & (g == gname)
        if int(sel.sum()) >= MIN_PRE:
            rows.append({"group": gname, "rise": float(zh[sel] @ zh[sel] - z0[sel] @ z0[sel]),
                         "allowance": float(5.0 * np.sqrt(2.0 * sel.sum()))})
    return {"params": [float(v) for v in th], "groups": rows}
