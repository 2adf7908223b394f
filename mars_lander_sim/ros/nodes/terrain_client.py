"""The dynamics node's terrain from terrain_node: GetPatch patches behind a FetchingSurface."""
from __future__ import annotations

import time
from typing import Any

import numpy as np
from mars_lander_msgs.msg import TerrainDescription
from mars_lander_msgs.srv import GetPatch
from rclpy.executors import Executor
from rclpy.node import Node

from mars_lander_sim.ros import graphmsgs as gm
from mars_lander_sim.common.errors import LanderError
from mars_lander_sim.ros.nodes.common import LATCHED_QOS
from mars_lander_sim.ros.terrain_patches import FetchingSurface
from mars_lander_terrain.surface import GridSurface


def _description(node: Node, executor: Executor, timeout_s: float) -> tuple[Any, TerrainDescription]:
    """The datum plane of the terrain node's latched /terrain/description, and the message."""
    got: list[TerrainDescription] = []
    sub = node.create_subscription(TerrainDescription, "/terrain/description", got.append,
                                   LATCHED_QOS)
    deadline = time.monotonic() + timeout_s
    while not got and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
    node.destroy_subscription(sub)
    if not got:
        raise LanderError(f"no /terrain/description from the terrain node within {timeout_s} s")
    surface = gm.surface_from_description(got[-1])
    return getattr(surface, "plane", surface), got[-1]


def service_surface(node: Node, executor: Executor,
                    timeout_s: float) -> tuple[FetchingSurface, TerrainDescription]:
    """A FetchingSurface whose patches come from /terrain/get_patch (bounded waits), and the
    terrain node's description of that terrain."""
    client = node.create_client(GetPatch, "/terrain/get_patch")

    def fetch(cx: float, cy: float, sx: float, sy: float, res: float) -> GridSurface:
        if not client.wait_for_service(timeout_sec=timeout_s):
            raise LanderError("terrain service /terrain/get_patch not available")
        req = GetPatch.Request(size_x=sx, size_y=sy, resolution=res)
        req.center.x, req.center.y = cx, cy
        fut = client.call_async(req)
        executor.spin_until_future_complete(fut, timeout_sec=timeout_s)
        rep = fut.result()
        if rep is None or not rep.success:
            why = rep.message if rep is not None else f"no answer within {timeout_s} s"
            raise LanderError(f"GetPatch at ({cx:.2f}, {cy:.2f}) m failed: {why}")
        z = np.asarray(rep.heights, dtype=float).reshape(rep.ny, rep.nx)
        return GridSurface(rep.origin_x, rep.origin_y, rep.resolution, rep.resolution, z)

    plane, desc = _description(node, executor, timeout_s)
    return FetchingSurface(fetch, plane=plane), desc
