"""Session 12 (issue 16, late12): a late body force behind a leg's alarm (diagnose/latebody.py).

Fast tests on synthetic accelerometer residuals and on the revision's checks (no simulation). No slow
test: no development recording was found where the revision moved the onset (docs/diagnose.md, "Late body
forces, session 12 (late12)": measured figures and why).
"""
from __future__ import annotations

import json
from types import SimpleNamespace as NS
from typing import Any

import numpy as np
import pytest

from mars_lander_sim.diagnose import latebody as lb
from mars_lander_sim.diagnose.detect import SignalSeries

DT = 0.001
SIG = 0.3  # the rig accelerometer's noise, m/s^2


def _acc(rng: np.random.Generator, shape: np.ndarray | None = None, u: np.ndarray | None = None,
         t_end: float = 0.7) -> list[SignalSeries]:
    """Three accelerometer axes of white noise (SIG) on 0..t_end s, plus shape(t) u (m/s^2)."""
    t = np.arange(0.0, t_end, DT)
    out = []
    for a in range(3):
        r = rng.normal(0.0, SIG, t.size)
        if shape is not None and u is not None:
            r = r + shape * u[a]
        out.append(SignalSeries("accel", f"f_{'xyz'[a]}", t, r, np.full(t.size, SIG ** 2), np.zeros((t.size, 2))))
    return out


def test_late_scan_places_a_ramp_at_its_start_not_inside_it() -> None:
    """A force ramping up over 100 ms (to 1.2 m/s^2) and released: the box of constant specific force sits
    inside the ramp (its start 20-60 ms late); the step-and-ramp change point puts the start within 10 ms
    in most draws."""
    errs_box, errs = [], []
    for seed in range(8):
        rng = np.random.default_rng(40 + seed)
        t = np.arange(0.0, 0.7, DT)
        ts = rng.uniform(0.15, 0.4)
        shape = np.clip((t - ts) / 0.1, 0.0, 1.0) * (t < ts + 0.1) * 1.2
        psi = rng.uniform(0, 2 * np.pi)
        ls = lb.late_scan(_acc(rng, shape, np.array([np.cos(psi), np.sin(psi), 0.0])), 0.05)
        assert ls is not None and ls["z"] > lb.LATE_Z
        errs_box.append(ls["t_box_s"] - ts)
        errs.append(ls["t0_s"] - ts)
    errs_box, errs = np.abs(errs_box), np.abs(errs)
    assert np.median(errs_box) > 0.015, errs_box          # the box alone: late
    assert (errs <= 0.010).sum() >= 6, errs                # the change point: the ramp's start


def test_late_scan_places_a_decaying_thrust_pulse() -> None:
    """A thrust blip (3 ms rise, 20 ms decay, 2 m/s^2 peak, mostly vertical) from 0.2 s: within 5 ms."""
    rng = np.random.default_rng(7)
    t = np.arange(0.0, 0.7, DT)
    tau = t - 0.2
    shape = np.where(tau < 0.003, np.clip(tau / 0.003, 0, 1), np.exp(-(tau - 0.003) / 0.02)) * (tau >= 0) * (tau < 0.08) * 2.0
    ls = lb.late_scan(_acc(rng, shape, np.array([0.05, 0.0, 1.0]) / np.hypot(0.05, 1.0)), 0.05)
    assert ls is not None and abs(ls["t0_s"] - 0.2) <= 0.005 and ls["z"] > 2 * lb.LATE_Z


def test_late_scan_on_white_noise_stays_below_its_threshold() -> None:
    """No force: the largest late box of 20 white-noise records stays below LATE_Z (the white-noise part of
    the floor; the recorded clean floor is measured in docs/diagnose.md)."""
    zs = [lb.late_scan(_acc(np.random.default_rng(200 + k)), 0.05)["z"] for k in range(20)]
    assert max(zs) < lb.LATE_Z, zs


def _d(onset: float = 0.05, pad: Any = None, cp: Any = None, bic: float = 1e4) -> NS:
    return NS(onset_=onset, onset_kind_="effect, located from the residual", alignment_=NS(t_touch_rec=0.05),
              pad_scan_=pad, onset_pad_=None, onset_changepoint_=cp or {"signals": ["strokes.stroke_2_1"]},
              n_resid_=1000, ranking_=[{"name": "strut_friction_leg2", "bic": bic}])


def _fit(share: float = 0.8, s_ss: float = 1100.0) -> dict[str, Any]:
    return {"status": "proposed", "share_out_of_sample": share, "terms": [1], "_z": np.full(1000, 1.5),
            "per_channel": {"strokes": {"ss_nominal": 3000.0, "ss_held_out_fit": s_ss, "n": 1000}}}


@pytest.fixture
def late_acc(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(11)
    t = np.arange(0.0, 0.7, DT)
    shape = ((t >= 0.3) & (t < 0.36)) * 1.5
    acc = _acc(rng, shape, np.array([1.0, 0.0, 0.0]))
    monkeypatch.setattr(lb, "accel_series", lambda d: acc)
    import mars_lander_sim.diagnose.acceptance as acc_mod
    monkeypatch.setattr(acc_mod, "worse_signals", lambda d, z: [])


def test_revise_moves_the_onset_only_when_every_check_holds(monkeypatch: pytest.MonkeyPatch, late_acc: None) -> None:
    d = _d()
    out = lb.revise(d, lambda d, box, keep_z=False: _fit())
    assert out["accepted"] and abs(d.onset_ - 0.3) <= 0.005 and d.onset_kind_ == lb.ONSET_KIND
    assert out["onset_before_s"] == 0.05
    json.dumps(lb.public(out), allow_nan=False, default=float)
    for fit, kw, failed in ((_fit(share=0.4), {}, "share"), (_fit(s_ss=2500.0), {}, "strokes_held_out"),
                            (_fit(), {"bic": 100.0}, "beats_best_candidate")):
        d = _d(**kw)
        out = lb.revise(d, lambda d, box, keep_z=False, f=fit: dict(f))
        assert not out["accepted"] and d.onset_ == 0.05 and not out["tries"][0]["checks"][failed], (failed, out)
    import mars_lander_sim.diagnose.acceptance as acc_mod
    monkeypatch.setattr(acc_mod, "worse_signals", lambda d, z: [{"signal": "stroke_1_1"}])
    d = _d()
    assert not lb.revise(d, lambda d, box, keep_z=False: _fit())["accepted"] and d.onset_ == 0.05


def test_revise_is_not_looked_for_at_a_pad_or_with_the_accelerometer_box(monkeypatch: pytest.MonkeyPatch,
                                                                        late_acc: None) -> None:
    def fit(d: Any, box: Any, keep_z: bool = False) -> dict[str, Any]:
        return _fit()
    for d in (_d(pad={"used": True, "leg": 3}), _d(cp={"signals": ["pose.x"], "accel_box_s": 0.31})):
        assert not lb.revise(d, fit)["accepted"] and d.onset_ == 0.05
    d = _d()
    d.onset_pad_ = {"leg": 2}
    assert not lb.revise(d, fit)["accepted"]


def test_late_effects_are_absent_at_null_and_start_late() -> None:
    import outside_dev_effects12 as dev

    from mars_lander_sim.core.extensions.plugins import SimContext

    ctx = SimContext(g=3.71, mass=876.0, normal=np.array([0.0, 0.0, 1.0]), n_samples=2)
    s = {"pad_force": np.tile([0.0, 0.0, 500.0], (2, 4, 1)), "quat": np.tile([0.0, 0.0, 0.0, 1.0], (2, 1))}
    for cls in dev.NEW12:
        th = np.stack([cls.draw(np.random.default_rng(3)), np.zeros(len(cls.params))])
        th[1, 1:] = th[0, 1:]
        eff = cls(th, ctx)
        ts = np.arange(0.0, 0.8, DT)
        F = np.array([eff.body_wrench(t, s)[0] for t in ts])                  # (T, 2, 3)
        mag = np.linalg.norm(F[:, 0], axis=1)
        assert not F[:, 1].any()                                               # null: nothing
        t_on = ts[np.argmax(mag > 0.05 * mag.max())]
        assert t_on >= th[0, 1] - 1e-9 and t_on <= th[0, 1] + 0.02, (cls.name, t_on, th[0, 1])
        assert eff.onset(0) == pytest.approx(t_on)


def test_revise_on_a_body_level_mismatch_keeps_an_earlier_onset_and_its_kind(late_acc: None) -> None:
    """Body-level (no stroke first): the scan's start only moves the onset earlier; when the located
    onset is already earlier, the number and its kind both stay (the kind names the number's source)."""
    d = _d(onset=0.2, cp={"signals": ["pose.x"]})
    out = lb.revise(d, lambda d, box, keep_z=False: _fit())
    assert out["accepted"] and d.onset_ == 0.2 and d.onset_kind_ == "effect, located from the residual"
    d = _d(onset=0.5, cp={"signals": ["pose.x"]})
    assert lb.revise(d, lambda d, box, keep_z=False: _fit())["accepted"]
    assert abs(d.onset_ - 0.3) <= 0.005 and d.onset_kind_ == lb.ONSET_KIND
