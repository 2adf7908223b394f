"""A node the graph started ends by itself when the graph's process is gone (a SIGKILLed
campaign worker, a test runner that timed out) instead of living on as an orphan; a node
started by hand (`ros2 run`, no WATCH_PARENT_ENV) does not watch its parent."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mars_lander_sim.ros.nodes import WATCH_PARENT_ENV, watch_parent


def test_the_watch_runs_only_under_the_graph(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(WATCH_PARENT_ENV, raising=False)
    assert watch_parent("x") is False  # by hand: never watches (and starts no thread)
    monkeypatch.setenv(WATCH_PARENT_ENV, "0")
    assert watch_parent("x") is False


def _alive(pid: int) -> bool:
    """Running (not gone, not a zombie waiting for init to reap it)."""
    try:
        state = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "\nState:\tZ" not in state


#: The graph's side, in its own process: start gnc_node exactly as Graph.start does (its own
#: session, the graph's environment), print its pid, then wait to be killed.
_PARENT = """
import json, subprocess, sys, time
from pathlib import Path
from mars_lander_sim.ros.graph import executable, isolated_env
log_dir = Path(sys.argv[1])
env = isolated_env(int(sys.argv[2]), log_dir)
log = (log_dir / "gnc_node.log").open("wb")
p = subprocess.Popen([str(executable("gnc_node"))], env=env, stdout=log, stderr=subprocess.STDOUT,
                     stdin=subprocess.DEVNULL, start_new_session=True)
print(json.dumps({"pid": p.pid}), flush=True)
time.sleep(600)
"""


@pytest.mark.ros
def test_a_graph_node_ends_when_its_graph_is_killed(tmp_path: Path, ros_env: dict[str, str],
                                                    ros_domain_id: int) -> None:
    parent = subprocess.Popen([sys.executable, "-c", _PARENT, str(tmp_path), str(ros_domain_id)],
                              env=ros_env, stdout=subprocess.PIPE, text=True)
    try:
        assert parent.stdout is not None
        pid = json.loads(parent.stdout.readline())["pid"]
        deadline = time.monotonic() + 60.0  # the node's start-up (imports, rclpy.init) under load
        log = tmp_path / "gnc_node.log"
        while time.monotonic() < deadline and b"ready" not in (log.read_bytes() if log.exists() else b""):
            if not _alive(pid):
                pytest.fail(f"gnc_node ended before its parent was killed: {log.read_text()}")
            time.sleep(0.2)
        time.sleep(1.0)  # spinning, its watch started after rclpy.init
        assert _alive(pid)
        parent.kill()  # SIGKILL: no clean-up of the graph's side can run
        parent.wait(timeout=10)
        deadline = time.monotonic() + 15.0
        while _alive(pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _alive(pid), "gnc_node outlived its graph by 15 s"
        assert "the process that started it" in log.read_text()
    finally:
        if parent.poll() is None:
            parent.kill()
        try:
            os.killpg(pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError, UnboundLocalError):
            pass
