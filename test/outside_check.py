"""The one check of a slow outside-the-library case (issue 16), shared by the test_diagnose_outside*
files: diagnose recording k of ``generate(k + 1, seed, effects=...)`` and assert what the issue asks
of an effect outside the library: answered ``unexplained`` (never a library name), the right leg
first where the effect is local, the onset within 10 ms of the key's, and a proposal reported as
``proposed`` exactly when its out-of-sample share reaches 50 %. A case with a measured reason it
still fails runs as a strict xfail.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml


def check_outside_case(k: int, seed: int, effects: list[Any], kind: str, reason: str | None,
                       tmp_path: Path, request: Any) -> Any:
    """Generate, diagnose and assert case k (see the module docstring); ``reason`` -> strict xfail.
    Returns the fitted Diagnoser, for a caller's own further checks."""
    from mars_lander_sim.diagnose.corpus import generate
    from mars_lander_sim.diagnose.fitting import Diagnoser
    from mars_lander_sim.diagnose.locate import legs_involved

    if reason is not None:
        request.applymarker(pytest.mark.xfail(strict=True, reason=reason))
    key = yaml.safe_load(generate(k + 1, seed, tmp_path, effects=list(effects)).read_text())
    e = key["recordings"][k]
    assert e["effect"] == kind
    d = Diagnoser().fit(tmp_path / e["bag"])
    assert d.verdict_ == "unexplained", d.report()
    if e.get("leg") is not None:
        assert legs_involved(d.mismatches_)[:1] == [e["leg"]], d.report()
    assert d.onset_ is not None and abs(d.onset_ - e["onset_recording_s"]) <= 0.010, (d.onset_, e["onset_recording_s"])
    sp = d.sparse_ or {}
    assert (sp.get("status") == "proposed") == ((sp.get("share_out_of_sample") or 0.0) >= 0.5)
    return d
