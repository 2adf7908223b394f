"""Executable `dynamics_node`: the touchdown model as the graph's clock master, in lockstep.

At each control instant t_k it publishes /clock, /lander/imu, /lander/pose, waits for the
/gnc/thrust_cmd whose header.stamp equals t_k, advances one period and publishes a
/lander/state per output instant and /lander/phase events; at the end /lander/observations.
A missing, late or malformed command is handled by `timeout_policy` (docs/icd.md). The landing
is a `LandingSpec` built from the parameters (``LandingSpec.from_params``, the same resolver as
the CLI); the logic is `mars_lander_sim.ros.lockstep.LockstepRun`; parameters: docs/graph.md.
Exit code: the run's status (lockstep.RunStatus: 0 ok, 3 missed, 4 rejected, 6 aborted,
7 diverged), 2 on bad parameters, 1 when interrupted before the end.
"""
from __future__ import annotations

import json
import math
import sys
import time
from functools import partial
from pathlib import Path
from typing import Any, Callable

import numpy as np
from mars_lander_msgs.msg import ThrusterCommand
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from mars_lander_gnc.law import load_gnc_config
from mars_lander_sim.common.errors import LanderError, PhysicsError
from mars_lander_sim.core.conditions import FIELDS
from mars_lander_sim.core.landing_spec import T_END_MAX_S, LandingSpec
from mars_lander_sim.ros import bagio, graphmsgs as gm
from mars_lander_sim.ros.cdrpack import decode_thrust_command
from mars_lander_sim.ros.lockstep import LockstepRun, RunStatus, check_command, recorder_missing
from mars_lander_sim.ros.nodes.common import (LATCHED_QOS, PUB_QOS, SUB_QOS, Inbox, declare, make_executor, msg_class,
                                              spin_node)
from mars_lander_sim.ros.nodes.terrain_client import service_surface
from mars_lander_terrain.errors import TerrainError

POLICIES = ("zero", "hold", "abort")
#: The recorder's latched readiness report (std_msgs/String, JSON; nodes/recorder.py).
READY_TOPIC = "/recorder/ready"
CMD_TOPIC = "/gnc/thrust_cmd"
DESCRIPTION_TOPIC = "/terrain/description"
#: wall s between sends of the first instant's sensor messages while no command answered them
RESEND_S = 0.2


class DynamicsNode(Node):
    """Publishes sensors, waits for the matching command, steps the core."""

    def __init__(self) -> None:
        super().__init__("dynamics_node")
        d = lambda *a, **k: declare(self, *a, **k)  # noqa: E731
        values: dict[str, Any] = {
            "case": d("case", "", "named case of config/cases.yaml ('' = conditions only)"),
            "name": d("name", "", "label of the landing ('' = the case name or custom)"),
            "terrain": d("terrain", "plane", "plane (the conditions' slope), service "
                         "(terrain_node's patches) or a terrain file (.npz)"),
            "config": d("config", "", "lander config YAML ('' = config/lander.yaml)"),
            "overrides": d("overrides", "{}", "JSON object of dotted lander-config overrides"),
            "extensions": d("extensions", "", "model_extensions.yaml ('' = none)"),
            "thrusters": d("thrusters", "auto", "attitude thrusters: auto (the case's), on, off"),
            "t_end": d("t_end", 0.0, "end of the run, s (0 = sim.t_end)", 0.0, T_END_MAX_S),
            "site_x": d("site_x", 0.0, "landing site x, m"),
            "site_y": d("site_y", 0.0, "landing site y, m"),
        }
        values.update({f: d(f, math.nan, f"landing condition {f} (NaN = the case's value or 0)")
                       for f in FIELDS})
        self.spec = LandingSpec.from_params(values)
        gnc = load_gnc_config()
        lim_a = d("max_thrust_a_n", float(gnc.f_m1_n), "largest accepted thrust of A1, A2, N", 0.0, 1e6)
        lim_b = d("max_thrust_b_n", float(gnc.f_m2_n), "largest accepted thrust of B1..B8, N", 0.0, 1e6)
        self.limits = np.array([lim_a] * 2 + [lim_b] * 8)
        self.timeout_s = d("gnc_timeout_s", 2.0, "wall time to wait for a command, s", 0.001, 600.0)
        self.policy = d("timeout_policy", "zero", "on a missing or bad command: zero, hold, abort")
        self.lost_after = d("gnc_lost_after", 5, "consecutive misses before no more waiting", 1, 10**6)
        self.wait_gnc = d("wait_for_gnc", True, "wait for a GNC on /lander/imu before starting")
        self.expect = d("expect_commands", True, "false: no GNC in this run; zero thrust (or a "
                        "command already there), no waiting, nothing counted as missed")
        self.wait_rec = d("wait_for_recorder", False, "wait for a recorder's readiness before "
                          "starting (also done whenever a recorder is seen)")
        self.discovery_s = d("discovery_timeout_s", 30.0, "max wait for peers, s", 0.0, 600.0)
        self.status_file = d("status_file", "", "write the run's status (JSON) here at the end")
        if self.policy not in POLICIES:
            raise LanderError(f"timeout_policy must be one of {POLICIES}, not {self.policy!r}")
        self.store = bagio.typestore()
        self.pubs = {t: self.create_publisher(msg_class(bagio.TOPIC_TYPES[t]), t,
                                              LATCHED_QOS if t == "/terrain/description" else PUB_QOS)
                     for t in ("/clock", "/lander/imu", "/lander/pose", "/lander/state",
                               "/lander/phase", "/lander/observations", "/terrain/description")}
        self.executor_ = make_executor()  # one executor: rclpy.spin_once re-adds the node
        self.executor_.add_node(self)
        self.cmds: dict[int, np.ndarray] = {}
        self.resent: set[int] = set()  # instants whose sensor messages were sent again (command())
        # raw: the command's CDR bytes decoded field by field (cdrpack), no rclpy message object
        self.cmd_sub = self.create_subscription(ThrusterCommand, CMD_TOPIC, self._on_cmd, SUB_QOS, raw=True)
        self.inbox: Inbox | None = None  # the loop's wait set on cmd_sub (loop())
        self.ready: dict[str, Any] = {}
        self.create_subscription(String, READY_TOPIC, self._on_ready, LATCHED_QOS)
        spec = self.spec
        if spec.terrain == "service":
            surface, self.description = service_surface(self, self.executor_, self.discovery_s)
            self.description.source = f"dynamics_node:service({self.description.source})"
        else:
            surface = spec.surface
            self.description = gm.description_msg(0, surface, f"dynamics_node:{spec.terrain}")
        self.run = LockstepRun(spec.cfg, spec.conditions, surface, spec.site_xy,
                               thrusters_on=spec.thrusters_on, t_end=spec.t_end,
                               extensions=spec.build_extensions(1), raw=True)
        self.status = RunStatus()
        #: wall s of the loop by part: building sensor messages, publishing (serialise + DDS),
        #: waiting for the GNC's command, stepping the core and building the state messages
        self.timing = {"sense_s": 0.0, "publish_s": 0.0, "wait_s": 0.0, "step_s": 0.0}
        self.consecutive = 0
        self.ended = False
        self.last = np.zeros(10)
        self.get_logger().info(f"landing {spec.summary()}")

    def _on_cmd(self, data: bytes) -> None:
        got = decode_thrust_command(data)
        if got is None:  # not plain CDR (another encapsulation): rclpy's own deserialisation
            msg = deserialize_message(data, ThrusterCommand)
            t_ns, thrust = gm.stamp_ns(msg.header), np.asarray(msg.thrust, dtype=float)
        else:
            t_ns, _, thrust = got
        if t_ns < self.run.t_ns:
            if t_ns not in self.resent:  # a GNC answering a repeat of the first instant: expected
                self.get_logger().warning(f"late command for t={t_ns * 1e-9:.3f} s ignored")
            return
        self.cmds.setdefault(t_ns, thrust)  # the first answer counts (as in the recorder's bag)

    def _on_ready(self, msg: String) -> None:
        try:
            self.ready = dict(json.loads(msg.data))
        except (json.JSONDecodeError, TypeError, ValueError):
            self.get_logger().warning(f"unreadable {READY_TOPIC}: {msg.data[:80]!r}")

    def publish(self, msgs: list) -> None:
        """Publish CDR bytes (cdrpack's, or rosbags messages serialised: one serialiser for bags
        and topics)."""
        for topic, msg in msgs:
            data = msg if isinstance(msg, bytes) else bytes(self.store.serialize_cdr(msg, msg.__msgtype__))
            self.pubs[topic].publish(data)

    def _gnc_matched(self) -> bool:
        return (self.pubs["/lander/imu"].get_subscription_count() > 0
                and self.cmd_sub.get_publisher_count() > 0)

    def _recorder_wanted(self) -> bool:
        return self.wait_rec or self.count_publishers(READY_TOPIC) > 0

    def _recorder_missing(self) -> str:
        """What the recorder still lacks ('' = ready): a matched publisher on every topic it
        records that this node publishes, and on the GNC's command once we see a GNC (so the bag
        gets the first command); with terrain_node's terrain, that node's latched description
        received (lockstep.recorder_missing: it is published once, before the run, and a
        recorder that discovers terrain_node late would otherwise stop before it arrives)."""
        need = set(self.pubs) | ({CMD_TOPIC} if self.wait_gnc and self._gnc_matched() else set())
        why = recorder_missing(self.ready, need, [DESCRIPTION_TOPIC] if self.spec.terrain == "service" else [])
        if why:
            return why
        # the recorder's report is its readers' side; each side matches on its own (docs/icd.md 9),
        # and our writer sends only to readers it has matched itself
        unmatched = sorted(t for t in set(self.pubs) & set(self.ready.get("topics", []))
                           if self.pubs[t].get_subscription_count() == 0)
        return f"our publisher has not matched it yet on {unmatched}" if unmatched else ""

    def _recorder_ready(self) -> bool:
        return not self._recorder_missing()

    def warm_up(self) -> None:
        """Load the compiled kernel and criteria (numba caches, ~1 s) before the loop, while
        discovery goes on: one control period of a throwaway run on the terrain's datum plane,
        and its observations. The landing's own run is not touched."""
        spec, plane = self.spec, getattr(self.run.surface, "plane", self.run.surface)
        try:
            run = LockstepRun(spec.cfg, spec.conditions, plane, spec.site_xy, thrusters_on=spec.thrusters_on,
                              t_end=spec.cfg.sim.control_period, extensions=spec.build_extensions(1), raw=True)
            run.start()
            run.sensor_messages()
            run.apply(np.zeros(10))
            run.finish()
        except Exception as err:  # noqa: BLE001 - a warm-up never stops the node; the real run reports its own errors
            self.get_logger().warning(f"warm-up run failed ({' '.join(str(err).split())}); continuing")

    def wait_for_peers(self) -> None:
        """Wait (bounded) until the GNC has matched us and the recorder has matched us and the
        GNC; LanderError if an expected recorder is not ready in time, a warning (and the
        timeout policy from the first step) if no GNC came."""
        deadline = time.monotonic() + self.discovery_s
        while time.monotonic() < deadline:
            gnc_ok = not self.wait_gnc or self._gnc_matched()
            rec_ok = not self._recorder_wanted() or self._recorder_ready()
            if gnc_ok and rec_ok:
                time.sleep(0.05)  # let the other side of each match settle too
                self.executor_.spin_once(timeout_sec=0.0)
                return
            self.executor_.spin_once(timeout_sec=0.02)
        if self._recorder_wanted() and (why := self._recorder_missing()):
            why = f"{why} on {READY_TOPIC}" if not self.ready else f"{READY_TOPIC} says: {why}"
            raise LanderError(f"recorder not ready within {self.discovery_s:g} s ({why}); "
                              "start it first, or set wait_for_recorder:=false")
        self.get_logger().warning(f"no GNC matched /lander/imu and {CMD_TOPIC} within "
                                  f"{self.discovery_s:g} s; starting anyway (policy '{self.policy}')")

    def command(self, t_ns: int, resend: Callable[[], None] | None = None) -> tuple[np.ndarray | None, str, str]:
        """(command answering t_ns, '', '') or (None, 'missed' | 'rejected', why). ``resend``
        (the first instant only) publishes this instant's sensor messages again every RESEND_S
        while no answer came: DDS matches each side of a topic on its own, so the GNC's reader
        (or its writer) can match ours a moment after ours matched it, and a message sent in
        between is lost to it (seen as a missed t=0 on a loaded machine: docs/icd.md 9)."""
        if not self.expect:
            self._poll(0.0)
            thr = self.cmds.pop(t_ns, None)
            if thr is None:
                return np.zeros(10), "", ""
            why = check_command(thr, self.limits)
            return (None, "rejected", f"rejected command ({why})") if why else (thr, "", "")
        lost = self.consecutive >= self.lost_after
        deadline = time.monotonic() + (0.0 if lost else self.timeout_s)
        if lost:
            self._poll(0.0)  # take what has arrived (a rejoining GNC)
        next_send = time.monotonic() + RESEND_S
        while t_ns not in self.cmds:
            if resend is not None and time.monotonic() >= next_send:
                self.resent.add(t_ns)
                resend()
                next_send = time.monotonic() + RESEND_S
            left = deadline - time.monotonic()
            if left <= 0:
                # a last take of what has arrived: this process may have been descheduled past
                # the deadline (a loaded machine) while the GNC's answer sat in the queue
                self._poll(0.0)
                if t_ns in self.cmds:
                    break
                return None, "missed", "GNC lost" if lost else f"no command within {self.timeout_s:g} s"
            self._poll(min(left, 0.1 if resend is None else RESEND_S / 2))
        thr = self.cmds.pop(t_ns)
        for old in [k for k in self.cmds if k < t_ns]:
            del self.cmds[old]
        why = check_command(thr, self.limits)
        return (None, "rejected", f"rejected command ({why})") if why else (thr, "", "")

    def _poll(self, timeout_s: float) -> None:
        """Take the commands that have arrived, waiting up to ``timeout_s`` for one: the loop's
        wait set once the loop runs, the executor before."""
        if self.inbox is not None:
            self.inbox.poll(timeout_s)
        else:
            self.executor_.spin_once(timeout_sec=timeout_s)

    def loop(self) -> int:
        """The landing: wait for peers, then lockstep until the Stepper is done; the exit code."""
        self.warm_up()
        self.wait_for_peers()
        self.publish(self.run.start())
        if self.spec.terrain == "service":  # terrain_node's own message (rclpy), re-labelled
            self.description.header.stamp.sec, self.description.header.stamp.nanosec = 0, 0
            self.pubs["/terrain/description"].publish(self.description)
        else:
            self.publish([("/terrain/description", self.description)])
        # from here on the commands come through one wait set (Inbox), not the executor; the
        # executor (parameter services, terrain_node's patches) is spun every 50 periods and by
        # a patch fetch; a command it would take after the Inbox did is simply not there
        self.inbox = Inbox(self, [(self.cmd_sub, self._on_cmd)])
        st, t0, cpu0 = self.status, time.monotonic(), time.process_time()
        sensed = False  # this instant's sensor messages went out at the end of the last period
        done = self.run.done
        try:
            while not done:
                t_ns = self.run.t_ns
                c0 = time.perf_counter()
                msgs = [] if sensed else self.run.sensor_messages()
                c1 = time.perf_counter()
                self.publish(msgs)
                c2 = time.perf_counter()
                # the first instant's sensor messages are sent again until answered (command())
                thr, kind, why = self.command(t_ns, partial(self.publish, msgs) if self.run.seq == 0 else None)
                c3 = time.perf_counter()
                self.timing["sense_s"] += c1 - c0
                self.timing["publish_s"] += c2 - c1
                self.timing["wait_s"] += c3 - c2
                if thr is None:
                    setattr(st, kind, getattr(st, kind) + 1)
                    st.first_problem = st.first_problem or f"t={t_ns * 1e-9:.3f} s: {why}"
                    if kind == "missed":  # a GNC that answers badly is not lost
                        self.consecutive += 1
                        if self.consecutive == self.lost_after:
                            self.get_logger().error(f"GNC lost after {self.lost_after} misses: no more "
                                                    f"waiting, policy '{self.policy}' from now on")
                    if self.consecutive <= self.lost_after and (kind == "missed" or st.rejected <= 5):
                        self.get_logger().warning(f"t={t_ns * 1e-9:.3f} s: {why}; policy '{self.policy}'")
                    if self.policy == "abort":
                        st.aborted = f"aborted at t={t_ns * 1e-9:.3f} s: {why}"
                        break
                    thr = self.last if self.policy == "hold" else np.zeros(10)
                    if kind == "rejected" and st.rejected == 5:
                        self.get_logger().warning("further rejected commands are counted, not logged")
                else:
                    self.consecutive = 0
                self.last = thr
                c4 = time.perf_counter()
                msgs = self.run.apply(thr)
                c5 = time.perf_counter()
                # the period's phase events, then the next instant's sensors (the GNC computes its
                # answer while) this period's states go out (docs/icd.md 9, step 5)
                self.publish([m for m in msgs if m[0] != "/lander/state"])
                c6 = time.perf_counter()
                done = self.run.done
                sensed = not done
                nxt = self.run.sensor_messages() if sensed else []
                c7 = time.perf_counter()
                self.publish(nxt)
                self.publish([m for m in msgs if m[0] == "/lander/state"])
                self.timing["step_s"] += c5 - c4
                self.timing["sense_s"] += c7 - c6
                self.timing["publish_s"] += (c6 - c5) + (time.perf_counter() - c7)
                if self.run.seq % 50 == 0:
                    self.get_logger().info(f"t={self.run.st.t:.2f} s, phase {self.run.phase}")
                    self.executor_.spin_once(timeout_sec=0.0)
        except PhysicsError as err:
            st.diverged = f"diverged at t={self.run.st.t:.3f} s: {' '.join(str(err).split())}"
        reason = st.diverged or st.aborted
        self.publish(self.run.finish(reason))
        wall = time.monotonic() - t0
        self.inbox.destroy()
        self.timing["loop_cpu_s"] = time.process_time() - cpu0  # this process's CPU in the loop
        st.periods, st.end_t_s = self.run.seq, float(self.run.st.t)
        st.verdict = "STABLE" if self.run.obs.stable[0] else str(self.run.obs.failure[0])
        self.ended = True
        self.get_logger().info(
            f"run ended at t={self.run.st.t:.3f} s ({reason or 'complete'}): {self.run.seq} "
            f"periods, {st.missed} missed commands, {st.rejected} rejected commands, {wall:.2f} s "
            f"wall, {self.run.st.t / max(wall, 1e-9):.2f} sim s per wall s; verdict {st.verdict}")
        self.write_status(wall)
        for topic in ("/lander/state", "/lander/phase", "/lander/observations", DESCRIPTION_TOPIC):
            self.pubs[topic].wait_for_all_acked(Duration(seconds=5.0))
        return st.exit_code()

    def write_status(self, wall_s: float) -> None:
        """The status JSON (RunStatus, the spec's parameters, wall time) to ``status_file``."""
        if not self.status_file:
            return
        data = {**self.status.as_dict(), "loop_wall_s": wall_s, "timing": self.timing,
                "spec": self.spec.to_params()}
        path = Path(self.status_file)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(data, indent=1, sort_keys=True))
        tmp.replace(path)

    def interrupted_code(self) -> int:
        """Exit code on SIGINT/SIGTERM: the run's status once it has ended, else 1."""
        return self.status.exit_code() if self.ended else 1


def main(args: list[str] | None = None) -> int:
    """Jazzy node main: build, run the landing once, clean shutdown; 2 on a bad set-up."""
    return spin_node(DynamicsNode, "dynamics_node", args, errors=(LanderError, TerrainError, ValueError),
                     run=lambda node: setattr(node, "exit_code", node.loop()),
                     interrupt_code=lambda node: 1 if node is None else node.interrupted_code())


if __name__ == "__main__":
    sys.exit(main())
