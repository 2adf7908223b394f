"""Start the ROS 2 node graph as separate processes, wait for the landing, stop everything.

The same executables and parameters as ``launch/landing.launch.py`` (which needs ros2launch,
not installable here): ``dynamics_node``, a GNC executable (``gnc_node`` by default, any
executable that honours docs/icd.md), ``terrain_node`` when the terrain is generated, and
``recorder``. Each runs from ``<prefix>/lib/mars_lander/`` (what ``ros2 run`` uses), in its
own process group, on an isolated ROS domain (``ROS_DOMAIN_ID``, localhost discovery), with
its parameters in a YAML params file and its log in ``<log_dir>/<name>.log``.

End of a run: the dynamics node exits by itself (t_end, at rest or abort) after publishing
``/lander/observations``; the recorder exits after that message and a quiet drain, closing the
bag; the others get SIGINT, then SIGTERM, then SIGKILL (bounded waits). No process is left.
No rclpy here: this module only builds command lines and environments.
"""
from __future__ import annotations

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

PACKAGE = "mars_lander"
REPO = SOURCE_ROOT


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
    #: a log line the node prints once ready; the nodes after it start only then
    ready: str | None = None


@dataclass
class GraphResult:
    """Exit codes (name -> code), the bag directory (or None), the log directory."""

    returncodes: dict[str, int | None]
    bag: Path | None
    log_dir: Path
    wall_s: float


def landing_nodes(dynamics: Mapping[str, Any], *, gnc: str | None = "gnc_node",
                  gnc_params: Mapping[str, Any] | None = None,
                  terrain_params: Mapping[str, Any] | None = None,
                  bag: Path | None = None) -> list[NodeSpec]:
    """The node list of one landing (shared with launch/landing.launch.py).

    ``dynamics``: dynamics_node parameters (docs/graph.md); ``gnc``: executable name or path,
    None for no controller (the dynamics applies its timeout policy from the first step);
    ``terrain_params``: start terrain_node with these (and the dynamics asks its services).
    """
    dyn = dict(dynamics)
    nodes: list[NodeSpec] = []
    if terrain_params is not None:
        nodes.append(NodeSpec("terrain_node", "terrain_node", dict(terrain_params)))
        dyn["terrain"] = "service"
    if bag is not None:
        nodes.append(NodeSpec("recorder", "recorder", {"bag": str(bag)}))
        dyn["wait_for_recorder"] = True
    if gnc:
        if bag is not None:  # the recorder must hear the GNC's first command
            nodes[-1].ready = "publisher seen on /gnc/thrust_cmd"
        nodes.append(NodeSpec("gnc", gnc, {"use_sim_time": True, **dict(gnc_params or {})}))
    dyn["wait_for_gnc"] = bool(gnc)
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
                if spec is self.nodes[-1]:
                    self._wait_ready()
                self.procs[spec.name] = subprocess.Popen(
                    cmd, env=self.env, stdout=log, stderr=subprocess.STDOUT,
                    stdin=subprocess.DEVNULL, start_new_session=True)
        except BaseException:
            self.stop()
            raise

    def _wait_ready(self, timeout_s: float = 60.0) -> None:
        """Wait until every started node with a ``ready`` line has printed it (bounded)."""
        deadline = time.monotonic() + timeout_s
        for spec in self.nodes[:-1]:
            while spec.ready and spec.ready not in self.log_path(spec.name).read_text(
                    errors="replace"):
                if self.procs[spec.name].poll() is not None:
                    raise GraphError(f"{spec.name} exited during start-up "
                                     f"(log: {self.log_path(spec.name)})")
                if time.monotonic() > deadline:
                    raise GraphError(f"{spec.name} not ready within {timeout_s} s "
                                     f"(no {spec.ready!r} in {self.log_path(spec.name)})")
                time.sleep(0.05)

    def wait(self) -> None:
        """Wait for the dynamics node (the last node) to end, within timeout_s."""
        main = self.procs[self.nodes[-1].name]
        try:
            main.wait(timeout=self.timeout_s)
        except subprocess.TimeoutExpired as err:
            raise GraphError(f"the landing did not end within {self.timeout_s} s wall "
                             f"(logs: {self.log_dir})") from err

    def _signal(self, name: str, sig: int) -> None:
        proc = self.procs[name]
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                pass

    def stop(self, recorder_grace_s: float = 10.0) -> None:
        """Let the recorder finish (it closes the bag), then stop every other process."""
        if "recorder" in self.procs:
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
        return GraphResult({n: p.returncode for n, p in self.procs.items()}, bag, self.log_dir,
                           time.monotonic() - t0)


@dataclass(frozen=True)
class Landing:
    """One landing for the graph: ``mars_lander_sim.core.landing.setup_landing``'s result (the one
    place a case name is resolved) plus what was asked (config path, overrides, case, t_end),
    so that node parameters and a bag's custom_data can rebuild it.
    """

    setup: Any
    t_end: float
    config_path: str
    overrides: dict[str, Any]
    case: str
    terrain: str = "plane"

    @property
    def cfg(self) -> Any:
        """LanderConfig with the case's and the user's overrides."""
        return self.setup.cfg

    @property
    def conditions(self) -> Any:
        """LandingConditions (user units)."""
        return self.setup.conditions

    @property
    def thrusters_on(self) -> bool:
        """Attitude thrusters on."""
        return bool(self.setup.thrusters_on)

    @property
    def site(self) -> tuple[float, float]:
        """Landing site (x, y), m."""
        return (float(self.setup.site[0]), float(self.setup.site[1]))

    def plane(self) -> Any:
        """The landing's surface (the conditions' plane, or the terrain file's terrain)."""
        return self.setup.surface

    def custom_data(self) -> dict[str, str]:
        """The bag metadata keys that let `mars-lander evaluate` rebuild the config."""
        import json

        return {"mars_lander.config": self.config_path,
                "mars_lander.overrides": json.dumps(self.overrides, sort_keys=True),
                "mars_lander.case": self.case, "mars_lander.thrusters_on": str(self.thrusters_on)}


def resolve_landing(case: str = "", conditions: Mapping[str, float] | None = None,
                    config: str = "", overrides: Mapping[str, Any] | None = None,
                    thrusters: str | bool | None = "auto", t_end: float = 0.0,
                    site: tuple[float, float] = (0.0, 0.0), terrain: str = "plane") -> Landing:
    """Resolve a landing with ``setup_landing`` (case conditions updated by ``conditions``).

    ``thrusters``: "auto"/None (the case's setting, else on), "on"/True, "off"/False;
    ``t_end`` 0: the config's sim.t_end; ``terrain``: "plane" or a terrain file (.npz).
    """
    from mars_lander_sim.common.errors import ConditionsError
    from mars_lander_sim.core.landing import setup_landing

    table = {"auto": None, "on": True, "off": False, None: None, True: True, False: False}
    if thrusters not in table:
        raise ConditionsError(f"thrusters must be auto, on or off, not {thrusters!r}")
    setup = setup_landing(case or None, dict(overrides or {}), dict(conditions or {}), terrain,
                          (float(site[0]), float(site[1])), table[thrusters], config or None)
    over = dict(overrides or {})
    if case:
        from mars_lander_sim.core.conditions import load_cases

        over = {**(load_cases()[case].get("overrides") or {}), **over}
    return Landing(setup, float(t_end) if t_end > 0 else float(setup.cfg.sim.t_end), config,
                   over, case, terrain)


def dynamics_params(landing: Landing, **extra: Any) -> dict[str, Any]:
    """dynamics_node parameters for ``landing`` (the same in launch/landing.launch.py)."""
    import json

    from mars_lander_sim.core.conditions import FIELDS

    params: dict[str, Any] = {"case": landing.case, "config": landing.config_path,
                              "terrain": landing.terrain,
                              "overrides": json.dumps(landing.overrides, sort_keys=True),
                              "thrusters": "on" if landing.thrusters_on else "off",
                              "t_end": landing.t_end, "site_x": landing.site[0],
                              "site_y": landing.site[1]}
    params.update({f: float(getattr(landing.conditions, f)) for f in FIELDS})
    params.update(extra)
    return params


def run_landing_graph(landing: Landing, record_dir: Path, *, gnc: str | None = "gnc_node",
                      gnc_params: Mapping[str, Any] | None = None,
                      terrain_params: Mapping[str, Any] | None = None,
                      dynamics_extra: Mapping[str, Any] | None = None,
                      domain_id: int | None = None, timeout_s: float = 600.0) -> GraphResult:
    """Run one landing as the node graph, recorded to ``record_dir/bag`` (logs in .../log).

    ``terrain_params``: start terrain_node with these (generated terrain, service mode);
    otherwise the dynamics uses the conditions' plane. Raises GraphError if a node failed.
    """
    import json

    record_dir = Path(record_dir)
    if record_dir.exists() and any(record_dir.iterdir()):
        raise GraphError(f"record directory {record_dir} is not empty")
    bag = record_dir / "bag"
    dyn = dynamics_params(landing, **dict(dynamics_extra or {}))
    nodes = landing_nodes(dyn, gnc=gnc, gnc_params=gnc_params, terrain_params=terrain_params,
                          bag=bag)
    for spec in nodes:
        if spec.name == "recorder":
            spec.params["custom_data"] = json.dumps(landing.custom_data())
    result = Graph(nodes, record_dir / "log", domain_id=domain_id, timeout_s=timeout_s).run()
    code = result.returncodes.get("dynamics_node")
    if code != 0:
        tail = (record_dir / "log" / "dynamics_node.log").read_text(errors="replace")[-600:]
        raise GraphError(f"dynamics_node exited with {code}: {tail.strip().splitlines()[-1:]}")
    if result.returncodes.get("recorder") not in (0, None):
        raise GraphError(f"recorder exited with {result.returncodes['recorder']} "
                         f"(log: {record_dir / 'log' / 'recorder.log'})")
    return result
