"""Locate a mismatch: which channels, signals and legs, from when to when, how far above noise.

For each signal the residual r (recording - prediction, bias removed) is averaged over sliding
windows of ``window_s``; the window score
    S = mean_w(r) / sqrt(sigma^2 / n_w + mean_w(sigma_m^2))
(sigma the white-noise floor, sigma_m(t) the model's own numerical uncertainty, fully correlated
within a window) is about standard normal where the model is right and grows where it misses
a smooth effect. A signal mismatches where |S| > ``threshold`` in at least ``min_windows``
consecutive windows; the onset is the centre of the earliest window of that run whose |S| stays
above ``low`` (hysteresis), the end that of the last flagged window.

A recording mismatches (:func:`corroborated`) when at least two signals mismatch or one does
at twice the threshold: a single signal drifting just over it late in the settling is weak
evidence on a recording whose model has its own long-term uncertainty.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass
class SignalMismatch:
    """Mismatch of one signal: times on the recording clock (s) and relative to touchdown."""

    channel: str
    signal: str
    onset: float
    end: float
    peak_score: float
    rms_over_noise: float
    leg: int | None
    scan_z: float | None = None  # max |Z| of the whitened box scan (detect.py) when it flags this signal
    #: which detector flagged it: "window" (the window score), "scan" (the whitened box scan alone,
    #: detect.merge_scan) or "force" (the force scan, forcescan.detect)
    source: str = "window"
    #: a scan-only signal whose strongest box is the ramp to the end from where a step to the end,
    #: on the same footing, is stronger still: that step's start (s; detect.BoxHit.t_step), else None
    scan_t_step: float | None = None
    #: the start (s) of the late shape (detect.scan_flags: the ramp to the end over its class's own
    #: threshold) that flagged this signal, else None: the onset's change point takes it as an alarm
    scan_late_t: float | None = None
    #: the whitened box scan would flag this signal on its own (detect.scan_flags): corroborated
    scan_flagged: bool = False

    def as_dict(self, t_touch: float) -> dict[str, Any]:
        return {"channel": self.channel, "signal": self.signal, "leg": self.leg,
                "onset_s": self.onset, "end_s": self.end,
                "onset_after_touchdown_s": self.onset - t_touch, "end_after_touchdown_s": self.end - t_touch,
                "peak_score": self.peak_score, "rms_over_noise": self.rms_over_noise, "scan_z": self.scan_z}


def _leg_of(signal: str) -> int | None:
    if signal.startswith("stroke_"):
        return int(signal.split("_")[1])
    return None


def window_scores(t: FloatArray, r: FloatArray, sigma: float, sigma_m: FloatArray | None,
                  window_s: float) -> tuple[FloatArray, FloatArray]:
    """(window start times, scores S) of a residual r (T,) with NaNs ignored (see module doc)."""
    dt = float(np.median(np.diff(t)))
    n_w = max(2, int(round(window_s / dt)))
    good = np.isfinite(r)
    rr = np.where(good, r, 0.0)
    sm2 = np.zeros_like(rr) if sigma_m is None else np.where(good, sigma_m ** 2, 0.0)
    c = np.concatenate([[0.0], np.cumsum(rr)])
    cm = np.concatenate([[0.0], np.cumsum(sm2)])
    cn = np.concatenate([[0], np.cumsum(good.astype(int))])
    s = c[n_w:] - c[:-n_w]
    m2 = cm[n_w:] - cm[:-n_w]
    n = np.maximum(cn[n_w:] - cn[:-n_w], 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        score = np.where(n > n_w // 2, (s / n) / np.sqrt(sigma ** 2 / n + m2 / n), 0.0)
    return t[: len(score)], score


def locate(res: dict[str, FloatArray], times: dict[str, FloatArray], sigma: dict[str, FloatArray],
           signal_names: dict[str, tuple[str, ...]], threshold: float = 6.0, window_s: float = 0.02,
           min_windows: int = 3, t_from: float = -np.inf,
           sigma_model: dict[str, FloatArray] | None = None, low: float = 3.0) -> list[SignalMismatch]:
    """All mismatching signals, sorted by onset. ``t_from``: ignore windows starting earlier;
    ``sigma_model``: channel -> (T, n) model uncertainty at the samples (default none)."""
    out: list[SignalMismatch] = []
    for name, r in res.items():
        t = times[name]
        for j, sig_name in enumerate(signal_names[name]):
            sm = None if sigma_model is None else sigma_model[name][:, j]
            sd = np.sqrt(sigma[name][j] ** 2 + (0.0 if sm is None else sm ** 2))
            z = r[:, j] / sd
            ts, score = window_scores(t, r[:, j], float(sigma[name][j]), sm, window_s)
            flag = (np.abs(score) > threshold) & (ts >= t_from)
            run = np.convolve(flag.astype(int), np.ones(min_windows, dtype=int), mode="full")[min_windows - 1:]
            starts = np.flatnonzero(run >= min_windows)
            if starts.size == 0:
                continue
            # hysteresis: back from the first flagged window while |S| stays above `low`;
            # a window is time-stamped at its centre
            i0 = int(starts[0])
            while i0 > 0 and abs(score[i0 - 1]) > low and ts[i0 - 1] >= t_from:
                i0 -= 1
            on = float(ts[i0] + 0.5 * window_s)
            last = int(np.flatnonzero(flag)[-1])
            end = float(ts[last] + window_s)
            sel = (t >= on) & (t <= end) & np.isfinite(z)
            out.append(SignalMismatch(
                channel=name, signal=sig_name, onset=on, end=end,
                peak_score=float(np.max(np.abs(score[flag]))),
                rms_over_noise=float(np.sqrt(np.mean(z[sel] ** 2))) if sel.any() else 0.0,
                leg=_leg_of(sig_name)))
    out.sort(key=lambda m: m.onset)
    return out


def corroborated(found: list[SignalMismatch], threshold: float) -> bool:
    """True when the mismatch is corroborated: >= 2 signals, or one at >= 2 x threshold, or one the
    whitened box scan flags on its own (``scan_flagged``: its own calibrated threshold)."""
    return len(found) >= 2 or any(m.peak_score >= 2.0 * threshold or getattr(m, "scan_flagged", False) for m in found)


def mismatch_window(found: list[SignalMismatch]) -> tuple[float, float] | None:
    """(earliest onset, latest end) over the mismatching signals, s; None when none mismatch."""
    if not found:
        return None
    return min(m.onset for m in found), max(m.end for m in found)


def legs_involved(found: list[SignalMismatch]) -> list[int]:
    """Legs whose stroke signals mismatch: those the window score flags first, ordered by their
    peak window score, then those only the whitened box scan flags (rms_over_noise 0), by their
    scan |Z| - the two scores are on different scales (a leg's joint box |Z| of 256 beside the
    effect's own leg at a window score of 32 and a |Z| of 1109, on a buffer-rod recording)."""
    best: dict[int, tuple[bool, float]] = {}
    for m in found:
        if m.leg is not None:
            key = (m.rms_over_noise > 0.0, m.peak_score)
            best[m.leg] = max(best.get(m.leg, key), key)
    return sorted(best, key=lambda k: (not best[k][0], -best[k][1]))
