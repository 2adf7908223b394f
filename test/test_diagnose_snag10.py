"""Session 10: a late ground-tangent force at one footpad (issue 16; docs/diagnose.md, "Session 10:
late pad-local forces").

Fast tests of the pad scan (padforce.py) on synthetic residuals whose answer is known by
construction: the template term acts only at its pad, while it presses, along the ground's tangent;
the scan finds an injected box's pad and start and leaves pure noise below its threshold; the
detector does nothing where another detector's mismatch is corroborated.
"""
from __future__ import annotations

import numpy as np
import pytest

import outside_dev_effects10 as dev10
from mars_lander_sim.core.extensions.plugins import SimContext
from mars_lander_sim.diagnose import padforce as P
from mars_lander_sim.diagnose.detect import SignalSeries
from mars_lander_sim.diagnose.locate import SignalMismatch


def _ctx(normal: np.ndarray, n: int = 2) -> SimContext:
    return SimContext(g=3.71, mass=876.0, normal=normal, n_samples=n)


def _state(fn: float) -> dict:
    pad = np.zeros((2, 4, 3))
    pad[..., 2] = fn
    return {"pad_force": pad}


def test_pad_tangent_box_acts_at_its_pad_while_it_presses_along_the_ground() -> None:
    n = np.array([np.sin(0.14), 0.0, np.cos(0.14)])        # an 8 deg slope about world y
    rows = np.array([[0.10, 3.0, 300.0, 1.0], [0.10, 2.0, 300.0, 2.0]])
    term = P.PadTangentBox(rows, _ctx(n))
    assert np.all(term.pad_force(0.09, _state(800.0)) == 0)                  # before the box
    assert np.all(term.pad_force(0.10 + P.ELEM_S, _state(800.0)) == 0)       # after it
    F = term.pad_force(0.11, _state(800.0 / n[2]))                          # inside, pressing
    assert np.count_nonzero(np.abs(F).sum(-1)) == 2
    assert np.linalg.norm(F[0, 2]) == pytest.approx(300.0) and F[0, 2] @ n == pytest.approx(0.0, abs=1e-9)
    assert np.linalg.norm(F[1, 1]) == pytest.approx(300.0) and F[1, 1] @ n == pytest.approx(0.0, abs=1e-9)
    assert F[0, 2] @ F[1, 1] == pytest.approx(0.0, abs=1e-6)                 # e_1 and e_2 are orthogonal
    assert np.all(term.pad_force(0.11, _state(10.0)) == 0)                   # a pad in the air: nothing


def _eff_state(fn: float, t: float) -> dict:
    pad = np.zeros((2, 4, 3))
    pad[..., 2] = fn
    vel = np.zeros((2, 4, 3))
    vel[..., 0] = 0.3
    vel[..., 2] = -0.1
    return {"pad_force": pad, "pad_vel": vel, "t": t}


@pytest.mark.parametrize("cls", dev10.SNAG10)
def test_session10_effects_act_late_at_their_pad_while_it_presses_and_not_at_null(cls) -> None:
    ctx = _ctx(np.array([0.0, 0.0, 1.0]))
    th = np.vstack([cls.draw(np.random.default_rng(3)), [p.null for p in cls.params]])
    names = [p.name for p in cls.params]
    th[0, names.index("t_s")], th[0, names.index("T")], th[0, names.index("leg")] = 0.1, 0.08, 3.0
    eff = cls(th, ctx)
    assert np.all(eff.pad_force(0.0, _eff_state(800.0, 0.0)) == 0)          # touchdown at t = 0
    assert np.all(eff.pad_force(0.05, _eff_state(800.0, 0.05)) == 0)        # before t_s
    F = eff.pad_force(0.14, _eff_state(800.0, 0.14))                         # mid-window
    assert np.all(np.isfinite(F))
    assert np.count_nonzero(np.abs(F[0]).sum(-1)) == 1 and np.abs(F[0, 2]).sum() > 0   # pad 3 only
    assert abs(F[0, 2, 2]) < 1e-9                                            # ground-tangent
    assert np.all(F[1] == 0)                                                 # null: no effect
    assert np.all(eff.pad_force(0.15, _eff_state(10.0, 0.15)) == 0)          # pad not pressing
    assert np.all(eff.pad_force(0.25, _eff_state(800.0, 0.25)) == 0)         # after the window


def _synthetic(rng: np.random.Generator, inject: tuple[int, float, float, tuple[float, float]] | None):
    """A template set on two synthetic signals (1 kHz) whose pad responses differ by construction,
    and a residual of white noise (+ the injected box: leg, start s after touchdown, length s, force)."""
    t_td = 10.0
    t = t_td - 0.05 + np.arange(0.0, 0.8, 1e-3)
    refs = t_td + np.array(P.REF_S)
    # response of an element starting at 0 (per newton): pad k's own smooth shape per signal and axis
    def resp(leg: int, dr: int, tau: np.ndarray) -> np.ndarray:
        w = 2 * np.pi * (3.0 + 2.0 * leg + 1.3 * dr)
        on = tau >= 0
        return np.where(on, 1e-3 * np.sin(w * np.clip(tau, 0, None) + leg) * (1 - np.exp(-np.clip(tau, 0, None) / 0.01)), 0.0)
    H = {}
    for j, tr in enumerate(refs):
        for leg in (1, 2, 3, 4):
            for dr in (1, 2):
                a = resp(leg, dr, t - tr) - resp(leg, dr, t - tr - P.ELEM_S)
                b = resp(leg, 3 - dr, t - tr) * 0.5 - resp(leg, 3 - dr, t - tr - P.ELEM_S) * 0.5
                H[(leg, dr, j)] = {"a": a[:, None], "b": b[:, None]}
    sd = 0.02
    r = rng.normal(0.0, sd, size=(t.size, 2))
    if inject is not None:
        leg, a0, L, F = inject
        k = np.arange(int(round(L / P.ELEM_S)))
        for dr, f in ((1, F[0]), (2, F[1])):
            for kk in k:
                ts = t_td + a0 + kk * P.ELEM_S
                j = max(0, int(np.searchsorted(refs, ts, side="right")) - 1)
                h = np.column_stack([H[(leg, dr, j)]["a"][:, 0], H[(leg, dr, j)]["b"][:, 0]])
                r += f * np.column_stack([np.interp(t - (ts - refs[j]), t, h[:, c], left=0.0) for c in (0, 1)])
    ser = [SignalSeries(s, s, t, r[:, c], np.full(t.size, sd ** 2), np.zeros((t.size, 1)))
           for c, s in enumerate(("a", "b"))]
    return {"H": H, "refs": refs, "series": ser, "times": {"a": t, "b": t}, "names": {"a": ("a",), "b": ("b",)},
            "t_touch": t_td}


def test_scan_finds_the_injected_pad_and_start_and_noise_stays_low() -> None:
    rng = np.random.default_rng(7)
    tm = _synthetic(rng, (3, 0.213, 0.08, (40.0, -25.0)))
    hit = P.scan(tm)
    assert hit.leg == 3
    assert abs(hit.t0 - (tm["t_touch"] + 0.213)) <= 0.004
    assert hit.z[3] > max(hit.z[k] for k in (1, 2, 4))
    assert hit.force[3][0] == pytest.approx(40.0, rel=0.25) and hit.force[3][1] == pytest.approx(-25.0, rel=0.25)
    zs = [P.scan(_synthetic(np.random.default_rng(s), None)).z_max for s in range(3)]
    assert max(zs) < 6.0                                                      # white noise: a chi^2_2 maximum


def test_pad_law_reproduces_an_injected_box_out_of_sample_and_not_noise() -> None:
    tm = _synthetic(np.random.default_rng(11), (2, 0.15, 0.1, (60.0, 30.0)))
    box = (tm["t_touch"] + 0.15, tm["t_touch"] + 0.25)
    law = P.pad_law(tm, 2, box)
    assert law["share"] is not None and law["share"] > 0.8                  # each channel predicted from the other
    assert law["force_n"][0] == pytest.approx(60.0, rel=0.2) and law["force_n"][1] == pytest.approx(30.0, rel=0.2)
    wrong = P.pad_law(tm, 4, box)                                             # another pad's law does not transfer
    assert wrong["share"] is None or wrong["share"] < law["share"] - 0.3
    noise = P.pad_law(_synthetic(np.random.default_rng(12), None), 2, box)
    assert noise["share"] is None                                            # excess within the noise's spread


class _D:
    """A Diagnoser stand-in: the pad scan must not simulate where another mismatch is corroborated."""

    threshold = 7.0
    force_scan_ = {"z": 1.0}

    def _run(self, *a, **k):  # pragma: no cover - reaching it fails the test
        raise AssertionError("the pad scan simulated although the mismatch was corroborated")


def _m(sig: str, source: str = "window") -> SignalMismatch:
    return SignalMismatch(channel="pose", signal=sig, onset=1.0, end=1.2, peak_score=9.0, rms_over_noise=2.0,
                          leg=None, source=source)


def test_detect_leaves_a_corroborated_mismatch_alone_and_nothing_to_propose() -> None:
    d = _D()
    found = [_m("x"), _m("y")]
    assert P.detect(d, found) is found and d.pad_scan_ is None
    out = P.propose_pad(d)
    assert out["status"] == "no pad-local box detected" and out["share_out_of_sample"] is None
    d2 = _D()
    d2.force_scan_ = {"skipped": "floor calibrated on profile drop_rig, not flight"}
    assert P.detect(d2, []) == [] and d2.pad_scan_ is None                    # no calibrated profile: nothing
