"""Start the ROS 2 node graph as separate processes, wait for the landing, stop everything.

The same executables and parameters as ``launch/landing.launch.py`` (which needs ros2launch,
not installable here): ``dynamics_node``, a GNC executable (``gnc_node`` by default, any
executable that honours docs/icd.md), ``terrain_node`` when the terrain is generated, and
``recorder``. Each runs from ``<prefix>/lib/mars_lander/`` (what ``ros2 run`` uses), in its
own process group, on an isolated ROS domain (``ROS_DOMAIN_ID``, localhost discovery), with
its parameters in a YAML params file and its log in ``<log_dir>/<name>.log``.

Start: every node at once; the dynamics node itself waits until the GNC and the recorder
have matched (the recorder's ``/recorder/ready``), so no start order matters.
End of a run: the dynamics node exits by itself (t_end, at rest or abort) after publishing
``/lander/observations`` and writing its status file (lockstep.RunStatus); the recorder exits
after that message and a quiet drain, closing the bag; the others get SIGINT, then SIGTERM,
then SIGKILL (bounded waits). No process is left. ``GraphResult.exit_code`` says what
happened (exitcodes.EXIT_*: missed, rejected commands, GNC exited, aborted, diverged, a node
failed). No rclpy here: this module only builds command lines and environments.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from mars_lander_sim.common.errors import GraphError
from mars_lander_sim.common.paths import SOURCE_ROOT
from mars_lander_sim.core.landing_spec import LandingSpec
from mars_lander_sim.ros.exitcodes import EXIT_GNC_EXITED, EXIT_MEANING, EXIT_NODE_FAILED, EXIT_OK
from mars_lander_sim.ros.nodes import WATCH_PARENT_ENV

PACKAGE = "mars_lander"
REPO = SOURCE_ROOT
#: Fast DDS profile given to the graph's processes (writer heartbeat 50 ms; the file says why)
FASTDDS_PROFILE = Path(__file__).with_name("fastdds_graph.xml")


def package_lib_dir() -> Path:
    """``<prefix>/lib/mars_lander`` via the ament index (``ros2 run``'s lookup), else install/."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix

        try:
            return Path(get_package_prefix(PACKAGE)) / "lib" / PACKAGE
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    return REPO / "install" / PACKAGE / "lib" / PACKAGE


def executable(name: str) -> Path:
    """Path of an executable: a path as given, or ``<prefix>/lib/mars_lander/<name>``."""
    if os.sep in name:
        path = Path(name)
    else:
        path = package_lib_dir() / name
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise GraphError(f"executable {name!r} not found at {path} (run: make setup)")
    return path


def isolated_env(domain_id: int | None, log_dir: Path) -> dict[str, str]:
    """Environment of the children: isolated domain, localhost discovery, logs in log_dir."""
    env = dict(os.environ)
    if domain_id is None:
        domain_id = int(env.get("ROS_DOMAIN_ID", "") or (os.getpid() % 100 + 1))
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_LOG_DIR"] = str(log_dir / "ros")
    env["PYTHONUNBUFFERED"] = "1"
    env["RCUTILS_LOGGING_BUFFERED_STREAM"] = "0"  # log lines reach the log files at once
    env[WATCH_PARENT_ENV] = "1"  # a node ends when its graph's process is gone (no orphans)
    if FASTDDS_PROFILE.is_file() and not (env.get("FASTRTPS_DEFAULT_PROFILES_FILE")
                                          or env.get("FASTDDS_DEFAULT_PROFILES_FILE")):
        # 50 ms writer heartbeats: the dynamics' final wait for acknowledgements (fastdds_graph.xml)
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = env["FASTDDS_DEFAULT_PROFILES_FILE"] = str(FASTDDS_PROFILE)
    return _overlay(env)


def _overlay(env: dict[str, str]) -> dict[str, str]:
    """Put this repo's colcon install/ overlay in front (as install/setup.bash would)."""
    install = REPO / "install"
    prefixes = [install / p for p in (PACKAGE, "mars_lander_msgs") if (install / p).is_dir()]
    if not prefixes:
        return env
    pyver = f"python{sys.version_info.major}.{sys.version_info.minor}"
    for key, sub in (("AMENT_PREFIX_PATH", None), ("PYTHONPATH", f"lib/{pyver}/site-packages"),
                     ("LD_LIBRARY_PATH", "lib")):
        have = [p for p in env.get(key, "").split(os.pathsep) if p]
        add = [str(p / sub) for p in prefixes] if sub else [*map(str, prefixes), sys.prefix]
        env[key] = os.pathsep.join([*add, *[p for p in have if p not in add]])
    return env


def write_params(path: Path, params: Mapping[str, Any]) -> Path:
    """A ROS 2 params file applying ``params`` to every node name (``/**``)."""
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": dict(params)}}, sort_keys=True))
    return path


@dataclass
class NodeSpec:
    """One process of the graph: a name (log and params file), an executable, parameters."""

    name: str
    exe: str
    params: dict[str, Any] = field(default_factory=dict)


@dataclass
class GraphResult:
    """Exit codes (name -> code), the bag directory (or None), the log directory, the nodes
    that had ended before the dynamics node did, and the dynamics' status (or None)."""

    returncodes: dict[str, int | None]
    bag: Path | None
    log_dir: Path
    wall_s: float
    ended_early: dict[str, int] = field(default_factory=dict)
    status: dict[str, Any] | None = None

    @property
    def gnc_exit(self) -> int | None:
        """The GNC's exit code if it ended before the landing did, else None."""
        return self.ended_early.get("gnc")

    @property
    def exit_code(self) -> int:
        """What happened (exitcodes.EXIT_*): a failed node > diverged > aborted > GNC exited >
        rejected > missed commands > ok."""
        dyn = self.returncodes.get("dynamics_node")
        rec = self.returncodes.get("recorder", 0)
        if self.status is None or rec not in (0, None):
            return EXIT_NODE_FAILED
        code = int(self.status["exit_code"])
        if code in (EXIT_OK, 3, 4) and self.gnc_exit is not None:
            return EXIT_GNC_EXITED
        return code if dyn == code or dyn is None else EXIT_NODE_FAILED

    def problems(self) -> list[str]:
        """One line per thing that went wrong (empty for a clean run)."""
        out: list[str] = []
        st = self.status
        if st is None:
            out.append(f"dynamics_node ended with exit code {self.returncodes.get('dynamics_node')} "
                       f"and no status (log: {self.log_dir / 'dynamics_node.log'})")
        else:
            if st["missed"]:
                out.append(f"{st['missed']} missed commands (first: {st['first_problem']})")
            if st["rejected"]:
                out.append(f"{st['rejected']} rejected commands (first: {st['first_problem']})")
            out += [st[k] for k in ("aborted", "diverged") if st[k]]
        if self.gnc_exit is not None:
            out.append(f"the GNC exited during the run with exit code {self.gnc_exit} "
                       f"(log: {self.log_dir / 'gnc.log'})")
        rec = self.returncodes.get("recorder")
        if rec not in (0, None):
            out.append(f"recorder exited with {rec} (log: {self.log_dir / 'recorder.log'})")
        return out

    def summary(self) -> str:
        """``graph: <meaning> (exit N): problem; problem`` or ``graph: ok (exit 0)``."""
        code = self.exit_code
        text = "; ".join(self.problems())
        return f"graph: {EXIT_MEANING[code]} (exit {code})" + (f": {text}" if text else "")


def landing_nodes(dynamics: Mapping[str, Any], *, gnc: str | None = "gnc_node",
                  gnc_params: Mapping[str, Any] | None = None,
                  terrain_params: Mapping[str, Any] | None = None,
                  bag: Path | None = None, custom_data: Mapping[str, str] | None = None) -> list[NodeSpec]:
    """The node list of one landing (shared with launch/landing.launch.py).

    ``dynamics``: dynamics_node parameters (docs/graph.md); ``gnc``: executable name or path,
    None for no controller (the dynamics applies its timeout policy from the first step);
    ``terrain_params``: start terrain_node with these (and the dynamics asks its services);
    ``bag``: start the recorder (``custom_data`` in its metadata). Every node runs on the sim
    clock (``use_sim_time``); the dynamics waits for the recorder's readiness.
    """
    dyn = dict(dynamics)
    nodes: list[NodeSpec] = []
    if terrain_params is not None:
        nodes.append(NodeSpec("terrain_node", "terrain_node", {"use_sim_time": True, **dict(terrain_params)}))
        dyn["terrain"] = "service"
    if bag is not None:
        nodes.append(NodeSpec("recorder", "recorder", {"use_sim_time": True, "bag": str(bag),
                                                       "custom_data": json.dumps(dict(custom_data or {}),
                                                                                 sort_keys=True)}))
        dyn["wait_for_recorder"] = True
    if gnc:
        nodes.append(NodeSpec("gnc", gnc, {"use_sim_time": True, **dict(gnc_params or {})}))
    dyn["wait_for_gnc"] = bool(gnc)
    dyn.setdefault("expect_commands", bool(gnc))  # no GNC: zero thrust, no misses (unless forced)
    nodes.append(NodeSpec("dynamics_node", "dynamics_node", dyn))
    return nodes


class Graph:
    """Run a list of NodeSpecs as processes; the last one (dynamics_node) ends the run."""

    def __init__(self, nodes: list[NodeSpec], log_dir: Path, *, domain_id: int | None = None,
                 timeout_s: float = 600.0) -> None:
        self.nodes = nodes
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = isolated_env(domain_id, self.log_dir)
        self.timeout_s = timeout_s
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.ended_early: dict[str, int] = {}
        self._logs: list[Any] = []

    def log_path(self, name: str) -> Path:
        """The combined stdout/stderr log of node ``name``."""
        return self.log_dir / f"{name}.log"

    def start(self) -> None:
        """Start every node (each in its own session, so a signal reaches its whole group)."""
        try:
            for spec in self.nodes:
                params = write_params(self.log_dir / f"{spec.name}.params.yaml", spec.params)
                cmd = [str(executable(spec.exe)), "--ros-args", "--params-file", str(params)]
                log = self.log_path(spec.name).open("wb")
                self._logs.append(log)
                self.procs[spec.name] = subprocess.Popen(
                    cmd, env=self.env, stdout=log, stderr=subprocess.STDOUT,
                    stdin=subprocess.DEVNULL, start_new_session=True)
        except BaseException:
            self.stop()
            raise

    def wait(self) -> None:
        """Wait for the dynamics node (the last node) to end, within timeout_s; stop early when
        the recorder or terrain_node fails (the dynamics would wait for them in vain)."""
        main = self.procs[self.nodes[-1].name]
        deadline = time.monotonic() + self.timeout_s
        while main.poll() is None:
            for name in ("recorder", "terrain_node"):
                proc = self.procs.get(name)
                if proc is not None and proc.poll() not in (None, 0):
                    return
            if time.monotonic() > deadline:
                raise GraphError(f"the landing did not end within {self.timeout_s} s wall "
                                 f"(logs: {self.log_dir})")
            try:
                main.wait(timeout=0.1)
            except subprocess.TimeoutExpired:
                pass

    def _signal(self, name: str, sig: int) -> None:
        proc = self.procs[name]
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                pass

    def stop(self, recorder_grace_s: float = 10.0) -> None:
        """Let the recorder finish (it closes the bag), then stop every other process; the
        nodes that had ended by themselves before are kept in ``ended_early``."""
        main = self.procs.get(self.nodes[-1].name)
        if main is not None and main.poll() is not None:
            self.ended_early = {n: p.returncode for n, p in self.procs.items()
                                if p is not main and n != "recorder" and p.poll() is not None}
        if "recorder" in self.procs:
            for name in self.procs:  # the GNC and terrain_node are done: stop them meanwhile
                if name != "recorder" and self.procs[name] is not main:
                    self._signal(name, signal.SIGINT)
            try:
                self.procs["recorder"].wait(timeout=recorder_grace_s)
            except subprocess.TimeoutExpired:
                pass
        for sig, grace in ((signal.SIGINT, 5.0), (signal.SIGTERM, 3.0), (signal.SIGKILL, 2.0)):
            alive = [n for n, p in self.procs.items() if p.poll() is None]
            if not alive:
                break
            for name in alive:
                self._signal(name, sig)
            deadline = time.monotonic() + grace
            for name in alive:
                try:
                    self.procs[name].wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        for proc in self.procs.values():  # a group member may outlive its leader
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        for log in self._logs:
            log.close()

    def run(self) -> GraphResult:
        """start + wait + stop, always stopping; returns the exit codes."""
        t0 = time.monotonic()
        self.start()
        try:
            self.wait()
        finally:
            self.stop()
        bag = next((Path(s.params["bag"]) for s in self.nodes if s.name == "recorder"), None)
        status = None
        status_file = self.nodes[-1].params.get("status_file")
        if status_file and Path(status_file).is_file():
            status = json.loads(Path(status_file).read_text())
        return GraphResult({n: p.returncode for n, p in self.procs.items()}, bag, self.log_dir,
                           time.monotonic() - t0, dict(self.ended_early), status)


def resolve_landing(case: str = "", conditions: Mapping[str, float] | None = None,
                    config: str = "", overrides: Mapping[str, Any] | None = None,
                    thrusters: str | bool | None = "auto", t_end: float = 0.0,
                    site: tuple[float, float] = (0.0, 0.0), terrain: str = "plane") -> LandingSpec:
    """``LandingSpec.resolve`` with the argument order of the former graph resolver."""
    return LandingSpec.resolve(case or None, conditions, overrides=overrides, terrain=terrain, site=site,
                               thrusters=thrusters, config=config or None, t_end=t_end or None)


def dynamics_params(spec: LandingSpec, **extra: Any) -> dict[str, Any]:
    """dynamics_node parameters for ``spec`` (``LandingSpec.to_params``) plus ``extra``."""
    return {**spec.to_params(), **extra}


def run_landing_graph(spec: LandingSpec, record_dir: Path, *, gnc: str | None = "gnc_node",
                      gnc_params: Mapping[str, Any] | None = None,
                      terrain_params: Mapping[str, Any] | None = None,
                      dynamics_extra: Mapping[str, Any] | None = None,
                      domain_id: int | None = None, timeout_s: float = 600.0) -> GraphResult:
    """Run one landing as the node graph, recorded to ``record_dir/bag`` (logs in .../log).

    ``terrain_params``: start terrain_node with these (``spec.terrain`` should be 'service');
    otherwise the dynamics uses the spec's own terrain. GraphError if the graph cannot start;
    what happened in the run is ``result.exit_code`` / ``result.summary()``.
    """
    record_dir = Path(record_dir)
    if record_dir.exists() and any(record_dir.iterdir()):
        raise GraphError(f"record directory {record_dir} is not empty")
    try:
        (record_dir / "log").mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise GraphError(f"cannot create record directory {record_dir}: {err.strerror or err}") from err
    dyn = dynamics_params(spec, status_file=str(record_dir / "log" / "dynamics_status.json"),
                          **dict(dynamics_extra or {}))
    nodes = landing_nodes(dyn, gnc=gnc, gnc_params=gnc_params, terrain_params=terrain_params,
                          bag=record_dir / "bag", custom_data=spec.to_custom_data())
    return Graph(nodes, record_dir / "log", domain_id=domain_id, timeout_s=timeout_s).run()
