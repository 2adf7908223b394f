"""`python -m mars_lander_sim.campaign.gnc_compare`: off / paper / flight on one named landing."""

from __future__ import annotations

import pytest

from mars_lander_sim.campaign.gnc_compare import main


def test_compare_prints_three_controllers(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["slow"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "case slow" and [ln.split()[0] for ln in out[1:]] == ["off", "paper", "flight"]
    assert all("L_min" in ln and "impulse" in ln for ln in out[1:])
    assert "impulse    0.0 N s" in out[1]  # thrusters off: no impulse


def test_compare_errors(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["table4-1"]) == 2
    assert "changes the lander model" in capsys.readouterr().err
    assert main(["no-such-case"]) == 2
    assert "unknown case 'no-such-case'" in capsys.readouterr().err
