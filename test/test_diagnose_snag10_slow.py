"""Session 10's development effects (test/outside_dev_effects10.py, late ground-tangent forces at one
footpad) through the detection stage (``Diagnoser._locate_only``; docs/diagnose.md, "Session 10: late
pad-local forces"), on ``generate(11, 99, effects=SNAG10)`` (development seed 99): rec_010, a snag at
pad 4 from 274 ms that no other detector flags, is detected by the pad scan on the pose with pad 4 as
its leg; the clean rec_000 stays ``none``.
"""
from __future__ import annotations

from pathlib import Path

import pytest

import outside_dev_effects10 as dev10
from diagnose_locate import locate


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from mars_lander_sim.diagnose.corpus import generate

    out = tmp_path_factory.mktemp("snag10") / "c99"
    generate(11, 99, out, effects=list(dev10.SNAG10))
    return out


_locate = locate


@pytest.mark.slow
@pytest.mark.timeout(900)  # two locate-only diagnoses with the pad scan: 88 s alone, over 120 s under load
def test_a_late_pad_snag_is_detected_by_the_pad_scan_with_its_leg_and_the_clean_one_is_not(corpus: Path) -> None:
    from mars_lander_sim.diagnose.locate import legs_involved

    d0, k0 = _locate(corpus, 0)
    assert k0["effect"] is None and d0.verdict_ == "none", d0.force_scan_
    d, key = _locate(corpus, 10)
    assert key["effect"] == "pad_snag" and key["leg"] == 4
    assert d.verdict_ == "located", d.force_scan_
    pad = d.force_scan_["pad"]
    assert pad["added"] and pad["leg"] == 4 and legs_involved(d.mismatches_) == [4], pad
