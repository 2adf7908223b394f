"""Pure logic behind terrain_node: building the terrain from parameters, checking requests.

Nothing here imports rclpy; terrain_node.py only converts messages to arrays and back.
Every check returns a reason string instead of raising, so a bad request gets
success=false and a message, never a crash of the node.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mars_lander_terrain.errors import TerrainError
from mars_lander_terrain.features import FeatureTerrain
from mars_lander_terrain.generate import generate_terrain
from mars_lander_terrain.io import load_terrain

FloatArray = NDArray[np.float64]
MAX_POINTS = 1_000_000
MAX_PATCH_NODES = 1_000_000


@dataclass(frozen=True)
class TerrainParams:
    """Node parameters: a saved file (terrain_file) or generation settings (SI + degrees)."""

    seed: int = 0
    size_x: float = 50.0
    size_y: float = 50.0
    preset: str = "paper-lunar"
    sampler: str = "algorithm1"
    slope_deg: float = 0.0
    slope_azimuth_deg: float = 0.0
    terrain_file: str = ""


def build_terrain(p: TerrainParams) -> tuple[FeatureTerrain, str]:
    """The terrain and a source string ('generated ...' or the file path)."""
    if p.terrain_file:
        return load_terrain(p.terrain_file), p.terrain_file
    t = generate_terrain(p.preset, p.seed, (p.size_x, p.size_y), p.sampler,
                         math.radians(p.slope_deg), math.radians(p.slope_azimuth_deg))
    return t, f"generated: preset {p.preset}, seed {p.seed}, sampler {p.sampler}"


@dataclass
class HeightsAnswer:
    """GetHeights response content (heights m, normals (n, 3))."""

    success: bool
    message: str
    heights: FloatArray = field(default_factory=lambda: np.empty(0))
    normals: FloatArray = field(default_factory=lambda: np.empty((0, 3)))


def answer_heights(t: FeatureTerrain, x: FloatArray, y: FloatArray,
                   max_points: int = MAX_POINTS) -> HeightsAnswer:
    """Heights and normals at (x, y) (m), or success=False with the reason."""
    n = x.size
    if n == 0:
        return HeightsAnswer(False, "no points in the request")
    if n > max_points:
        return HeightsAnswer(False, f"{n} points exceed the limit of {max_points} per request")
    bad = ~(np.isfinite(x) & np.isfinite(y))
    if bad.any():
        return HeightsAnswer(False, f"point {int(np.argmax(bad))} is not finite (NaN or inf)")
    out = ~t.in_field(x, y)
    if out.any():
        k = int(np.argmax(out))
        x0, x1, y0, y1 = t.bounds
        return HeightsAnswer(False, f"point {k} ({x[k]:.3f}, {y[k]:.3f}) m is outside the field "
                                    f"[{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] m")
    try:
        z, normals = t.height_normal(x, y)
    except TerrainError as err:  # defensive: a query error becomes a reason
        return HeightsAnswer(False, str(err))
    return HeightsAnswer(True, f"{n} points", z, normals.reshape(-1, 3))


@dataclass
class PatchAnswer:
    """GetPatch response content: node (ix, iy) at origin + (ix, iy) * resolution, m."""

    success: bool
    message: str
    origin_x: float = 0.0
    origin_y: float = 0.0
    nx: int = 0
    ny: int = 0
    resolution: float = 0.0
    heights: FloatArray = field(default_factory=lambda: np.empty(0))


def answer_patch(t: FeatureTerrain, cx: float, cy: float, size_x: float, size_y: float,
                 resolution: float, max_nodes: int = MAX_PATCH_NODES) -> PatchAnswer:
    """Row-major (iy * nx + ix) height grid centred on (cx, cy), or success=False with reason."""
    vals = (cx, cy, size_x, size_y, resolution)
    if not all(math.isfinite(v) for v in vals):
        return PatchAnswer(False, "centre, sizes and resolution must be finite numbers")
    if not (size_x > 0 and size_y > 0 and resolution > 0):
        return PatchAnswer(False, f"need size_x > 0, size_y > 0 and resolution > 0 m "
                                  f"(got {size_x}, {size_y}, {resolution})")
    nx = int(round(size_x / resolution)) + 1
    ny = int(round(size_y / resolution)) + 1
    if nx * ny > max_nodes:
        return PatchAnswer(False, f"patch too large: {nx} x {ny} nodes exceed the limit of {max_nodes}")
    ox = cx - 0.5 * (nx - 1) * resolution
    oy = cy - 0.5 * (ny - 1) * resolution
    corners_x = np.array([ox, ox + (nx - 1) * resolution])
    corners_y = np.array([oy, oy + (ny - 1) * resolution])
    if not np.all(t.in_field(*np.meshgrid(corners_x, corners_y))):
        x0, x1, y0, y1 = t.bounds
        return PatchAnswer(False, f"patch [{corners_x[0]:.3f}, {corners_x[1]:.3f}] x [{corners_y[0]:.3f}, "
                                  f"{corners_y[1]:.3f}] m extends outside the field "
                                  f"[{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] m")
    radius = 0.5 * math.hypot((nx - 1) * resolution, (ny - 1) * resolution) + resolution
    local = t.local_surface((cx, cy), radius)
    gx, gy = np.meshgrid(ox + resolution * np.arange(nx), oy + resolution * np.arange(ny))
    z = local.height(gx, gy)
    return PatchAnswer(True, f"{nx} x {ny} nodes", ox, oy, nx, ny, resolution, z.ravel())


def description_fields(t: FeatureTerrain, source: str) -> dict[str, object]:
    """Field values of mars_lander_msgs/TerrainDescription (lists of floats, SI units)."""
    m = t.metadata
    x0, x1, y0, y1 = t.bounds
    return {
        "preset": str(m.get("preset", "")), "seed": int(m.get("seed", 0)),
        "length_x": x1 - x0, "length_y": y1 - y0,
        "slope_alpha": t.plane.alpha_s, "slope_beta": t.plane.beta_s,
        "crater_x": t.craters[:, 0].tolist(), "crater_y": t.craters[:, 1].tolist(),
        "crater_d": t.craters[:, 2].tolist(),
        "rock_x": t.rocks[:, 0].tolist(), "rock_y": t.rocks[:, 1].tolist(), "rock_d": t.rocks[:, 2].tolist(),
        "source": source,
    }
