"""The leg and onset of an unexplained mismatch from a VERTICAL (ground-normal) force at one footpad (issue 16, session 18).

A rock crushing under one pad after contact, a pad landing on a buried stone, a pad sinking into a soft
pocket: the ground's normal force on ONE pad changes by a few hundred N to ~2 kN for tens of ms (or
holds). Where no secondary strut crushes and no buffer rod yields the gear passes it on rigidly: the
strokes barely move (their SNR ~0), and the body feels a force F n and the moment
    M = (r_p - r_CoM) x F n                                          (Newton-Euler, paper Eq. 7-8)
whose direction in roll / pitch names the pad (legs on +x_B, +y_B, -x_B, -y_B: an upward push at pad 1
pitches the body by M_y = -a F, at pad 2 rolls it by M_x = +a F; ``moment_signature``). The pose
(attitude) and the accelerometer see it; the window score's stroke ranking (locate.legs_involved) does
not, so the verdict's legs were wrong (session 17's blind check: 3 of 3).

Templates are the model's own responses (the gear, the contact, Eq. 7-8), simulated in ONE batch of
``PadNormalElements``: per pad p (1-4) and reference start (``REF_S`` after the simulated touchdown)
one elementary box of ``ELEM_N`` newtons along n at pad p, ``ELEM_S`` long, acting only while the pad
presses (normal force > ``PRESS_N``); and the two rivals, on the same references: a box of ``ELEM_N``
along n on the main body (forcevert.py's rival: no moment; the CoM) and boxes of ``ELEM_M`` N m about
the body's x and y axes (a pure moment: no preferred pad). An element at any start t_0 is the nearest
earlier reference's response, delayed (padforce.delayed_columns). A profile w over L consecutive
elements (``SHAPES``: a box, a half-sine, a step held to the references' end; 20-200 ms) of model m
with k_m free amplitudes (pad or CoM: 1; moment: 2) gives
    q_m = max over (t_0, L, shape) of b^T A^-1 b,  b = H^T Sigma^-1 r,  A = H^T Sigma^-1 H,
against the detector's covariance Sigma = D + U U^T (padforce.py's module doc), chi^2 with k_m degrees
of freedom where the model is right. The models are compared on one footing: each q as its
normal-equivalent Z (detect._z_equivalent with k_m) squared (``q1``). The best pad p's margin is the
least of three (``judge``): its q1 over the next pad's (the moment's direction, and beside it the sign
of the force: a push at pad 3 and a give at pad 1 tilt the body alike, their vertical forces differ),
over the CoM's normal force (no moment), and - on the body moment's own best profile - its moment
constrained to p's axis over the perpendicular one (``axis_q``: a moment with no preferred pad reads
alike on both). Two models that explain the signal equally well differ in q by about 2 sqrt(q) (its
own spread), so the *score* is the margin less ``SPREAD_Z`` times that; the pad is *significant* when
the score reaches ``margin_q1`` (calibrated on clean recordings, config/diagnose_pad_normal.yaml,
scripts/calibrate_padnormal.py), all on the pose (``CHANNELS``).

``refine(d)`` runs on unexplained verdicts only (decide.decide, after padlocal.refine) and never
changes a verdict: where the pad is significant and no stroke is flagged by the window score against it
(a stroke the window score ranks is direct evidence of its leg: a strut that crushes; then the pad must
be that leg), the pad's leg goes first and the reason says why; where nothing located an onset, the
onset is the start of the pad's best profile on every channel within ``ONSET_WIN_S`` of the pose's
(``ONSET_RULE``: where the residual located one, it stands).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict

from mars_lander_sim.common.errors import ConfigError
from mars_lander_sim.core.extensions.plugins import Param, Term

FloatArray = NDArray[np.float64]

#: Elementary box: length (s), force along n (N) and the moment rival's element (N m).
ELEM_S = 0.02
ELEM_N = 500.0
ELEM_M = 500.0
#: A pad presses above this normal force, N: the element acts only then.
PRESS_N = 50.0
#: Reference starts after the simulated touchdown, s (one every ELEM_S, like padforce.REF_S).
REF_S = tuple(round(0.02 + ELEM_S * k, 3) for k in range(24))
#: Profile starts scanned (s after touchdown) on a GRID_S grid; lengths in elements (20-200 ms).
START_S = (0.02, 0.40)
GRID_S = 0.002
LENGTHS = tuple(range(1, 11))
SHAPES = ("box", "half-sine", "step")
#: The channels that decide the pad (the attitude carries the moment's direction).
CHANNELS = ("pose",)
#: ONSET_RULE: the located onset (onset.effect_onset's change point) stands where there is one; the pad
#: profile's start replaces it only where there is none. Development seed 272 rec_002 (a 727 N stone at
#: pad 3): located onset -6.2 ms from the truth's 5 % point, the pad profile's on every channel -38.4 ms
#: (a 20 ms pose box at the pad's contact, a 180 ms all-channel box); session 17's blind set: the located
#: onsets of this kind were within +3.5 / +6.0 ms where the leg was wrong.
#: The onset's window around the pose profile's start, s (before, after).
ONSET_WIN_S = (0.06, 0.03)
#: Model labels: pads 1-4, the CoM's normal force and the body moment (M_x, M_y).
MODELS = ("pad1", "pad2", "pad3", "pad4", "com", "moment")
NULL_FILE = "diagnose_pad_normal.yaml"


class PadNormalElements(Term):
    """The template batch (not a candidate). ``kind`` 1-4: a box of F along the ground normal n at pad
    ``kind`` while it presses (N, world, the contract's pad_force); 5: F n on the main body at the CoM
    (body_wrench, no moment); 6, 7: a moment F about the body's x, y axis (N m). The box acts on
    t0 <= t < t0 + ELEM_S (sim clock, s)."""

    name = "pad_normal_elements"
    params = (Param("t0", "s", -1.0, 100.0, 1.0, null=-1.0), Param("kind", "1", 0.0, 7.0, 1.0),
              Param("F", "N", -1e4, 1e4, 100.0))

    def _on(self, t: float) -> FloatArray:
        th = self.theta
        return ((t >= th[:, 0]) & (t < th[:, 0] + ELEM_S)).astype(float) * th[:, 2]

    def pad_force(self, t: float, s: dict[str, Any]) -> FloatArray:
        n = np.asarray(self.ctx.normal, dtype=float)
        kind = self.theta[:, 1].astype(int)
        F = np.zeros((self.ctx.n_samples, 4, 3))
        on = self._on(t)
        idx = np.flatnonzero((kind >= 1) & (kind <= 4) & (on != 0.0))
        if idx.size:
            fn = np.asarray(s["pad_force"], dtype=float)[idx, kind[idx] - 1] @ n
            F[idx, kind[idx] - 1, :] = (on[idx] * (fn > PRESS_N))[:, None] * n[None, :]
        return F

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[FloatArray, FloatArray]:
        n = np.asarray(self.ctx.normal, dtype=float)
        kind = self.theta[:, 1].astype(int)
        w = self._on(t)
        F = np.where((kind == 5)[:, None], w[:, None] * n[None, :], 0.0)
        M = np.zeros((self.ctx.n_samples, 3))
        M[:, 0] = np.where(kind == 6, w, 0.0)
        M[:, 1] = np.where(kind == 7, w, 0.0)
        return F, M


def moment_signature(leg: int, azimuth_deg: tuple[float, ...] = (0.0, 90.0, 180.0, 270.0)) -> FloatArray:
    """The unit direction of (r_p - r_CoM) x n in the body's (x, y) for an upward force at pad ``leg`` on
    level ground (n = z_B; legs at the config's azimuths, paper Eq. 7-8): pad 1 (+x_B) -> (0, -1),
    pad 2 (+y_B) -> (+1, 0), pad 3 -> (0, +1), pad 4 -> (-1, 0). The pad's height below the CoM adds no
    roll / pitch moment to a vertical force."""
    a = np.deg2rad(azimuth_deg[leg - 1])
    r = np.array([np.cos(a), np.sin(a), -1.0])
    m = np.cross(r, np.array([0.0, 0.0, 1.0]))[:2]
    return np.round(m / np.linalg.norm(m), 12)


def template_rows(t_touch_sim: float) -> tuple[FloatArray, list[tuple[str, int, int]]]:
    """Rows (7 x len(REF_S), 3) of ``PadNormalElements`` and their labels (model, axis 0/1, reference index)."""
    rows, labels = [], []
    for j, dt in enumerate(REF_S):
        for kind in range(1, 8):
            amp = ELEM_M if kind >= 6 else ELEM_N
            rows.append([t_touch_sim + dt, kind, amp])
            labels.append((MODELS[min(kind, 6) - 1], 1 if kind == 7 else 0, j))
    return np.array(rows, dtype=float), labels


def templates(d: Any) -> dict[str, Any]:
    """The element responses of a Diagnoser ``d`` (after its model uncertainty), one batch:
    {"H": {(model, axis, ref): channel -> (T, n) residual change per unit}, "refs" (recording clock, s),
    "series": detect.series_of of the residual from 50 ms before touchdown, "times", "names", "t_touch"}."""
    from mars_lander_sim.diagnose import align as al
    from mars_lander_sim.diagnose.detect import series_of

    rec = d.recording_
    rows, labels = template_rows(float(d.nominal_run_.t_touch[0]))
    run = d._run([(PadNormalElements, rows)], len(rows))
    r0 = d.residuals_before_
    H = {}
    for k, lab in enumerate(labels):
        rk = al.residuals(rec, d._pred(run, k), d.alignment_.offset, d.alignment_.t_touch_rec)
        H[lab] = {n: np.nan_to_num(r0[n] - rk[n]) / rows[k, 2] for n in r0}
    times = {n: rec.channels[n].t for n in r0}
    names = {n: rec.profile.channels[n].signals for n in r0}
    t_td = float(d.alignment_.t_touch_rec)
    ser = series_of(r0, times, d.alignment_.sigma, d.basis_, names, t_td - 0.05, d.interp_var_)
    refs = rows[::7, 0] + d.alignment_.offset
    return {"H": H, "refs": refs, "series": ser, "times": times, "names": names, "t_touch": t_td}


def columns(tm: dict[str, Any], model: str, grid: FloatArray, series: list[Any]) -> FloatArray:
    """(n, G, k) stacked responses of model ``model``'s element starting at each grid time (s, recording
    clock): the nearest earlier reference's, delayed (padforce.delayed_columns)."""
    from mars_lander_sim.diagnose.padforce import delayed_columns

    return delayed_columns(tm, [(model, ax) for ax in range(2 if model == "moment" else 1)], grid, series)


def profile_scan(tm: dict[str, Any], model: str, t_range: tuple[float, float],
                 channels: tuple[str, ...] | None = CHANNELS) -> dict[str, Any]:
    """The profile (``SHAPES`` x ``LENGTHS`` elements, start on the GRID_S grid over ``t_range``, recording
    clock, s) of model ``model`` of largest q on the signals of ``channels`` (None: all). A "step" runs
    from its start to the references' end. Returns {"q", "q1" (1-dof equivalent), "t0", "length_s",
    "shape", "amp" (N or N m per axis)}."""
    from mars_lander_sim.diagnose.detect import _z_equivalent
    from mars_lander_sim.diagnose.forcescan import Stacked

    ser = [s for s in tm["series"] if channels is None or s.channel in channels]
    st = Stacked.of(ser)
    Sr = st.solve(st.r)
    step = int(round(ELEM_S / GRID_S))
    lo, hi = t_range
    n_start = max(1, int(np.floor((hi - lo) / GRID_S + 1e-9)) + 1)
    t_end = float(tm["refs"][-1] + ELEM_S)
    l_step = max(1, int(np.floor((t_end - lo) / ELEM_S + 1e-9)))  # the longest step's elements
    grid = lo + GRID_S * np.arange(n_start + step * max(max(LENGTHS), l_step))
    C = columns(tm, model, np.asarray(grid, dtype=float), ser)                    # (n, G, k)
    G, k = grid.size, C.shape[2]
    Cf = C.reshape(C.shape[0], k * G)
    b = (Cf.T @ Sr).reshape(G, k)
    Gm = (Cf.T @ st.solve(Cf)).reshape(G, k, G, k)
    best: dict[str, Any] = {"q": -1.0, "t0": float(lo), "length_s": 0.0, "shape": None, "amp": [0.0] * k}
    a = np.arange(n_start)
    for shape in SHAPES:
        for L in (LENGTHS if shape != "step" else (0,)):
            if shape == "step":  # elements from each start to the references' end (ragged: one by one)
                Ls = np.maximum(1, np.floor((t_end - grid[a]) / ELEM_S + 1e-9).astype(int))
            else:
                Ls = np.full(n_start, L)
            for Lv in np.unique(Ls):
                aa = a[Ls == Lv]
                kk = np.arange(Lv)
                w = np.ones(Lv) if shape != "half-sine" else np.sin(np.pi * (kk + 0.5) / Lv)
                ix = aa[:, None] + step * kk[None, :]                                # (S, Lv)
                bw = np.einsum("l,sli->si", w, b[ix])
                A = np.einsum("a,b,sabij->sij", w, w, Gm[ix[:, :, None], :, ix[:, None, :], :])  # (S, L, L, k, k)
                A = A + 1e-12 * max(float(np.abs(A).max()), 1e-300) * np.eye(k)[None]
                F = np.linalg.solve(A, bw[..., None])[..., 0]
                q = np.einsum("si,si->s", bw, F)
                m = int(np.argmax(q))
                if q[m] > best["q"]:
                    best = {"q": float(q[m]), "t0": float(grid[aa[m]]), "length_s": float(Lv * ELEM_S),
                            "shape": shape, "amp": [float(x) for x in F[m]], "b": [float(x) for x in bw[m]],
                            "A": [[float(x) for x in row] for row in A[m]]}
    z = float(_z_equivalent(np.array([max(best["q"], 0.0)]), k)[0])
    best["q1"] = z * z
    return best


class PadNormalNull(BaseModel):
    """The calibrated threshold (config/diagnose_pad_normal.yaml): ``margin_q1`` (1-dof q, 2 ln LR), the least score (judge) of the
    best pad that makes it significant (named for the margin it bounds); ``calibration`` how it was set."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    margin_q1: float
    calibration: dict[str, Any]


def load_null(path: Path | None = None) -> PadNormalNull:
    """The calibrated margin (default: the shipped config/diagnose_pad_normal.yaml); ConfigError (one line,
    naming the field) when the file is missing or wrong."""
    from mars_lander_sim.common.paths import config_file
    from mars_lander_sim.common.yamlconfig import read_mapping, validate

    p = Path(path) if path is not None else config_file(NULL_FILE)
    return validate(PadNormalNull, read_mapping(p, ConfigError, "pad-normal margin"), str(p), ConfigError)


def axis_q(moment: dict[str, Any]) -> dict[int, float]:
    """The moment profile's q (1 dof) with its moment constrained to the body's x axis (0: pads 2 / 4's
    signature) or y axis (1: pads 1 / 3's; ``moment_signature``): (u^T b)^2 / (u^T A u) at its b, A."""
    b, A = np.asarray(moment["b"], dtype=float), np.asarray(moment["A"], dtype=float)
    return {ax: float(b[ax] ** 2 / max(A[ax, ax], 1e-300)) for ax in (0, 1)}


#: The moment axis of each pad's signature (``moment_signature``: pads 1, 3 pitch the body, pads 2, 4 roll it).
PAD_AXIS = {1: 1, 2: 0, 3: 1, 4: 0}


def scan_models(tm: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Per model (``MODELS``) its best pose profile (``profile_scan`` over START_S after touchdown), with its b, A."""
    t_td = tm["t_touch"]
    return {m: profile_scan(tm, m, (t_td + START_S[0], t_td + START_S[1])) for m in MODELS}


#: The margin's allowance for its own spread, in sd: two models that explain a signal of noncentrality
#: lambda equally well differ in q by ~N(0, (2 sqrt(lambda))^2) (var chi^2_1(lambda) = 2 + 4 lambda), so a
#: fixed margin calibrated where q ~ 10 is crossed by chance at q ~ 10^3 (synthetic check: a 45-degree
#: moment at q ~ 4.7e4 read an axis margin of 570). The score is margin - SPREAD_Z 2 sqrt(q_best).
SPREAD_Z = 3.0


def judge(res: dict[str, dict[str, Any]], margin: float) -> dict[str, Any]:
    """The best pad of the models' profiles ``res`` (``scan_models``) and its margin (1-dof q, 2 ln LR) = the
    least of three: over every other pad (the moment's direction and the sign of the force beside it),
    over the CoM's normal force (no moment) and, on the body moment's own best profile, its moment along
    the pad's axis over the perpendicular one (a moment with no preferred pad reads alike on both);
    significant when its score (the margin less ``SPREAD_Z`` times its own spread) reaches ``margin``."""
    pads = sorted(MODELS[:4], key=lambda m: -res[m]["q1"])
    best = pads[0]
    leg = int(best[3])
    qa = axis_q(res["moment"])
    parts = {"pads": res[best]["q1"] - res[pads[1]]["q1"], "com": res[best]["q1"] - res["com"]["q1"],
             "moment_axis": qa[PAD_AXIS[leg]] - qa[1 - PAD_AXIS[leg]]}
    top = min(parts, key=lambda k: parts[k])
    mq = parts[top]
    score = mq - SPREAD_Z * 2.0 * np.sqrt(max(res[best]["q1"], 0.0))
    return {"score": float(score), "q1": {m: res[m]["q1"] for m in MODELS}, "moment_axis_q": {"x": qa[0], "y": qa[1]},
            "profiles": {m: {k: v for k, v in p.items() if k not in ("b", "A")} for m, p in res.items()},
            "leg": leg, "order": [int(p[3]) for p in pads], "margins": parts, "margin_q1": mq,
            "strongest_rival": top, "significant": bool(score >= margin), "margin_threshold": margin}


def evidence(tm: dict[str, Any], margin: float) -> dict[str, Any]:
    """``judge`` of ``scan_models`` on templates ``tm``."""
    return judge(scan_models(tm), margin)


def refine(d: Any) -> dict[str, Any] | None:
    """The pad-normal leg order and onset of an unexplained Diagnoser ``d`` (module doc). Sets
    ``d.pad_normal_`` (the evidence, JSON) and, when taken, ``d.legs_``, ``d.onset_``, ``d.onset_kind_`` and
    appends to ``d.reason_``. Returns the evidence, or None where it does not apply (no pose, no
    alignment, the pad-local tangent scan already took the leg)."""
    from mars_lander_sim.diagnose.locate import legs_involved

    d.pad_normal_ = None
    d.pad_normal_called_ = True  # decide's unexplained branch reached it (scripts/padnormal_eval.py)
    if not ENABLED or getattr(d, "alignment_", None) is None or "pose" not in d.residuals_before_:
        return None
    if (getattr(d, "pad_local_", None) or {}).get("taken") or (getattr(d, "pad_scan_", None) or {}).get("used"):
        return None
    tm = templates(d)
    res = scan_models(tm)
    ev = judge(res, load_null().margin_q1)
    ev["models"] = res  # every model's best pose profile with its b, A (judge again offline)
    before = legs_involved(d.mismatches_)
    stroke_first = legs_involved([m for m in d.mismatches_ if m.rms_over_noise > 0.0])  # the window score's
    leg, q, ma = ev["leg"], ev["q1"], ev["moment_axis_q"]
    t_td = tm["t_touch"]
    p = ev["profiles"][f"pad{leg}"]
    lo = max(p["t0"] - ONSET_WIN_S[0], t_td + START_S[0] - 0.02)
    pa = profile_scan(tm, f"pad{leg}", (lo, p["t0"] + ONSET_WIN_S[1]), channels=None)  # every channel: the onset
    pa = {k: v for k, v in pa.items() if k not in ("b", "A")}
    ev.update({"legs_located": before, "onset_located_s": d.onset_, "taken": False, "onset_s": pa["t0"],
               "profile_all_channels": pa})
    d.pad_normal_ = ev
    riv = (f"next pad {q['pad%d' % ev['order'][1]]:.1f}, CoM normal force {q['com']:.1f}, body moment {q['moment']:.1f} "
           f"(along x {ma['x']:.1f}, y {ma['y']:.1f})")
    rule = (f"margin {ev['margin_q1']:.1f} over {ev['strongest_rival']}, less {SPREAD_Z:g} x its spread "
            f"{2.0 * np.sqrt(max(q['pad%d' % leg], 0.0)):.1f}: score {ev['score']:.1f}")
    if not ev["significant"]:
        ev["why"] = f"pad {leg}: {rule} < {ev['margin_threshold']:g}: the located legs and onset stand"
        return ev
    if stroke_first and stroke_first[0] != leg:
        ev["why"] = (f"pad {leg} is significant but the window score ranks leg {stroke_first[0]}'s stroke first "
                     "(a stroke's own evidence of its leg): the located legs and onset stand")
        return ev
    d.legs_ = [leg] + [k for k in before if k != leg]
    if d.onset_ is None:  # the profile's start is the evidence only where nothing located an onset (ONSET_RULE)
        d.onset_ = float(pa["t0"])
        d.onset_kind_ = f"effect, the start of the pad scan's ground-normal force profile at pad {leg}"
        ev["onset_taken"] = True
    else:
        ev["onset_taken"] = False
    ev["taken"] = True
    ev["why"] = (f"pad {leg}: ground-normal force profile ({p['shape']} {1e3 * p['length_s']:.0f} ms, "
                 f"{p['amp'][0]:.0f} N), q = {q['pad%d' % leg]:.1f}, rivals {riv}; {rule} >= {ev['margin_threshold']:g}")
    d.reason_ = (d.reason_ + "; " if getattr(d, "reason_", None) else "") + ev["why"]
    return ev


#: Whether ``refine`` acts (decide.decide calls it on every unexplained verdict).
ENABLED = True
