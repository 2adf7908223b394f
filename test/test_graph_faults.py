"""`mars-lander graph` says what went wrong, in its exit code and one summary line (issue 11 #3).

A faulty GNC (test/broken_gnc_node.py, fault from t = 0.3 s, inside near-tip's thruster window
0.21-2.21 s) and a diverging model, each through the whole command (processes, bag, offline
evaluation). Exit codes: mars_lander_sim/ros/lockstep.py EXIT_*, docs/reliability.md.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from mars_lander_sim.ros import bagio
from mars_lander_sim.ros.lockstep import (EXIT_ABORTED, EXIT_DIVERGED, EXIT_GNC_EXITED, EXIT_MISSED,
                                          EXIT_REJECTED)

pytestmark = pytest.mark.ros
BROKEN = Path(__file__).resolve().parent / "broken_gnc_node.py"
T_END = "0.5"


def _gnc(tmp_path: Path) -> str:
    """An executable wrapper running the broken GNC with this interpreter."""
    exe = tmp_path / "broken_gnc"
    exe.write_text(f"#!/bin/sh\nexec {sys.executable} {BROKEN} \"$@\"\n")
    exe.chmod(0o755)
    return str(exe)


def _graph(tmp_path: Path, env: dict[str, str], *extra: str) -> tuple[subprocess.CompletedProcess[str], dict]:
    cmd = [sys.executable, "-m", "mars_lander_sim.cli.main", "graph", "--case", "near-tip",
           "--t-end", T_END, "--record", str(tmp_path / "rec"), "--gnc-timeout", "0.3", "--json", *extra]
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert "Traceback" not in res.stderr, res.stderr[-2000:]
    return res, json.loads(res.stdout)


def test_silent_gnc_exits_3_and_says_so(tmp_path: Path, ros_env: dict[str, str]) -> None:
    res, out = _graph(tmp_path, ros_env, "--gnc", _gnc(tmp_path), "--gnc-set", "mode=silent")
    assert res.returncode == EXIT_MISSED == out["exit_code"]
    n = round(float(T_END) / 0.01) - 30  # every period from 0.3 s on
    assert out["status"]["missed"] == n and out["status"]["rejected"] == 0
    last = res.stderr.strip().splitlines()[-1]
    assert last.startswith("mars-lander: graph: missed commands (exit 3):")
    assert f"{n} missed commands (first: t=0.300 s: no command within 0.3 s)" in last
    assert out["observations"] is not None  # the landing still ends and evaluates
    with bagio.BagReader(tmp_path / "rec" / "bag") as reader:
        assert reader.counts["/gnc/thrust_cmd"] == 30  # 0.00 .. 0.29 s: the first commands are all there


def test_a_first_imu_lost_to_discovery_is_sent_again(tmp_path: Path, ros_env: dict[str, str]) -> None:
    """The first Imu never reaches the GNC (its reader matched late): the dynamics sends the first
    instant again until answered, nothing is missed, and the bag keeps one message per instant."""
    res, out = _graph(tmp_path, ros_env, "--gnc", _gnc(tmp_path), "--gnc-set", "mode=deaf-first",
                      "--gnc-timeout", "2.0")
    assert res.returncode == 0, res.stderr[-1500:]
    assert out["status"]["missed"] == 0 and out["status"]["rejected"] == 0
    assert "late command" not in (tmp_path / "rec" / "log" / "dynamics_node.log").read_text()
    with bagio.BagReader(tmp_path / "rec" / "bag") as reader:
        stamps = {topic: [t for _, _, t, _ in reader.raw_messages([topic])]
                  for topic in ("/clock", "/lander/imu", "/gnc/thrust_cmd")}
    for topic, got in stamps.items():
        assert len(got) == len(set(got)), topic  # one per instant
    assert stamps["/gnc/thrust_cmd"] == stamps["/lander/imu"] == stamps["/clock"]  # each Imu answered once
    assert len(stamps["/lander/imu"]) == round(float(T_END) / 0.01)
    assert " repeats of an instant not kept)" in (tmp_path / "rec" / "log" / "recorder.log").read_text()


@pytest.mark.parametrize("mode, word", [("nan", "non-finite thrust"), ("negative", "negative thrust"),
                                        ("huge", "over-limit thrust")])
def test_bad_thrusts_are_rejected_exit_4(mode: str, word: str, tmp_path: Path, ros_env: dict[str, str]) -> None:
    res, out = _graph(tmp_path, ros_env, "--gnc", _gnc(tmp_path), "--gnc-set", f"mode={mode}")
    assert res.returncode == EXIT_REJECTED, res.stderr[-1500:]
    assert out["status"]["rejected"] == round(float(T_END) / 0.01) - 30 and out["status"]["missed"] == 0
    assert "rejected commands (exit 4)" in res.stderr and word in res.stderr
    # what the lander applied: zero (policy zero), never the bad values
    states = bagio.load_states(tmp_path / "rec" / "bag")
    assert all(max(abs(v) for v in m.applied_thrust) < 1e3 for _, m in states)


@pytest.mark.slow
def test_inf_thrust_is_rejected(tmp_path: Path, ros_env: dict[str, str]) -> None:
    res, _ = _graph(tmp_path, ros_env, "--gnc", _gnc(tmp_path), "--gnc-set", "mode=inf")
    assert res.returncode == EXIT_REJECTED and "non-finite thrust" in res.stderr


def test_crashed_gnc_exits_5_with_its_exit_code(tmp_path: Path, ros_env: dict[str, str]) -> None:
    res, out = _graph(tmp_path, ros_env, "--gnc", _gnc(tmp_path), "--gnc-set", "mode=crash")
    assert res.returncode == EXIT_GNC_EXITED, res.stderr[-1500:]
    assert "the GNC exited during the run with exit code 3" in res.stderr
    assert out["status"]["missed"] > 0


def test_abort_policy_exits_6(tmp_path: Path, ros_env: dict[str, str]) -> None:
    res, out = _graph(tmp_path, ros_env, "--gnc", _gnc(tmp_path), "--gnc-set", "mode=silent",
                      "--gnc-set", "fault_at_s=0.0", "--timeout-policy", "abort")
    assert res.returncode == EXIT_ABORTED
    assert "aborted (exit 6)" in res.stderr and "aborted at t=0.000 s: no command within 0.3 s" in res.stderr
    assert out["status"]["periods"] == 0


def test_no_gnc_is_not_a_fault(tmp_path: Path, ros_env: dict[str, str]) -> None:
    """--gnc none: zero thrust by choice, no waiting, nothing missed, exit 0."""
    res, out = _graph(tmp_path, ros_env, "--gnc", "none")
    assert res.returncode == 0 and out["status"]["missed"] == 0 and out["status"]["periods"] == 50


def test_diverged_state_exits_7(tmp_path: Path, ros_env: dict[str, str]) -> None:
    """A 1 ms impact step is unstable (the strut mode, issue 13): runaway footpad penetration."""
    res, out = _graph(tmp_path, ros_env, "--set", "sim.dt_impact=0.001")
    assert res.returncode == EXIT_DIVERGED, res.stderr[-1500:]
    assert "diverged (exit 7): diverged at t=" in res.stderr and "runaway footpad penetration" in res.stderr
