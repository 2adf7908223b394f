"""Executable `player`: replay a bag on its own clock, raw CDR as stored.

Parameters (read once): `bag` (input directory, never modified), `rate` (replay speed factor,
> 0; 1.0 = real time), `start_offset` (s of bag time skipped from the first message),
`topics` (list to replay; empty = every topic but /clock), `publish_clock` (publish
/clock from the bag's log times before each message, so subscribers on sim time follow the
bag), `wait_subscribers_s` (wait up to this long, wall s, until every replayed topic has a
subscriber, and every `wait_for_topics` topic a publisher and a subscriber, then `settle_s`). Driving a GNC node open loop: replay /lander/imu and
/lander/phase with /clock and record /gnc/thrust_cmd.
"""
from __future__ import annotations

import sys
import time

import rclpy
from builtin_interfaces.msg import Time
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from mars_lander_sim.ros import bagio
from mars_lander_sim.common.errors import BagError
from mars_lander_sim.ros.nodes.common import PUB_QOS, declare, msg_class, spin_node


class Player(Node):
    """Publish a bag's messages at their log times divided by `rate`."""

    def __init__(self) -> None:
        super().__init__("player")
        self.bag = str(declare(self, "bag", "", "input bag directory"))
        self.rate = float(declare(self, "rate", 1.0, "replay speed factor", 1e-3, 1e6))
        self.start_offset = float(declare(self, "start_offset", 0.0,
                                          "bag time skipped at the start, s", 0.0, 1e6))
        topics = list(declare(self, "topics", [""], "topics to replay ([''] = all)"))
        self.publish_clock = bool(declare(self, "publish_clock", True, "publish /clock"))
        self.wait_s = float(declare(self, "wait_subscribers_s", 5.0,
                                    "max wall time to wait for subscribers, s", 0.0, 600.0))
        self.settle_s = float(declare(self, "settle_s", 0.5,
                                      "wait after subscribers are seen, wall s", 0.0, 60.0))
        self.wait_topics = [t for t in declare(
            self, "wait_for_topics", [""],
            "also wait until these topics have a publisher and a subscriber (e.g. the GNC's "
            "/gnc/thrust_cmd and its recorder)") if t]
        self.wanted = {t for t in topics if t}
        if not self.bag:
            raise BagError("player: parameter 'bag' (input directory) is required")
        with bagio.BagReader(self.bag) as reader:
            types = reader.topics
            missing = self.wanted - set(types)
            if missing:
                raise BagError(f"player: bag {self.bag} lacks topics {sorted(missing)}")
            chosen = self.wanted or {t for t in types if t != "/clock"}
            self.records = list(reader.raw_messages(sorted(chosen)))
        self.pubs = {t: self.create_publisher(msg_class(types[t]), t, PUB_QOS) for t in chosen}
        self.clock_pub = self.create_publisher(Clock, "/clock", PUB_QOS)

    def _wait_for_subscribers(self) -> None:
        deadline = time.monotonic() + self.wait_s
        while time.monotonic() < deadline:
            others = all(self.count_publishers(t) > 0 and self.count_subscribers(t) > 0
                         for t in self.wait_topics)
            if others and all(p.get_subscription_count() > 0 for p in self.pubs.values()):
                time.sleep(self.settle_s)  # the subscriber side of each match settles too
                return
            rclpy.spin_once(self, timeout_sec=0.05)
        idle = [t for t, p in self.pubs.items() if p.get_subscription_count() == 0]
        if idle:
            self.get_logger().warning(f"no subscriber on {idle}; replaying anyway")

    def run(self) -> int:
        """Replay; returns the number of messages published."""
        if not self.records:
            return 0
        self._wait_for_subscribers()
        t_first = self.records[0][2] + int(round(self.start_offset * 1e9))
        wall0 = time.monotonic()
        sent = 0
        last_clock = None
        for topic, _msgtype, t_ns, data in self.records:
            if t_ns < t_first:
                continue
            delay = wall0 + (t_ns - t_first) * 1e-9 / self.rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            if self.publish_clock and t_ns != last_clock:
                self.clock_pub.publish(Clock(clock=Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9)))
                last_clock = t_ns
            self.pubs[topic].publish(data)
            sent += 1
        for pub in (*self.pubs.values(), self.clock_pub):
            pub.wait_for_all_acked(Duration(seconds=2.0))
        self.get_logger().info(f"replayed {sent} messages from {self.bag}")
        return sent


def main(args: list[str] | None = None) -> int:
    """Jazzy node main: replay once, then exit 0 (2 on a bag error)."""
    return spin_node(Player, "player", args, errors=(BagError,), run=lambda node: node.run())


if __name__ == "__main__":
    sys.exit(main())
