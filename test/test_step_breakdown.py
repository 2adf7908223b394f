"""scripts/step_breakdown.py's bad-input paths: one line on stderr and exit 2, before any child runs."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "scripts"))

import step_breakdown as SB  # noqa: E402


def _one_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("step_breakdown: error: ") and "\n" not in err, err
    return err


def test_a_missing_bag_is_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert SB.main([str(tmp_path / "no_such_bag")]) == 2
    assert "not found" in _one_line(capsys)


def test_a_truncated_bag_is_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / "cut"
    bag.mkdir()
    src = REPO / "bags" / "nominal" / "nominal.mcap"
    (bag / "cut.mcap").write_bytes(src.read_bytes()[:2000])
    assert SB.main([str(bag)]) == 2
    _one_line(capsys)


@pytest.mark.parametrize("args", [["--t-end", "nan"], ["--t-end", "0"], ["--t-end", "30"], ["--reps", "0"]])
def test_a_bad_duration_or_repeat_is_one_line_exit_2(args: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert SB.main([str(REPO / "bags" / "nominal"), *args]) == 2
    assert _one_line(capsys).startswith("step_breakdown: error: --")
