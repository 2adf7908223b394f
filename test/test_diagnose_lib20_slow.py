"""Check 4's numerics clause (diagnose/hookstep.py, session 20) on the recording it was found on:
library seed 49 rec_006, a one-leg Stribeck friction on leg 1 of an 8-degree slope (key F_c 1237 N,
c_v 1499 N s/m), which leg 1 reaches 52 ms after the first pad. Check 4 refused strut_friction_leg1
there (the lead's blind run of session 19), and the truth's own law, simulated in the diagnosis
model, fails it too: the 0.5 ms hook interval ratchets leg 1's plastic crush forward before it
crushes (docs/diagnose.md, "Library misses, session 20"). One fit, decided twice: with the clause
(named, the rise gone at 0.25 ms) and without it (unexplained by check 4, as before)."""
from __future__ import annotations

import copy

import pytest
import yaml


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_seed49_one_leg_friction_is_named_once_the_hook_interval_rise_is_rejudged(tmp_path, monkeypatch) -> None:
    from mars_lander_sim.diagnose import decide, hookstep
    from mars_lander_sim.diagnose.corpus import generate
    from mars_lander_sim.diagnose.fitting import Diagnoser

    key = yaml.safe_load(generate(9, 49, tmp_path, keep=lambda it: it.index == 6).read_text())
    e = key["recordings"][0]
    assert e["effect"] == "one_leg_stribeck" and e["leg"] == 1
    d = Diagnoser()
    d._decide = lambda: None  # type: ignore[method-assign]  # decided below, twice
    d.fit(tmp_path / e["bag"])
    del d._decide
    old = copy.deepcopy(d)

    decide.decide(d)
    assert d.acceptance_ is not None and d.best_ is not None
    th = d.acceptance_["time_holdout"]
    assert d.verdict_ == "named" and d.best_["name"] == "strut_friction_leg1", d.report()
    assert {w["group"] for w in th["refined"]["groups"]} >= {"strokes leg 1"}
    assert th["refined"]["still_worse"] == [] and th["ok"]
    f1 = d.best_["params"]["F_c"] + d.best_["params"]["c_v"]  # N at 1 m/s, the benchmark's scored quantity
    assert abs(f1 - (e["params"]["F_c"] + e["params"]["c_v"])) / (e["params"]["F_c"] + e["params"]["c_v"]) < 0.15
    assert abs(d.onset_ - e["onset_recording_s"]) <= 0.010

    monkeypatch.setattr(hookstep, "ENABLED", False)
    decide.decide(old)
    assert old.acceptance_ is not None and old.reason_ is not None
    assert old.verdict_ == "unexplained" and "acts before the mismatch starts" in old.reason_, old.reason_
    assert {w["group"] for w in old.acceptance_["time_holdout"]["worse"]} >= {"strokes leg 1"}
