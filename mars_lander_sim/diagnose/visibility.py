"""How visible a corpus' concealed effect is in its recording, before any diagnosis (issue 16).

A miss ("none") on an effect the channels cannot show is a limit of the rig, not of the diagnosis.
For each affected recording of a corpus this re-runs the truth twice in one batch, with the effect's
parameters and with its nulls (the same true conditions, the corpus' truth step), samples both
noiselessly on each fitted channel's own rate over the recorded window, and scales the difference
d_i(t) of every signal by that signal's white-noise sigma:

    SNR_i = sqrt(sum_t (d_i / sigma_i)^2),     SNR = sqrt(sum_i SNR_i^2)   (noise units)

SNR is the matched-filter signal-to-noise ratio of the effect's exact signature in white sensor
noise: an UPPER bound on what any detector can reach. The diagnosis does not know the true
conditions (it fits them from a dispersed log sheet) nor the effect's form, so its floor is higher;
an effect with SNR below a few units is invisible on this rig whatever the method.
``snr_given_conditions``: the same signature measured against white noise PLUS the log-sheet
dispersion of the touchdown conditions (align.PLANNED_STD; their Jacobian by forward differences of
a tenth of it, nine more truth runs in the same batch): what is left of the effect that no error in
the conditions can mimic. The diagnosis estimates the conditions from the free flight, better than
the log sheet, so its own floor lies between the two numbers.
``first_visible_s``: the first time after touchdown (s) that any signal's |d| exceeds 3 sigma.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from mars_lander_sim.common.errors import DiagnoseError
from mars_lander_sim.core.conditions import LandingConditions
from mars_lander_sim.core.extensions.plugins import Term
from mars_lander_sim.diagnose.align import PLANNED_STD
from mars_lander_sim.diagnose.corpus import DT_TRUTH, ENVIRONMENT, OUT_DT_TRUTH, SIM_SPAN, plan
from mars_lander_sim.diagnose.profiles import get_profile
from mars_lander_sim.diagnose.recording import channel_signals
from mars_lander_sim.diagnose.simchannels import raw_channels, resample_raw, rig_config, run_terms

#: |d| / sigma above which a signal counts as visible for ``first_visible_s``.
VISIBLE_SIGMA = 3.0
#: Forward-difference step of the conditions' Jacobian, in units of their log-sheet dispersion.
NUDGE = 0.1


def _signals(run: Any, k: int, profile: Any, plane: tuple[float, float], t_touch: float) -> dict[str, np.ndarray]:
    raw = raw_channels(run, k, profile, profile.pre_s + 0.02)
    out = {}
    for name, spec in profile.channels.items():
        if not spec.fitted:
            continue
        ts = np.arange(t_touch - profile.pre_s, t_touch + profile.post_s, 1.0 / spec.rate_hz)
        ts = ts[(ts >= raw[name].t[0]) & (ts <= raw[name].t[-1])]
        out[name] = np.column_stack([ts, channel_signals(spec, resample_raw(raw[name], ts), plane)])
    return out


def _nudged(true: dict[str, float]) -> list[dict[str, float]]:
    """The true conditions with one log-sheet quantity moved by a tenth of its dispersion each."""
    out = []
    for k, sd in PLANNED_STD.items():
        c = dict(true)
        c[k] = c[k] + NUDGE * sd
        out.append(c)
    return out


def _whitened(sig: dict[str, np.ndarray], profile: Any) -> np.ndarray:
    """Every fitted channel's signals over sigma, one vector (channels in profile order)."""
    parts = []
    for name, spec in profile.channels.items():
        if name in sig:
            s = np.asarray(spec.noise, dtype=float)
            parts.append((sig[name][:, 1:][:, s > 0] / s[s > 0]).ravel())
    return np.concatenate(parts)


def _marginal_snr(w: list[np.ndarray]) -> float:
    """sqrt(d^T (I + J C J^T)^-1 d): the signature d = w_effect - w_null in white noise plus the
    log-sheet dispersion C of the conditions (their whitened Jacobian J by forward differences)."""
    n = min(len(x) for x in w)
    d = w[0][:n] - w[1][:n]
    J = np.column_stack([(x[:n] - w[1][:n]) / (NUDGE * sd) for x, sd in zip(w[2:], PLANNED_STD.values())])
    P = np.diag([1.0 / sd ** 2 for sd in PLANNED_STD.values()])
    Jd = J.T @ d
    q = float(d @ d - Jd @ np.linalg.solve(P + J.T @ J, Jd))
    return float(np.sqrt(max(q, 0.0)))


def effect_visibility(corpus: str | Path, effects: list[type[Term]] | None = None,
                      only: list[int] | None = None) -> list[dict[str, Any]]:
    """One dict per affected recording of ``corpus`` (a `mars-lander corpus` directory made with
    ``effects``, in the same order): index, effect, SNR, per-channel SNR, best signal, first visible."""
    from mars_lander_sim.core.config import load_lander_config

    key = yaml.safe_load((Path(corpus) / "key.yaml").read_text())
    items = plan(int(key["n"]), int(key["seed"]), effects)
    profile = get_profile(key.get("profile", "drop_rig"))
    base = rig_config(load_lander_config(), {"environment": ENVIRONMENT}, DT_TRUTH, OUT_DT_TRUTH, SIM_SPAN)
    out = []
    for it, rec in zip(items, key["recordings"]):
        if it.effect is None or (only is not None and it.index not in only):
            continue
        if it.effect.name != rec["effect"]:
            raise DiagnoseError(f"recording {it.index}: the key says {rec['effect']!r}, these effects give "
                                f"{it.effect.name!r}: pass the corpus' effects in the order it was made with")
        eff = it.effect
        plane = (float(np.deg2rad(it.true["alpha_s_deg"])), float(np.deg2rad(it.true["beta_s_deg"])))
        conds = [LandingConditions(**it.true)] + [LandingConditions(**c) for c in _nudged(it.true)]
        nulls = [p.null for p in eff.params]
        if hasattr(eff, "config_update"):
            r_eff = run_terms(eff.config_update(base, it.theta), conds[:1], plane, [], 1)
            r_null = run_terms(base, conds, plane, [], len(conds))
            rows = [(r_eff, 0)] + [(r_null, j) for j in range(len(conds))]
        else:
            th = np.vstack([it.theta] + [nulls] * len(conds))
            r = run_terms(base, conds[:1] + conds, plane, [(eff, th)], len(conds) + 1)
            rows = [(r, j) for j in range(len(conds) + 1)]
        t_touch = float(rows[1][0].t_touch[rows[1][1]])
        sig = [_signals(r, k, profile, plane, t_touch) for r, k in rows]
        sw, s0 = sig[0], sig[1]
        per: dict[str, float] = {}
        best, best_snr, first = "", 0.0, np.inf
        for name, spec in profile.channels.items():
            if name not in s0:
                continue
            n = min(len(sw[name]), len(s0[name]))
            sd = np.asarray(spec.noise, dtype=float)
            use = sd > 0
            z = (sw[name][:n, 1:] - s0[name][:n, 1:])[:, use] / sd[use]
            per[name] = float(np.sqrt((z ** 2).sum()))
            col = np.sqrt((z ** 2).sum(axis=0))
            if col.size and col.max() > best_snr:
                best_snr, best = float(col.max()), str(np.asarray(spec.signals)[use][int(col.argmax())])
            hit = np.abs(z).max(axis=1) > VISIBLE_SIGMA
            after = s0[name][:n, 0] >= t_touch
            if (hit & after).any():
                first = min(first, float(s0[name][:n, 0][hit & after][0] - t_touch))
        snr_c = _marginal_snr([_whitened(x, profile) for x in sig])
        out.append({"index": it.index, "effect": eff.name, "snr": float(np.sqrt(sum(v * v for v in per.values()))),
                    "snr_given_conditions": snr_c,
                    "snr_channels": per, "best_signal": best, "best_signal_snr": best_snr,
                    "first_visible_s": None if not np.isfinite(first) else first,
                    "key_onset_s": None if rec.get("onset_recording_s") is None
                    else float(rec["onset_recording_s"] - rec["touchdown_recording_s"])})
    return out
