"""Session 15 (pad15): the leg and onset of an unexplained mismatch from the pad scan's per-pad evidence
(issue 16; docs/diagnose.md, "Late pad-local forces, session 15 (pad15)").

Fast tests on synthetic templates whose answer is known by construction (test_diagnose_snag10's
``_synthetic``: white noise plus an injected box of ground-tangent force at one pad), and of the
session's development effects (test/outside_dev_effects15.py): they act at their own pad only, from
t_l after that pad's own contact, along the ground, and the pressing variant only while it presses.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import outside_dev_effects15 as dev15
from mars_lander_sim.core.extensions.plugins import SimContext
from mars_lander_sim.diagnose import padlocal as PL
from mars_lander_sim.diagnose.detect import _z_equivalent
from mars_lander_sim.diagnose.locate import SignalMismatch
from test_diagnose_snag10 import _synthetic


def test_q_from_z_inverts_the_normal_equivalent_of_a_chi2_with_two_degrees_of_freedom() -> None:
    for q in (0.5, 9.21, 150.0, 3000.0):
        assert PL._q_from_z(float(_z_equivalent(np.array([q]), 2)[0])) == pytest.approx(q, rel=1e-6)


def test_profile_scan_finds_the_injected_pad_box_start_and_force() -> None:
    tm = _synthetic(np.random.default_rng(7), (3, 0.213, 0.08, (40.0, -25.0)))
    t_inj = tm["t_touch"] + 0.213
    best = PL.profile_scan(tm, 3, (t_inj - 0.06, t_inj + 0.04))
    assert abs(best["t0"] - t_inj) <= 0.004
    assert best["length_s"] == pytest.approx(0.08)
    assert best["force_n"][0] == pytest.approx(40.0, rel=0.25) and best["force_n"][1] == pytest.approx(-25.0, rel=0.3)


def test_localise_gives_the_pad_when_significant_and_not_on_noise() -> None:
    tm = _synthetic(np.random.default_rng(7), (2, 0.15, 0.1, (60.0, 30.0)))
    loc = PL.localise(tm, None, tm["t_touch"])
    assert loc["leg"] == 2 and loc["order"][0] == 2 and loc["significant"]
    assert abs(loc["onset_s"] - (tm["t_touch"] + 0.15)) <= 0.004
    for seed in range(3):
        noise = _synthetic(np.random.default_rng(seed), None)
        assert not PL.localise(noise, None, noise["t_touch"])["significant"]


def _diag(tm: dict, legs: list[int], used: bool = False) -> SimpleNamespace:
    ms = [SignalMismatch("stroke", f"stroke_{k}_1", tm["t_touch"] + 0.1, tm["t_touch"] + 0.3, 20.0 - k, 2.0, k) for k in legs]
    return SimpleNamespace(pad_scan_={"tm": tm, "used": used}, alignment_=SimpleNamespace(t_touch_rec=tm["t_touch"]),
                           residuals_before_={"pose": None}, mismatches_=ms, onset_=tm["t_touch"] + 0.05,
                           onset_kind_="effect, located from the residual", force_templates_=None)


def test_refine_puts_the_pad_first_and_takes_its_onset_only_when_significant(monkeypatch: pytest.MonkeyPatch) -> None:
    tm = _synthetic(np.random.default_rng(7), (4, 0.15, 0.1, (60.0, 30.0)))
    cur = {"tm": tm}
    monkeypatch.setattr(PL.pf, "templates", lambda d, elem_n=300.0: cur["tm"])  # the second force's set: the same
    d = _diag(tm, [1, 2, 4])
    assert PL.refine(d) is None and not hasattr(d, "legs_")                 # shipped off: nothing changes
    monkeypatch.setattr(PL, "ENABLED", True)
    loc = PL.refine(d)
    assert loc is not None and loc["taken"] and d.legs_ == [4, 1, 2]
    assert abs(d.onset_ - (tm["t_touch"] + 0.15)) <= 0.004 and "pad 4" in d.onset_kind_
    assert d.pad_scan_["leg"] == 4 and d.pad_scan_["detected"]             # the proposal's pad law (propose_pad)
    d = _diag(tm, [1, 2])                                                   # the strokes name other legs
    loc = PL.refine(d)
    assert loc is not None and loc["significant"] and not loc["taken"] and not hasattr(d, "legs_")
    d = _diag(tm, [])                                                       # no stroke flagged: the pad fills the gap
    assert PL.refine(d)["taken"] and d.legs_ == [4]
    noise = _synthetic(np.random.default_rng(1), None)
    cur["tm"] = noise
    d = _diag(noise, [1, 2])
    loc = PL.refine(d)
    assert loc is not None and not loc["taken"] and not hasattr(d, "legs_")
    assert d.onset_ == noise["t_touch"] + 0.05                               # the located onset stands
    d = _diag(tm, [1], used=True)                                           # the pad scan's own answer stands
    assert PL.refine(d) is None and not hasattr(d, "legs_")


def _state(fn: float) -> dict:
    pad = np.zeros((2, 4, 3))
    pad[..., 2] = fn
    return {"pad_force": pad}


@pytest.mark.parametrize("cls", dev15.NEW15)
def test_session15_effects_act_at_their_pad_after_its_own_contact_along_the_ground(cls) -> None:
    ctx = SimContext(g=3.71, mass=876.0, normal=np.array([0.0, 0.0, 1.0]), n_samples=2)
    th = np.vstack([cls.draw(np.random.default_rng(3)), [p.null for p in cls.params]])
    names = [p.name for p in cls.params]
    th[0, names.index("t_l")], th[0, names.index("T")], th[0, names.index("leg")] = 0.05, 0.08, 2.0
    th[0, names.index("A")] = 500.0
    eff = cls(th, ctx)
    assert np.all(eff.pad_force(0.0, _state(800.0)) == 0)                  # pad 2's contact at t = 0
    assert np.all(eff.pad_force(0.04, _state(800.0)) == 0)                 # before t_l
    F = eff.pad_force(0.09, _state(800.0))                                  # mid-window
    assert np.count_nonzero(np.abs(F[0]).sum(-1)) == 1 and np.linalg.norm(F[0, 1]) == pytest.approx(500.0, rel=0.02)
    assert abs(F[0, 1, 2]) < 1e-9 and np.all(F[1] == 0)                     # ground-tangent; null: none
    assert np.all(eff.pad_force(0.14, _state(800.0)) == 0)                 # after the window
    lifted = eff.pad_force(0.091, _state(10.0))
    assert (np.abs(lifted).sum() == 0) == cls.pressing_only                # only the pressing variant stops
