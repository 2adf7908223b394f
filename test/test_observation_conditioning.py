"""scripts/observation_conditioning.py: an equal-physics observation's sensitivity to the touchdown.

Sample 202 off's L_min (a line every longer fine step fails, sessions 10-14) moves by 0.3 mm when
v_h changes by a relative 1e-6 (3 um/s), while sample 297 on's A_max (the other such line) moves
by less than 0.01 m/s^2 (docs/performance.md, "Session 19 in one paragraph"). The slow test runs the
two samples at the converged step; the fast ones check the bad-input paths.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

import observation_conditioning as OC  # noqa: E402


@pytest.mark.parametrize("bad", ["297", "297:x", "a:on", "297:on:1", ":off"])
def test_a_malformed_sample_is_one_line_exit_2(bad: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert OC.main([bad]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("observation_conditioning: error: sample ") and "\n" not in err


@pytest.mark.parametrize("args", [["--dt", "nan"], ["--dt", "0"], ["--dt", "0.01"], ["--eps", "inf"], ["--eps", "0.5"]])
def test_a_bad_step_or_change_is_one_line_exit_2(args: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert OC.main(["1:on", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("observation_conditioning: error: --") and "\n" not in err


def test_a_good_sample_parses() -> None:
    assert OC.parse_sample("297:on") == (297, True) and OC.parse_sample("0:off") == (0, False)


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_l_min_of_202_off_is_ill_conditioned_a_max_of_297_on_is_not() -> None:
    obs, _ = OC.run(202, False, 1.25e-5, (1e-6, -1e-6))
    conv, _ = OC.stored(202, False)  # type: ignore[misc]
    assert obs[0, 0] == pytest.approx(conv[0], abs=1e-6)  # the stored converged solution, reproduced
    assert np.abs(obs[1:, 0] - obs[0, 0]).max() > 1e-4     # 3 um/s of v_h: more than 0.1 mm of L_min
    obs, _ = OC.run(297, True, 1.25e-5, (1e-6, -1e-6))
    assert np.abs(obs[1:, 4] - obs[0, 4]).max() < 0.05     # A_max: below 0.05 m/s^2 (0.1 %)
