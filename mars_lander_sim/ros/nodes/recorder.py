"""Executable `recorder`: write graph topics to a rosbag2 MCAP bag, raw CDR as received.

Parameters (read once): `bag` (output directory, must not exist), `topics` (list; default
every topic of ``bagio.TOPIC_TYPES``), `stop_topic` (after a message on it, e.g. the final
``/lander/observations``, the recorder drains for `drain_s` of silence, or for 0.05 s once
no publisher is left on any recorded topic, and exits; empty: run until SIGINT/SIGTERM). The bag is closed (MCAP footer, metadata.yaml) on every way out.
The log time of a message is its own stamp (header.stamp, or Clock.clock) read from the CDR
bytes, so a bag's times are simulation times independent of delivery jitter.

Throughput (docs/graph.md "Throughput"): the recorded topics are read through one rcl wait set
(``nodes.common.Inbox``: every message waiting on a topic taken in one wake-up, no executor
dispatch; after a take the recorder sleeps `batch_s`, default 10 ms, so that it wakes about once
per 10 ms instead of once per burst of the lockstep), and the messages are kept in memory and written to the bag in batches of
`buffer_messages` (default 50 000, ~25 MB: a 10 s landing is written after its last message),
so the recorder's share of the two cores during the lockstep loop is its reading only. The
executor (parameter services) is spun with the readiness report, every 0.1 s.

Readiness: whenever the set of its subscriptions that have matched a publisher changes, or a
latched message arrives, the recorder publishes ``/recorder/ready`` (std_msgs/String, latched:
reliable, transient local, depth 1) with JSON ``{"topics": [...recorded], "matched": [...with a
matched publisher], "received": {latched topic: messages taken}}``; the dynamics node waits for
it to list the GNC's ``/gnc/thrust_cmd`` and, with terrain_node's terrain, to have received that
node's ``/terrain/description`` before its first step, so the bag has the first command and the
terrain node's description whoever starts the nodes (docs/graph.md, lockstep.recorder_missing).
"""
from __future__ import annotations

import json
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from mars_lander_sim.ros import bagio
from mars_lander_sim.common.errors import BagError
from mars_lander_sim.ros.nodes.common import (LATCHED_QOS, LATCHED_TOPICS, SUB_QOS, Inbox, declare, make_executor,
                                              msg_class, spin_node)



#: the recorder's subscription to a latched topic: TRANSIENT_LOCAL like its publishers, but a
#: deeper history than their depth 1, because several nodes latch one each on the same topic
#: (terrain_node's /terrain/description and the dynamics' own copy) and the recorder takes its
#: messages in batches (batch_s): with depth 1 a second arrival could replace the first before it
#: was taken. (The fresh-clone CI's lost description of terrain_node was another cause: a recorder
#: that discovered terrain_node late, after the landing; the dynamics now waits until the recorder
#: reports that message received: lockstep.recorder_missing.)
LATCHED_SUB_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=64, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)

class Recorder(Node):
    """Subscribe with raw=True to each topic and append the bytes to a BagWriter."""

    def __init__(self) -> None:
        super().__init__("recorder")
        bag = str(declare(self, "bag", "", "output bag directory (must not exist)"))
        topics = list(declare(self, "topics", list(bagio.TOPIC_TYPES), "topics to record"))
        self.stop_topic = str(declare(self, "stop_topic", "/lander/observations",
                                      "exit after a message on this topic ('' = never)"))
        custom = str(declare(self, "custom_data", "{}",
                             "JSON object of strings for metadata.yaml custom_data"))
        self.drain_s = float(declare(self, "drain_s", 0.5,
                                     "silence before exiting after stop_topic, s", 0.0, 60.0))
        self.buffer_messages = int(declare(self, "buffer_messages", 50_000, "messages kept in memory "
                                           "before they are written to the bag (1 = each at once)", 1, 10**7))
        self.batch_s = float(declare(self, "batch_s", 0.01, "after taking messages, wait this long so that the "
                                     "next ones are taken in one batch (fewer wake-ups), s", 0.0, 1.0))
        if not bag:
            raise BagError("recorder: parameter 'bag' (output directory) is required")
        unknown = [t for t in topics if t not in bagio.TOPIC_TYPES]
        if unknown:
            raise BagError(f"recorder: no known type for topics {unknown}")
        self.writer = bagio.BagWriter(bag)
        try:
            items = json.loads(custom).items()
        except (json.JSONDecodeError, AttributeError) as err:
            raise BagError(f"recorder: custom_data is not a JSON object: {err}") from err
        for key, value in items:
            self.writer.set_custom_data(str(key), str(value))
        self.stopped = False
        self.topics = list(topics)
        self.matched: set[str] = set()
        #: messages taken per latched topic (reported: the dynamics waits for terrain_node's)
        self.received = {t: 0 for t in topics if t in LATCHED_TOPICS}
        self._reported_received: dict[str, int] = {}
        self.subs = {}
        self.handlers: list = []
        self.pending: list[tuple[str, int, bytes]] = []  # (topic, log time ns, CDR) not yet written
        self.last_rx = time.monotonic()
        self.count = 0
        self.last_stamp: dict[str, int] = {}  # per topic of bagio.ONE_PER_INSTANT: the last stamp kept
        self.repeats = 0  # repeats of an instant not recorded (the dynamics' first-instant handshake)
        self.ready_pub = self.create_publisher(String, "/recorder/ready", LATCHED_QOS)
        for topic in topics:
            msgtype = bagio.TOPIC_TYPES[topic]
            self.writer.add_topic(topic, msgtype)
            stamped = bagio.starts_with_stamp(msgtype, self.writer.store)
            # a latched topic (published once, TRANSIENT_LOCAL) is only replayed to a
            # TRANSIENT_LOCAL subscriber; every other topic is VOLATILE (matches any publisher)
            qos = LATCHED_SUB_QOS if topic in LATCHED_TOPICS else SUB_QOS
            on_message = self._latched_callback(topic, stamped) if topic in self.received else \
                self._callback(topic, stamped)
            self.subs[topic] = self.create_subscription(msg_class(msgtype), topic, on_message, qos, raw=True)
            self.handlers.append((self.subs[topic], on_message))
        self.get_logger().info(f"recording {len(topics)} topics to {bag}")
        self._report(force=True)

    def _callback(self, topic: str, stamped: bool):  # noqa: ANN202 - closure
        once = stamped and topic in bagio.ONE_PER_INSTANT

        def on_message(data: bytes) -> None:
            t_ns = bagio.cdr_stamp_ns(data) if stamped else self.get_clock().now().nanoseconds
            self.last_rx = time.monotonic()
            if once:
                if self.last_stamp.get(topic) == t_ns:  # the first instant sent again (bagio.ONE_PER_INSTANT)
                    self.repeats += 1
                    return
                self.last_stamp[topic] = t_ns
            self.pending.append((topic, t_ns, data))
            self.count += 1
            if len(self.pending) >= self.buffer_messages:
                self.flush()
            if topic == self.stop_topic:
                self.stopped = True
        return on_message

    def _latched_callback(self, topic: str, stamped: bool):  # noqa: ANN202 - closure
        """The callback of a latched topic: also counted for the readiness report, and logged
        (one message per publisher and run)."""
        record = self._callback(topic, stamped)

        def on_latched(data: bytes) -> None:
            record(data)
            self.received[topic] += 1
            self.get_logger().info(f"received latched {topic} ({len(data)} bytes, {self.received[topic]} so far)")
        return on_latched

    def flush(self) -> None:
        """Write the messages kept in memory to the bag, in arrival order."""
        pending, self.pending = self.pending, []
        write = self.writer.write_raw
        for topic, t_ns, data in pending:
            write(topic, t_ns, data)

    def run(self) -> None:
        """Spin until stop_topic was seen and the graph is quiet (``_drained``).

        The messages come through the Inbox (a message the executor would take after the Inbox
        did is simply not there: the same callback either way); the executor, for the parameter
        services, is spun with the readiness report every 0.1 s."""
        inbox = Inbox(self, self.handlers)
        executor = make_executor()
        executor.add_node(self)
        next_report = 0.0
        try:
            while rclpy.ok():
                if inbox.poll(0.05) and self.batch_s > 0 and not self.stopped:
                    time.sleep(self.batch_s)  # a lockstep period's burst, and the next ones, in one take
                if time.monotonic() >= next_report:
                    executor.spin_once(timeout_sec=0.0)
                    self._report()
                    next_report = time.monotonic() + 0.1
                if self.stopped and self.pending:
                    self.flush()  # write while the drain waits for stragglers
                if self.stopped and self._drained():
                    inbox.poll(0.0)  # anything that came between the last take and this check
                    return
        finally:
            executor.remove_node(self)
            inbox.destroy()

    def _drained(self) -> bool:
        """After stop_topic: quiet for drain_s, or quiet for 0.05 s with no publisher left on
        any recorded topic (the dynamics exits only once its messages are acknowledged, so
        everything it sent is in hand; nobody else can still send)."""
        quiet = time.monotonic() - self.last_rx
        if quiet > self.drain_s:
            return True
        return quiet > min(0.05, self.drain_s) and all(sub.get_publisher_count() == 0 for sub in self.subs.values())

    def _report(self, force: bool = False) -> None:
        """Publish /recorder/ready (latched) at start and whenever the matched set or the
        counts of latched messages received change."""
        matched = {t for t, sub in self.subs.items() if sub.get_publisher_count() > 0}
        if matched == self.matched and self.received == self._reported_received and not force:
            return
        for topic in sorted(matched - self.matched):  # a line tests and tools can wait for
            self.get_logger().info(f"publisher matched on {topic}")
        self.matched, self._reported_received = matched, dict(self.received)
        self.ready_pub.publish(String(data=json.dumps({"topics": self.topics, "matched": sorted(matched),
                                                       "received": self.received})))

    def close(self) -> None:
        """Close the bag (idempotent) and log the count."""
        if not self.writer.closed:
            self.flush()
            self.writer.close()
            again = f" ({self.repeats} repeats of an instant not kept)" if self.repeats else ""
            self.get_logger().info(f"bag closed: {self.count} messages{again}")


def main(args: list[str] | None = None) -> int:
    """Jazzy node main; SIGINT and SIGTERM end the spin and the bag is closed in every case."""
    return spin_node(Recorder, "recorder", args, errors=(BagError,), run=lambda node: node.run(),
                     cleanup=lambda node: node.close())


if __name__ == "__main__":
    sys.exit(main())
