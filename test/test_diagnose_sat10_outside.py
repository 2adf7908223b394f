"""Session 10's development effects (test/outside_dev_effects10s.py: non-linear sensor laws and a
physical load limiter) and the sensor-law proposal (diagnose/lawpropose.py).

Fast: the effects are absent at their null and act as they say. Slow: recordings of the development
corpora (seeds 102 and 103, the same recordings as ``mars-lander corpus --n 12 --seed 102/103``) are
diagnosed in full: a saturating accelerometer and a saturating stroke transducer come back
unexplained with a sensor-law proposal naming the right signal, the right law and its level within
2 % (accelerometer) or 5 % (stroke: 2.5 % and 6.6 % measured on seed 103 rec_001 and rec_005); the
physical crush-force cap (which also lowers the peak deceleration) is not proposed as a sensor law.
"""
from __future__ import annotations

import json
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

import outside_dev_effects10s as dev10


def _ctx(n: int = 2) -> Any:
    return SimpleNamespace(g=3.71, mass=876.0, normal=np.array([0.0, 0.0, 1.0]), n_samples=n)


def test_session10_effects_are_absent_at_null_and_act_as_they_say() -> None:
    t = np.arange(0.0, 0.2, 1e-3)
    f = np.column_stack([np.sin(30 * t), np.cos(20 * t), 80.0 * np.exp(-((t - 0.08) / 0.02) ** 2)])
    raw = {"f": f}
    sat = dev10.AccelSat(np.array([[0.6], [1.0]]), _ctx())
    out = sat.sensor("accel", t, raw, 0, 0.05)["f"]
    assert out[:, 2].max() == pytest.approx(0.6 * f[t >= 0.05, 2].max()) and np.allclose(out[:, :2], f[:, :2])
    assert sat.sensor("accel", t, raw, 1, 0.05) is raw and sat.sensor("strokes", t, raw, 0, 0.05) is raw
    db = dev10.AccelDeadband(np.array([[2.0], [0.0]]), _ctx())
    assert np.allclose(db.sensor("accel", t, raw, 0, 0.05)["f"][:, 2], np.maximum(f[:, 2] - 2.0, 0.0))
    assert db.sensor("accel", t, raw, 1, 0.05) is raw
    cu = dev10.AccelCubic(np.array([[-0.1], [0.0]]), _ctx())
    assert np.allclose(cu.sensor("accel", t, raw, 0, 0.05)["f"][:, 2], f[:, 2] - 0.1 * f[:, 2] ** 3 / 2500.0)
    assert cu.sensor("accel", t, raw, 1, 0.05) is raw
    D = np.outer(np.clip(t - 0.05, 0.0, None), np.arange(1.0, 9.0))
    ss = dev10.StrokeSat(np.array([[0.5, 3.0], [1.0, 3.0]]), _ctx())
    s = ss.sensor("strokes", t, {"stroke": D}, 0, 0.05)["stroke"]
    assert np.allclose(s[:, 2], np.minimum(D[:, 2], 0.5 * D[:, 2].max())) and np.allclose(np.delete(s, 2, 1), np.delete(D, 2, 1))
    rd = {"stroke": D}
    assert ss.sensor("strokes", t, rd, 1, 0.05) is rd and dev10.StrokeSat.leg_for(np.array([0.5, 3.0])) == 2
    cap = dev10.PhysCrushCap(np.array([[2000.0, 0.004], [0.0, 0.004]]), _ctx())
    st = {"stroke": np.full((2, 4, 2), 0.006)}
    cap.strut_force(0.0, st)
    F = cap.strut_force(1e-3, {"stroke": st["stroke"] + 0.001})   # compressing at 1 m/s, past D0
    assert np.allclose(F[0], -2000.0 * np.tanh(200.0)) and np.allclose(F[1], 0.0)


# ------------------------------------------------------------------------------------------ slow
#: (seed, recording) -> (effects of the corpus, kind, (law, signal) the proposal must name, or None: no sensor law)
_SLOW: dict[tuple[int, int], tuple[tuple[str, ...], str, tuple[str, str] | None]] = {
    (102, 1): (("AccelSat", "AccelDeadband", "AccelCubic"), "accel_sat", ("clip", "f_z")),
    (103, 1): (("StrokeSat", "AccelSat", "PhysCrushCap"), "stroke_sat", ("stroke_clip", "stroke_2_2")),
    (103, 3): (("StrokeSat", "AccelSat", "PhysCrushCap"), "phys_crush_cap", None),
}


@pytest.mark.slow
@pytest.mark.timeout(1200)
@pytest.mark.parametrize("case", sorted(_SLOW), ids=[f"seed{s}_rec{k:03d}_{_SLOW[(s, k)][1]}" for s, k in sorted(_SLOW)])
def test_session10_sensor_law_proposed_with_its_level_and_not_for_physics(case: tuple[int, int], tmp_path: Any,
                                                                         monkeypatch: Any) -> None:
    import yaml

    from mars_lander_sim.diagnose.corpus import generate
    from mars_lander_sim.diagnose.fitting import Diagnoser

    seed, k = case
    names, kind, want = _SLOW[case]
    log = tmp_path / "levels.jsonl"
    monkeypatch.setenv("SAT10_LEVEL_LOG", str(log))
    key = yaml.safe_load(generate(k + 1, seed, tmp_path / "c", effects=[getattr(dev10, n) for n in names]).read_text())
    e = key["recordings"][k]
    assert e["effect"] == kind
    d = Diagnoser().fit(tmp_path / "c" / e["bag"])
    assert d.verdict_ == "unexplained", d.report()
    sp = d.sparse_ or {}
    law = sp if sp.get("family") == "sensor law" else next(a for a in sp.get("also", []) if a["family"] == "sensor law")
    if want is None:
        assert law["status"] != "proposed" and sp.get("family") != "sensor law", law["status"]
        return
    assert sp.get("family") == "sensor law" and sp["status"] == "proposed", sp.get("status")
    term = sp["terms"][0]
    assert (term["law"], term["signal"]) == want
    theta = float(list(e["params"].values())[0])
    level = next(r["level"] for r in map(json.loads, log.read_text().splitlines()) if abs(r["theta"][0] - theta) < 1e-12)
    assert term["value"] == pytest.approx(level, rel=0.02 if term["channel"] == "accel" else 0.05)
    assert sp["share_out_of_sample"] >= 0.9
