"""Smoke executable `smoke_talker`: publishes ThrusterCommand at a fixed rate.

Proves that the interface package and a mars_lander executable work over ROS 2 (used by
test/test_ros2_run_contract.py). Parameters: `topic` (default /smoke/thrust_cmd),
`rate_hz` (Hz, default 20.0), `thrust_n` (N, value put in every one of the ten thrusts).
"""
from __future__ import annotations

import sys

from mars_lander_msgs.msg import ThrusterCommand
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.node import Node

from mars_lander_sim.ros.nodes.common import spin_node


class SmokeTalker(Node):
    """Publishes a ThrusterCommand with an increasing sequence number."""

    def __init__(self) -> None:
        super().__init__("smoke_talker")
        topic = self.declare_parameter(
            "topic", "/smoke/thrust_cmd",
            ParameterDescriptor(description="topic of the ThrusterCommand")).value
        rate_hz = self.declare_parameter(
            "rate_hz", 20.0,
            ParameterDescriptor(description="publish rate, Hz",
                                floating_point_range=[FloatingPointRange(
                                    from_value=0.1, to_value=1000.0)])).value
        self._thrust_n = float(self.declare_parameter(
            "thrust_n", 25.0, ParameterDescriptor(description="each thrust, N")).value)
        self._pub = self.create_publisher(ThrusterCommand, topic, 10)
        self._sequence = 0
        self.create_timer(1.0 / float(rate_hz), self._tick)

    def _tick(self) -> None:
        msg = ThrusterCommand()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = "base_link"
        msg.sequence = self._sequence
        msg.thrust = [self._thrust_n] * 10
        self._pub.publish(msg)
        self._sequence += 1


def main(args: list[str] | None = None) -> int:
    """Entry point: the shared Jazzy node main (init, spin, clean shutdown, one-line errors)."""
    return spin_node(SmokeTalker, "smoke_talker", args)


if __name__ == "__main__":
    sys.exit(main())
