"""Executable `dynamics_node`: the touchdown model as the graph's clock master, in lockstep.

At each control instant t_k it publishes /clock, /lander/imu, /lander/pose, waits for the
/gnc/thrust_cmd whose header.stamp equals t_k, advances one period and publishes a
/lander/state per output instant and /lander/phase events; at the end /lander/observations.
A missing, late or malformed command is handled by `timeout_policy` (docs/icd.md). The logic
is `mars_lander_sim.ros.lockstep.LockstepRun`; parameters: docs/graph.md.
"""
from __future__ import annotations

import json
import math
import sys
import time

import numpy as np
import rclpy
from mars_lander_msgs.msg import ThrusterCommand
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from mars_lander_sim.ros import bagio, graphmsgs as gm
from mars_lander_sim.core.conditions import FIELDS
from mars_lander_sim.common.errors import LanderError, PhysicsError
from mars_lander_sim.ros.graph import resolve_landing
from mars_lander_sim.ros.lockstep import LockstepRun
from mars_lander_sim.ros.nodes.common import LATCHED_QOS, PUB_QOS, SUB_QOS, declare, msg_class, spin_node
from mars_lander_sim.ros.nodes.terrain_client import service_surface
from mars_lander_terrain.errors import TerrainError

POLICIES = ("zero", "hold", "abort")


class DynamicsNode(Node):
    """Publishes sensors, waits for the matching command, steps the core."""

    def __init__(self) -> None:
        super().__init__("dynamics_node")
        d = lambda *a, **k: declare(self, *a, **k)  # noqa: E731
        case = d("case", "", "named case of config/cases.yaml ('' = conditions only)")
        self.terrain = d("terrain", "plane", "plane (the conditions' slope), service "
                         "(terrain_node's patches) or a terrain file (.npz)")
        cond = {f: d(f, math.nan, f"landing condition {f} (NaN = the case's value or 0)")
                for f in FIELDS}
        self.landing = resolve_landing(
            case, {k: v for k, v in cond.items() if not math.isnan(v)},
            d("config", "", "lander config YAML ('' = config/lander.yaml)"),
            json.loads(d("overrides", "{}", "JSON object of dotted lander-config overrides")),
            d("thrusters", "auto", "attitude thrusters: auto (the case's), on, off"),
            d("t_end", 0.0, "end of the run, s (0 = sim.t_end)", 0.0, 600.0),
            (d("site_x", 0.0, "landing site x, m"), d("site_y", 0.0, "landing site y, m")),
            "plane" if self.terrain == "service" else self.terrain)
        self.timeout_s = d("gnc_timeout_s", 2.0, "wall time to wait for a command, s", 0.001, 600.0)
        self.policy = d("timeout_policy", "zero", "on a missing or bad command: zero, hold, abort")
        self.lost_after = d("gnc_lost_after", 5, "consecutive misses before no more waiting", 1, 10**6)
        self.wait_gnc = d("wait_for_gnc", True, "wait for a GNC on /lander/imu before starting")
        self.wait_rec = d("wait_for_recorder", False, "wait for a recorder before starting")
        self.discovery_s = d("discovery_timeout_s", 30.0, "max wait for peers, s", 0.0, 600.0)
        if self.policy not in POLICIES:
            raise LanderError(f"timeout_policy must be one of {POLICIES}, not {self.policy!r}")
        self.store = bagio.typestore()
        self.pubs = {t: self.create_publisher(msg_class(bagio.TOPIC_TYPES[t]), t,
                                              LATCHED_QOS if t == "/terrain/description" else PUB_QOS)
                     for t in ("/clock", "/lander/imu", "/lander/pose", "/lander/state",
                               "/lander/phase", "/lander/observations", "/terrain/description")}
        self.executor_ = SingleThreadedExecutor()  # one executor: rclpy.spin_once re-adds the node
        self.executor_.add_node(self)
        self.cmds: dict[int, np.ndarray] = {}
        self.create_subscription(ThrusterCommand, "/gnc/thrust_cmd", self._on_cmd, SUB_QOS)
        if self.terrain == "service":
            surface = service_surface(self, self.executor_, self.discovery_s)
        else:
            surface = self.landing.plane()
        lg = self.landing
        self.run = LockstepRun(lg.cfg, lg.conditions, surface, lg.site,
                               thrusters_on=lg.thrusters_on, t_end=lg.t_end)
        self.misses = self.consecutive = 0
        self.last = np.zeros(10)

    def _on_cmd(self, msg: ThrusterCommand) -> None:
        t_ns = gm.stamp_ns(msg.header)
        if t_ns < self.run.t_ns:
            self.get_logger().warning(f"late command for t={t_ns * 1e-9:.3f} s ignored")
            return
        self.cmds[t_ns] = np.asarray(msg.thrust, dtype=float)

    def publish(self, msgs: list) -> None:
        """Publish rosbags messages as CDR bytes (one serialiser for bags and topics)."""
        for topic, msg in msgs:
            self.pubs[topic].publish(bytes(self.store.serialize_cdr(msg, msg.__msgtype__)))

    def wait_for_peers(self) -> None:
        """Wait (bounded) until the GNC and the recorder have matched our publishers."""
        need = [("/lander/imu", self.wait_gnc), ("/lander/observations", self.wait_rec)]
        deadline = time.monotonic() + self.discovery_s
        while time.monotonic() < deadline:
            gnc_ok = not self.wait_gnc or (self.count_publishers("/gnc/thrust_cmd") > 0 and (
                not self.wait_rec or self.count_subscribers("/gnc/thrust_cmd") > 1))  # + recorder
            if gnc_ok and all(self.pubs[t].get_subscription_count() > 0 for t, w in need if w):
                time.sleep(0.3)  # let the other side of each match settle too
                return
            self.executor_.spin_once(timeout_sec=0.05)
        self.get_logger().warning("peers not all discovered in time; starting anyway")

    def command(self, t_ns: int) -> tuple[np.ndarray | None, str]:
        """The command answering t_ns, or (None, why) after the timeout."""
        lost = self.consecutive >= self.lost_after
        deadline = time.monotonic() + (0.0 if lost else self.timeout_s)
        if lost:
            self.executor_.spin_once(timeout_sec=0.0)  # take what has arrived (a rejoining GNC)
        while t_ns not in self.cmds:
            left = deadline - time.monotonic()
            if left <= 0:
                return None, "GNC lost" if lost else f"no command within {self.timeout_s} s"
            self.executor_.spin_once(timeout_sec=min(left, 0.1))
        thr = self.cmds.pop(t_ns)
        for old in [k for k in self.cmds if k < t_ns]:
            del self.cmds[old]
        if not np.all(np.isfinite(thr)) or np.any(thr < 0):
            return None, f"malformed command (NaN or negative thrust): {thr.tolist()}"
        return thr, ""

    def loop(self) -> None:
        """The landing: wait for peers, then lockstep until the Stepper is done."""
        self.wait_for_peers()
        self.publish(self.run.start())
        if self.terrain != "service":
            self.publish([("/terrain/description",
                           gm.description_msg(0, self.run.surface, f"dynamics_node:{self.terrain}"))])
        reason, t0 = "", time.monotonic()
        try:
            while not self.run.done:
                t_ns = self.run.t_ns
                self.publish(self.run.sensor_messages())
                thr, why = self.command(t_ns)
                if thr is None:
                    self.misses += 1
                    self.consecutive += 1
                    if self.consecutive == self.lost_after:
                        self.get_logger().error(f"GNC lost after {self.lost_after} misses: no more "
                                                f"waiting, policy '{self.policy}' from now on")
                    if self.consecutive <= self.lost_after:  # once lost, only the total is logged
                        self.get_logger().warning(f"t={t_ns * 1e-9:.3f} s: {why}; policy '{self.policy}'")
                    if self.policy == "abort":
                        reason = f"aborted at t={t_ns * 1e-9:.3f} s: {why}"
                        break
                    thr = self.last if self.policy == "hold" else np.zeros(10)
                else:
                    self.consecutive = 0
                self.last = thr
                self.publish(self.run.apply(thr))
                if self.run.seq % 50 == 0:
                    self.get_logger().info(f"t={self.run.st.t:.2f} s, phase {self.run.phase}")
        except PhysicsError as err:
            reason = f"aborted: {err}"
        self.publish(self.run.finish(reason))
        wall = time.monotonic() - t0
        self.get_logger().info(
            f"run ended at t={self.run.st.t:.3f} s ({reason or 'complete'}): {self.run.seq} "
            f"periods, {self.misses} missed commands, {wall:.2f} s wall, "
            f"{self.run.st.t / max(wall, 1e-9):.2f} sim s per wall s; verdict "
            f"{'STABLE' if self.run.obs.stable[0] else self.run.obs.failure[0]}")
        for topic in ("/lander/state", "/lander/phase", "/lander/observations"):
            self.pubs[topic].wait_for_all_acked(Duration(seconds=5.0))


def main(args: list[str] | None = None) -> int:
    """Jazzy node main: build, run the landing once, clean shutdown; 2 on a bad set-up."""
    return spin_node(DynamicsNode, "dynamics_node", args, errors=(LanderError, TerrainError, ValueError),
                     run=lambda node: node.loop(), interrupt_code=1)


if __name__ == "__main__":
    sys.exit(main())
