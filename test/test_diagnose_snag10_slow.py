"""Session 10's development effects (test/outside_dev_effects10.py, late ground-tangent forces at one
footpad) through the detection stage (``Diagnoser._locate_only``; docs/diagnose.md, "Session 10: late
pad-local forces"), on ``generate(11, 99, effects=SNAG10)`` (development seed 99): rec_010, a snag at
pad 4 from 274 ms that no other detector flags, reads its largest pose |Z| on pad 4 (8.85 in session 10);
the clean rec_000 stays ``none``. Since session 12 the pad scan's threshold (padforce.THRESHOLD, 18.91:
a 1 % false-alarm target on clean recordings, docs/diagnose.md "Pad scan threshold, session 12 (pad12)")
is above that: the snag is scanned, right pad first, but no longer detected (``none``), the measured
cost of controlling the clean false alarms. Until session 11 this test asserted the detection at 6.1.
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
def test_a_late_pad_snag_reads_its_pad_first_but_stays_under_the_calibrated_threshold(corpus: Path) -> None:
    from mars_lander_sim.diagnose.locate import legs_involved

    d0, k0 = _locate(corpus, 0)
    assert k0["effect"] is None and d0.verdict_ == "none", d0.force_scan_
    from mars_lander_sim.diagnose.padforce import THRESHOLD

    d, key = _locate(corpus, 10)
    assert key["effect"] == "pad_snag" and key["leg"] == 4
    pad = d.force_scan_["pad"]
    assert pad["best_pad"] == 4 and pad["z_per_leg"]["4"] > 6.1, pad   # the pose still points at the right pad
    assert pad["z"] < THRESHOLD and not pad["detected"] and not pad["added"], pad
    assert d.verdict_ == "none" and legs_involved(d.mismatches_) == [], d.force_scan_
