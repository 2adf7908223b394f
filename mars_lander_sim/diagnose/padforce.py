"""A matched filter for a late, time-limited ground-tangent force at ONE footpad (issue 16, session 10).

A pad that snags on a rock edge or ploughs into a rut 50-300 ms after touchdown feels a
ground-tangent force of a few hundred newtons for 40-150 ms. It reaches the body only through
that pad's gear (the struts, the rod) and only while the pad presses on the ground: a pad in the
air, or one whose friction still holds it, passes little or nothing on. Its *template* is the
model's own response, simulated like the force scan's (forcescan.py), but at the pad: per pad
(legs 1-4), per ground-tangent axis (e_1 the world x projected on the ground plane, e_2 = n x e_1)
and per reference start (``REF_S`` after the simulated touchdown) one elementary box of ``ELEM_N``
newtons and ``ELEM_S`` long, applied only while that pad presses (normal force > ``PRESS_N``)
- one batch of 4 x 2 x len(REF_S) simulations. The element's response at any start t_0 is the
nearest earlier reference's, delayed (the gear's state changes slowly against 20 ms), and a box
[t_0, t_0 + L) is the sum of L / ELEM_S consecutive elements. To first order the residual is
    r = sum_k (F_1 h_{1,k} + F_2 h_{2,k}) + noise,
and its generalised likelihood ratio against the detector's own covariance Sigma = D + U U^T
(detect.py: white noise, interpolation error, the model's uncertainty basis, each signal's own
step and ramp),
    q(p, t_0, L) = b^T A^-1 b,   b = H^T Sigma^-1 r,   A = H^T Sigma^-1 H,   H = [h_1, h_2] summed,
is chi^2 with 2 degrees of freedom where the model is right; every (t_0, L) comes from the
per-grid-start b and Gram matrix of the element columns (one Woodbury solve per pad).

The clean residual has structure the basis does not span, so the detection threshold on the
normal-equivalent Z of max q is calibrated on clean recordings (``THRESHOLD``; docs/diagnose.md,
"Session 10: late pad-local forces" and "Pad scan threshold, session 12 (pad12)"), and the pad's box is compared with the same box of force
on the main body (world x, y: the force scan's rival) - a pad-local answer needs the pad to read
higher.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mars_lander_sim.core.extensions.plugins import Param, Term
from mars_lander_sim.diagnose.detect import SignalSeries, _z_equivalent

FloatArray = NDArray[np.float64]

#: Elementary box of the templates: length (s) and force (N: the effects' size, small against the
#: ~10 kN crush forces; a pad whose friction holds it passes such a force on only in part).
ELEM_S = 0.02
ELEM_N = 300.0
#: A pad presses on the ground (the template force acts) above this normal force, N.
PRESS_N = 50.0
#: Reference starts of the elements after the simulated touchdown, s: one every ELEM_S, so that a
#: box's elements are each simulated where they act (a pad's contact comes and goes within 50 ms
#: while the lander rocks: with references 50 ms apart a pad that lands between two of them had a
#: zero template from the earlier one; development seed 99 rec_005).
REF_S = tuple(round(0.03 + ELEM_S * k, 3) for k in range(24))
#: Box starts scanned, s after touchdown, on a grid of GRID_S; box lengths (multiples of ELEM_S), s.
START_S = (0.03, 0.35)
GRID_S = 0.002
LENGTHS_S = (0.04, 0.06, 0.08, 0.10, 0.12, 0.16)


class PadTangentBox(Term):
    """An elementary box of ground-tangent force at one pad (the template, not a candidate):
        F_W = F e_j  at pad ``leg`` for t0 <= t < t0 + ELEM_S while it presses (N, world),
    e_1 the world x axis projected on the ground plane, e_2 = n x e_1 (``dir`` 1, 2)."""

    name = "pad_tangent_box"
    params = (Param("t0", "s", -1.0, 100.0, 1.0, null=-1.0), Param("leg", "1", 0.0, 4.0, 1.0),
              Param("F", "N", -1e4, 1e4, 100.0), Param("dir", "1", 0.0, 2.0, 1.0))

    def pad_force(self, t: float, s: dict[str, Any]) -> FloatArray:
        n = np.asarray(self.ctx.normal, dtype=float)
        ax = getattr(self, "_axes", None)
        if ax is None or not np.array_equal(ax[0], n):  # one plane per run: the axes once, not every step
            ax = self._axes = (n, *tangent_axes(n))
        e1, e2 = ax[1], ax[2]
        F = np.zeros((self.ctx.n_samples, 4, 3))
        th = self.theta
        leg = th[:, 1].astype(int)
        fn = np.asarray(s["pad_force"], dtype=float) @ n                               # (N, 4) N
        on = (t >= th[:, 0]) & (t < th[:, 0] + ELEM_S) & (leg >= 1)
        idx = np.flatnonzero(on)
        if idx.size:
            press = fn[idx, leg[idx] - 1] > PRESS_N
            e = np.where((th[idx, 3] == 2)[:, None], e2[None, :], e1[None, :])
            F[idx, leg[idx] - 1, :] = (th[idx, 2] * press)[:, None] * e
        return F


def tangent_axes(n: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The ground plane's tangent axes: e_1 the world x projected on the plane (unit), e_2 = n x e_1."""
    x = np.array([1.0, 0.0, 0.0])
    e1 = x - (x @ n) * n
    e1 = e1 / np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def template_rows(t_touch_sim: float, elem_n: float = ELEM_N) -> tuple[FloatArray, list[tuple[int, int, int]]]:
    """Parameter rows (4 x 2 x len(REF_S), 4) of the elements (force ``elem_n``, N) and their labels (leg, dir, ref index)."""
    rows, labels = [], []
    for j, dt in enumerate(REF_S):
        for leg in (1, 2, 3, 4):
            for dr in (1, 2):
                rows.append([t_touch_sim + dt, leg, elem_n, dr])
                labels.append((leg, dr, j))
    return np.array(rows, dtype=float), labels


def templates(d: Any, elem_n: float = ELEM_N) -> dict[str, Any]:
    """The element responses of a Diagnoser ``d`` (after its model uncertainty) to elements of ``elem_n``
    newtons (a pad that friction holds passes a small force on in part only: the response per newton
    depends on the element's size), one batch:
    {"H": {(leg, dir, ref): channel -> (T, n) residual change per newton}, "refs": reference starts
    (recording clock, s), "Z": {label: the element run's normalised residual vector (fitting._zvec)},
    "series": detect.series_of of the residual, "times", "names", "t_touch"}."""
    from mars_lander_sim.diagnose import align as al
    from mars_lander_sim.diagnose.detect import series_of

    rec = d.recording_
    rows, labels = template_rows(float(d.nominal_run_.t_touch[0]), elem_n)
    run = d._run([(PadTangentBox, rows)], len(rows))
    r0 = d.residuals_before_
    H, Z = {}, {}
    for k, lab in enumerate(labels):
        pk = d._pred(run, k)
        rk = al.residuals(rec, pk, d.alignment_.offset, d.alignment_.t_touch_rec)
        H[lab] = {n: np.nan_to_num(r0[n] - rk[n]) / elem_n for n in r0}
        Z[lab] = d._zvec(pk)  # the proposal's pad-local bases (``propose_pad``)
    times = {n: rec.channels[n].t for n in r0}
    names = {n: rec.profile.channels[n].signals for n in r0}
    t_td = float(d.alignment_.t_touch_rec)
    ser = series_of(r0, times, d.alignment_.sigma, d.basis_, names, t_td - 0.05, d.interp_var_)
    refs = rows[::8, 0] + d.alignment_.offset  # 8 rows per reference (4 pads x 2 axes)
    return {"H": H, "Z": Z, "refs": refs, "series": ser, "times": times, "names": names, "t_touch": t_td, "elem_n": elem_n}


def _shifted(h: FloatArray, t: FloatArray, delta: float) -> FloatArray:
    """A template (T,) on sample times t (s) delayed by ``delta`` s (0 before its start)."""
    return np.interp(t - delta, t, h, left=0.0)


@dataclass
class PadHit:
    """The pad scan's result: per pad its best box (start, length, s; |Z|; force along e_1, e_2, N)."""

    z: dict[int, float]
    box: dict[int, tuple[float, float]]
    force: dict[int, tuple[float, float]]
    leg: int
    t0: float
    length: float

    @property
    def z_max(self) -> float:
        return max(self.z.values())


def delayed_columns(tm: dict[str, Any], keys: list[tuple[Any, ...]], grid: FloatArray,
                    series: list[SignalSeries]) -> FloatArray:
    """(n, G, len(keys)) stacked responses of the elements ``tm["H"][(*key, j)]`` starting at each grid
    time (s, recording clock): per grid time the nearest earlier reference j's response, delayed."""
    refs = tm["refs"]
    sel = [(s, np.isin(tm["times"][s.channel], s.t), tm["names"][s.channel].index(s.signal)) for s in series]
    n = sum(len(s.t) for s in series)
    out = np.zeros((n, grid.size, len(keys)))
    for gi, t0 in enumerate(grid):
        j = max(0, int(np.searchsorted(refs, t0, side="right")) - 1)
        delta = float(t0 - refs[j])
        for col, key in enumerate(keys):
            h = tm["H"][(*key, j)]
            out[:, gi, col] = np.concatenate([_shifted(h[s.channel][w, c], s.t, delta) for s, w, c in sel])
    return out


def element_columns(tm: dict[str, Any], leg: int, grid: FloatArray, series: list[SignalSeries]) -> FloatArray:
    """(n, G, 2) stacked responses (per newton) of an element starting at each grid time (s, recording
    clock) along e_1, e_2 at pad ``leg``: the nearest earlier reference's, delayed."""
    return delayed_columns(tm, [(leg, 1), (leg, 2)], grid, series)


def scan(tm: dict[str, Any], start_s: tuple[float, float] = START_S, lengths_s: tuple[float, ...] = LENGTHS_S,
         grid_s: float = GRID_S, channels: tuple[str, ...] | None = None, legs: tuple[int, ...] = (1, 2, 3, 4),
         t_range: tuple[float, float] | None = None) -> PadHit:
    """Per pad (``legs``), the box of ground-tangent force (start on a ``grid_s`` grid over ``start_s``
    after touchdown, or over ``t_range`` on the recording clock, s; length in ``lengths_s``) of largest
    GLR (module doc) on the signals of ``channels`` (default all: the marginal of Sigma on them is
    exact), as its normal-equivalent |Z| with 2 degrees of freedom. Boxes are sums of elements one
    ELEM_S apart, so per residue of the grid modulo an element the box statistics come from the
    cumulative sums of forcescan.box_estimates."""
    from mars_lander_sim.diagnose.forcescan import Stacked, box_estimates, box_q

    ser = [s for s in tm["series"] if channels is None or s.channel in channels]
    st = Stacked.of(ser)
    Sr = st.solve(st.r)
    t_td = tm["t_touch"]
    step = int(round(ELEM_S / grid_s))
    Ls = [int(round(L / ELEM_S)) for L in lengths_s]
    lo, hi = (t_td + start_s[0], t_td + start_s[1]) if t_range is None else t_range
    n_start = int(np.floor((hi - lo) / grid_s + 1e-9)) + 1
    grid = lo + grid_s * np.arange(n_start + step * max(Ls))
    z, box, force = {}, {}, {}
    for leg in legs:
        C = element_columns(tm, leg, np.asarray(grid, dtype=float), ser)        # (n, G, 2)
        G = grid.size
        Cf = C.reshape(C.shape[0], 2 * G)
        b = (Cf.T @ Sr).reshape(G, 2)
        Gm = (Cf.T @ st.solve(Cf)).reshape(G, 2, G, 2)
        best = (-1.0, 0.0, 0.0, (0.0, 0.0))
        for r in range(min(step, G)):
            idx = np.arange(r, G, step)
            F, V = box_estimates(b[idx], Gm[idx][:, :, idx, :], min(Ls), max(Ls))
            q = box_q(F, V, np.zeros(F.shape[:2]))
            for L in Ls:
                ok = (idx < n_start) & np.isfinite(F[:, L, 0])
                if not ok.any():
                    continue
                m = int(np.flatnonzero(ok)[np.argmax(q[ok, L])])
                if q[m, L] > best[0]:
                    best = (float(q[m, L]), float(grid[idx[m]]), L * ELEM_S, (float(F[m, L, 0]), float(F[m, L, 1])))
        z[leg] = float(_z_equivalent(np.array([max(best[0], 0.0)]), 2)[0])
        box[leg] = (best[1], best[2])
        force[leg] = best[3]
    leg = max(z, key=lambda k: z[k])
    return PadHit(z=z, box=box, force=force, leg=leg, t0=box[leg][0], length=box[leg][1])


def body_rival(body: tuple[Any, ...], t_touch: float, start_s: tuple[float, float] = START_S,
               lengths_s: tuple[float, ...] = LENGTHS_S, channels: tuple[str, ...] | None = None) -> float:
    """The largest normal-equivalent |Z| (2 degrees of freedom, against Sigma alone, like ``scan``) of a
    box of horizontal force on the main body (world x, y) over the same starts and lengths, from the
    force scan's elementary responses ``body`` = (series, H, times, names, element starts; forcescan.
    templates), on the signals of ``channels`` (default all): the rival of a pad-local answer."""
    from mars_lander_sim.diagnose import forcescan as fsc

    ser, H, times, names, t_elem = body
    ser = [s for s in ser if channels is None or s.channel in channels]
    b, G = fsc.element_stats(ser, H, times, names)
    Ls = [int(round(L / fsc.ELEM_S)) for L in lengths_s]
    F, V = fsc.box_estimates(b, G, min(Ls), max(Ls))
    q = fsc.box_q(F, V, np.zeros(F.shape[:2]))
    a = np.asarray(t_elem) - t_touch
    ok_a = (a >= start_s[0] - 0.5 * fsc.ELEM_S) & (a <= start_s[1] + 0.5 * fsc.ELEM_S)
    ok_L = np.zeros(q.shape[1], dtype=bool)
    ok_L[Ls] = True
    qq = np.where(ok_a[:, None] & ok_L[None, :] & np.isfinite(q), q, 0.0)
    return float(_z_equivalent(np.array([qq.max()]), 2)[0])


#: Detection threshold of the pad scan's max |Z| (2 degrees of freedom) over pads, starts and lengths
#: **on the pose alone** (the pose, not every channel: on clean development recordings the all-channel
#: scan read up to 17.8, the accelerometer's late model structure, which every pad's template matches
#: alike). Session 12 (docs/diagnose.md, "Pad scan threshold, session 12 (pad12)"): the threshold of
#: session 10 (6.1, from 12 clean recordings of seed 99) was crossed by clean recordings (seed 117
#: rec_006: 7.97; seed 121 rec_003 7.01, rec_017 6.15). Protocol (scripts/calibrate_padscan.py fit,
#: fixed before the data): on the clean recordings where the shipped diagnosis runs the pad scan,
#: T = max(1.1 x the largest, the one-sided 95 % parametric-bootstrap upper bound of the 99 % quantile
#: of a Frechet law fitted to the maxima) - a 1 % per-recording false-alarm target. Calibration:
#: generate(20, 121, [NoEffect]), 19 of 20 where the pad scan runs (rec_004, 48.7, already located by
#: another detector), maxima 1.46-7.01 (median 2.84); Frechet Q_0.99 10.75, its 95 % bound 18.91
#: (1.1 x 7.01 = 7.71); the fitted law's false-alarm rate at the old 6.1: 6 % per recording. Held out:
#: docs/diagnose.md. At 18.91 the pad scan detects none of the development effects of session 10
#: (their pose |Z| 6.3-9.4): its detection is, in effect, off until a better calibrated statistic exists.
THRESHOLD = 18.91
#: The window after the pad's box (the mismatch's and the proposal's), s: a tangent force displaces
#: the body, which stays displaced (the pose) after the force ends.
PROPOSE_AFTER_S = 0.25
#: The channels the detection and the leg use.
DETECT_CHANNELS = ("pose",)
#: The onset: the box start of the all-channel scan of the detected pad within this window around the
#: pose's box start, s (the pose responds to a force by its double integral: its box start is coarse).
ONSET_WIN_S = (0.06, 0.03)


def detect(d: Any, found: list[Any], body: tuple[Any, ...] | None = None) -> list[Any]:
    """The pad scan of a Diagnoser ``d`` (after the force scan, forcescan.detect; ``found`` its mismatches,
    ``body`` the force scan's templates for the body rival, default ``d.force_templates_``; ``d.pad_scan
    = False`` skips it). Runs only where no other detector has a
    corroborated mismatch, or where the force scan's box is the only one (``found`` all from it): a
    recording the window score or the box scan already explains keeps its mismatches, legs and onset.
    The pose-only scan (``DETECT_CHANNELS``) detects when its |Z| clears ``THRESHOLD``; its pad is the
    leg when it reads higher than a box of horizontal force on the body on the same channels
    (``body_rival``), else no leg is given; the onset is the start of the all-channel scan's box for
    that pad within ``ONSET_WIN_S`` of the pose's box start. With nothing corroborated the pose's x and
    y are added as mismatching from the onset to the pose box's end + ``PROPOSE_AFTER_S`` (two signals:
    corroborated), with the leg; with the force scan's box alone, its signals get the leg and onset when
    the pad reads higher. The result is kept in ``d.force_scan_["pad"]`` (and ``d.pad_scan_``, with the
    templates for ``propose_pad``); ``used`` says the onset is the pad scan's (onset.effect_onset)."""
    from mars_lander_sim.diagnose.locate import SignalMismatch, corroborated

    d.pad_scan_ = None
    d.legs_ = d.pad_local_ = d.pad_normal_ = None  # a previous fit's pad-local leg order and evidence (padlocal, padnormal)
    fs = getattr(d, "force_scan_", None)
    if not getattr(d, "pad_scan", True) or not isinstance(fs, dict) or "z" not in fs:
        return found  # switched off, or no calibrated force scan for this profile
    body = body if body is not None else getattr(d, "force_templates_", None)
    only_force = bool(found) and all(getattr(m, "source", "") == "force" for m in found)
    if corroborated(found, d.threshold) and not only_force:
        return found
    chans = tuple(c for c in DETECT_CHANNELS if c in d.residuals_before_)
    if not chans:
        return found
    tm = templates(d)
    hp = scan(tm, channels=chans)
    t_td = float(d.alignment_.t_touch_rec)
    zb = body_rival(body, t_td, channels=chans) if body is not None else float("nan")
    detected = hp.z_max > THRESHOLD
    local = not (np.isfinite(zb) and zb >= hp.z_max)
    ha = scan(tm, legs=(hp.leg,), t_range=(max(hp.t0 - ONSET_WIN_S[0], t_td + START_S[0]), hp.t0 + ONSET_WIN_S[1]))
    t0 = max(ha.t0, t_td - 0.005)
    t1 = max(t0 + ha.length, hp.t0 + hp.length)
    info = {"z": hp.z_max, "threshold": THRESHOLD, "channels": list(chans), "z_per_leg": {str(k): v for k, v in hp.z.items()},
            "leg": hp.leg if local else None, "best_pad": hp.leg, "box_s": [t0, t0 + ha.length],
            "box_pose_s": [hp.t0, hp.t0 + hp.length], "z_all_channels": ha.z[hp.leg],
            "force_tangent_n": list(ha.force[hp.leg]), "z_body": zb, "detected": detected, "added": False, "used": False}
    d.pad_scan_ = {**info, "tm": tm}
    fs["pad"] = info
    if not detected:
        return found
    leg = hp.leg if local else None
    by_sig = {(m.channel, m.signal): m for m in found}
    if not corroborated(found, d.threshold):
        for sig in ("x", "y"):  # the pose's horizontal position: where the detection is
            by_sig[("pose", sig)] = SignalMismatch(channel="pose", signal=sig, onset=t0, end=t1 + PROPOSE_AFTER_S,
                                                   peak_score=hp.z_max, rms_over_noise=0.0, leg=leg,
                                                   scan_z=hp.z_max, source="pad")
        info["added"] = info["used"] = True
    elif local:  # the force scan's box alone: the pad reads higher, its leg and onset stand for it
        for m in by_sig.values():
            m.leg, m.onset, m.end = leg, t0, max(m.end, t1)
        info["used"] = True
    d.pad_scan_.update(info)
    return sorted(by_sig.values(), key=lambda m: m.onset)


def pad_law(tm: dict[str, Any], leg: int, box: tuple[float, float], after_s: float = PROPOSE_AFTER_S) -> dict[str, Any]:
    """The pad-local law's out-of-sample score in the detector's own metric: a constant ground-tangent
    force (F_1, F_2) at pad ``leg`` over ``box`` (s, recording clock), r ~ H F, H the sum of the pad's
    elements on the box (``element_columns``), on the detector's series (``tm["series"]``) from 50 ms
    before the box to ``after_s`` after it; per recorded channel c held out, F by generalised least
    squares on the others against their marginal Sigma (D + U U^T, exact), and the held-out channel's
    energy e_c^T Sigma_cc^-1 e_c, e_c = r_c - H_c F_-c. share = 1 - (sum_c SS_c - n) / (sum_c SS0_c - n),
    SS0_c = r_c^T Sigma_cc^-1 r_c, n the number of samples (their expectation where the model is right).
    Returns {"share", "excess", "n", "force_n" (all channels), "per_channel"}."""
    from mars_lander_sim.diagnose.detect import SignalSeries
    from mars_lander_sim.diagnose.forcescan import Stacked

    t0, t1 = box
    lo, hi = t0 - 0.05, t1 + after_s
    ser = [SignalSeries(x.channel, x.signal, x.t[w], x.r[w], x.var[w], x.U[w], x.ramp_col)
           for x in tm["series"] for w in [(x.t >= lo) & (x.t <= hi)] if w.any()]
    starts = t0 + ELEM_S * np.arange(max(1, int(round((t1 - t0) / ELEM_S))))
    H = element_columns(tm, leg, np.asarray(starts, dtype=float), ser).sum(axis=1)        # (n, 2)
    chans = sorted({x.channel for x in ser})
    if len(chans) < 2:
        return {"share": None, "excess": float("nan"), "n": 0, "force_n": [float("nan")] * 2, "per_channel": {}}

    def part(sel: list[bool]) -> tuple[Any, FloatArray]:
        sub = [x for x, k in zip(ser, sel) if k]
        rows = np.concatenate([np.full(len(x.t), k) for x, k in zip(ser, sel)])
        return Stacked.of(sub), H[rows]

    ss, ss0, n, per = 0.0, 0.0, 0, {}
    for c in chans:
        st_o, H_o = part([x.channel != c for x in ser])
        st_c, H_c = part([x.channel == c for x in ser])
        A = H_o.T @ st_o.solve(H_o)
        F = np.linalg.lstsq(A + 1e-12 * np.abs(A).max() * np.eye(2), H_o.T @ st_o.solve(st_o.r), rcond=None)[0]
        e = st_c.r - H_c @ F
        a, b = float(e @ st_c.solve(e)), float(st_c.r @ st_c.solve(st_c.r))
        ss, ss0, n = ss + a, ss0 + b, n + st_c.r.size
        per[c] = {"before": b, "after": a, "n": int(st_c.r.size)}
    st, _ = part([True] * len(ser))
    A = H.T @ st.solve(H)
    F_all = np.linalg.lstsq(A + 1e-12 * np.abs(A).max() * np.eye(2), H.T @ st.solve(st.r), rcond=None)[0]
    excess = ss0 - n
    share = None if excess <= 5.0 * np.sqrt(2.0 * n) else min(1.0, 1.0 - (ss - n) / excess)
    return {"share": share, "excess": excess, "n": n, "force_n": [float(F_all[0]), float(F_all[1])], "per_channel": per}


def propose_pad(d: Any) -> dict[str, Any]:
    """A pad-local law for an unexplained recording whose pad scan detected a box with a leg (``detect``):
    a constant ground-tangent force at that pad over the box, scored out of sample with each recorded
    channel held out in the detector's own metric (``pad_law``: the fits' residual vector, divided by
    sqrt(sigma^2 + sigma_m^2), holds less than its noise there - seed 99 rec_005's window excess was
    -3190 - while the detector's joint covariance sees the effect); proposed when the share reaches
    lasso.MIN_SHARE (50 %). The box's start and length come from the scan over every channel."""
    from mars_lander_sim.diagnose.lasso import MIN_SHARE

    ps = getattr(d, "pad_scan_", None)
    if not ps or not ps.get("detected") or ps.get("leg") is None:
        return {"status": "no pad-local box detected", "share_out_of_sample": None, "terms": []}
    tm, leg = ps["tm"], int(ps["leg"])
    t0, t1 = ps["box_s"]
    law = pad_law(tm, leg, (t0, t1))
    a, b = t0 - tm["t_touch"], t1 - tm["t_touch"]
    F = law["force_n"]
    base = {"space": "the detector's: Sigma = D + U U^T (detect.py)", "legs": [leg], "bases": 2,
            "held_out": "channels", "window_s": [t0 - 0.05, t1 + PROPOSE_AFTER_S], "force_tangent_n": F,
            "box_after_touchdown_s": [float(a), float(b)], "share_out_of_sample": law["share"],
            "note": f"a constant ground-tangent force at pad {leg} over the pad scan's box, generalised least "
                    "squares, each channel held out; share = out-of-sample fraction of the window's excess"}
    share = law["share"]
    if share is None:
        return {**base, "status": f"the window's excess over its noise ({law['excess']:.0f}) is within the noise's "
                                  f"own spread: nothing to regress", "terms": []}
    label = (f"pad {leg} ground-tangent force ({F[0]:.4g}, {F[1]:.4g}) N along (e_1, e_2) on "
             f"[{1e3 * a:.0f}, {1e3 * b:.0f}] ms after touchdown")
    if share < MIN_SHARE:
        return {**base, "status": f"nothing sensible found: a pad {leg} tangent-force box reproduces {100 * share:.0f} % "
                                  f"of the window's excess out of sample (< {100 * MIN_SHARE:.0f} %)", "terms": []}
    term = {"kind": "pad_window", "label": label, "equation": label, "leg": leg, "unit": "N",
            "weight": float(np.hypot(*F)), "t0_after_touchdown_s": float(a), "t1_after_touchdown_s": float(b),
            "share_out_of_sample": share}
    return {**base, "status": "proposed", "terms": [term]}
