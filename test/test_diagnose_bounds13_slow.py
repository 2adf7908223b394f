"""Check 8 (bounds.py) end to end, on the development recording that found it (slow).

``generate(4, 141, effects=[LateOscForce])`` rec_003 is the recording of ``mars-lander corpus --n 12
--seed 141`` with session 12's development effects (test/outside_dev_effects12.py) rec_003: each
recording's draws come from its own seed, and index 3 is the oscillating force in both rotations. A
1.3 kN, 24 Hz horizontal body force for 188 ms from 195 ms after touchdown: outside the library.
Before check 8 it was named propellant_slosh with f_s at its 0.5 Hz lower bound (m_s 7.4 kg).
"""
from __future__ import annotations

from typing import Any

import pytest


@pytest.mark.slow
@pytest.mark.timeout(2400)
def test_late_oscillating_force_is_not_named_slosh_at_its_frequency_bound(tmp_path: Any) -> None:
    import yaml

    from outside_dev_effects12 import LateOscForce

    from mars_lander_sim.diagnose.corpus import generate
    from mars_lander_sim.diagnose.fitting import Diagnoser

    key = yaml.safe_load(generate(4, 141, tmp_path / "c", effects=[LateOscForce]).read_text())
    e = key["recordings"][3]
    assert e["effect"] == "late_osc_force" and e["params"]["f"] == pytest.approx(24.0, abs=0.01)
    d = Diagnoser().fit(tmp_path / "c" / e["bag"])
    assert d.verdict_ != "named", d.report()
    if d.best_ is not None and d.best_["name"] == "propellant_slosh":
        rows = (d.acceptance_ or {})["bounds"]["at_bound"]
        assert any(r["param"] == "f_s" and r["held"] for r in rows), rows
        assert "bound of its range" in str(d.reason_)
