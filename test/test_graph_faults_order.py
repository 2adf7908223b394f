"""The bag has the GNC's first commands whoever starts the nodes, in whatever order (issue 11
#6): started by hand, dynamics first, the GNC 1 s later, the recorder 2 s after that; the
dynamics waits for the recorder's /recorder/ready to list /gnc/thrust_cmd. And a dynamics node
told to wait for a recorder that never comes stops with one line."""
from __future__ import annotations

import subprocess
import time
from pathlib import Path

import pytest

from mars_lander_sim.core.landing_spec import LandingSpec
from mars_lander_sim.ros import bagio
from mars_lander_sim.ros.graph import dynamics_params, executable, write_params

pytestmark = pytest.mark.ros


def _start(name: str, params: dict, tmp_path: Path, env: dict[str, str]) -> subprocess.Popen[bytes]:
    pf = write_params(tmp_path / f"{name}.yaml", params)
    log = (tmp_path / f"{name}.log").open("wb")
    return subprocess.Popen([str(executable(name)), "--ros-args", "--params-file", str(pf)], env=env,
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def test_hand_started_in_the_worst_order_records_every_command(
        tmp_path: Path, ros_env: dict[str, str], node_groups: dict[str, subprocess.Popen[bytes]]) -> None:
    spec = LandingSpec.resolve("near-tip", t_end=0.5)
    procs = node_groups
    procs["dyn"] = _start("dynamics_node", dynamics_params(spec, wait_for_recorder=True), tmp_path, ros_env)
    time.sleep(1.0)
    procs["gnc"] = _start("gnc_node", {"use_sim_time": True}, tmp_path, ros_env)
    time.sleep(2.0)
    procs["rec"] = _start("recorder", {"bag": str(tmp_path / "bag")}, tmp_path, ros_env)
    assert procs["dyn"].wait(timeout=90) == 0, (tmp_path / "dynamics_node.log").read_text()[-1500:]
    assert procs["rec"].wait(timeout=30) == 0
    with bagio.BagReader(tmp_path / "bag") as reader:
        counts = reader.counts
    assert counts["/gnc/thrust_cmd"] == counts["/lander/imu"] == 50
    first = bagio.read_messages(tmp_path / "bag", ["/gnc/thrust_cmd"])[0]
    assert first[1] == 0 and first[2].sequence == 0  # the very first command, t = 0


def test_a_recorder_that_never_comes_is_one_line(tmp_path: Path, ros_env: dict[str, str]) -> None:
    spec = LandingSpec.resolve("near-tip", t_end=0.5)
    params = dynamics_params(spec, wait_for_recorder=True, wait_for_gnc=False, discovery_timeout_s=1.0)
    proc = _start("dynamics_node", params, tmp_path, ros_env)
    assert proc.wait(timeout=60) == 2
    text = (tmp_path / "dynamics_node.log").read_text()
    assert "dynamics_node: error: recorder not ready within 1 s (no recorder seen on /recorder/ready)" in text
    assert "Traceback" not in text
