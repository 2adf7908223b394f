"""Smoke executable `smoke_terrain`: serves GetHeights on a flat horizontal plane.

Heights are `plane_height` (m) everywhere, normals world +z. Used by
test/test_ros2_run_contract.py; the real terrain node is terrain_node.
Parameters: `service` (default /terrain/get_heights), `plane_height` (m, default 0.0).
"""
from __future__ import annotations

import sys

from geometry_msgs.msg import Vector3
from mars_lander_msgs.srv import GetHeights
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from mars_lander_sim.ros.nodes.common import spin_node


class SmokeTerrain(Node):
    """Answers GetHeights with a constant height and the +z normal."""

    def __init__(self) -> None:
        super().__init__("smoke_terrain")
        service = self.declare_parameter(
            "service", "/terrain/get_heights",
            ParameterDescriptor(description="name of the GetHeights service")).value
        self._z = float(self.declare_parameter(
            "plane_height", 0.0, ParameterDescriptor(description="plane height, m")).value)
        self.create_service(GetHeights, service, self._on_get_heights)

    def _on_get_heights(self, request: GetHeights.Request,
                        response: GetHeights.Response) -> GetHeights.Response:
        n = len(request.points)
        response.success = True
        response.message = f"flat plane z={self._z} m"
        response.heights = [self._z] * n
        response.normals = [Vector3(x=0.0, y=0.0, z=1.0) for _ in range(n)]
        return response


def main(args: list[str] | None = None) -> int:
    """Entry point: the shared Jazzy node main (init, spin, clean shutdown, one-line errors)."""
    return spin_node(SmokeTerrain, "smoke_terrain", args)


if __name__ == "__main__":
    sys.exit(main())
