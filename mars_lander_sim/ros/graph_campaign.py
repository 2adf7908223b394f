"""The graph backend of a campaign: one landing through the lockstep ROS 2 graph, faults counted.

`run_graph_landing` starts `dynamics_node` (the campaign's terrain file loaded by the dynamics
itself, so its terrain is the in-process one bit for bit), the GNC executable under test and a
`recorder` of the four topics that tell what happened (/lander/imu, /gnc/thrust_cmd,
/lander/phase, /lander/observations), on a ROS domain id reserved for this process
(`domain_coordinator`, a port per id, so parallel graphs never share a domain), waits for the
landing (bounded wall time), stops every process and reads the bag:

- the six observations and the verdict: the dynamics' own /lander/observations (computed by
  `criteria.observations` on the same Stepper as in-process, float64 on the wire);
- the GNC faults: the dynamics' own status file (`lockstep.RunStatus`: control periods
  without a command in time (missed), commands refused as NaN, inf, negative or over the limit
  (rejected), aborted, diverged) and the GNC's exit code if it ended before the landing did.

No rclpy here (the nodes are processes); nothing above the ROS layer is imported.
"""
from __future__ import annotations

import contextlib
import itertools
import os
import shutil
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from mars_lander_sim.common.errors import BagError, GraphError, LanderError
from mars_lander_sim.core.landing_spec import LandingSpec
from mars_lander_sim.core.obs_schema import SI_NAMES
from mars_lander_sim.ros.graph import Graph, dynamics_params, landing_nodes

#: Topics recorded per landing: enough for the verdict and the fault counts (no 1 kHz state).
TOPICS = ("/lander/imu", "/gnc/thrust_cmd", "/lander/phase", "/lander/observations")
OUTPUTS = SI_NAMES  # the six, SI, as criteria.Observations names them
GNC = "gnc"

_DOMAIN: list[int] = []
_HOLD = contextlib.ExitStack()


def reserved_domain_id() -> int:
    """A ROS_DOMAIN_ID (1..100) reserved for this process while it lives (domain_coordinator
    holds a port per id; without it, a pid-derived id)."""
    if _DOMAIN:
        return _DOMAIN[0]
    try:
        import domain_coordinator
    except ImportError:
        _DOMAIN.append(os.getpid() % 100 + 1)
        return _DOMAIN[0]
    candidates = itertools.count(os.getpid() % 100)
    _DOMAIN.append(int(_HOLD.enter_context(
        domain_coordinator.domain_id(lambda: next(candidates) % 100 + 1))))
    return _DOMAIN[0]


def _nan_result(status: str, exit_code: int = -1) -> dict[str, Any]:
    out: dict[str, Any] = {k: float("nan") for k in OUTPUTS}
    out.update(stable=False, failure="graph_error", gnc_missed=0, gnc_rejected=0,
               gnc_exit=exit_code, gnc_status=status)
    return out


def read_observations(bag: Path) -> dict[str, Any] | None:
    """The dynamics' own /lander/observations of a recorded landing (None if absent)."""
    from mars_lander_sim.ros.bagio import BagReader
    from mars_lander_sim.ros.graphmsgs import observations_dict

    obs = None
    with BagReader(bag) as reader:
        for _topic, _t, msg in reader.messages(["/lander/observations"]):
            obs = observations_dict(msg)
    return obs


def fault_status(status: Mapping[str, Any] | None, gnc_exit: int | None) -> str:
    """'ok' or the ';'-joined faults of a run: silent (no period answered), missed, rejected,
    aborted, diverged, crashed (the GNC exited during the run), graph_error (no status)."""
    if status is None:
        return "graph_error" + (";crashed" if gnc_exit is not None else "")
    out = []
    if status["missed"] and status["missed"] >= status["periods"]:
        out.append("silent")
    elif status["missed"]:
        out.append("missed")
    if status["rejected"]:
        out.append("rejected")
    out += [k for k in ("aborted", "diverged") if status[k]]
    if gnc_exit is not None:
        out.append("crashed")
    return ";".join(out) or "ok"


def run_graph_landing(*, gnc: str, conditions: Mapping[str, float], site_xy: tuple[float, float],
                      terrain_file: str, t_end: float, work_dir: Path,
                      lander_config: str | None = None, thrusters_on: bool = True,
                      gnc_params: Mapping[str, Any] | None = None, gnc_timeout_s: float = 2.0,
                      timeout_policy: str = "zero", wall_timeout_s: float = 900.0,
                      keep_bag: bool = False, extensions: str | None = None) -> dict[str, Any]:
    """One landing through the graph with the GNC executable `gnc` (name in lib/mars_lander or
    a path). Returns the six observations (SI: l_min, h_min m, alpha_e_max rad, d_s_max m,
    a_max m/s^2, psi rad), stable, failure, gnc_missed, gnc_rejected (control periods), gnc_exit
    (the GNC's exit code if it ended before the landing did, else -1), gnc_status
    (`fault_status`), wall_s. Never raises for a faulty GNC: a landing the graph could not
    finish is failure 'graph_error' with NaN outputs."""
    work = Path(work_dir)
    if work.exists():
        shutil.rmtree(work)  # a landing lost in a killed run: start it again from nothing
    (work / "log").mkdir(parents=True)
    t0 = time.monotonic()
    spec = LandingSpec.resolve(None, dict(conditions), overrides={}, terrain=terrain_file, site=site_xy,
                               thrusters="on" if thrusters_on else "off", config=lander_config or None,
                               t_end=t_end, extensions=extensions)  # the dynamics_node loads the extensions
    status_file = work / "log" / "dynamics_status.json"
    dyn = dynamics_params(spec, status_file=str(status_file), timeout_policy=timeout_policy,
                          gnc_timeout_s=gnc_timeout_s)
    bag = work / "bag"
    nodes = landing_nodes(dyn, gnc=gnc, gnc_params=dict(gnc_params or {}), bag=bag,
                          custom_data=spec.to_custom_data())
    for node in nodes:
        if node.name == "recorder":
            node.params["topics"] = list(TOPICS)
    graph = Graph(nodes, work / "log", domain_id=reserved_domain_id(), timeout_s=wall_timeout_s)
    try:
        result = graph.run()
    except GraphError as err:  # did not start, or did not end within wall_timeout_s
        res = _nan_result("graph_timeout" if "did not end" in str(err) else "graph_error",
                          graph.ended_early.get(GNC, -1) if hasattr(graph, "ended_early") else -1)
        res.update(wall_s=time.monotonic() - t0, detail=str(err))
        return res
    status = result.status
    gnc_exit = result.gnc_exit
    obs = None
    try:
        obs = read_observations(bag)
    except (BagError, LanderError, OSError):
        obs = None
    if not keep_bag:
        shutil.rmtree(bag, ignore_errors=True)
    text = fault_status(status, gnc_exit)
    if obs is None or status is None:
        res = _nan_result(text if "graph_error" in text else text + ";graph_error",
                          -1 if gnc_exit is None else int(gnc_exit))
    else:
        res = {**{k: obs[k] for k in OUTPUTS}, "stable": obs["stable"], "failure": obs["failure"],
               "gnc_exit": -1 if gnc_exit is None else int(gnc_exit), "gnc_status": text}
    if status is not None:
        res.update(gnc_missed=int(status["missed"]), gnc_rejected=int(status["rejected"]))
    res["wall_s"] = time.monotonic() - t0
    res["detail"] = result.summary()
    return res
