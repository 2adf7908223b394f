"""Session 8's development effects outside the library (test/outside_dev_effects8.py): changes that
start well after touchdown, detected by the late-shape rule of the box scan (detect.scan_flags).

The fast test checks the effects act where and when they say; the slow one runs the detection stage
(``Diagnoser._locate_only``) on ``generate(4, 80, effects=NEW8)``: the clean rec_000 stays ``none``,
the late pad settle of rec_003 (pose x 1.2 mm off from 202 ms; its box/step |Z| 5 under the own
slow-error prior, its ramp 34 under the single threshold 49, missed before session 8) is detected
on the pose by its ramp; its onset within 10 ms is a strict xfail with the measured reason.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import outside_dev_effects8 as dev8
from mars_lander_sim.core.extensions.plugins import SimContext
from diagnose_locate import locate


def _ctx(n: int = 2) -> SimContext:
    return SimContext(g=3.71, mass=876.0, normal=np.array([0.0, 0.0, 1.0]), n_samples=n)


def test_session8_effects_are_absent_at_null_and_start_late() -> None:
    ctx = _ctx()
    pad = np.tile([300.0, 0.0, 800.0], (2, 4, 1))
    s = {"pad_force": pad, "t_contact": np.zeros(2)}
    shear = dev8.LateSoilShear(np.array([[0.25, 0.2, 0.0, 3.0], [0.0, 0.2, 0.0, 3.0]]), ctx)
    assert np.all(shear.pad_force(0.19, s) == 0)                          # before t_s
    dF = shear.pad_force(0.23, s)                                          # ramp complete (20 ms)
    assert dF[0, 2] == pytest.approx([200.0, 0.0, 0.0]) and np.count_nonzero(dF) == 1
    push = dev8.LateBodyPush(np.array([[300.0, 0.1, np.pi / 2], [0.0, 0.1, 0.0]]), ctx)
    assert np.all(push.body_wrench(0.09, s)[0] == 0)
    F, M = push.body_wrench(0.11, s)                                       # half way up the ramp
    assert F[0] == pytest.approx([0.0, 150.0, 0.0], abs=1e-9) and np.all(F[1] == 0) and np.all(M == 0)
    settle = dev8.LatePadSettle(np.array([[0.5, 0.3, 2.0], [0.0, 0.3, 2.0]]), ctx)
    assert np.all(settle.pad_force(0.29, s) == 0)
    dF = settle.pad_force(0.35, s)                                         # ramp complete (40 ms)
    assert dF[0, 1] == pytest.approx([0.0, 0.0, -400.0]) and np.count_nonzero(dF) == 1
    before = {"pad_force": pad, "t_contact": np.full(2, np.inf)}          # no contact yet: nothing
    assert np.all(settle.pad_force(1.0, before) == 0) and np.all(push.body_wrench(1.0, before)[0] == 0)


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from mars_lander_sim.diagnose.corpus import generate

    out = tmp_path_factory.mktemp("out8") / "c80"
    generate(4, 80, out, effects=list(dev8.NEW8))
    return out


_locate = locate


@pytest.mark.slow
def test_a_late_pad_settle_is_detected_on_the_pose_and_the_clean_recording_is_not(corpus: Path) -> None:
    d0, k0 = _locate(corpus, 0)
    assert k0["effect"] is None and d0.verdict_ == "none"
    d, key = _locate(corpus, 3)
    assert key["effect"] == "late_pad_settle"
    assert d.verdict_ == "located", [m.as_dict(0.0) for m in d.weak_mismatches_]
    late = [m for m in d.mismatches_ if m.scan_late_t is not None]
    assert late and {m.channel for m in late} == {"pose"}, [(m.channel, m.signal, m.scan_late_t) for m in d.mismatches_]


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="session 8: the located onset of a slow late creep on the pose is "
                   "117 ms early on rec_003 (the change point on pose x up to its ramp's start + 50 ms, "
                   "where the creep is still under one noise floor); the accelerometer, which would place "
                   "it, sees 0.45 m/s^2 at most")
def test_the_late_pad_settles_onset_is_located_within_10_ms(corpus: Path) -> None:
    d, key = _locate(corpus, 3)
    assert d.onset_ is not None and abs(d.onset_ - key["onset_recording_s"]) <= 0.010
