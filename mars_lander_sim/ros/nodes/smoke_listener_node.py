"""Smoke executable `smoke_listener`: receives ThrusterCommand and calls GetHeights once.

Prints one line per event to stdout (`received ThrusterCommand sequence=... thrust0=... N`,
`GetHeights answered success=... heights=[...]`) and, when `exit_after` > 0, exits 0 once it
has received that many commands and had its service call answered, or 1 after `timeout_s`
(s). Used by test/test_ros2_run_contract.py.
Parameters: `topic`, `service`, `exit_after` (count, 0 = run until stopped), `timeout_s`.
"""
from __future__ import annotations

import sys
import time

import rclpy
from geometry_msgs.msg import Point
from mars_lander_msgs.msg import ThrusterCommand
from mars_lander_msgs.srv import GetHeights
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.task import Future


class SmokeListener(Node):
    """Counts received commands; asks the terrain service for two heights once it is up."""

    def __init__(self) -> None:
        super().__init__("smoke_listener")
        topic = self.declare_parameter(
            "topic", "/smoke/thrust_cmd",
            ParameterDescriptor(description="topic of the ThrusterCommand")).value
        service = self.declare_parameter(
            "service", "/terrain/get_heights",
            ParameterDescriptor(description="GetHeights service to call")).value
        self.exit_after = int(self.declare_parameter(
            "exit_after", 0, ParameterDescriptor(description="commands to await, 0 = forever")).value)
        self.timeout_s = float(self.declare_parameter(
            "timeout_s", 30.0, ParameterDescriptor(description="give up after, s")).value)
        self.received = 0
        self.answered = False
        self._future: Future | None = None
        self.create_subscription(ThrusterCommand, topic, self._on_command, 10)
        self._client = self.create_client(GetHeights, service)
        self.create_timer(0.1, self._maybe_call)

    def _on_command(self, msg: ThrusterCommand) -> None:
        self.received += 1
        print(f"received ThrusterCommand sequence={msg.sequence} thrust0={msg.thrust[0]:.3f} N",
              flush=True)

    def _maybe_call(self) -> None:
        if self._future is not None or not self._client.service_is_ready():
            return
        request = GetHeights.Request(points=[Point(x=1.0, y=2.0), Point(x=-3.0, y=0.5)])
        self._future = self._client.call_async(request)
        self._future.add_done_callback(self._on_answer)

    def _on_answer(self, future: Future) -> None:
        result = future.result()
        heights = list(result.heights) if result is not None else []
        print(f"GetHeights answered success={result is not None and result.success} "
              f"heights={heights}", flush=True)
        self.answered = True

    @property
    def done(self) -> bool:
        return self.exit_after > 0 and self.received >= self.exit_after and self.answered


def main(args: list[str] | None = None) -> int:
    """Jazzy node main: spin until done (exit 0), timeout (exit 1) or stopped (exit 0)."""
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = SmokeListener()
        deadline = time.monotonic() + node.timeout_s
        while rclpy.ok() and not node.done:
            rclpy.spin_once(node, timeout_sec=0.1)
            if node.exit_after > 0 and time.monotonic() > deadline:
                print(f"timeout after {node.timeout_s} s: received={node.received} "
                      f"answered={node.answered}", flush=True)
                code = 1
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
