"""Session 9's development effects on the stroke transducers (test/outside_dev_effects9s.py) and the
stroke sensor-side proposal (diagnose/propose.py, propose_stroke_sensor).

The fast test checks that the effects are absent at null and act where they say. The slow test
diagnoses recordings of ``generate(n, 88, effects=NEW9S)`` in full and asserts what issue 16 asks of
an outside effect (never a library name; unexplained, the right leg first, the onset within 10 ms;
a proposal only at >= 50 % out of sample: outside_check.check_outside_case) and of a sensor-side one:
the stroke gain and lag come back as a stroke-sensor law on the right strut, the physical one-strut
seize does not.
"""
from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

import outside_dev_effects9s as dev9
from outside_check import check_outside_case


def _ctx(n: int = 2) -> Any:
    return SimpleNamespace(g=3.71, mass=876.0, normal=np.array([0.0, 0.0, 1.0]), n_samples=n)


def test_session9s_effects_are_absent_at_null_and_act_where_they_say() -> None:
    t = np.arange(0.0, 0.2, 1e-3)
    D = np.outer(np.clip(t - 0.05, 0.0, None), np.arange(1.0, 9.0))   # (T, 8) m, from touchdown at 0.05 s
    raw = {"stroke": D}
    gain = dev9.StrokeGainStrut(np.array([[-0.1, 6.0], [0.0, 6.0]]), _ctx())
    out = gain.sensor("strokes", t, raw, 0, 0.05)["stroke"]
    assert np.allclose(out[:, 5], 0.9 * D[:, 5]) and np.allclose(np.delete(out, 5, 1), np.delete(D, 5, 1))
    assert gain.sensor("strokes", t, raw, 1, 0.05) is raw and gain.sensor("accel", t, raw, 0, 0.05) is raw
    assert dev9.StrokeGainStrut.leg_for(np.array([-0.1, 6.0])) == 3
    lag = dev9.StrokeLagStrut(np.array([[0.004, 3.0]]), _ctx(1))
    y = lag.sensor("strokes", t, raw, 0, 0.05)["stroke"]
    lag_s = 1e-3 / (1.0 - np.exp(-1e-3 / 0.004))  # a ramp's steady lag behind the sample-held input: ~tau + dt / 2
    assert np.allclose(y[120:, 2], D[120:, 2] - 3.0 * lag_s, atol=1e-6)
    assert np.allclose(np.delete(y, 2, 1), np.delete(D, 2, 1))
    step = dev9.StrokeOffsetStep(np.array([[0.0008, 0.06, 1.0]]), _ctx(1))
    s = step.sensor("strokes", t, raw, 0, 0.05)["stroke"]
    assert np.allclose(s[:, 0] - D[:, 0], np.where(t >= 0.11 - 1e-12, 0.0008, 0.0)) and step.onset(0) == pytest.approx(0.11)
    seize = dev9.StrutSeizeOne(np.array([[1500.0, 7.0], [0.0, 7.0]]), _ctx())
    st = {"stroke": np.full((2, 4, 2), 0.004)}
    seize.strut_force(0.0, st)
    F = seize.strut_force(1e-3, {"stroke": st["stroke"] + 0.001})   # compressing at 1 m/s
    assert F[0, 3, 0] == pytest.approx(1500.0, rel=1e-6) and np.count_nonzero(F) == 1
    assert dev9.StrutSeizeOne.leg_for(np.array([1500.0, 7.0])) == 4


# ------------------------------------------------------------------------------------------ slow
#: recording index of generate(10, 88, effects=NEW9S) -> (kind, whether the stroke-sensor law must be
#: the proposal (True) or must not be proposed at all (False))
_SLOW_CASES: dict[int, tuple[str, bool]] = {
    1: ("stroke_gain_strut", True),
    2: ("stroke_lag_strut", True),
    9: ("strut_seize_one", False),
}


@pytest.mark.slow
@pytest.mark.timeout(1200)
@pytest.mark.parametrize("k", sorted(_SLOW_CASES), ids=[f"rec{k:03d}_{_SLOW_CASES[k][0]}" for k in sorted(_SLOW_CASES)])
def test_session9s_stroke_sensor_proposed_on_the_right_strut_and_not_for_physics(k: int, tmp_path: Any, request: Any) -> None:
    kind, sensor = _SLOW_CASES[k]
    d = check_outside_case(k, 88, list(dev9.NEW9S), kind, None, tmp_path, request)
    sp = d.sparse_ or {}
    import yaml
    e = yaml.safe_load((tmp_path / "key.yaml").read_text())["recordings"][k]
    strut = int(e["params"]["strut"])
    if sensor:
        assert sp.get("status") == "proposed" and sp.get("family") == "stroke sensor", sp.get("status")
        assert {t["strut"] for t in sp["terms"]} == {strut}
        cls = {"stroke_gain_strut": "stroke_scale_basis", "stroke_lag_strut": "stroke_lag_basis"}[kind]
        assert [t["class"] for t in sp["terms"]] == [cls]
        if kind == "stroke_gain_strut":
            assert sp["terms"][0]["weight"] == pytest.approx(e["params"]["g"], abs=0.01)
        else:
            assert sp["terms"][0]["lag_tau_s"] == pytest.approx(e["params"]["tau"], rel=0.25)
    else:
        assert sp.get("family") != "stroke sensor"
        fam = {a["family"]: a for a in sp.get("also", [])}
        assert fam["stroke sensor"]["status"] != "proposed"
