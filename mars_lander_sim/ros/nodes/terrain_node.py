"""`terrain_node`: serves the terrain's heights/normals and height patches over ROS 2.

Services: /terrain/get_heights (mars_lander_msgs/srv/GetHeights), /terrain/get_patch
(mars_lander_msgs/srv/GetPatch). Topic: /terrain/description (TerrainDescription), published
once, RELIABLE + TRANSIENT_LOCAL (depth 1) so late subscribers get it, stamped t = 0 of the
simulation clock (the terrain holds from the start of the run; never wall time, so a bag's
time span is the landing's).
Parameters (read-only after start): seed, size_x, size_y (m), preset, sampler, slope_deg,
slope_azimuth_deg, terrain_file (a saved .npz; overrides generation when non-empty),
max_points, max_patch_nodes. The logic lives in mars_lander_terrain.service (pure).
"""
from __future__ import annotations

import sys

import numpy as np
from geometry_msgs.msg import Vector3
from mars_lander_msgs.msg import TerrainDescription
from mars_lander_msgs.srv import GetHeights, GetPatch
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from mars_lander_sim.ros.nodes.common import declare, spin_node
from mars_lander_terrain import service
from mars_lander_terrain.errors import TerrainError

DESCRIPTION_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)


class TerrainNode(Node):
    """Builds the terrain once from its parameters and answers queries on it."""

    def __init__(self, heights_service: str = "/terrain/get_heights",
                 patch_service: str = "/terrain/get_patch",
                 description_topic: str = "/terrain/description") -> None:
        super().__init__("terrain_node")
        p = service.TerrainParams(
            seed=declare(self, "seed", 0, "random seed of the generated terrain", 0, 2**31 - 1),
            size_x=declare(self, "size_x", 50.0, "field length l1 along world x, m", 1.0, 1000.0),
            size_y=declare(self, "size_y", 50.0, "field width l2 along world y, m", 1.0, 1000.0),
            preset=declare(self, "preset", "paper-lunar", "terrain preset name (config/terrain_<name>.yaml)"),
            sampler=declare(self, "sampler", "algorithm1", "size sampler: algorithm1 or exact"),
            slope_deg=declare(self, "slope_deg", 0.0, "datum slope alpha_s, deg", 0.0, 45.0),
            slope_azimuth_deg=declare(self, "slope_azimuth_deg", 0.0,
                                      "beta_s: azimuth of steepest descent from +x towards +y, deg",
                                      -360.0, 360.0),
            terrain_file=declare(self, "terrain_file", "", "saved terrain (.npz); empty: generate"))
        self._max_points = declare(self, "max_points", service.MAX_POINTS,
                                   "largest number of points per GetHeights request", 1, 10_000_000)
        self._max_nodes = declare(self, "max_patch_nodes", service.MAX_PATCH_NODES,
                                  "largest number of nodes per GetPatch request", 4, 10_000_000)
        self.terrain, source = service.build_terrain(p)
        self.create_service(GetHeights, heights_service, self._on_heights)
        self.create_service(GetPatch, patch_service, self._on_patch)
        self._pub = self.create_publisher(TerrainDescription, description_topic, DESCRIPTION_QOS)
        msg = TerrainDescription(**service.description_fields(self.terrain, source))
        msg.header.frame_id = "world"
        msg.header.stamp.sec, msg.header.stamp.nanosec = 0, 0  # sim time 0, not wall time
        self._pub.publish(msg)
        self.get_logger().info(f"terrain ready ({source}): {self.terrain.n_craters} craters, "
                               f"{self.terrain.n_rocks} rocks")

    def _on_heights(self, request: GetHeights.Request, response: GetHeights.Response) -> GetHeights.Response:
        pts = request.points
        x = np.fromiter((q.x for q in pts), dtype=float, count=len(pts))
        y = np.fromiter((q.y for q in pts), dtype=float, count=len(pts))
        ans = service.answer_heights(self.terrain, x, y, self._max_points)
        response.success, response.message = ans.success, ans.message
        if ans.success:
            response.heights = ans.heights.tolist()
            response.normals = [Vector3(x=a, y=b, z=c) for a, b, c in ans.normals.tolist()]
        return response

    def _on_patch(self, request: GetPatch.Request, response: GetPatch.Response) -> GetPatch.Response:
        ans = service.answer_patch(self.terrain, request.center.x, request.center.y, request.size_x,
                                   request.size_y, request.resolution, self._max_nodes)
        response.success, response.message = ans.success, ans.message
        if ans.success:
            response.origin_x, response.origin_y = ans.origin_x, ans.origin_y
            response.nx, response.ny, response.resolution = ans.nx, ans.ny, ans.resolution
            response.heights = ans.heights.tolist()
        return response


def main(args: list[str] | None = None) -> int:
    """Entry point: the shared Jazzy node main (init, spin, clean shutdown, one-line errors)."""
    return spin_node(TerrainNode, "terrain_node", args, errors=(TerrainError,))


if __name__ == "__main__":
    sys.exit(main())
