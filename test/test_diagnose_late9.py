"""Session 9: late pad-local changes, their leg and onset (issue 16; docs/diagnose.md, "Session 9:
late changes, their leg and onset").

Fast tests of the development effects (test/outside_dev_effects9l.py) and of the late pad template
(onset.pad_scan, onset.late_pad) on synthetic residuals whose answer is known by construction.
"""
from __future__ import annotations

import numpy as np
import pytest

import outside_dev_effects9l as dev9
from mars_lander_sim.core.extensions.plugins import SimContext
from mars_lander_sim.diagnose.detect import SignalSeries
from mars_lander_sim.diagnose.onset import PAD_REF_S, PadStep, late_pad, pad_scan


def _ctx(n: int = 2) -> SimContext:
    return SimContext(g=3.71, mass=876.0, normal=np.array([0.0, 0.0, 1.0]), n_samples=n)


def _state(t_contact: float = 0.0, z: float = 0.0) -> dict:
    pad = np.tile([0.0, 0.0, 800.0], (2, 4, 1))
    pos = np.zeros((2, 4, 3))
    pos[..., 2] = z
    return {"pad_force": pad, "pad_pos": pos, "t_contact": np.full(2, t_contact)}


def test_session9_effects_are_absent_at_null_and_act_on_their_pad_only() -> None:
    ctx = _ctx()
    drop = dev9.PadBearingDrop(np.array([[0.4, 0.2, 3.0], [0.0, 0.2, 3.0]]), ctx)
    assert np.all(drop.pad_force(0.0, _state()) == 0)                      # lands at t = 0
    assert np.all(drop.pad_force(0.15, _state()) == 0)                     # before t_l
    dF = drop.pad_force(0.25, _state())                                    # 50 ms after t_l: fully on
    assert dF[0, 2, 2] == pytest.approx(-320.0) and np.count_nonzero(dF) == 1
    pan = dev9.PadHardPan(np.array([[4e6, 0.006, 2.0], [0.0, 0.006, 2.0]]), ctx)
    assert np.all(pan.pad_force(0.0, _state(z=0.0)) == 0)                  # first contact at z = 0
    assert np.all(pan.pad_force(0.1, _state(z=-0.005)) == 0)               # 5 mm deep: above the layer
    dF = pan.pad_force(0.2, _state(z=-0.008))                              # 8 mm: 2 mm into the layer
    assert dF[0, 1, 2] == pytest.approx(8000.0) and np.count_nonzero(dF) == 1
    creep = dev9.PadCreepLoss(np.array([[0.5, 0.1, 0.2, 1.0], [0.0, 0.1, 0.0, 1.0]]), ctx)
    assert np.all(creep.pad_force(0.0, _state()) == 0)
    dF = creep.pad_force(0.2, _state())                                    # half way through T_c
    assert dF[0, 0, 2] == pytest.approx(-200.0) and np.count_nonzero(dF) == 1
    assert np.all(np.isfinite(creep.pad_force(0.3, _state())))             # T_c = 0 at null: no NaN


def test_pad_step_template_scales_with_the_pads_own_load_and_the_rival_is_on_the_body() -> None:
    rows = np.array([[0.1, 2.0, 0.2, 0.0], [0.1, 0.0, 200.0, 1.0]])
    term = PadStep(rows, _ctx())
    s = _state()
    s["pad_force"][:, 1, 2] = 500.0
    assert np.all(term.pad_force(0.05, s) == 0)
    F = term.pad_force(0.2, s)
    assert F[0, 1, 2] == pytest.approx(100.0) and np.count_nonzero(F) == 1   # 0.2 x 500 N, pad 2 only
    Fb, Mb = term.body_wrench(0.2, s)
    assert Fb[1, 0] == pytest.approx(200.0) and np.count_nonzero(Fb) == 1 and np.all(Mb == 0)


#: directions of the synthetic templates in (x, theta_x, h_m): a pad's response tilts the body
#: towards it and lowers it; the body's horizontal force moves it without tilt or sinkage
_DIRS = {1: (1.0, 0.0, 1.0), 2: (0.0, 1.0, 1.0), 3: (-1.0, 0.0, 1.0), 4: (0.0, -1.0, 1.0),
         "x": (1.0, 0.0, 0.0), "y": (0.0, 0.2, 0.0)}


def _tm(r: np.ndarray, t: np.ndarray) -> dict:
    """A synthetic template set: each kind's step response (1 - exp(-tau / 30 ms))_+ along _DIRS."""
    refs = np.array(PAD_REF_S)
    H = {}
    for kd, a in _DIRS.items():
        for j, tr in enumerate(refs):
            shape = np.where(t >= tr, 1.0 - np.exp(-np.clip(t - tr, 0.0, None) / 0.03), 0.0)
            H[(kd, j)] = {"pose": shape[:, None] * np.asarray(a)[None, :]}
    names = ("x", "theta_x", "h_m")
    ser = [SignalSeries("pose", n, t, r[:, i], np.ones(t.size), np.zeros((t.size, 1))) for i, n in enumerate(names)]
    return {"series": ser, "H": H, "refs": refs, "times": {"pose": t}, "names": {"pose": names}}


def test_late_pad_finds_the_pad_and_its_onset_in_a_synthetic_residual() -> None:
    """A residual that *is* pad 3's response to a step from 412 ms (2 noise sd at full size, rising
    with 30 ms) plus white noise: the late pad template names pad 3 and a change point within 5 ms
    (|Z| ~ 50; at half that size the rise is located ~10 ms early: the timing of a slow rise is what
    limits it); pure noise reads no more than ~4 sigma."""
    rng = np.random.default_rng(9)
    t = np.arange(0.0, 1.0, 1e-3)
    tau = np.clip(t - 0.412, 0.0, None)
    signal = 2.0 * np.where(t >= 0.412, 1.0 - np.exp(-tau / 0.03), 0.0)[:, None] * np.asarray(_DIRS[3])[None, :]
    r = signal + rng.normal(size=(t.size, 3))
    out = late_pad(_tm(r, t), t_alarm=0.45, t_touch=0.0)
    assert out["leg"] == 3 and out["kind"] == 3 and abs(out["t0"] - 0.412) <= 0.005, out
    noise = pad_scan(_tm(rng.normal(size=(t.size, 3)), t), 0.3, 0.5, 0.004, window=(0.25, 0.8))
    assert max(float(z.max()) for z in noise["z"].values()) < 4.5
    body = 0.5 * np.where(t >= 0.412, 1.0 - np.exp(-tau / 0.03), 0.0)[:, None] * np.asarray(_DIRS["x"])[None, :]
    out = late_pad(_tm(body + rng.normal(size=(t.size, 3)), t), t_alarm=0.45, t_touch=0.0)
    assert out["leg"] is None and out["z_leg"]["xy"] > max(out["z_leg"][str(k)] for k in (1, 2, 3, 4))  # a push: no leg
