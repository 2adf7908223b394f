"""Session 8's development effects outside the library for naming and proposals
(test/outside_dev_effects8n.py), the state hold-out (diagnose/stateholdout.py) and the new proposal
families (diagnose/propose.py: per-leg stroke-windowed strut forces, the accelerometer's own
sensor-side bases).

The slow test diagnoses recordings of ``generate(n, 80, effects=NEW8N)`` and asserts what issue 16
asks of an outside effect: never a library name; where it is answered ``unexplained``, the right leg
first and the onset within 10 ms; a proposal only when it reproduces >= 50 % out of sample. What
stays open is a strict xfail with its measured reason.
"""
from __future__ import annotations

import numpy as np
import pytest

import outside_dev_effects8n as dev8
from outside_check import check_outside_case
from mars_lander_sim.core.extensions.plugins import SimContext


def _ctx(n: int = 2) -> SimContext:
    return SimContext(g=3.71, mass=876.0, normal=np.array([0.0, 0.0, 1.0]), n_samples=n)


def test_session8n_effects_are_absent_at_null_and_act_where_they_say() -> None:
    ctx = _ctx()
    s = {"stroke": np.full((2, 4, 2), 0.004)}
    bind = dev8.StrutBindPastStroke(np.array([[1500.0, 0.005, 2.0], [0.0, 0.005, 2.0]]), ctx)
    assert np.all(bind.strut_force(0.0, s) == 0)
    F = bind.strut_force(1e-3, {"stroke": s["stroke"] + 0.0005})        # below D_b: nothing
    assert np.all(F == 0)
    F = bind.strut_force(2e-3, {"stroke": s["stroke"] + 0.0025})        # 1.5 mm past D_b, compressing at 2 m/s
    assert F[0, 1] == pytest.approx([1500.0, 1500.0], rel=1e-6) and np.count_nonzero(F) == 2
    bump = dev8.StrutCrushBump(np.array([[2000.0, 0.008, 0.002, 3.0], [0.0, 0.008, 0.002, 3.0]]), ctx)
    bump.strut_force(0.0, s)
    F = bump.strut_force(1e-3, {"stroke": np.full((2, 4, 2), 0.008)})   # at the peak, compressing
    assert F[0, 2] == pytest.approx([2000.0, 2000.0], rel=1e-6) and np.count_nonzero(F) == 2
    F = bump.strut_force(2e-3, {"stroke": np.full((2, 4, 2), 0.016)})   # 4 w past it
    assert F[0, 2, 0] == pytest.approx(2000.0 * np.exp(-8.0), rel=1e-3)
    assert np.all(dev8.StrutCrushBump(np.array([[0.0, 0.008, 0.002, 0.0]] * 2), ctx).strut_force(0.0, s) == 0)
    t = np.arange(0.0, 0.2, 5e-4)
    f = np.column_stack([np.sin(40 * t), 0 * t, 9.0 + 50 * t])
    lag = dev8.AccelDelay(np.array([[0.004], [0.0]]), ctx)
    out = lag.sensor("accel", t, {"f": f}, 0, 0.05)["f"]
    assert np.allclose(out[20:, 2], f[:-8, 2][12:]) and lag.onset(0) == pytest.approx(0.05)
    assert lag.sensor("accel", t, {"f": f}, 1, 0.05)["f"] is f
    tilt = dev8.AccelMisalign(np.array([[0.05, 1.0], [0.0, 1.0]]), ctx)
    g = tilt.sensor("accel", t, {"f": f}, 0, 0.05)["f"]
    assert np.allclose(np.linalg.norm(g, axis=1), np.linalg.norm(f, axis=1))   # a rotation
    assert np.allclose(g[:, 0], np.cos(0.05) * f[:, 0] + np.sin(0.05) * f[:, 2]) and np.allclose(g[:, 1], f[:, 1])


# ------------------------------------------------------------------------------------------ slow
#: recording index of generate(15, 80, effects=NEW8N) -> (kind, reason it stays open or None, the
#: proposal family expected or None: a sensor-side effect must come back as a sensor-side law)
_SLOW_CASES: dict[int, tuple[str, str | None, str | None]] = {
    1: ("strut_bind_past_stroke", None, None),  # a binding from 3.5 mm, strokes 4.4 mm: the rival's starts (session 15)
    2: ("strut_crush_bump", None, None),
    3: ("accel_delay", None, "sensor"),
    4: ("accel_misalign", None, "sensor"),
    6: ("strut_bind_past_stroke", None, None),
}


@pytest.mark.slow
@pytest.mark.timeout(1200)
@pytest.mark.parametrize("k", sorted(_SLOW_CASES), ids=[f"rec{k:03d}_{_SLOW_CASES[k][0]}" for k in sorted(_SLOW_CASES)])
def test_session8n_outside_effect_never_named_right_leg_onset(k: int, tmp_path, request) -> None:
    kind, reason, family = _SLOW_CASES[k]
    d = check_outside_case(k, 80, list(dev8.NEW8N), kind, reason, tmp_path, request)
    sp = d.sparse_ or {}
    if family is not None:
        assert sp.get("status") == "proposed" and sp.get("family") == family, sp.get("status")
