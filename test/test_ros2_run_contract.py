"""The `ros2 run` contract, tested through what ros2run itself relies on.

ros2cli is not on PyPI, so `ros2 run mars_lander <exe>` is proven by its two lookups: the
package is found through the ament index (ament_index_python.get_package_prefix) and every
declared executable is an executable file at <prefix>/lib/mars_lander/<exe>. Then two smoke
executables run as separate processes on an isolated domain and a ThrusterCommand passes and a
GetHeights call is answered.
"""
from __future__ import annotations

import ast
import os
import signal
import subprocess
from pathlib import Path

import pytest

from conftest import INSTALL, REPO, overlay_env

PACKAGE = "mars_lander"


def declared_console_scripts() -> list[str]:
    """Executable names of setup.py's CONSOLE_SCRIPTS, read without running setup()."""
    tree = ast.parse((REPO / "setup.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and t.id == "CONSOLE_SCRIPTS" for t in node.targets):
            entries = ast.literal_eval(node.value)
            return [entry.split("=", 1)[0].strip() for entry in entries]
    raise AssertionError("setup.py has no module-level CONSOLE_SCRIPTS list")


@pytest.fixture
def package_prefix(monkeypatch: pytest.MonkeyPatch) -> Path:
    """Prefix of mars_lander found through the ament index of this repo's install/."""
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    monkeypatch.setenv("AMENT_PREFIX_PATH", overlay_env()["AMENT_PREFIX_PATH"])
    prefix = Path(get_package_prefix(PACKAGE))
    assert (Path(get_package_share_directory(PACKAGE)) / "package.xml").is_file()
    return prefix


def test_package_found_through_ament_index(package_prefix: Path) -> None:
    assert package_prefix == INSTALL / PACKAGE
    marker = package_prefix / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE
    assert marker.is_file()


def test_every_console_script_is_a_ros2_run_executable(package_prefix: Path) -> None:
    names = declared_console_scripts()
    assert {"mars-lander", "smoke_talker", "smoke_listener", "smoke_terrain"} <= set(names)
    missing = [n for n in names
               if not (package_prefix / "lib" / PACKAGE / n).is_file()
               or not os.access(package_prefix / "lib" / PACKAGE / n, os.X_OK)]
    assert not missing, (f"not executable under {package_prefix}/lib/{PACKAGE}: {missing} "
                         "(run `make setup` after adding to CONSOLE_SCRIPTS)")


def _stop(proc: subprocess.Popen[bytes]) -> None:
    """SIGINT (the nodes shut down cleanly), then SIGKILL if it is still alive after 5 s."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


def _exe(name: str) -> str:
    return str(INSTALL / PACKAGE / "lib" / PACKAGE / name)


@pytest.mark.ros
@pytest.mark.timeout(90)
def test_custom_message_passes_and_service_answers(ros_env: dict[str, str],
                                                   tmp_path: Path) -> None:
    servers = []
    try:
        for name, params in (("smoke_talker", ["thrust_n:=12.5", "rate_hz:=20.0"]),
                             ("smoke_terrain", ["plane_height:=0.25"])):
            args = [_exe(name), "--ros-args"]
            for p in params:
                args += ["-p", p]
            log = open(tmp_path / f"{name}.log", "wb")  # noqa: SIM115 - closed with the process
            servers.append(subprocess.Popen(args, env=ros_env, stdout=log,
                                            stderr=subprocess.STDOUT))
        result = subprocess.run(
            [_exe("smoke_listener"), "--ros-args", "-p", "exit_after:=3",
             "-p", "timeout_s:=30.0"],
            env=ros_env, capture_output=True, text=True, timeout=60)
    finally:
        for proc in servers:
            _stop(proc)
    out = result.stdout
    assert result.returncode == 0, f"listener failed:\n{out}\n{result.stderr}"
    received = [line for line in out.splitlines() if line.startswith("received ThrusterCommand")]
    assert len(received) >= 3
    assert all("thrust0=12.500 N" in line for line in received)
    assert "GetHeights answered success=True heights=[0.25, 0.25]" in out
    for proc in servers:  # both servers were still running until stopped, then exited cleanly
        assert proc.returncode in (0, -signal.SIGINT), proc.args


@pytest.mark.ros
@pytest.mark.timeout(30)
def test_listener_without_peers_times_out(ros_env: dict[str, str]) -> None:
    """Alone on the isolated domain, the listener sees nothing and reports failure."""
    result = subprocess.run(
        [_exe("smoke_listener"), "--ros-args", "-p", "exit_after:=1", "-p", "timeout_s:=1.5"],
        env=ros_env, capture_output=True, text=True, timeout=20)
    assert result.returncode == 1
    assert "timeout after 1.5 s: received=0 answered=False" in result.stdout
