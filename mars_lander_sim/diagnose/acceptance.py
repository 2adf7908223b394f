"""Before a term is named: it must not make any signal worse, and it must hold out of sample.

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
   right answers.)
2. **Held out.** When the mismatch shows on two or more channels, each of them in turn is held
   out: the term is refitted on the other channels (one Gauss-Newton step from the fitted
   parameters with the fit's own Jacobian, clipped to the bounds), re-simulated, and the held-out
   channel's excess chi^2 over its sample count must not grow (``HOLDOUT_GAIN`` = 0: the
   approximate terms leave as little as 2 % of gain there, pad_friction on the pose of the
   same development recording). A term that only fits one channel by bending another's
   physics fails here.
"""
from __future__ import annotations

from typing import Any

import numpy as np

#: Share of a held-out channel's excess chi^2 the term fitted without it must remove.
HOLDOUT_GAIN = 0.0
#: Largest rise of a signal's RMS residual (in noise-and-model floors) a named term may cause.
RMS_WORSE = 3.0


def per_signal_chi2(z: np.ndarray, labels: list[tuple[str, str]]) -> dict[tuple[str, str], tuple[float, int]]:
    """(channel, signal) -> (chi^2, n) of a residual vector with one label per element."""
    out: dict[tuple[str, str], list[float]] = {}
    lab = np.array([f"{c}\x00{s}" for c, s in labels])
    for key in np.unique(lab):
        sel = lab == key
        c, s = str(key).split("\x00")
        out[(c, s)] = [float(z[sel] @ z[sel]), int(sel.sum())]
    return {k: (v[0], int(v[1])) for k, v in out.items()}


def acceptance(d: Any, z_term: np.ndarray, name: str, theta: np.ndarray) -> dict[str, Any]:
    """The two checks of the module docstring for the fitted Diagnoser ``d``; ``ok`` and why."""
    labels = d._zsignals()
    before = per_signal_chi2(d._z_nominal, labels)
    after = per_signal_chi2(z_term, labels)
    worse = []
    for key, (c0, n) in before.items():
        c1 = after[key][0]
        if c1 - c0 > 5.0 * np.sqrt(2.0 * n) and np.sqrt(c1 / n) - np.sqrt(c0 / n) > RMS_WORSE:
            worse.append({"channel": key[0], "signal": key[1], "chi2_nominal": c0, "chi2_term": c1, "n": n})
    out: dict[str, Any] = {"ok": not worse, "worse_signals": worse, "holdout": []}
    flagged = sorted({m.channel for m in d.mismatches_})
    st = getattr(d, "fit_state_", {}).get(name)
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
    for c, (_, th), zh in zip(flagged, rows, zs):
        sel = chan == c
        n = int(sel.sum())
        e0 = float(d._z_nominal[sel] @ d._z_nominal[sel]) - n
        eh = float(zh[sel] @ zh[sel]) - n
        informative = e0 > 5.0 * np.sqrt(2.0 * n)  # else the channel has too little excess to judge
        gain = 1.0 - eh / e0 if e0 > 0 else 0.0
        out["holdout"].append({"held_out": c, "params": [float(v) for v in th], "gain": gain,
                               "informative": bool(informative)})
        if informative and gain < HOLDOUT_GAIN:
            out["ok"] = False
    return out
