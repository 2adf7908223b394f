"""The leg and the onset of an unexplained mismatch from the pad scan's per-pad evidence (issue 16, session 15).

A late ground-tangent force at one footpad large enough for the window score or the box scan to
flag (a rock under the pad shearing off: 400-1000 N for 40-100 ms) is located by those detectors, so
the pad scan (padforce.detect) never runs there, and the verdict's legs are the strokes ranked by
their window score (locate.legs_involved) - every leg's stroke answers a pad's shove through the body
- and its onset the change point of the earliest alarm. This module asks the pad scan's question on
such a recording anyway: per pad p, the generalised likelihood ratio of a time-limited
ground-tangent force profile at p against the detector's covariance Sigma = D + U U^T (padforce.py's
module doc; the templates are the model's own responses, paper Eq. 7-8 through the gear)
    q_p = max over (t_0, L, shape) of b^T A^-1 b,  b = H^T Sigma^-1 r,  A = H^T Sigma^-1 H,
H = sum_k w_k [h_1, h_2](t_0 + k ELEM_S) the profile's elements (w = 1: a box; w_k = sin(pi (k + 1/2)
/ n): a half-sine sampled at the elements' midpoints), and compares the pads: the leg order is the
pads' q on the pose (padforce.DETECT_CHANNELS: the channel whose clean statistic is small,
docs/diagnose.md "Session 10: late pad-local forces") when the best pad is *significant*: its q
exceeds every other pad's and a box of horizontal force on the body (padforce.body_rival) by at least
``MARGIN_Q`` (the log likelihood ratio of two non-nested 2-parameter models, 2 ln LR; see ``MARGIN_Q``),
and it does not contradict the strokes: where the window score flagged some legs' strokes, the pad
must be one of them (then it goes first); where it flagged none, the pad fills the gap. (At |Z| ~ 44
two pads' q differ by ~80 from the templates' own error: development seed 216 rec_006, pad 1 over the
strokes' right leg 4; docs/diagnose.md, "Late pad-local forces, session 15".)
Its onset is the start of the best profile on every channel for that pad within ``ONSET_WIN_S`` of
the pose's box (the accelerometer times the force; the pose, its double integral, is coarse):
``onset_kind`` "effect, the start of the pad scan's ground-tangent force profile at pad p".
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from mars_lander_sim.diagnose import padforce as pf

FloatArray = NDArray[np.float64]

#: The template sets' element forces, N: padforce's own (300) and one that makes a held pad slide (900;
#: the effects of interest are 200-1200 N: docs/diagnose.md, "Late pad-local forces, session 15").
TEMPLATE_N = (pf.ELEM_N, 900.0)
#: Profile lengths scanned for the onset, in elements of padforce.ELEM_S (40-160 ms).
ONSET_LENGTHS = tuple(range(2, 9))
#: The onset's window around the pose box's start, s (before, after).
ONSET_WIN_S = (0.08, 0.04)
#: The margin (2 ln LR) by which the best pad must beat every other pad and the body's box: 1.1 x the
#: largest margin on 31 clean recordings where no detector located a mismatch (the model's own pose
#: structure, which a chi^2 quantile would ignore: margins up to 27.5 there), from session 12's stats
#: files (`python scripts/calibrate_padscan.py margin --cal /work/scratch/pad12/st_cal
#: /work/scratch/pad12/st_held /work/scratch/pad12/st_statonly`; seeds 117, 121, 131, none an effect of
#: this session); fixed before any development effect of session 15 was scanned.
MARGIN_Q = 30.2


def _q_from_z(z: float) -> float:
    """The chi^2 q (2 degrees of freedom) whose upper tail equals a normal-equivalent |Z|'s two-sided tail
    (detect._z_equivalent inverted): P = exp(-q / 2) = 2 Phi(-|Z|), so q = -2 (ln 2 + ln Phi(-|Z|)), in log space."""
    from scipy import stats

    return float(max(-2.0 * (np.log(2.0) + stats.norm.logsf(abs(z))), 0.0))


def profile_scan(tm: dict[str, Any], leg: int, t_range: tuple[float, float], lengths: tuple[int, ...] = ONSET_LENGTHS,
                 channels: tuple[str, ...] | None = None, grid_s: float = pf.GRID_S) -> dict[str, Any]:
    """The profile (box or half-sine of ``lengths`` elements, start on a ``grid_s`` grid over ``t_range``,
    recording clock, s) of ground-tangent force at pad ``leg`` of largest q (module doc) on the
    signals of ``channels`` (default all). Returns {"q", "t0", "length_s", "shape", "force_n"}: force
    the profile's peak along (e_1, e_2), N."""
    from mars_lander_sim.diagnose.forcescan import Stacked

    ser = [s for s in tm["series"] if channels is None or s.channel in channels]
    st = Stacked.of(ser)
    Sr = st.solve(st.r)
    step = int(round(pf.ELEM_S / grid_s))
    lo, hi = t_range
    n_start = int(np.floor((hi - lo) / grid_s + 1e-9)) + 1
    grid = lo + grid_s * np.arange(n_start + step * max(lengths))
    C = pf.element_columns(tm, leg, np.asarray(grid, dtype=float), ser)             # (n, G, 2)
    G = grid.size
    Cf = C.reshape(C.shape[0], 2 * G)
    b = (Cf.T @ Sr).reshape(G, 2)
    Gm = (Cf.T @ st.solve(Cf)).reshape(G, 2, G, 2)
    best: dict[str, Any] = {"q": -1.0, "t0": float(lo), "length_s": 0.0, "shape": None, "force_n": [0.0, 0.0]}
    for L in lengths:
        k = np.arange(L)
        for shape, w in (("box", np.ones(L)), ("half-sine", np.sin(np.pi * (k + 0.5) / L))):
            for a in range(n_start):
                ix = a + step * k
                bw = w @ b[ix]                                                       # (2,)
                A = np.einsum("k,l,kilj->ij", w, w, Gm[ix][:, :, ix, :])
                A = A + 1e-12 * max(np.abs(A).max(), 1e-300) * np.eye(2)
                F = np.linalg.solve(A, bw)
                q = float(bw @ F)
                if q > best["q"]:
                    best = {"q": q, "t0": float(grid[a]), "length_s": L * pf.ELEM_S, "shape": shape,
                            "force_n": [float(F[0]), float(F[1])]}
    return best


def localise(tms: dict[str, Any] | list[dict[str, Any]], body: tuple[Any, ...] | None, t_touch: float) -> dict[str, Any]:
    """The pad scan's per-pad evidence on a recording (``tms``: one or more template sets, padforce.templates
    at different element forces - a pad that friction holds passes a small force on in part only, a
    large one makes it slide: the response is not linear in the force, so each pad's q is its best over
    the sets; ``body`` the force scan's templates for the body rival or None; ``t_touch`` the recording's
    touchdown, s): the pose |Z| and q per pad, the all-channel |Z| per pad, the body rival, the leg order,
    whether the best pad is significant (module doc), and the onset of its best profile (s, recording clock)."""
    tms = [tms] if isinstance(tms, dict) else list(tms)
    chans: tuple[str, ...] | None = tuple(c for c in pf.DETECT_CHANNELS if any(s.channel == c for s in tms[0]["series"]))
    chans = chans or None  # no pose: every channel
    hits = [pf.scan(tm, channels=chans) for tm in tms]
    qp: dict[int, float] = {}
    src: dict[int, int] = {}
    for i, hp in enumerate(hits):
        for k, z in hp.z.items():
            if k not in qp or _q_from_z(z) > qp[k]:
                qp[k], src[k] = _q_from_z(z), i
    zb = pf.body_rival(body, t_touch, channels=chans) if body is not None else float("nan")
    qb = _q_from_z(zb) if np.isfinite(zb) else 0.0
    order = sorted(qp, key=lambda k: -qp[k])
    leg = order[0]
    rival = max([qp[k] for k in order[1:]] + [qb])
    significant = bool(qp[leg] - rival >= MARGIN_Q)
    tm, hp = tms[src[leg]], hits[src[leg]]
    t0p = hp.box[leg][0]
    lo = max(t0p - ONSET_WIN_S[0], t_touch + pf.START_S[0])
    prof = profile_scan(tm, leg, (lo, t0p + ONSET_WIN_S[1]))
    return {"z_pose": {str(k): hits[src[k]].z[k] for k in qp}, "q_pose": {str(k): v for k, v in qp.items()},
            "elem_n_per_pad": {str(k): tms[src[k]].get("elem_n", pf.ELEM_N) for k in qp},
            "z_pose_per_set": [{str(k): v for k, v in h.z.items()} for h in hits],
            "z_body": zb, "q_body": qb, "box_pose_s": {str(k): list(hits[src[k]].box[k]) for k in qp},
            "order": order, "leg": leg, "margin_q": qp[leg] - rival, "significant": significant,
            "onset_s": prof["t0"], "profile": f"{prof['shape']} {1e3 * prof['length_s']:.0f} ms",
            "profile_q": prof["q"], "profile_length_s": prof["length_s"], "force_n": prof["force_n"],
            "template_set": src[leg],
            "onset_kind": f"effect, the start of the pad scan's ground-tangent force profile at pad {leg}"}


#: Whether ``refine`` acts (decide.decide calls it on every unexplained verdict). Shipped **off**: it did
#: not hold out - held-out seed 226 rec_001 (a 1015 N half-sine at pad 4, no stroke flagged) took pad 2,
#: and the library's generate(9, 1) rec_006 (one-leg Stribeck friction at leg 3, strokes [3, 2, 1, 4])
#: became [1, 3, 2, 4] (docs/diagnose.md, "Late pad-local forces, session 15"). Off, a diagnosis is
#: unchanged (refine returns at once: no template, no leg, no onset).
ENABLED = False


def refine(d: Any) -> dict[str, Any] | None:
    """The leg order and onset of an unexplained Diagnoser ``d`` (after decide.decide's verdict, before
    its proposal) from the pad scan's per-pad evidence (``localise``), when the best pad is significant.
    Not where the pad scan itself made or placed the mismatch (padforce.detect, ``used``: its leg and onset
    stand). Sets ``d.pad_local_`` (the evidence; JSON) and, when significant, ``d.legs_`` (that pad
    first, then the located legs: locate.legs_involved), ``d.onset_`` / ``d.onset_kind_`` (the profile's
    start) and ``d.pad_scan_`` as a detection with that leg and box, for the proposal (padforce.propose_pad)
    and so that latebody.revise does not re-read the mismatch as a body force's."""
    from mars_lander_sim.diagnose.locate import legs_involved

    d.pad_local_ = None
    ps = getattr(d, "pad_scan_", None) or {}
    if not ENABLED or ps.get("used") or getattr(d, "alignment_", None) is None:
        return None
    if "pose" not in d.residuals_before_:
        return None  # the pose carries the leg (module doc): a flight recording has none
    tms = [ps["tm"] if ps.get("tm") is not None and n == pf.ELEM_N else pf.templates(d, n) for n in TEMPLATE_N]
    t_td = float(d.alignment_.t_touch_rec)
    loc = localise(tms, getattr(d, "force_templates_", None), t_td)
    tm = tms[loc["template_set"]]
    before = legs_involved(d.mismatches_)
    loc.update({"legs_located": before, "onset_located_s": d.onset_, "taken": False, "margin_threshold": MARGIN_Q})
    d.pad_local_ = loc
    if not loc["significant"]:
        loc["why"] = (f"pad {loc['leg']} beats the next pad or the body's box by {loc['margin_q']:.1f} "
                      f"(2 ln LR) < {MARGIN_Q:g}: the located legs and onset stand")
        return loc
    leg = int(loc["leg"])
    if before and leg not in before:  # the strokes' window score names other legs: two detectors disagree
        loc["why"] = (f"pad {leg} is not among the legs whose strokes mismatch ({before}): the located legs "
                      "and onset stand")
        return loc
    d.legs_ = [leg] + [k for k in before if k != leg]
    d.onset_ = float(loc["onset_s"])
    d.onset_kind_ = loc["onset_kind"]
    t0, L = float(loc["onset_s"]), float(loc["profile_length_s"])
    d.pad_scan_ = {**ps, "tm": tm, "detected": True, "leg": leg, "box_s": [t0, t0 + L], "used": True,
                   "source": "padlocal"}
    loc["taken"] = True
    return loc
