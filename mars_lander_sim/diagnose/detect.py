"""A detector matched to the residual's noise and correlation: a whitened multi-scale box scan.

The residual of a recording against its nominal simulation is, where the model is right,
    r = e + U c,        e ~ N(0, D),   c ~ N(0, I_m),
with D the diagonal white sensor noise (the free-flight noise floors, sigma^2) and U (n x m) the
model's own correlated uncertainty written as a low-rank basis over *every* signal at once
(uncertainty.py): the response to +-1 sigma of each estimated touchdown condition, the joint
ensemble draws' deviations over sqrt(ensemble), the step-halving difference, and the clock
uncertainty times each signal's rate. Its covariance is Sigma = D + U U^T, inverted exactly by
the Woodbury identity,
    Sigma^-1 x = D^-1 x - D^-1 U M^-1 U^T D^-1 x,      M = I + U^T D^-1 U   (m x m).
The missing effect is tested as a box of unknown amplitude on one signal, h = 1 on
[t0, t0 + L) (the generalised likelihood ratio of a mean shift, i.e. a matched filter, the
CUSUM's fixed-length form): its standardised statistic
    Z(t0, L) = h^T Sigma^-1 r / sqrt(h^T Sigma^-1 h)
is N(0, 1) under the model, whatever the correlation U puts into the residual. Every start t0
(each sample from 20 ms before touchdown) and every length of ``SCALES_S`` (plus "to the end",
a step, and a ramp to the end, h = (t - t0) for t >= t0: a sensor bias drifting from t0, tested
without the signal's own slow-error ramp in U, see ``_without_own_ramp``) are scanned by
cumulative sums: per signal and scale O(T m^2). The recording mismatches
when max |Z| over all signals, starts and lengths exceeds ``threshold`` (a family-wise
false-alarm rate: the number of nearly independent tests is about n_signals x sum_L T/L,
~2e4 here, so a Gaussian max stays below 5.0 with probability ~0.99; the rate actually
measured on clean recordings is in docs/diagnose.md). Per signal, the box of largest |Z| gives
the onset (its start: where the effect itself begins, not touchdown), and the end of the last
significant box the end of the mismatch.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Box lengths of the scan, s (a step to the end of the record is scanned as well).
SCALES_S = (0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.4)
#: Threshold of max |Z| above which a box refines the onset and end of a signal the window
#: score flags (family-wise rate for a Gaussian residual, see the module docstring).
THRESHOLD = 6.0
#: Threshold above which the scan alone flags a signal, calibrated on clean recordings
#: (scripts/calibrate_scan.py fit, session 6): 1.1 x the largest of 18 clean recordings' max |Z|
#: (44.5: a leg's strokes in the crush; the accelerometer reached 41.4 in the settling), leave-one-out
#: 0 of 18 over it (one-sided 95 % bound 15 % per recording). The clean residual has structure the
#: uncertainty basis does not span (footpad micro-slip bursts in the crush, the settling), so a lower
#: threshold raises false alarms. Re-run with the ramp to the end in the scan on 26 clean recordings
#: (the 18, 8 more of generate(8, 72)): largest 44.5 unchanged, leave-one-out 0 of 26. (Session 5's 40 was set when a joint group's Z saturated at 37.1:
#: with the saturation removed, 2 of these 18 clean recordings exceed 40.)
DETECT_THRESHOLD = 49.0  # the drop rig's (profiles.DROP_RIG.scan_threshold); per profile in profiles.py


@dataclass
class SignalSeries:
    """One signal of the stacked residual: its recording times (s), residual, noise variance and
    the rows of the low-rank uncertainty basis at its samples (T, m)."""

    channel: str
    signal: str
    t: FloatArray
    r: FloatArray
    var: FloatArray
    U: FloatArray
    #: the column of U that is this signal's own slow-error ramp (``with_drift``), -1 if none
    ramp_col: int = -1


@dataclass
class BoxHit:
    """The most significant box of one signal: start, end (s, recording clock), statistic Z,
    amplitude (signal units) and the end of the last box above the threshold."""

    channel: str
    signal: str
    t0: float
    t1: float
    z: float
    amplitude: float
    end: float
    group: str = ""  # the group key (``_group_key``) the hit belongs to
    #: when the ramp to the end is the strongest box but a step to the end, tested on the same
    #: footing (``_step_against_ramp``), is stronger still: that step's start (s), else None
    t_step: float | None = None
    #: per shape family (``SHAPES``: finite boxes, the step to the end, the ramp to the end) the
    #: group's largest |Z| and that box's start (s, recording clock): the late-shape rule of
    #: ``merge_scan`` judges each against its own clean-calibrated threshold
    z_shape: dict[str, tuple[float, float]] | None = None


def _woodbury_mb(series: list[SignalSeries]) -> tuple[FloatArray, FloatArray]:
    """(M = I + U^T D^-1 U, U^T D^-1 r) summed over the signals."""
    m = series[0].U.shape[1]
    M = np.eye(m)
    b = np.zeros(m)
    for s in series:
        Ud = s.U / s.var[:, None]
        M += s.U.T @ Ud
        b += Ud.T @ s.r
    return M, b


def _woodbury(series: list[SignalSeries], mb: tuple[FloatArray, FloatArray] | None = None) -> tuple[FloatArray, FloatArray]:
    """(Cholesky factor L of M^-1 such that a^T M^-1 a = |L^T a|^2, and M^-1 U^T D^-1 r)."""
    M, b = _woodbury_mb(series) if mb is None else mb
    m = M.shape[0]
    Minv = np.linalg.inv(M)
    Minv = 0.5 * (Minv + Minv.T)
    L = np.linalg.cholesky(Minv + 1e-12 * np.eye(m) * np.trace(Minv) / m)
    return L, Minv @ b


def _group_key(s: SignalSeries) -> str:
    """Signals tested jointly: the three accelerometer axes (a body force has some direction),
    the two struts of a leg (a leg-local effect), each other signal alone."""
    if s.signal in ("f_x", "f_y", "f_z"):
        return f"{s.channel}.f"
    if s.signal.startswith("stroke_"):
        return f"{s.channel}.leg{s.signal.split('_')[1]}"
    return f"{s.channel}.{s.signal}"


def gumbel_quantile(x: FloatArray, p: float) -> float:
    """The p-quantile of a Gumbel (maximum) law fitted by moments to maxima x (clean recordings' largest
    statistics: a maximum over many nearly independent tests): mu - beta ln(-ln p), beta = s sqrt(6) / pi,
    mu = mean - 0.5772 beta. The calibration scripts' floors (scripts/calibrate_*.py)."""
    beta = float(np.std(x, ddof=1)) * np.sqrt(6.0) / np.pi
    return float(np.mean(x)) - 0.5772 * beta - beta * float(np.log(-np.log(p)))


def _z_equivalent(q: FloatArray, dof: int) -> FloatArray:
    """The two-sided-normal equivalent |Z| of a chi^2_dof statistic q (same tail probability),
    computed in log space: log P = log Q(dof/2, q/2), and where scipy's chi2.logsf underflows
    (q > ~1400) its asymptotic form (a - 1) ln x - x - ln Gamma(a), a = dof/2, x = q/2; then
    Z = -Phi^-1(P/2) from log P (scipy.special.ndtri_exp). (Before session 6 the tail was clipped
    at P = 1e-300, so every Z of a joint group saturated at 37.1 and the scan-alone threshold of 40
    could never be reached by a leg's strokes or the accelerometer.)"""
    if dof == 1:
        return np.sqrt(np.maximum(q, 0.0))
    from scipy import special, stats
    q = np.maximum(np.asarray(q, dtype=float), 0.0)
    lp = stats.chi2.logsf(q, dof)
    a, x = 0.5 * dof, np.maximum(0.5 * q, 1e-300)
    lp = np.where(np.isfinite(lp), lp, (a - 1.0) * np.log(x) - x - special.gammaln(a))
    return np.asarray(np.maximum(-special.ndtri_exp(np.minimum(lp, 0.0) - np.log(2.0)), 0.0))


def _cumsum0(x: FloatArray) -> FloatArray:
    return np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(x, axis=0)])


def _sums(s: SignalSeries, L: FloatArray, g: FloatArray, ramp: bool = False) -> tuple[FloatArray, ...]:
    """One signal's cumulative sums of Sigma^-1 r, 1/var and D^-1 U L; with ``ramp`` also those
    weighted by tau = t - t_first (s) and tau^2 the ramp to the end is built from."""
    w = (s.r - s.U @ g) / s.var                               # Sigma^-1 r on this signal
    uL = (s.U / s.var[:, None]) @ L
    if not ramp:
        return _cumsum0(w), _cumsum0(1.0 / s.var), _cumsum0(uL)
    tau = s.t - s.t[0]
    return (_cumsum0(w), _cumsum0(1.0 / s.var), _cumsum0(uL), _cumsum0(tau * w), _cumsum0(tau / s.var),
            _cumsum0(tau ** 2 / s.var), _cumsum0(tau[:, None] * uL))


def _prepare(series: list[SignalSeries]) -> tuple[list[SignalSeries], dict[str, list[int]], list[tuple[FloatArray, ...]]]:
    """NaN-safe series, the groups (``_group_key``) and per signal the cumulative sums of
    Sigma^-1 r, of 1/var and of D^-1 U L (Woodbury) the box statistics are built from."""
    series = [SignalSeries(s.channel, s.signal, s.t, np.nan_to_num(s.r), np.where(np.isfinite(s.r), s.var, 1e30),
                           np.nan_to_num(s.U), s.ramp_col) for s in series]
    L, g = _woodbury(series)
    groups: dict[str, list[int]] = {}
    for i, s in enumerate(series):
        groups.setdefault(_group_key(s), []).append(i)
    return series, groups, [_sums(s, L, g) for s in series]


def _group_boxes(series: list[SignalSeries], idx: list[int], pre: list[tuple[FloatArray, ...]],
                 t_from: float, scales_s: tuple[float, ...], mb: tuple[FloatArray, FloatArray] | None = None) -> Any:
    """For one group, per box length, the step to the end and the ramp to the end: (start indices,
    end indices, normal-equivalent Z (S,), amplitudes (S, G); a ramp's amplitude is its slope,
    signal units per s). ``mb``: ``_woodbury_mb(series)``, computed once per scan."""
    s0 = series[idx[0]]
    T = len(s0.t)
    if any(len(series[i].t) != T for i in idx):
        raise ValueError("signals of one group must share their sample times")
    dt = float(np.median(np.diff(s0.t)))
    i_from = int(np.searchsorted(s0.t, t_from))
    lengths = sorted({max(1, int(round(L_s / dt))) for L_s in scales_s})
    G = len(idx)
    for n in lengths + [-1]:
        i0 = np.arange(i_from, T if n < 0 else T - n + 1)
        if i0.size == 0:
            continue
        i1 = np.full(i0.shape, T) if n < 0 else i0 + n
        b = np.stack([pre[i][0][i1] - pre[i][0][i0] for i in idx], axis=1)          # (S, G)
        a = np.stack([pre[i][2][i1] - pre[i][2][i0] for i in idx], axis=1)          # (S, G, m)
        A = -np.einsum("sgm,shm->sgh", a, a)
        for q, i in enumerate(idx):
            A[:, q, q] += pre[i][1][i1] - pre[i][1][i0]
        A += 1e-12 * np.abs(A).max() * np.eye(G)
        amp = np.linalg.solve(A, b[..., None])[..., 0]                           # (S, G)
        yield i0, i1, _z_equivalent(np.einsum("sg,sg->s", b, amp), G), amp
    yield _ramp_boxes(series, _without_own_ramp(series, idx, _woodbury_mb(series) if mb is None else mb), idx, i_from, T)


def _without_own_ramp(series: list[SignalSeries], idx: list[int], mb: tuple[FloatArray, FloatArray]
                      ) -> dict[int, tuple[FloatArray, ...]]:
    """The group's cumulative sums (with the ramp's) with the group's own slow-error ramps
    (``with_drift``) taken out of the uncertainty basis: a ramp tested against a covariance that
    already holds a ramp of the same signal reads only its departure from that ramp (a late
    drift's hinge), so the ramp to the end is tested against the rest of Sigma (zeroing column c
    of U sets row and column c of M to the identity's, entry c of U^T D^-1 r to 0); what the
    model's own slow error does on clean recordings is bounded by the clean calibration of the
    threshold (scripts/calibrate_scan.py)."""
    cols = [series[i].ramp_col for i in idx if series[i].ramp_col >= 0]
    M, b = mb[0].copy(), mb[1].copy()
    M[cols, :] = 0.0
    M[:, cols] = 0.0
    M[cols, cols] = 1.0
    b[cols] = 0.0
    L, g = _woodbury(series, (M, b))
    out = {}
    for i in idx:
        s = series[i]
        U = s.U.copy()
        U[:, cols] = 0.0
        out[i] = _sums(SignalSeries(s.channel, s.signal, s.t, s.r, s.var, U, s.ramp_col), L, g, ramp=True)
    return out


def _ramp_boxes(series: list[SignalSeries], pre: dict[int, tuple[FloatArray, ...]], idx: list[int], i_from: int, T: int
                ) -> tuple[Any, Any, FloatArray, FloatArray]:
    """The ramp to the end, h_k = (t_k - t0) for t_k >= t0 (0 before): the physical form of a
    sensor bias drifting at a constant rate from t0 (a rate of signal units per s), tested like a
    box, b = h^T Sigma^-1 r, A = h^T Sigma^-1 h (Woodbury), from the tau-weighted cumulative sums:
    sum_{k>=i0} (tau_k - tau_0) x_k = (C[tau x]_T - C[tau x]_i0) - tau_0 (C[x]_T - C[x]_i0)."""
    i0 = np.arange(i_from, max(i_from, T - 1))
    tau0 = series[idx[0]].t[i0] - series[idx[0]].t[0]
    G = len(idx)

    def tail(c: FloatArray) -> FloatArray:
        return c[T] - c[i0] if c.ndim == 1 else c[T][None, :] - c[i0]
    b = np.stack([tail(pre[i][3]) - tau0 * tail(pre[i][0]) for i in idx], axis=1)                     # (S, G)
    a = np.stack([tail(pre[i][6]) - tau0[:, None] * tail(pre[i][2]) for i in idx], axis=1)             # (S, G, m)
    A = -np.einsum("sgm,shm->sgh", a, a)
    for q, i in enumerate(idx):
        A[:, q, q] += tail(pre[i][5]) - 2.0 * tau0 * tail(pre[i][4]) + tau0 ** 2 * tail(pre[i][1])
    A += 1e-12 * np.abs(A).max() * np.eye(G) + 1e-300 * np.eye(G)
    amp = np.linalg.solve(A, b[..., None])[..., 0]
    return i0, np.full(i0.shape, T), _z_equivalent(np.einsum("sg,sg->s", b, amp), G), amp


def _step_against_ramp(series: list[SignalSeries], idx: list[int], i_from: int, T: int,
                       mb: tuple[FloatArray, FloatArray]) -> tuple[Any, FloatArray, FloatArray]:
    """The step to the end tested on the same footing as the ramp to the end (against Sigma without
    the group's own slow-error ramps, ``_without_own_ramp``): (start indices, |Z|, amplitudes).
    Used only to say *where* a group's change starts when the ramp wins the scan: against the full
    Sigma a late step loses part of its statistic to the signal's own ramp prior, which the ramp's
    test does not have, and the ramp from the first instant then "wins" (a stroke transducer's
    0.5 mm step at 283 ms after touchdown: step 73.2, ramp from -17.5 ms 83.2)."""
    pre = _without_own_ramp(series, idx, mb)
    i0 = np.arange(i_from, max(i_from, T - 1))
    b = np.stack([pre[i][0][T] - pre[i][0][i0] for i in idx], axis=1)
    a = np.stack([pre[i][2][T] - pre[i][2][i0] for i in idx], axis=1)
    A = -np.einsum("sgm,shm->sgh", a, a)
    for q, i in enumerate(idx):
        A[:, q, q] += pre[i][1][T] - pre[i][1][i0]
    A += 1e-12 * np.abs(A).max() * np.eye(len(idx)) + 1e-300 * np.eye(len(idx))
    amp = np.linalg.solve(A, b[..., None])[..., 0]
    return i0, _z_equivalent(np.einsum("sg,sg->s", b, amp), len(idx)), amp


def scan(series: list[SignalSeries], t_from: float, threshold: float = THRESHOLD,
         scales_s: tuple[float, ...] = SCALES_S) -> list[BoxHit]:
    """Per group of signals (``_group_key``), the box of largest statistic (module docstring):
    the joint GLR b^T A^-1 b of a box of free amplitude on each signal of the group, as its
    normal-equivalent |Z|; only groups above ``threshold`` are returned (one hit per signal of
    the group, its own amplitude), strongest first. NaN residual samples get no weight."""
    series, groups, pre = _prepare(series)
    mb = _woodbury_mb(series)
    hits: list[BoxHit] = []
    for idx in groups.values():
        s0 = series[idx[0]]
        T = len(s0.t)
        best: tuple[float, int, int, FloatArray] = (0.0, 0, 0, np.zeros(len(idx)))
        sig_end = -np.inf
        j_best = j = -1
        items = list(_group_boxes(series, idx, pre, t_from, scales_s, mb))
        z_shape: dict[str, tuple[float, float]] = {}
        for j, (i0, i1, z, amp) in enumerate(items):
            k = int(np.argmax(z)) if z.size else 0
            fam = _shape_family(j, len(items))
            zf = _family_z(fam, z, s0.t, i0)
            kf = int(np.argmax(zf)) if zf.size else 0
            if zf.size and zf[kf] > z_shape.get(fam, (0.0, 0.0))[0]:
                z_shape[fam] = (float(zf[kf]), float(s0.t[int(i0[kf])]))
            if z.size and z[k] > best[0]:
                best = (float(z[k]), int(i0[k]), int(i1[k]), amp[k].copy())
                j_best = j
            over = z > threshold
            if over.any():
                sig_end = max(sig_end, float(s0.t[min(int(i1[over].max()), T) - 1]))
        by_ramp = j_best == j >= 0  # the last item of _group_boxes is the ramp to the end
        if best[0] > threshold and by_ramp:  # where does it start: a step or a ramp, on equal footing
            i0s, zs, amps = _step_against_ramp(series, idx, int(np.searchsorted(s0.t, t_from)), T, mb)
            k = int(np.argmax(zs)) if zs.size else 0
            t_step = float(s0.t[int(i0s[k])]) if zs.size and zs[k] > best[0] else None
        else:
            t_step = None
        if best[0] > threshold:
            zb, i0b, i1b, amp_b = best
            for q, i in enumerate(idx):
                hits.append(BoxHit(series[i].channel, series[i].signal, float(s0.t[i0b]), float(s0.t[i1b - 1]),
                                   zb, float(amp_b[q]), sig_end, _group_key(series[i]), t_step, z_shape))
    hits.sort(key=lambda h: -abs(h.z))
    return hits


#: Shape families of the scan (``_group_boxes`` yields the finite boxes, then the step to the end,
#: then the ramp to the end).
SHAPES = ("box", "step", "ramp")


def _shape_family(j: int, n_items: int) -> str:
    """The shape family of the j-th of ``n_items`` items ``_group_boxes`` yields."""
    return "ramp" if j == n_items - 1 else "step" if j == n_items - 2 else "box"


#: Shortest ramp to the end the late-shape rule counts, s: a ramp starting in the record's last
#: ~20 ms is a short box tested without the signal's own slow-error prior (on a clean recording the
#: accelerometer's ramp from 972 ms read |Z| 16.6), not a drift.
RAMP_MIN_S = 0.1


def _family_z(fam: str, z: FloatArray, t: FloatArray, i0: FloatArray) -> FloatArray:
    """A shape family's |Z| per start as the late-shape rule counts it: ramps shorter than
    ``RAMP_MIN_S`` get 0."""
    if fam != "ramp" or not z.size:
        return z
    return np.where(t[np.asarray(i0, dtype=int)] <= t[-1] - RAMP_MIN_S, z, 0.0)


def scan_profile(series: list[SignalSeries], t_from: float, scales_s: tuple[float, ...] = SCALES_S
                 ) -> dict[str, tuple[FloatArray, FloatArray]]:
    """Group key -> (box start times (s, recording clock), max |Z| over the box lengths of the
    boxes starting there): the scan's statistic resolved in time, for its calibration on clean
    recordings by class and time after touchdown (scripts/calibrate_scan.py)."""
    series, groups, pre = _prepare(series)
    mb = _woodbury_mb(series)
    out = {}
    for key, idx in groups.items():
        s0 = series[idx[0]]
        zmax = np.zeros(len(s0.t))
        for i0, _, z, _ in _group_boxes(series, idx, pre, t_from, scales_s, mb):
            np.maximum.at(zmax, i0, z)
        i_from = int(np.searchsorted(s0.t, t_from))
        out[key] = (s0.t[i_from:], zmax[i_from:])
    return out


def scan_profile_shapes(series: list[SignalSeries], t_from: float, scales_s: tuple[float, ...] = SCALES_S
                        ) -> dict[str, dict[str, tuple[FloatArray, FloatArray]]]:
    """Group key -> shape family (``SHAPES``) -> (box start times (s, recording clock), max |Z| of
    that family's boxes starting there): ``scan_profile`` resolved by shape, for the calibration of
    the late-shape thresholds (scripts/calibrate_scan.py)."""
    series, groups, pre = _prepare(series)
    mb = _woodbury_mb(series)
    out: dict[str, dict[str, tuple[FloatArray, FloatArray]]] = {}
    for key, idx in groups.items():
        s0 = series[idx[0]]
        items = list(_group_boxes(series, idx, pre, t_from, scales_s, mb))
        i_from = int(np.searchsorted(s0.t, t_from))
        fam: dict[str, FloatArray] = {f: np.zeros(len(s0.t)) for f in SHAPES}
        for j, (i0, _, z, _) in enumerate(items):
            f = _shape_family(j, len(items))
            np.maximum.at(fam[f], i0, _family_z(f, z, s0.t, i0))
        out[key] = {f: (s0.t[i_from:], zz[i_from:]) for f, zz in fam.items()}
    return out


def max_abs_z(series: list[SignalSeries], t_from: float, scales_s: tuple[float, ...] = SCALES_S) -> dict[str, float]:
    """Signal ('channel.signal') -> max |Z| of the scan (no threshold): for calibration on clean data."""
    return {f"{h.channel}.{h.signal}": abs(h.z) for h in scan(series, t_from, threshold=0.0, scales_s=scales_s)}


def series_of(res: dict[str, FloatArray], times: dict[str, FloatArray], sigma: dict[str, FloatArray],
              basis: dict[str, FloatArray], signal_names: dict[str, tuple[str, ...]], t_from: float,
              extra_var: dict[str, FloatArray] | None = None) -> list[SignalSeries]:
    """The stacked residual as SignalSeries from t_from on (residual and basis per channel);
    ``extra_var``: channel -> (T, n) variance added to the noise (the prediction's interpolation error)."""
    out = []
    for name in sorted(res):
        w = times[name] >= t_from
        for j, sig in enumerate(signal_names[name]):
            var = np.full(int(w.sum()), float(sigma[name][j]) ** 2)
            if extra_var is not None and name in extra_var:
                var = var + extra_var[name][w, j]
            out.append(SignalSeries(name, sig, times[name][w], res[name][w, j], var, basis[name][w, j, :]))
    return with_drift(out, t_from + 0.05, DRIFT_NOISE_UNITS)


#: Prior 1-sigma of each signal's own slow model error after touchdown, in noise floors: a
#: step and a ramp (to that size at the record's end). Measured on a clean development
#: recording (seed 0 of a 4-recording pulse corpus, rec_000): H_M 0.23 mm below the model from
#: touchdown to the end (0.77 noise floors, Z = 11 without these terms: the footpad creep and
#: the camera's attitude bias are slow errors no condition perturbation spans).
DRIFT_NOISE_UNITS = 1.0


def with_drift(series: list[SignalSeries], t_touch: float, size: float) -> list[SignalSeries]:
    """The series with two more basis columns per signal (its own step and ramp from t_touch,
    each ``size`` noise floors), zero on the other signals."""
    n = len(series)
    out = []
    for i, s in enumerate(series):
        extra = np.zeros((len(s.t), 2 * n))
        after = s.t >= t_touch
        span = max(float(s.t[-1] - t_touch), 1e-3)
        sd = size * np.sqrt(float(np.min(s.var)))
        extra[:, 2 * i] = sd * after
        extra[:, 2 * i + 1] = sd * np.clip((s.t - t_touch) / span, 0.0, None)
        out.append(SignalSeries(s.channel, s.signal, s.t, s.r, s.var, np.hstack([s.U, extra]), s.U.shape[1] + 2 * i + 1))
    return out


#: Thresholds of the late shapes (docs/diagnose.md, "Session 8: late changes"): per (scan class,
#: shape family), the |Z| of that family above which the scan alone flags a group. A late change (a
#: pad's soil giving way, a late push, an accelerometer bias drifting) is absorbed by every signal's
#: own slow-error step and ramp prior (``with_drift``, one noise floor each: boxes and steps read it
#: in prior sigmas); only the ramp to the end, tested without the own ramp (``_without_own_ramp``),
#: reads its size, and its clean maxima are far below the crush's box statistics that set
#: ``DETECT_THRESHOLD``. Calibrated by ``scripts/calibrate_scan.py fit-shapes --margin 2.0`` on 29
#: clean drop-rig recordings (generate(16, 57) and (8, 72) with NoEffect, seed 53's 2, seed 80's 3
#: of test/outside_dev_effects8.py): per cell the larger of 2 x the largest clean maximum (12.8,
#: 12.3, 13.5) and the 1 - 0.05/3 Gumbel quantile of the log maxima; leave-one-out 0 of 29 over the
#: whole rule (this and the 49), one-sided 95 % bound 10 % per recording.
SHAPE_THRESHOLDS: dict[tuple[str, str], float] = {("accel", "ramp"): 25.5, ("pose_pos", "ramp"): 26.9,
                                                  ("pose_att", "ramp"): 27.1}


def scan_flags(h: BoxHit, detect_threshold: float,
               shape_thresholds: dict[tuple[str, str], float] | None = None) -> tuple[bool, float | None]:
    """(does the scan alone flag this hit's group, the start (s) of the late shape that flagged it,
    None when the overall |Z| did): |Z| over ``detect_threshold``, or a shape family's |Z| over its
    class's threshold in ``shape_thresholds`` (default ``SHAPE_THRESHOLDS``; only where
    ``detect_threshold`` is finite: a profile without a calibrated scan has none)."""
    if abs(h.z) > detect_threshold:
        return True, None
    if not np.isfinite(detect_threshold) or not h.z_shape:
        return False, None
    table = SHAPE_THRESHOLDS if shape_thresholds is None else shape_thresholds
    cls = group_class(h.group)
    for fam, (z, t0) in h.z_shape.items():
        thr = table.get((cls or "", fam))
        if thr is not None and z > thr:
            return True, t0
    return False, None


def merge_scan(found: list, hits: list[BoxHit], t_touch: float, detect_threshold: float = DETECT_THRESHOLD,
               shape_thresholds: dict[tuple[str, str], float] | None = None) -> list:
    """Window-score mismatches (locate.py) merged with the scan's hits: a signal both flag gets
    the earlier of the two onsets (the scan's is the start of its strongest box: where the effect
    itself starts, not where a window mean has grown over the threshold; never before 5 ms ahead
    of touchdown) and the later of the two ends, and when the scan would flag it alone
    (``scan_flags``) it is marked ``scan_flagged``, which locate.corroborated counts (a lone weak
    window alarm with a scan |Z| far over its threshold was uncorroborated, while the same scan hit
    without the window alarm counted; its peak score, on the window score's scale, is kept: the
    legs are ordered by it); a signal only the scan flags is added when ``scan_flags``
    says so (its |Z| over ``detect_threshold``, or a late shape over its own threshold). Sorted by
    onset."""
    from mars_lander_sim.diagnose.locate import SignalMismatch, _leg_of

    by_sig = {(m.channel, m.signal): m for m in found}
    for h in hits:
        m = by_sig.get((h.channel, h.signal))
        flag, t_late = scan_flags(h, detect_threshold, shape_thresholds)
        if m is None and flag:
            z = abs(h.z) if t_late is None else max(z for z, _ in (h.z_shape or {}).values())
            t_step = h.t_step if t_late is None else None
            by_sig[(h.channel, h.signal)] = SignalMismatch(
                channel=h.channel, signal=h.signal, onset=max(h.t0 if t_late is None else t_late, t_touch - 0.005),
                end=h.end, peak_score=z, rms_over_noise=0.0, leg=_leg_of(h.signal), scan_z=z, source="scan",
                scan_t_step=None if t_step is None else max(t_step, t_touch - 0.005),
                scan_late_t=None if t_late is None else max(t_late, t_touch - 0.005), scan_flagged=True)
        elif m is not None:
            m.onset = min(m.onset, max(h.t0, t_touch - 0.005))
            m.end, m.scan_z = max(m.end, h.end), abs(h.z)
            if flag:  # the scan would flag it alone: a weak window alarm on it must not make it count less
                m.scan_flagged = True
                m.scan_late_t = None if t_late is None else max(t_late, t_touch - 0.005)
    return sorted(by_sig.values(), key=lambda m: m.onset)


def group_class(group: str) -> str | None:
    """The class of a scan group key for the calibration by class and time (scripts/calibrate_scan.py):
    "accel" (the accelerometer's axes), "pose_pos", "pose_att", "strokes" (a leg's two), "imu" (the
    flight profile's IMU: attitude, rates, specific force), else None."""
    ch, _, sig = group.partition(".")
    if ch == "accel":
        return "accel"
    if ch == "imu":
        return "imu"
    if ch == "pose":
        return "pose_att" if sig.startswith("theta") else "pose_pos"
    if ch == "strokes":
        return "strokes"
    return None
