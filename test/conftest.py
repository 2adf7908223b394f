"""Shared fixtures: the project's paths and an isolated ROS 2 environment for subprocesses.

`ros_env` gives each test a dict of environment variables for the processes it starts:
a ROS_DOMAIN_ID reserved for this test process (domain_coordinator), discovery limited to
localhost, ROS_LOG_DIR in the test's tmp dir, and the colcon install/ overlay of this repo
(AMENT_PREFIX_PATH, PYTHONPATH, LD_LIBRARY_PATH), so the tests work with or without
`source scripts/env.sh`. The pytest process itself never imports rclpy: start nodes with
subprocess (or multiprocessing spawn), never fork.
"""
from __future__ import annotations

import importlib.util
import itertools
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from cpu_bound import cpu_s  # test/ is on sys.path (the rootdir conftest)

REPO = Path(__file__).resolve().parents[1]
INSTALL = REPO / "install"
OVERLAY_PACKAGES = ("mars_lander", "mars_lander_msgs")


def _prepend(paths: list[Path], current: str | None) -> str:
    parts = [str(p) for p in paths if p.exists()]
    parts += [p for p in (current or "").split(os.pathsep) if p and p not in parts]
    return os.pathsep.join(parts)


def overlay_env(base: dict[str, str] | None = None) -> dict[str, str]:
    """A copy of `base` (default os.environ) with this repo's install/ overlay in front."""
    env = dict(os.environ if base is None else base)
    pyver = f"python{sys.version_info.major}.{sys.version_info.minor}"
    prefixes = [INSTALL / pkg for pkg in OVERLAY_PACKAGES]
    env["AMENT_PREFIX_PATH"] = _prepend(prefixes + [Path(sys.prefix)], env.get("AMENT_PREFIX_PATH"))
    env["PYTHONPATH"] = _prepend([p / "lib" / pyver / "site-packages" for p in prefixes],
                                 env.get("PYTHONPATH"))
    env["LD_LIBRARY_PATH"] = _prepend([p / "lib" for p in prefixes], env.get("LD_LIBRARY_PATH"))
    return env


@pytest.fixture(scope="session")
def ros_domain_id() -> Iterator[int]:
    """A ROS_DOMAIN_ID (1..100) reserved for this pytest process while the session lasts."""
    if importlib.util.find_spec("rclpy") is None or importlib.util.find_spec(
            "domain_coordinator") is None:
        pytest.skip("ROS 2 Jazzy wheels not installed in this interpreter: run `make setup`")
    import domain_coordinator

    # Start the search at a pid-dependent place so parallel sessions rarely probe the same ids.
    candidates = itertools.count(os.getpid() % 100)

    def selector() -> int:
        return next(candidates) % 100 + 1

    with domain_coordinator.domain_id(selector) as domain:
        yield int(domain)


@pytest.fixture
def ros_env(ros_domain_id: int, tmp_path: Path,
            monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    """Environment for ROS processes started by this test (also applied to os.environ)."""
    if not (INSTALL / "mars_lander_msgs").is_dir():
        pytest.fail(f"{INSTALL}/mars_lander_msgs missing: run `make setup` first")
    log_dir = tmp_path / "ros_log"
    log_dir.mkdir()
    settings = {
        "ROS_DOMAIN_ID": str(ros_domain_id),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "ROS_LOG_DIR": str(log_dir),
        "RCUTILS_LOGGING_BUFFERED_STREAM": "0",
        "PYTHONUNBUFFERED": "1",
    }
    env = overlay_env()
    env.update(settings)
    for key in ("AMENT_PREFIX_PATH", "PYTHONPATH", "LD_LIBRARY_PATH", *settings):
        monkeypatch.setenv(key, env[key])
    return env


@pytest.fixture
def node_groups() -> Iterator[dict[str, subprocess.Popen[bytes]]]:
    """Hand-started node processes (each its own session, `start_new_session=True`), by name: at
    teardown each still running gets SIGINT on its process group, then SIGKILL after 10 s."""
    procs: dict[str, subprocess.Popen[bytes]] = {}
    yield procs
    for p in procs.values():
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGINT)
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


# The two warm-ups run as two processes at once (each compiles into the shared on-disk cache;
# numba writes each cache file to a temporary name and renames it, so concurrent writers are safe):
# in session 13's fresh clone on this 2-core machine both were ready in 354 s, where session 12's,
# one after the other, took 801 s (docs/performance.md, "Session 13").
_WARM_DEFAULT = "from mars_lander_sim.campaign.engine import warm_process; warm_process()\n"
# the sdirk2w copy of the step (`kernel.advance_w`), which a default run never compiles but
# test_fine_kick_w.py does
_WARM_SDIRK2W = (
    "import numpy as np\n"
    "from mars_lander_sim.campaign.engine import CONDITION_FIELDS\n"
    "from mars_lander_sim.core.config import load_lander_config\n"
    "from mars_lander_sim.core.conditions import ConditionsBatch\n"
    "from mars_lander_sim.core.simulate import simulate\n"
    "from mars_lander_terrain.features import FeatureTerrain\n"
    "from mars_lander_terrain.surface import PlaneSurface\n"
    "cfg = load_lander_config().with_updates(**{'sim.fine_scheme': 'sdirk2w'})\n"
    "field = FeatureTerrain(PlaneSurface(0.0, 0.0), np.zeros((0, 3)), np.zeros((0, 3)), (0.0, 10.0, 0.0, 10.0))\n"
    "simulate(cfg, ConditionsBatch(**{f: np.zeros(1) for f in CONDITION_FIELDS}), field, np.array([[5.0, 5.0]]), t_end=0.02)\n")
# A warm-up is stopped when its process has used WARM_TIMEOUT_S of CPU (a compile that hangs burns
# CPU), or at WARM_WALL_S whatever it used: session 14's first fresh clone, run while two helpers'
# compiles and runs shared the 2 cores (load 7-9), was stopped by a 1800 s wall bound with only
# ~520 CPU s used by each compile, and every test that compiled after it failed.
WARM_TIMEOUT_S = 1800.0
WARM_WALL_S = 3600.0


def pytest_collection_finish(session: pytest.Session) -> None:
    """Compile the numba kernels into their on-disk cache once, before the first test, outside
    every test's timeout (pytest.ini: 120 s): on a fresh clone the first compile of the stepper's
    `advance` takes several minutes on this 2-core machine, and it would otherwise fall inside
    whichever test happens to run first. Clean subprocesses (the pytest process stays free of numba
    and never forks after rclpy), the default kernel and the sdirk2w copy in parallel; with a warm
    cache it takes a few seconds. A failure is reported and left to the tests themselves to show."""
    if session.config.option.collectonly or not session.items:
        return
    import tempfile
    import time

    t0 = time.monotonic()
    env = overlay_env()
    logs = {name: tempfile.TemporaryFile("w+") for name in ("default", "sdirk2w")}  # not a pipe: never blocks
    procs = {name: subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.DEVNULL,
                                    stderr=logs[name], text=True)
             for name, code in (("default", _WARM_DEFAULT), ("sdirk2w", _WARM_SDIRK2W))}
    failures: list[str] = []
    took: dict[str, float] = {}
    while len(took) < len(procs):
        wall = time.monotonic() - t0
        for name, p in procs.items():
            if name in took:
                continue
            if p.poll() is not None:
                took[name] = time.monotonic() - t0
                if p.returncode != 0:
                    logs[name].seek(0)
                    err = logs[name].read()
                    failures.append(f"{name}: {(err.strip().splitlines() or ['?'])[-1]}")
                continue
            cpu = cpu_s(p.pid)
            if wall > WARM_WALL_S or (cpu if cpu is not None else wall) > WARM_TIMEOUT_S:
                p.kill()
                p.wait()
                took[name] = wall
                used = "" if cpu is None else f", {cpu:.0f} CPU s"
                failures.append(f"{name}: stopped after {wall:.0f} s{used} (bounds {WARM_TIMEOUT_S:.0f} CPU s, "
                                f"{WARM_WALL_S:.0f} s)")
        time.sleep(0.2)
    for log in logs.values():
        log.close()
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    each = ", ".join(f"{k} {v:.0f} s" for k, v in took.items())
    msg = (f"numba kernels ready in {time.monotonic() - t0:.0f} s ({each})" if not failures
           else "warning: kernel warm-up failed: " + "; ".join(failures))
    if reporter is not None:
        reporter.write_line(msg)
