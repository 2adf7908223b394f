"""A sensor-local scan: a short glitch confined to ONE recorded signal (issue 16, session 17).

"The lander is right, the sensor is not": a data hold, a spike, a short offset or ramp on one
accelerometer axis, one strut transducer or one pose coordinate changes that one signal for a few
to ~100 ms and nothing else. The whitened box scan (detect.py) has its thresholds set over all
channels and a wide window by the clean model structure (footpad micro-slip bursts, contact-timing
transients), so a one-signal glitch at a matched-filter SNR of ~50 was answered ``none``.

The scan. Per signal s of the stacked residual r (recording - model, detect.series_of) and its
covariance Sigma = D + U U^T (detect.py: white noise, the conditions' and the model's correlated
uncertainty, each signal's own slow step and ramp), the generalised likelihood ratio of an additive
change a h confined to s, with h one of the glitch shapes on [t0, t0 + L):

* ``box``:  h = 1 (a spike for L of 2-5 ms; an offset that steps back after L);
* ``ramp``: h = (i - i0 + 1) / n (a drift that resets after L; i the sample, n samples in L);
* ``hold``: h = y(t0) - y(t) (the signal's own departure from its value at t0, y the model's
  prediction: a sensor that holds its last value reads y(t0) where the truth is y(t); its
  amplitude is 1, so a hold is taken only with a fitted a in [HOLD_A_MIN, HOLD_A_MAX]),

    Z = h^T Sigma^-1 r / sqrt(h^T Sigma^-1 h)       (N(0, 1) where the model is right),

computed for every start and length ``LENGTHS_S`` by cumulative sums (Woodbury: h^T Sigma^-1 x =
h^T D^-1 x - (U^T D^-1 h)^T M^-1 U^T D^-1 x, M = I + U^T D^-1 U, only U's columns non-zero on s).
The clean residual is not white, so |Z| is judged against a floor calibrated on clean recordings
per signal class and time bin after touchdown (config/diagnose_sensor_null.yaml,
scripts/calibrate_sensorscan.py): the score is max |Z| / threshold(class, bin), detected above 1.

Sensor-side or physical. A glitch has no counterpart on the OTHER channels; a body force or moment
over the same window does (the accelerometer reads the CoM's specific force, the pose integrates
it twice, the strokes respond through the legs: simchannels.raw_channels). The rival: a body
force and moment box on the glitch's window (:class:`GlitchRival`, six columns F_x, F_y, F_z,
M_x, M_y, M_z, and the same over the 50 ms before the window: the model's own responses, simulated in
one batch, per newton / newton metre). With
q(X) = (X^T Sigma^-1 r)^T (X^T Sigma^-1 X)^-1 X^T Sigma^-1 r the GLR of the columns X:

    z_g|f = sqrt(q([g, F]) - q(F))       (what the one-signal glitch adds beyond the wrench),
    z_f|g = Z-equivalent of q([g, F]) - q(g), 13 dof   (what the wrench adds beyond the glitch),

plus a local timing error of the model on every signal over the window (:func:`timing_column`: a
contact event simulated a little early or late), sensor-side when z_g|f >= SIDE_KEEP x |Z_g| (the wrench leaves most of the glitch unexplained) and
z_g|f > z_f|g and, on an accelerometer axis or a strut, the glitch's own time course has |Z| <
SIBLING_Z on each other axis or the leg's other strut (:func:`sibling_z`: a body force shows on the
axes its direction has, a leg-local change on both struts); else physical.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from mars_lander_sim.common.errors import ConfigError
from mars_lander_sim.common.paths import config_file
from mars_lander_sim.common.yamlconfig import read_mapping, validate
from mars_lander_sim.core.extensions.plugins import Param, Term
from mars_lander_sim.diagnose.detect import SignalSeries, _z_equivalent

FloatArray = NDArray[np.float64]

#: Glitch lengths scanned, s (2 ms: a spike; 100 ms: the longest hold the issue names).
LENGTHS_S = (0.002, 0.005, 0.01, 0.015, 0.02, 0.03, 0.04, 0.05, 0.06, 0.08, 0.1)
SHAPES = ("box", "ramp", "hold")
#: The fitted amplitude of a hold (1 for a true hold: the reading is y(t0)) taken as a hold, 1.
HOLD_A_MIN, HOLD_A_MAX = 0.5, 1.5
#: Time bins of the glitch's start after touchdown (s): each (signal class, bin) has its own floor.
BINS_S = (0.0, 0.05, 0.1, 0.2, 0.4, 10.0)
#: The scan's starts: from touchdown to this long after it, s.
SPAN_S = 0.6
#: Sensor-side rule (module doc): the share of the glitch's |Z| the wrench must leave unexplained.
SIDE_KEEP = 0.5
NULL_FILE = "diagnose_sensor_null.yaml"


def signal_class(channel: str, signal: str) -> str:
    """The floor's class of a signal: accelerometer axes, pose position, pose attitude, strokes."""
    if signal.startswith("f_"):
        return "accel"
    if signal.startswith("stroke_"):
        return "stroke"
    if signal.startswith("theta_") or signal.startswith("w_"):
        return f"{channel}_att"
    return f"{channel}_pos"


@dataclass
class GlitchHit:
    """The strongest glitch of one signal: shape, start and end (s, recording clock), Z, amplitude
    (signal units; a hold's is the fitted share of y(t0) - y(t), 1), and its time bin."""

    channel: str
    signal: str
    shape: str
    t0: float
    t1: float
    z: float
    amplitude: float
    bin: int
    score: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)


class SensorNull(BaseModel):
    """The clean floor of the sensor-local scan (config/diagnose_sensor_null.yaml), calibrated by
    scripts/calibrate_sensorscan.py on clean simulated recordings: ``threshold[class]`` per time bin
    (``bins_s``) the |Z| above which a glitch is detected."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    profile: str = "drop_rig"
    bins_s: list[float]
    lengths_s: list[float]
    threshold: dict[str, list[float]]
    calibration: str = ""
    target_rate: float = Field(default=0.01, gt=0, lt=1)


def load_null(path: str | Path | None = None) -> SensorNull:
    """The calibrated floor (default: the shipped config/diagnose_sensor_null.yaml)."""
    p = Path(path) if path is not None else config_file(NULL_FILE)
    return validate(SensorNull, read_mapping(p, ConfigError, "sensor-scan floor"), str(p), ConfigError)


def _cum(x: FloatArray) -> FloatArray:
    return np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(x, axis=0)])


def woodbury(series: list[SignalSeries]) -> tuple[FloatArray, FloatArray]:
    """(M^-1, w = M^-1 U^T D^-1 r) over every signal, M = I + U^T D^-1 U (detect.py)."""
    m = series[0].U.shape[1]
    M, b = np.eye(m), np.zeros(m)
    for s in series:
        ok = np.isfinite(s.r)
        Ud = np.nan_to_num(s.U[ok]) / s.var[ok, None]
        M += np.nan_to_num(s.U[ok]).T @ Ud
        b += Ud.T @ s.r[ok]
    Minv = np.linalg.inv(M)
    Minv = 0.5 * (Minv + Minv.T)
    return Minv, Minv @ b


def _quad(a: FloatArray, Mi: FloatArray) -> FloatArray:
    """Per row i of ``a`` (n, c) the quadratic form a_i^T Mi a_i: (a Mi) . a row by row, the product on
    BLAS (np.einsum("ij,jk,ik->i") summed it in one loop: 2.2 of rec_000's 2.7 CPU s of the scan, session
    19); equal to round-off (test_diagnose_speed19.py: within 1e-12 of the largest form)."""
    return np.einsum("ij,ij->i", a @ Mi, a)


def scan_signal(s: SignalSeries, y: FloatArray, Minv: FloatArray, w: FloatArray, t_from: float, t_to: float,
                lengths_s: tuple[float, ...] = LENGTHS_S) -> dict[str, tuple[FloatArray, FloatArray, FloatArray, FloatArray]]:
    """Per shape, (Z, amplitude, start s, length s) of every glitch of signal ``s`` starting in
    [t_from, t_to] (recording clock, s); ``y``: the model's prediction of the signal at s.t (its unit),
    for the hold. ``Minv``, ``w``: :func:`woodbury` over every signal. A hold whose amplitude is
    outside [HOLD_A_MIN, HOLD_A_MAX] gets Z = 0."""
    ok = np.isfinite(s.r)
    sc = float(np.sqrt(np.median(s.var)))     # one noise floor: Z is unchanged, the sums stay well scaled
    r = np.where(ok, s.r, 0.0) / sc
    iv = np.where(ok, sc * sc / s.var, 0.0)
    cols = np.flatnonzero(np.any(np.nan_to_num(s.U) != 0.0, axis=0))
    U = np.nan_to_num(s.U[:, cols]) / sc * iv[:, None]              # D^-1 U, (T, c)
    Mi, wc = Minv[np.ix_(cols, cols)], w[cols]
    yv = np.nan_to_num(y) / sc
    idx = np.arange(len(r), dtype=float)
    C = {k: _cum(v) for k, v in {"1": iv, "r": r * iv, "i": idx * iv, "ii": idx * idx * iv, "ir": idx * r * iv,
                                 "y": yv * iv, "yy": yv * yv * iv, "yr": yv * r * iv}.items()}
    CU, CiU, CyU = _cum(U), _cum(idx[:, None] * U), _cum(yv[:, None] * U)
    dt = float(np.median(np.diff(s.t)))
    starts = np.flatnonzero((s.t >= t_from) & (s.t <= t_to))
    out: dict[str, list[tuple[FloatArray, ...]]] = {k: [] for k in SHAPES}
    for L in lengths_s:
        n = max(1, int(round(L / dt)))
        i0 = starts[starts + n <= len(r)]
        if i0.size == 0:
            continue
        i1 = i0 + n

        S = {k: v[i1] - v[i0] for k, v in C.items()}.__getitem__  # the window sums
        sU, siU, syU = CU[i1] - CU[i0], CiU[i1] - CiU[i0], CyU[i1] - CyU[i0]
        c = (i0 - 1.0)
        y0 = yv[i0]
        parts = {
            "box": (S("r"), S("1"), sU),
            "ramp": ((S("ir") - c * S("r")) / n, (S("ii") - 2 * c * S("i") + c * c * S("1")) / n ** 2,
                     (siU - c[:, None] * sU) / n),
            "hold": (y0 * S("r") - S("yr"), y0 * y0 * S("1") - 2 * y0 * S("y") + S("yy"), y0[:, None] * sU - syU),
        }
        for shape, (hr, hh, a) in parts.items():
            num = hr - a @ wc
            den = hh - _quad(a, Mi)
            good = den > 1e-12 * np.maximum(hh, 1e-300)
            z = np.where(good, num / np.sqrt(np.where(good, den, 1.0)), 0.0)
            amp = np.where(good, num / np.where(good, den, 1.0), 0.0) * (1.0 if shape == "hold" else sc)
            if shape == "hold":
                z = np.where((amp >= HOLD_A_MIN) & (amp <= HOLD_A_MAX), z, 0.0)
            out[shape].append((z, amp, s.t[i0], np.full(i0.size, n * dt)))
    return {k: tuple(np.concatenate([p[j] for p in v]) for j in range(4)) for k, v in out.items() if v}  # type: ignore[misc]


def model_signals(d: Any, series: list[SignalSeries]) -> list[FloatArray]:
    """The model's prediction of each series' signal at its samples (recording - residual, the
    bias removed: y = recording - r; a hold's template needs the signal's own course)."""
    rec = d.recording_
    out = []
    for s in series:
        ch = rec.channels[s.channel]
        j = rec.profile.channels[s.channel].signals.index(s.signal)
        yr = rec.signals(s.channel)[:, j]
        out.append(np.interp(s.t, ch.t, yr) - s.r)
    return out


def _bin(t_rel: FloatArray, bins: list[float] | tuple[float, ...]) -> FloatArray:
    return np.clip(np.searchsorted(np.asarray(bins), t_rel, side="right") - 1, 0, len(bins) - 2)


def profile_max(series: list[SignalSeries], ys: list[FloatArray], t_td: float,
                lengths_s: tuple[float, ...] = LENGTHS_S, bins: tuple[float, ...] = BINS_S,
                span_s: float = SPAN_S) -> dict[str, list[GlitchHit]]:
    """Per signal ``channel.signal``, the strongest glitch (largest |Z| over shapes and lengths) of
    each time bin after touchdown ``t_td`` (recording clock, s): the calibration's statistic."""
    Minv, w = woodbury(series)
    out: dict[str, list[GlitchHit]] = {}
    for s, y in zip(series, ys):
        prof = scan_signal(s, y, Minv, w, t_td, t_td + span_s, lengths_s)
        hits: list[GlitchHit] = []
        for b in range(len(bins) - 1):
            best: GlitchHit | None = None
            for shape, (z, amp, t0, L) in prof.items():
                sel = np.flatnonzero(_bin(t0 - t_td, bins) == b)
                if sel.size == 0:
                    continue
                k = sel[np.argmax(np.abs(z[sel]))]
                if best is None or abs(z[k]) > abs(best.z):
                    best = GlitchHit(s.channel, s.signal, shape, float(t0[k]), float(t0[k] + L[k]), float(z[k]),
                                     float(amp[k]), b)
            if best is not None:
                hits.append(best)
        out[f"{s.channel}.{s.signal}"] = hits
    return out


def scored(hits: list[GlitchHit], null: SensorNull) -> list[GlitchHit]:
    """The hits with a calibrated floor, each with its score |Z| / threshold(class, bin) set."""
    out = []
    for h in hits:
        thr = null.threshold.get(signal_class(h.channel, h.signal))
        if thr is not None and h.bin < len(thr):
            h.score = abs(h.z) / thr[h.bin]
            out.append(h)
    return out


def best_glitch(prof: dict[str, list[GlitchHit]], null: SensorNull) -> GlitchHit | None:
    """The glitch of largest score |Z| / threshold(class, bin) over every signal and bin (None when
    no signal has a calibrated floor)."""
    return max((h for hits in prof.values() for h in scored(hits, null)), key=lambda h: h.score, default=None)


class GlitchRival(Term):
    """The physical rival of a glitch (module doc; not a candidate): a body force and moment box with
    sharp edges, F_W = (F_x, F_y, F_z) (N, world) and M_B = (M_x, M_y, M_z) (N m, body) for
    t_0 <= t < t_0 + T (sim clock, s), else 0 - the glitch's own window (boxterm's smoothed edges,
    5 ms, cannot follow a 2 ms spike: a clean 3-axis 2 ms impulse then looked sensor-side). Its
    compiled law: fastlaws' ``glitch_box`` (its forces to the bit, its tail after t_0 + T per control
    period; twelve runs per glitch: ``rival_columns``)."""

    name = "sensor_glitch_rival"
    params = (Param("F_x", "N", -5000.0, 5000.0, 100.0), Param("F_y", "N", -5000.0, 5000.0, 100.0),
              Param("F_z", "N", -5000.0, 5000.0, 100.0), Param("M_x", "N m", -8000.0, 8000.0, 100.0),
              Param("M_y", "N m", -8000.0, 8000.0, 100.0), Param("M_z", "N m", -8000.0, 8000.0, 100.0),
              Param("t_0", "s", -1.0, 1e4, 0.01, null=-1.0), Param("T", "s", 0.0, 0.6, 0.02, null=0.0))

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[FloatArray, FloatArray]:
        on = ((t >= self.theta[:, 6]) & (t < self.theta[:, 6] + self.theta[:, 7])).astype(float)
        return self.theta[:, 0:3] * on[:, None], self.theta[:, 3:6] * on[:, None]


RIVAL_N = 400.0  # the rival's elementary force, N, and moment, N m (small against the contact's)
#: The rival starts this much before the glitch, s: the model's accelerometer shows a force box on
#: [t_0, t_0 + T) at the 1 kHz samples from one sample after t_0 (a 2 ms box at +1, +2 ms, measured
#: on cal270 rec_008: scratch dbg2.py), where a sensor glitch starts at its own first sample.
RIVAL_LEAD_S = 0.001
#: The rival's second box: the same wrench over this long before the glitch, s (a 20-60 ms body kick
#: from 166 ms, development seed 260 rec_005, left a "glitch" on f_x at 211-261 ms that the wrench over
#: that window alone did not explain: z_g|f 19.3 of 18.3, sensor-side).
RIVAL_PRE_S = 0.05


def glitch_template(series: list[SignalSeries], ys: list[FloatArray], h: GlitchHit) -> FloatArray:
    """The glitch's template h stacked over ``series`` (zero except on its signal)."""
    parts = []
    for s, y in zip(series, ys):
        g = np.zeros(len(s.t))
        if (s.channel, s.signal) == (h.channel, h.signal):
            on = (s.t >= h.t0 - 1e-9) & (s.t < h.t1 - 1e-9)
            i0 = int(np.argmax(on))
            if h.shape == "box":
                g[on] = 1.0
            elif h.shape == "ramp":
                g[on] = np.arange(1, int(on.sum()) + 1) / max(int(on.sum()), 1)
            else:
                g[on] = np.nan_to_num(y[i0] - y[on])
        parts.append(g)
    return np.concatenate(parts)


def rival_columns(d: Any, series: list[SignalSeries], hits: list[GlitchHit]) -> list[FloatArray]:
    """Per glitch, the rival's twelve columns (stacked residual change per N / N m: F_x, F_y, F_z, M_x,
    M_y, M_z on the glitch's window, then the same on the RIVAL_PRE_S before it: a force that ended
    before the window leaves the legs' response in it), all glitches' in one simulated batch."""
    from mars_lander_sim.diagnose import align as al
    from mars_lander_sim.diagnose.boxsums import stack_like

    off = d.alignment_.offset
    nk = 12
    rows = np.zeros((nk * len(hits), 8))
    for i, h in enumerate(hits):
        t_a = h.t0 - off - RIVAL_LEAD_S  # the accelerometer shows a force one sample later
        for k in range(nk):
            rows[nk * i + k, k % 6] = RIVAL_N
        rows[nk * i:nk * i + 6, 6], rows[nk * i:nk * i + 6, 7] = t_a, h.t1 - h.t0
        rows[nk * i + 6:nk * i + 12, 6], rows[nk * i + 6:nk * i + 12, 7] = t_a - RIVAL_PRE_S, RIVAL_PRE_S
    run = d._run([(GlitchRival, rows)], len(rows))
    rec, r0 = d.recording_, d.residuals_before_
    times = {n: rec.channels[n].t for n in r0}
    names = {n: rec.profile.channels[n].signals for n in r0}
    cols = []
    for k in range(len(rows)):
        rk = al.residuals(rec, d._pred(run, k), off, d.alignment_.t_touch_rec)
        cols.append(stack_like(series, {n: np.nan_to_num(rk[n] - r0[n]) / RIVAL_N for n in r0}, times, names))
    return [np.column_stack(cols[nk * i:nk * i + nk]) for i in range(len(hits))]


def candidates(prof: dict[str, list[GlitchHit]], null: SensorNull, min_score: float = 1.0,
               most: int = 6) -> list[GlitchHit]:
    """The signals' glitches over ``min_score`` against ``null`` (one per signal: of its bins over the
    threshold, the one of largest |Z|), strongest score first, at most ``most``."""
    out = []
    for hits in prof.values():
        over = [g for g in scored(hits, null) if g.score > min_score]
        if over:  # detected by its score; located by |Z| among the bins over their threshold (a hold from
            # 225 ms was placed at 195 ms, in the bin before, whose threshold is lower)
            out.append(max(over, key=lambda g: abs(g.z)))
    return sorted(out, key=lambda g: -g.score)[:most]


#: The local timing rival's margin either side of the glitch's window, s.
TIMING_PAD_S = 0.005


def timing_column(series: list[SignalSeries], ys: list[FloatArray], h: GlitchHit) -> FloatArray:
    """A local timing error of the model over the glitch's window +- TIMING_PAD_S, on every signal:
    dy/dt of the model's signal (its unit per s; a contact event a little earlier or later than
    simulated moves every channel by -delta dy/dt, delta the shift, s). The clock column of the
    uncertainty basis shifts the whole record; this one a single event: without it, a clean
    recording's bipolar 2 ms transients on all three accelerometer axes (a later pad's impact,
    mistimed) looked sensor-side."""
    parts = []
    for s, y in zip(series, ys):
        g = np.zeros(len(s.t))
        on = (s.t >= h.t0 - TIMING_PAD_S) & (s.t < h.t1 + TIMING_PAD_S)
        if on.sum() >= 2 and len(s.t) >= 3:
            g[on] = np.nan_to_num(np.gradient(np.nan_to_num(y), s.t))[on]
        parts.append(g)
    return np.concatenate(parts)


def judge(d: Any, series: list[SignalSeries], ys: list[FloatArray], hits: list[GlitchHit]) -> None:
    """The sensor-side test of each glitch (``h.extra``: :func:`side_test`'s result and ``sensor_side``)
    against its rival: the body wrench over its window and a local timing error of the model."""
    if not hits:
        return
    from mars_lander_sim.diagnose.boxsums import Stacked

    st = Stacked.of(series)
    for h, F in zip(hits, rival_columns(d, series, hits)):
        g = glitch_template(series, ys, h)
        test = side_test(st, g, np.column_stack([F, timing_column(series, ys, h)]))
        test["z_sibling"] = sibling_z(series, st, g, h)
        h.extra = {**test, "sensor_side": bool(sensor_side(test))}


#: The largest |Z| of the glitch's own time course on a sibling signal (another accelerometer axis, the
#: leg's other strut) for it to be sensor-side: a force of any direction but along one body axis shows
#: on two or three axes at once
#: (clean recordings' 2 ms transients did, on all three, unexplained by the body wrench), a one-axis
#: glitch on one. Two N(0, 1) siblings exceed 4 with probability 1.3e-4.
SIBLING_Z = 4.0


def sibling_z(series: list[SignalSeries], st: Any, g: FloatArray, h: GlitchHit) -> float:
    """The largest |Z| of the glitch's stacked template ``g`` moved onto each sibling signal (its values
    on the glitch's samples put on the sibling's samples of the same times): the other accelerometer
    axes, or the other strut of a stroke's leg (a leg-local physical change - a pad force, a strut's
    friction - moves both struts of the leg: generate(9, 1)'s strut friction showed on stroke_3_1 as a
    ramp the body wrench left unexplained, sensor-side, score 42); 0 on another signal."""
    cls = signal_class(h.channel, h.signal)
    if cls not in ("accel", "stroke"):
        return 0.0
    offs = np.cumsum([0] + [len(s.t) for s in series])
    i = next(k for k, s in enumerate(series) if (s.channel, s.signal) == (h.channel, h.signal))
    own = g[offs[i]:offs[i + 1]]
    leg = h.signal.split("_")[1] if cls == "stroke" else ""
    best = 0.0
    for k, s in enumerate(series):
        sib = s.signal.startswith("f_") if cls == "accel" else s.signal.startswith(f"stroke_{leg}_")
        if k == i or s.channel != h.channel or not sib:
            continue
        x = np.zeros_like(g)
        x[offs[k]:offs[k + 1]] = np.interp(s.t, series[i].t, own, left=0.0, right=0.0)
        Sx = st.solve(x)
        den = float(x @ Sx)
        if den > 0:
            best = max(best, abs(float(Sx @ st.r)) / np.sqrt(den))
    return float(best)


def side_test(st: Any, g: FloatArray, F: FloatArray) -> dict[str, float]:
    """The sensor-side test (module doc) of a glitch template g (n,) against rival columns F (n, k) under
    the stacked residual and covariance ``st`` (boxsums.Stacked of the series):
    {"z_glitch", "z_glitch_given_rival", "z_rival_given_glitch"}."""
    X = np.column_stack([g, F])
    SX = st.solve(X)
    b, A = SX.T @ st.r, X.T @ SX
    A = 0.5 * (A + A.T)

    def q(idx: list[int]) -> float:
        Ai = A[np.ix_(idx, idx)]
        return float(b[idx] @ np.linalg.lstsq(Ai, b[idx], rcond=None)[0])

    k = F.shape[1]
    q_all, q_g, q_f = q(list(range(k + 1))), q([0]), q(list(range(1, k + 1)))
    return {"z_glitch": float(np.sqrt(max(q_g, 0.0))), "z_glitch_given_rival": float(np.sqrt(max(q_all - q_f, 0.0))),
            "z_rival_given_glitch": float(_z_equivalent(np.array([max(q_all - q_g, 0.0)]), k)[0])}


def sensor_side(test: dict[str, float]) -> bool:
    """The rule of the module doc on :func:`side_test`'s result."""
    return (test["z_glitch_given_rival"] >= SIDE_KEEP * test["z_glitch"]
            and test["z_glitch_given_rival"] > test["z_rival_given_glitch"]
            and test.get("z_sibling", 0.0) < SIBLING_Z)


def detect(d: Any, found: list[Any]) -> list[Any]:
    """The sensor-local scan of a Diagnoser ``d`` (after the force and pad scans, before locating):
    ``d.sensor_scan_`` keeps the strongest glitch, its score against the calibrated floor and, when
    it is detected, the sensor-side test against the wrench rival. When it is detected and
    sensor-side and the other detectors found no corroborated mismatch, its signal is added to
    ``found`` (source "sensor", flagged against its own calibrated threshold: corroborated) and
    ``d.sensor_only_`` is set: the verdict is then ``unexplained`` without a library fit
    (:func:`verdict_if_only`): no library term is a change that ends after 5-100 ms on one signal.
    Skipped when ``d.sensor_scan`` is False or the recording's profile is not the floor's."""
    from mars_lander_sim.diagnose.forcescan import scan_inputs
    from mars_lander_sim.diagnose.locate import SignalMismatch, corroborated

    d.sensor_scan_, d.sensor_only_ = None, False
    if not getattr(d, "sensor_scan", True):
        return found
    null = load_null()
    if d.recording_.profile.name != null.profile:
        d.sensor_scan_ = {"skipped": f"floor calibrated on profile {null.profile}, not {d.recording_.profile.name}"}
        return found
    tpl = getattr(d, "force_templates_", None)
    series = tpl[0] if tpl is not None else scan_inputs(d)[0]
    ys = model_signals(d, series)
    t_td = d.alignment_.t_touch_rec
    prof = profile_max(series, ys, t_td, tuple(null.lengths_s), tuple(null.bins_s))
    top = best_glitch(prof, null)
    if top is None:
        return found
    cands = candidates(prof, null)
    other = corroborated(found, d.threshold)
    if not other:  # the rival's 12 runs only where the verdict can rest on the scan (it only annotates otherwise)
        judge(d, series, ys, cands)
    side = [h for h in cands if h.extra.get("sensor_side")]
    h = side[0] if side else (cands[0] if cands else top)
    info: dict[str, Any] = {"channel": h.channel, "signal": h.signal, "shape": h.shape, "box_s": [h.t0, h.t1],
                            "box_after_touchdown_s": [h.t0 - t_td, h.t1 - t_td], "z": h.z, "amplitude": h.amplitude,
                            "score": h.score, "detected": bool(h.score > 1.0), "sensor_side": h.extra.get("sensor_side"),
                            "added": False, **{k: v for k, v in h.extra.items() if k != "sensor_side"},
                            "n_over_threshold": len(cands), "n_physical": len(cands) - len(side)}
    if other:
        info["sensor_side"] = None
        info["not_judged"] = "another detector found a corroborated mismatch: the verdict does not rest on the scan"
    d.sensor_scan_ = info
    if not side or other:
        return found
    leg = int(h.signal.split("_")[1]) if h.signal.startswith("stroke_") else None
    m = SignalMismatch(channel=h.channel, signal=h.signal, onset=h.t0, end=h.t1, peak_score=h.score,
                       rms_over_noise=0.0, leg=leg, scan_z=abs(h.z), source="sensor", scan_flagged=True)
    info["added"], d.sensor_only_ = True, True
    return sorted([*found, m], key=lambda x: x.onset)


def verdict_if_only(d: Any) -> bool:
    """When the sensor-local scan alone found the mismatch (``d.sensor_only_``): verdict
    ``unexplained`` with the glitch's start as the onset and the reason; True when it did."""
    info = getattr(d, "sensor_scan_", None) or {}
    if not getattr(d, "sensor_only_", False):
        return False
    d.verdict_ = "unexplained"
    d.onset_ = d.onset_located_ = float(info["box_s"][0])
    d.onset_kind_ = "effect, located from the residual"
    d.reason_ = (f"a short sensor-side glitch on {info['channel']}.{info['signal']} ({info['shape']}, "
                 f"{1e3 * (info['box_s'][1] - info['box_s'][0]):.0f} ms from "
                 f"{1e3 * info['box_after_touchdown_s'][0]:.0f} ms after touchdown, |Z| {abs(info['z']):.1f}, "
                 f"{info['score']:.2f} x its clean threshold): a body force or moment over the same window "
                 f"leaves it unexplained (|Z| {info['z_glitch_given_rival']:.1f} of {info['z_glitch']:.1f}); "
                 "no library term is a change that ends after 5-100 ms on one signal")
    return True
