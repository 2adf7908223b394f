"""The conformance check against real GNC processes; parameters of the GNC node (marker ros)."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import INSTALL, REPO

pytestmark = pytest.mark.ros

LIB = INSTALL / "mars_lander" / "lib" / "mars_lander"


def _exe(name: str) -> str:
    path = LIB / name
    if not path.is_file():
        pytest.fail(f"{path} missing: run `make setup`")
    return str(path)


def _check(args: list[str], env: dict[str, str], timeout: float = 100.0) -> subprocess.CompletedProcess[str]:
    cmd = [_exe("gnc_conformance"), "--domain", env["ROS_DOMAIN_ID"], *args]
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("gnc", ["gnc_node", "flight_gnc_node"])
def test_project_gncs_pass(gnc: str, ros_env: dict[str, str]) -> None:
    out = _check([_exe(gnc)], ros_env)
    assert out.returncode == 0, out.stdout + out.stderr
    assert out.stdout.startswith(f"PASS {gnc}: 15 scenarios, 610 Imu, 610 replies"), out.stdout


def test_wrong_sign_gnc_fails_naming_the_violation(ros_env: dict[str, str]) -> None:
    out = _check(["--quick", str(REPO / "test" / "broken_gnc_node.py")], ros_env)
    assert out.returncode == 1, out.stdout + out.stderr
    assert "FAIL broken_gnc_node.py" in out.stdout
    assert "wrong sign of response to a known attitude error x6" in out.stdout
    assert "wrong sign of response to a known rate x6" in out.stdout
    assert "[attitude_Y+] theta_Y = +5 deg" in out.stdout


def test_a_first_imu_lost_to_discovery_is_sent_again(ros_env: dict[str, str]) -> None:
    """A GNC whose reader matched a moment late never sees the check's first Imu: the checker
    sends it again (RESEND_S) instead of failing a conforming GNC with 'no reply' at t = 0."""
    gnc = str(REPO / "test" / "broken_gnc_node.py")
    out = _check(["--quick", gnc, "--ros-args", "-p", "mode:=deaf-first"], ros_env)
    assert out.returncode == 0, out.stdout + out.stderr
    assert out.stdout.startswith("PASS broken_gnc_node.py: 14 scenarios"), out.stdout


def test_cli_gnc_check_and_a_gnc_that_never_starts(ros_env: dict[str, str], tmp_path: Path) -> None:
    cli = [sys.executable, "-m", "mars_lander_sim.cli.main", "gnc-check"]
    out = subprocess.run([*cli, "--quick", "--domain", ros_env["ROS_DOMAIN_ID"], "gnc_node"],
                         env=ros_env, capture_output=True, text=True, timeout=100)
    assert out.returncode == 0 and out.stdout.startswith("PASS gnc_node: 14 scenarios"), out.stdout + out.stderr
    dead = tmp_path / "dead_gnc.py"
    dead.write_text("import sys\nprint('cannot start: no thrusters configured')\nsys.exit(3)\n")
    out = _check(["--startup-timeout", "20", str(dead)], ros_env)
    assert out.returncode == 1
    assert "no reply: the GNC exited with code 3" in out.stdout and "no thrusters configured" in out.stdout
    out = subprocess.run([*cli, "no_such_gnc"], env=ros_env, capture_output=True, text=True, timeout=30)
    assert out.returncode == 2 and "mars-lander: error: GNC executable 'no_such_gnc' not found" in out.stderr


_PARAM_CLIENT = r"""
import sys, rclpy
from rclpy.parameter import Parameter
from rcl_interfaces.srv import SetParameters
from mars_lander_msgs.msg import PhaseEvent
from mars_lander_gnc import runtime
assert (PhaseEvent.ENGINE_OFF, PhaseEvent.THRUSTERS_WINDOW_OVER, PhaseEvent.ABORTED) == (
    runtime.ENGINE_OFF, runtime.THRUSTERS_WINDOW_OVER, runtime.ABORTED)
rclpy.init()
node = rclpy.create_node("param_client")
cli = node.create_client(SetParameters, "/gnc_node/set_parameters")
assert cli.wait_for_service(timeout_sec=20.0), "no /gnc_node/set_parameters"
for name, value in [("window_s", 3.0), ("a_nm_per_deg", 20.0), ("l1_m", 0.0), ("use_sim_time", False)]:
    req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    fut = cli.call_async(req)
    rclpy.spin_until_future_complete(node, fut, timeout_sec=10.0)
    r = fut.result().results[0]
    print(f"{name}|{r.successful}|{r.reason}")
node.destroy_node()
rclpy.shutdown()
"""


def test_gnc_node_parameters_runtime_policy(ros_env: dict[str, str]) -> None:
    gnc = subprocess.Popen([_exe("gnc_node")], env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        out = subprocess.run([sys.executable, "-c", _PARAM_CLIENT], env=ros_env, capture_output=True,
                             text=True, timeout=60)
        assert out.returncode == 0, out.stdout + out.stderr
        res = {ln.split("|")[0]: ln.split("|")[1:] for ln in out.stdout.splitlines() if "|" in ln}
        assert res["window_s"][0] == "False" and "window_s cannot change at run time" in res["window_s"][1]
        assert res["a_nm_per_deg"] == ["True", ""]
        assert res["l1_m"][0] == "False"  # out of range (descriptor or model)
        assert res["use_sim_time"][0] == "False" and "sim time" in res["use_sim_time"][1]
    finally:
        gnc.terminate()
        try:
            gnc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            gnc.kill()
            gnc.wait()
    time.sleep(0.1)
