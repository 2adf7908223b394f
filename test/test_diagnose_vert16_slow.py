"""One whole diagnosis of a late vertical slam (forcevert.py, issue 16, session 16; slow, ~1-4 min).

The recording is development seed 231's rec_001 (test/outside_dev_effects16.py): a vertical half-sine
of 2163 N over 119 ms from 229 ms after touchdown. Before the vertical axis the diagnosis answered
``none`` (the horizontal force scan's |Z| 5.3 under its 5.8); with it the vertical branch detects it and
the verdict must be ``unexplained`` - never a library name - with the vertical scan as its detection.
"""
from __future__ import annotations

from pathlib import Path

import pytest

pytestmark = pytest.mark.slow


def test_a_late_vertical_slam_is_detected_and_not_named(tmp_path: Path) -> None:
    from outside_dev_effects16 import NEW16

    from mars_lander_sim.diagnose.corpus import generate
    from mars_lander_sim.diagnose.fitting import Diagnoser

    generate(2, 231, tmp_path, effects=list(NEW16))
    d = Diagnoser().fit(tmp_path / "bags" / "rec_001")
    fs = d.force_scan_
    assert fs["vertical"]["detected"] and fs["branch"] == "vertical"
    assert fs["vertical"]["z"] > fs["vertical"]["threshold"]
    b0, b1 = fs["box_s"]
    t_td = float(d.alignment_.t_touch_rec)
    assert 0.15 < b0 - t_td < 0.40 and b1 > b0  # the slam's box, not the crush
    assert d.verdict_ == "unexplained"
