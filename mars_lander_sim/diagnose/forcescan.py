"""A matched filter for a missing force on the main body, over every channel at once (issue 16).

The per-signal box scan (detect.py) tests a mean shift of one signal; a short horizontal force
on the lander does not look like that: it shows on the accelerometer as F/m while it acts, on
the pose as a displacement that keeps growing after it, and on the strokes through the legs.
Its *template* is the model's own response, computed by simulation: a batch of elementary
force boxes (``ELEM_S`` = 10 ms long, ``ELEM_N`` along world x or y, one every 10 ms from 10 ms
before touchdown to ``SPAN_S`` after it), each sample's residual change h_e (recording - model,
per newton, every signal on the recording's samples: the model's response to +1 N). A missing
box of force F (world x, y; N) on [t_a, t_b) leaves, to first order (the force is small against
the ~10 kN contact forces), the residual
    r = sum_{e in [a, b)} (F_x h_{e,x} + F_y h_{e,y}) + noise.
Its generalised likelihood ratio against the model's own noise and uncertainty
Sigma = D + U U^T (detect.py: the white sensor noise and interpolation error D; U the conditions'
+-1 sigma responses, the ensemble, the step correction, the clock, each signal's step and ramp),
    q(a, b) = b^T A^-1 b,    b = H^T Sigma^-1 r,    A = H^T Sigma^-1 H      (H = [h_x, h_y] summed),
is chi^2 with 2 degrees of freedom where the model is right, whatever correlation U puts in the
residual; every (a, b) with a box of ``MIN_BOX_S``-``MAX_BOX_S`` comes from cumulative sums of
the per-element b_e and of the Gram matrix H_e^T Sigma^-1 H_e' (Woodbury, one pass).

The clean residual has structure no condition perturbation spans (footpad micro-slip bursts,
contact-timing transients), so q is not chi^2 on clean recordings: the detection threshold on
the normal-equivalent Z of max q is **calibrated on clean simulated recordings** (``THRESHOLD``,
its measurement in docs/diagnose.md, "Detection of small, short effects"), not taken from the
chi^2 table.

Onset: the start of the box of largest q, refined on the accelerometer alone at its sample rate
(:func:`refine_onset`: the change point of the accelerometer residual projected on the fitted
force's direction, within one element of the box start).

The vertical axis (world z, session 16) is a separate branch with its own templates, floor and
threshold (forcevert.py): the same box sums with one direction (``element_stats(..., axes=1)``,
``box_estimates`` for any number of directions), run after the horizontal scan in :func:`detect`.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from mars_lander_sim.common.errors import ConfigError
from mars_lander_sim.common.paths import config_file
from mars_lander_sim.common.yamlconfig import read_mapping, validate
from mars_lander_sim.core.extensions.plugins import Param, Term
from mars_lander_sim.diagnose.boxsums import (ELEM_N, ELEM_S, Stacked, best_box, box_estimates, box_q, element_responses,
                                              element_stats, floor_variance, locate_box, stack_like)
from mars_lander_sim.diagnose.detect import SignalSeries

__all__ = ["ELEM_N", "ELEM_S", "Stacked", "best_box", "box_estimates", "box_q", "element_stats", "floor_variance",
           "locate_box", "stack_like"]  # re-exported: they live in boxsums.py (forcevert.py shares them)

FloatArray = NDArray[np.float64]

#: ELEM_S, ELEM_N (boxsums.py, re-exported): elementary box length and spacing, s; its force, N.
#: Elementary boxes start from 10 ms before the simulated touchdown to SPAN_S after it, s.
SPAN_S = 0.40
#: Scanned box lengths, s (multiples of ELEM_S).
MIN_BOX_S = 0.02
MAX_BOX_S = 0.30


class ForceBoxes(Term):
    """Elementary force box on the main body (the matched filter's template, not a candidate):
        F_W = (F_x, F_y, 0) N for t0 <= t < t0 + ELEM_S (sim clock, s), else 0; no moment.
    """

    name = "force_box"
    fast_law = "box"  # its compiled law (fastlaws.py; this class only, not a subclass)
    params = (Param("t0", "s", -1.0, 100.0, 1.0, null=-1.0), Param("F_x", "N", -1e4, 1e4, 100.0),
              Param("F_y", "N", -1e4, 1e4, 100.0))

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[FloatArray, FloatArray]:
        on = (t >= self.theta[:, 0]) & (t < self.theta[:, 0] + ELEM_S)
        F = np.zeros((self.ctx.n_samples, 3))
        F[:, 0] = np.where(on, self.theta[:, 1], 0.0)
        F[:, 1] = np.where(on, self.theta[:, 2], 0.0)
        return F, np.zeros_like(F)


def template_rows(t_touch_sim: float) -> FloatArray:
    """Parameter rows (2E, 3) of the elementary boxes: E starts, world x then world y."""
    starts = t_touch_sim + np.arange(-ELEM_S, SPAN_S, ELEM_S)
    return np.array([[s, ELEM_N, 0.0] for s in starts] + [[s, 0.0, ELEM_N] for s in starts])


@dataclass
class ForceHit:
    """The most significant force box: start and end (s, recording clock), Z, force (world x, y; N)."""

    t0: float
    t1: float
    z: float
    force_n: tuple[float, float]
    onset: float
    z_accel: float
    #: the accelerometer branch: max Z of the boxes fitted on the accelerometer alone against its
    #: own clean floor (NaN without that floor), and whether the hit clears either threshold
    z_acc_floor: float = float("nan")
    detected: bool = False
    branch: str = "all"


class NullTable(BaseModel):
    """The clean model floor of the force boxes (config/diagnose_force_null.yaml), calibrated by
    ``scripts/calibrate_forcescan.py`` on clean simulated recordings.

    ``s2[a]``: the floor variance (N^2 per axis) of the boxes starting at element a, for lengths
    min_len, min_len + 1, ... elements (ragged: boxes end by the last element); ``threshold``:
    the normal-equivalent Z of max q above which a recording mismatches."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    elem_s: float = Field(gt=0)
    span_s: float = Field(gt=0)
    min_len: int = Field(ge=1)
    max_len: int = Field(ge=1)
    threshold: float = Field(gt=0)
    s2: list[list[float]]
    #: the recording profile whose clean recordings set the floor: the scan is calibrated, and
    #: run, only for it (a 200 Hz flight IMU has another noise and model floor)
    profile: str = "drop_rig"
    calibration: str = ""
    #: the accelerometer branch (boxes fitted on the accelerometer alone): its floor, same layout,
    #: and its threshold; empty / None: no such branch
    s2_accel: list[list[float]] = []
    threshold_accel: float | None = None
    #: run the accelerometer branch (off in the shipped file: held out, it raised 1 false alarm in
    #: 6 clean recordings and located detected forces worse than the all-channel branch)
    accel_branch: bool = False
    #: the vertical branch (world z, forcevert.py; scripts/calibrate_forcescan.py fit-z): its elements'
    #: span after touchdown (s), its floor (N^2, same layout; measured not larger than s2 at contact:
    #: 29 N at touchdown rising to ~95 N at 400 ms for 20 ms boxes, against a flat 66-80 N) and threshold
    #: (normal-equivalent Z, 1 degree of freedom); None / empty: no vertical branch
    span_z_s: float | None = None
    s2_z: list[list[float]] = []
    threshold_z: float | None = None
    calibration_z: str = ""

    def table(self, accel: bool = False, vertical: bool = False) -> FloatArray:
        """s2 (or ``s2_accel``, or ``s2_z``) as (E, max_len + 1) with NaN where no box."""
        rows = self.s2_z if vertical else (self.s2_accel if accel else self.s2)
        E = len(rows)
        out = np.full((E, self.max_len + 1), np.nan)
        for a, row in enumerate(rows):
            out[a, self.min_len:self.min_len + len(row)] = row
        return out


NULL_FILE = "diagnose_force_null.yaml"


def load_null(path: str | Path | None = None) -> NullTable:
    """The calibrated floor (default: the shipped config/diagnose_force_null.yaml)."""
    p = Path(path) if path is not None else config_file(NULL_FILE)
    return validate(NullTable, read_mapping(p, ConfigError, "force-scan floor"), str(p), ConfigError)


def null_from(s2: FloatArray, threshold: float, min_len: int, max_len: int, calibration: str,
              s2_accel: FloatArray | None = None, threshold_accel: float | None = None) -> NullTable:
    """A NullTable of a floor variance (E, max_len + 1) (NaN = no box; an uncalibrated box gets
    the largest floor of its length), optionally with the accelerometer branch's."""
    return NullTable(elem_s=ELEM_S, span_s=SPAN_S, min_len=min_len, max_len=max_len, threshold=threshold,
                     s2=_ragged(s2, min_len, max_len), calibration=calibration,
                     s2_accel=[] if s2_accel is None else _ragged(s2_accel, min_len, max_len),
                     threshold_accel=threshold_accel)


def _ragged(s2: FloatArray, min_len: int, max_len: int) -> list[list[float]]:
    """The rows of a floor (E, max_len + 1) as stored: boxes that end by the last element; an
    uncalibrated box gets the largest floor of its length."""
    import warnings

    E = s2.shape[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        fill = np.nanmax(s2, axis=0)
    rows = []
    for a in range(E):
        Ls = range(min_len, min(max_len, E - a) + 1)
        rows.append([float(s2[a, L]) if np.isfinite(s2[a, L]) else float(fill[L]) for L in Ls])
    return rows


def scan_force(series: list[SignalSeries], H: list[dict[str, FloatArray]], times: dict[str, FloatArray],
               signal_names: dict[str, tuple[str, ...]], t_elem_rec: FloatArray, null: NullTable,
               accel: str | None = "accel") -> ForceHit:
    """The matched-filter scan (module doc) against the calibrated floor ``null``. ``H``: 2E
    residual changes per newton (channel -> (T, n); E along world x, then E along y);
    ``t_elem_rec`` (E,): element starts, recording clock.

    Two branches, each against its own clean floor and threshold: the boxes fitted on every
    channel, and (when ``null`` has the accelerometer's floor) on the accelerometer alone - the
    one sensor that reads a body force directly, F/m while it acts, where the pose and strokes
    respond through the contact, non-additively (docs/diagnose.md). Its templates are the
    elements' whole accelerometer responses: cut 20 ms after each element (the direct part only),
    bursts mimic a body force better - two of 14 clean recordings then reached Z 9.7 and 9.9.
    The hit is detected when either branch clears its threshold (false-alarm rates add: each
    threshold is set for half the rate, scripts/calibrate_forcescan.py); the box is located by
    the all-channel branch when it clears its threshold (the accelerometer's box was the worse
    one: a 150 N pulse from 29 ms located at 129 ms against 39 ms), else by the accelerometer's.
    The branch runs only when ``null.accel_branch``."""
    b, G = element_stats(series, H, times, signal_names)
    F, V = box_estimates(b, G, null.min_len, null.max_len)
    s2 = null.table()
    E = min(s2.shape[0], F.shape[0])
    _, _, z = best_box(F[:E], V[:E], s2[:E])
    branch, Fs, Vs, s2s, thr = "all", F, V, s2, null.threshold
    z_af = float("nan")
    has_acc = accel is not None and any(s.channel == accel for s in series)
    if has_acc and null.accel_branch and null.s2_accel and null.threshold_accel:
        ba, Ga = element_stats(series, H, times, signal_names, channels=(accel,))  # type: ignore[arg-type]
        Fa, Va = box_estimates(ba, Ga, null.min_len, null.max_len)
        s2a = null.table(accel=True)
        Ea = min(s2a.shape[0], Fa.shape[0])
        _, _, z_af = best_box(Fa[:Ea], Va[:Ea], s2a[:Ea])
        if z <= null.threshold and z_af > null.threshold_accel:  # the accelerometer alone detects
            branch, Fs, Vs, s2s, thr, E = "accel", Fa, Va, s2a, null.threshold_accel, Ea
    a, L = locate_box(Fs[:E], Vs[:E], s2s[:E], thr)
    Fb = Fs[a, L]
    t0 = float(t_elem_rec[a])
    onset, z_acc = t0, 0.0
    if has_acc:
        onset, z_acc = refine_onset([s for s in series if s.channel == accel], H, times, signal_names,
                                    t_elem_rec, a, L, Fb, accel)  # type: ignore[arg-type]
    detected = bool(z > null.threshold or (np.isfinite(z_af) and z_af > (null.threshold_accel or np.inf)))
    return ForceHit(t0=t0, t1=t0 + L * ELEM_S, z=z, force_n=(float(Fb[0]), float(Fb[1])), onset=onset,
                    z_accel=z_acc, z_acc_floor=z_af, detected=detected, branch=branch)


def accel_channel(d: Any) -> str | None:
    """The recording's accelerometer channel ("accel", else "imu"), or None."""
    return "accel" if "accel" in d.residuals_before_ else ("imu" if "imu" in d.residuals_before_ else None)


def templates(d: Any) -> tuple[list[SignalSeries], list[dict[str, FloatArray]], dict[str, FloatArray],
                               dict[str, tuple[str, ...]], FloatArray]:
    """The scan's inputs for a Diagnoser ``d`` after its model uncertainty: the residual series
    (detect.series_of, with the drift terms), the 2E elementary responses per newton (one batch),
    times and signal names per channel, and the element starts (recording clock, s). Keeps the
    elementary runs' normalised residual vectors in ``d.force_templates_z_`` (propose.py)."""
    rows = template_rows(float(d.nominal_run_.t_touch[0]))
    H, zk = element_responses(d, ForceBoxes, rows)
    t_elem = rows[: len(rows) // 2, 0] + d.alignment_.offset
    d.force_templates_z_ = (zk, t_elem, ELEM_N)  # the proposal's time-local bases (propose.py)
    ser, times, names = scan_inputs(d)
    return ser, H, times, names, t_elem


def scan_inputs(d: Any) -> tuple[list[SignalSeries], dict[str, FloatArray], dict[str, tuple[str, ...]]]:
    """The residual series of a Diagnoser ``d`` after its model uncertainty (detect.series_of, with the
    drift terms, from 50 ms before touchdown), times and signal names per channel: the scan's inputs."""
    from mars_lander_sim.diagnose.detect import series_of

    rec = d.recording_
    r0 = d.residuals_before_
    times = {n: rec.channels[n].t for n in r0}
    names = {n: rec.profile.channels[n].signals for n in r0}
    ser = series_of(r0, times, d.alignment_.sigma, d.basis_, names, d.alignment_.t_touch_rec - 0.05, d.interp_var_)
    return ser, times, names


def detect(d: Any, found: list[Any]) -> list[Any]:
    """The force scan of a Diagnoser ``d`` (after its model uncertainty, before locating): the
    elementary boxes simulated in one batch, the scan against the shipped floor; when its Z
    exceeds the floor's threshold and the other detectors found no corroborated mismatch on the
    accelerometer, its horizontal signals are added to (or have their onset moved earlier in)
    the mismatches ``found``, with the box as their window (two signals: corroborated). (A late
    448 N pulse was flagged on the pose alone, 83 ms after it started, and the box was left out.)
    ``d.force_scan_`` keeps the hit. Skipped (``found`` returned) when ``d.force_scan`` is False,
    the recording has no accelerometer, or its profile is not the one the floor was calibrated on
    (a clean flight-profile recording crossed the drop-rig floor: 9.4 x on f_x). Keeps the templates
    in ``d.force_templates_`` (series, H, times, names, element starts) for the pad scan's body rival
    (padforce.detect, which runs after this).

    The vertical branch (forcevert.run, when the floor has one) runs after it; its result is
    ``d.force_scan_["vertical"]``. When the horizontal scan does not detect and the vertical one does,
    the scan's detection is the vertical box (``branch`` "vertical", ``box_s``, ``onset_s``; the
    horizontal box kept as ``box_s_horizontal``) and, on the same rule, the accelerometer's f_z is
    added (flagged against the vertical branch's calibrated threshold: ``scan_flagged``)."""
    from mars_lander_sim.diagnose.locate import SignalMismatch, corroborated

    d.force_scan_ = None
    d.force_templates_ = None
    rec = d.recording_
    acc = accel_channel(d)
    if not getattr(d, "force_scan", True) or acc is None:
        return found
    null = load_null()
    if rec.profile.name != null.profile:  # no floor for this profile: the scan would be uncalibrated
        d.force_scan_ = {"skipped": f"floor calibrated on profile {null.profile}, not {rec.profile.name}"}
        return found
    ser, H, times, names, t_elem = templates(d)
    d.force_templates_ = (ser, H, times, names, t_elem)  # the pad scan's body rival (padforce.detect)
    hit = scan_force(ser, H, times, names, t_elem, null, accel=acc)
    d.force_scan_ = {"z": hit.z, "threshold": null.threshold, "box_s": [hit.t0, hit.t1], "onset_s": hit.onset,
                     "force_world_n": list(hit.force_n), "z_accel": hit.z_accel, "detected": hit.detected,
                     "z_accel_floor": None if not np.isfinite(hit.z_acc_floor) else hit.z_acc_floor,
                     "threshold_accel": null.threshold_accel, "branch": hit.branch, "added": False}
    from mars_lander_sim.diagnose import forcevert
    vz = forcevert.run(d, ser, times, names, null)  # the vertical axis (session 16), None without its floor
    d.force_scan_["vertical"] = vz
    if vz is not None and vz["detected"] and not hit.detected:  # the vertical branch is the scan's detection
        d.force_scan_.update(box_s_horizontal=d.force_scan_["box_s"], box_s=list(vz["box_s"]), onset_s=vz["box_s"][0],
                             force_world_n=[0.0, 0.0, vz["force_z_n"]], detected=True, branch="vertical")
        hit = ForceHit(t0=vz["box_s"][0], t1=vz["box_s"][1], z=vz["z"], force_n=(0.0, 0.0), onset=vz["box_s"][0],
                       z_accel=0.0, detected=True, branch="vertical")
    if not hit.detected or (corroborated(found, d.threshold) and any(m.channel == acc for m in found)):
        return found  # the other detectors' corroborated mismatch, on the accelerometer too, stands as it is
    d.force_scan_["added"] = True
    t_on = max(hit.onset, d.alignment_.t_touch_rec - 0.005)
    z_peak = hit.z if hit.branch in ("all", "vertical") else hit.z_acc_floor
    by_sig = {(m.channel, m.signal): m for m in found}
    sigs = rec.profile.channels[acc].signals
    # the horizontal body axes (f_x, f_y: two signals, corroborated), or the vertical one (f_z, flagged
    # against the vertical branch's own calibrated threshold: corroborated as a scan's flag is)
    for sig in (sigs[-1:] if hit.branch == "vertical" else sigs[-3:-1]):
        m = by_sig.get((acc, sig))
        if m is None:
            by_sig[(acc, sig)] = SignalMismatch(channel=acc, signal=sig, onset=t_on, end=hit.t1,
                                                peak_score=z_peak, rms_over_noise=0.0, leg=None, scan_z=z_peak,
                                                source="force", scan_flagged=hit.branch == "vertical")
        else:
            m.onset, m.end, m.scan_z = min(m.onset, t_on), max(m.end, hit.t1), z_peak
    return sorted(by_sig.values(), key=lambda m: m.onset)


def refine_onset(acc: list[SignalSeries], H: list[dict[str, FloatArray]], times: dict[str, FloatArray],
                 signal_names: dict[str, tuple[str, ...]], t_elem_rec: FloatArray, a: int, L: int,
                 F: FloatArray, accel: str, before_s: float = ELEM_S, after_s: float = ELEM_S) -> tuple[float, float]:
    """The box's start located on the accelerometer alone, at its sample rate: the template is the
    model's accelerometer response to the fitted force F from a trial start t_s to a trial end t_e
    (the element responses on [t_s, t_e) only, the elements outside dropped; elements before the
    box get the box's force): exact for the direct part F/m, first order for the legs' response.
    t_e runs over every second sample within one element either side of the box's end; t_s over
    every sample from ``before_s`` ahead of the box's start to min(``after_s``, half the box)
    after it (default one element either side). Reaching further back finds the start of a longer
    force whose tail was located (test_diagnose_detect_force), but on recordings it is pulled into
    the early crush, where the clean accelerometer residual has most structure against Sigma (a
    late 530 N gust from 247 ms, located as [119, 399] ms: refined to 2 ms with 120 ms of
    reach-back); later starts (``after_s`` 20 ms) put 3 of 16 toy pulses 14-18 ms late. The start of
    the largest GLR against the accelerometer's own Sigma is returned, with that GLR's |Z|."""
    st = Stacked.of(acc)
    E = len(t_elem_rec)
    per_e = np.stack([stack_like(acc, H[e], times, signal_names) * F[0] + stack_like(acc, H[E + e], times, signal_names) * F[1]
                      for e in range(E)])                                       # (E, n)
    P = np.vstack([np.zeros((1, per_e.shape[1])), np.cumsum(per_e, axis=0)])      # P[k] = sum_{e < k}
    Ud = st.U / st.var[:, None]
    Minv = np.linalg.inv(np.eye(st.U.shape[1]) + st.U.T @ Ud)
    Sr = st.r / st.var - Ud @ (Minv @ (Ud.T @ st.r))                              # Sigma^-1 r
    t = st.t
    dt = float(np.median(np.diff(acc[0].t)))
    t_a, t_b = float(t_elem_rec[a]), float(t_elem_rec[a]) + L * ELEM_S
    best = (-np.inf, t_a)
    ends = np.arange(t_b - ELEM_S, t_b + ELEM_S + dt / 2, 2 * dt)
    for t_s in np.arange(max(t_a - before_s, float(t_elem_rec[0])), t_a + min(after_s, 0.5 * L * ELEM_S) + dt / 2, dt):
        e0 = int(np.clip(np.searchsorted(t_elem_rec, t_s, side="right") - 1, 0, E - 1))
        head = per_e[e0] * (t < t_s)
        for t_e in ends:
            e1 = int(np.clip(np.searchsorted(t_elem_rec, t_e, side="left") - 1, 0, E - 1))
            if e1 < e0 or t_e - t_s < 2 * dt:
                continue
            h = P[e1 + 1] - P[e0] - head
            if e1 + 1 < E:
                h = h - per_e[e1] * (t >= t_e)
            hd = h / st.var
            den = float(hd @ h - (Ud.T @ h) @ (Minv @ (Ud.T @ h)))
            if den <= 0:
                continue
            qz = float(h @ Sr) ** 2 / den
            if qz > best[0]:
                best = (qz, float(t_s))
    return best[1], float(np.sqrt(max(best[0], 0.0)))
