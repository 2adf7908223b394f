"""One whole diagnosis of a late vertical box (forcevert.py, issue 16, session 16; slow, ~1-4 min).

The recording is development seed 231's rec_002 (test/outside_dev_effects16.py): a vertical box of
-973 N for 100 ms from 194 ms after touchdown. Measured (docs/diagnose.md, "Vertical body forces,
session 16"): the vertical branch detects it (|Z| 54 against 9.01) with its box from 180 ms, the
horizontal scan too (|Z| 44), and the verdict is ``unexplained`` - never a library name.
"""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

pytestmark = pytest.mark.slow


@pytest.mark.timeout(1800)  # a corpus of 3 at the truth's step and one whole diagnosis: ~90 CPU s, 5-10 min at load 8
def test_a_late_vertical_box_is_detected_on_z_and_not_named(tmp_path: Path) -> None:
    from outside_dev_effects16 import NEW16

    from mars_lander_sim.diagnose.corpus import generate
    from mars_lander_sim.diagnose.fitting import Diagnoser

    generate(3, 231, tmp_path, effects=list(NEW16))
    key = yaml.safe_load((tmp_path / "key.yaml").read_text())["recordings"][2]
    assert key["effect"] == "vert_slam_box"
    d = Diagnoser().fit(tmp_path / "bags" / "rec_002")
    vz = d.force_scan_["vertical"]
    assert vz["detected"] and vz["z"] > vz["threshold"]
    assert abs(vz["box_s"][0] - key["onset_recording_s"]) < 0.03  # the slam's start, not the crush
    assert d.verdict_ == "unexplained"
