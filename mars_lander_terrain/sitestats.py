"""Site statistics: the equivalent slope under the four footpads and the local roughness.

Used to explain landing outcomes by place (Section 6.2: failures at the inner edges of large
craters, "where a high equivalent slope exists", and in rugged areas).

Footpads: the lander's four footpads sit at radius `pad_radius` (m; 1.577 m = d / sqrt(2) for
the adjacent-footpad distance d = 2.23 m of Table 3) from the symmetry axis, at body azimuths
yaw + 0, 90, 180, 270 deg (legs 1..4, docs/contracts.md). The equivalent slope is the slope of
the least-squares plane z = a + b x + c y through the four ground points under the pads; for
this symmetric cross it is exact in closed form: with e1 = (cos yaw, sin yaw),
e2 = (-sin yaw, cos yaw), grad = ((z1 - z3) e1 + (z2 - z4) e2) / (2 R). The misfit
w = (z1 - z2 + z3 - z4) / 4 (m) measures how far the four points are from one plane (a
lander on rigid legs would rock by that much). Roughness is the RMS of the heights on a
square grid (spacing radius/rings) within `radius` of the site about their own least-squares plane (m).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mars_lander_terrain.errors import TerrainQueryError
from mars_lander_terrain.surface import Surface

FloatArray = NDArray[np.float64]
PAD_RADIUS_M = 1.577


@dataclass(frozen=True)
class SiteStats:
    """Per-site statistics, arrays of shape (n,).

    slope: equivalent slope under the pads, rad; downhill_azimuth: its direction from ENU +x
    towards +y, rad; misfit: four-pad non-planarity w, m; pad_heights: (n, 4) m;
    roughness: RMS height about the local plane within the radius, m; relief: max - min
    height within the radius, m; local_slope: slope of that disc's plane, rad.
    """

    slope: FloatArray
    downhill_azimuth: FloatArray
    misfit: FloatArray
    pad_heights: FloatArray
    roughness: FloatArray
    relief: FloatArray
    local_slope: FloatArray


def footpad_points(sites_xy: ArrayLike, yaw: ArrayLike = 0.0, pad_radius: float = PAD_RADIUS_M) -> FloatArray:
    """Ground (x, y) under the four footpads, (n, 4, 2) m, legs at yaw + k 90 deg."""
    s = np.asarray(sites_xy, dtype=float).reshape(-1, 2)
    ang = np.asarray(yaw, dtype=float).reshape(-1, 1) + 0.5 * np.pi * np.arange(4)
    return np.stack((s[:, :1] + pad_radius * np.cos(ang), s[:, 1:] + pad_radius * np.sin(ang)), axis=-1)


def site_stats(surface: Surface, sites_xy: ArrayLike, yaw: ArrayLike = 0.0,
               pad_radius: float = PAD_RADIUS_M, radius: float = 2.0, rings: int = 10) -> SiteStats:
    """Equivalent slope and roughness at each site (x, y) (m) for a lander yawed by `yaw` (rad)."""
    s = np.asarray(sites_xy, dtype=float).reshape(-1, 2)
    if s.size == 0 or not np.all(np.isfinite(s)) or not (pad_radius > 0 and radius > 0):
        raise TerrainQueryError("site stats: need at least one finite site, pad_radius > 0 and radius > 0 m")
    yaw_a = np.broadcast_to(np.asarray(yaw, dtype=float).reshape(-1), (len(s),))
    pads = footpad_points(s, yaw_a, pad_radius)
    z = surface.height(pads[..., 0], pads[..., 1])  # (n, 4)
    e1 = np.stack((np.cos(yaw_a), np.sin(yaw_a)), -1)
    e2 = np.stack((-np.sin(yaw_a), np.cos(yaw_a)), -1)
    grad = ((z[:, 0] - z[:, 2])[:, None] * e1 + (z[:, 1] - z[:, 3])[:, None] * e2) / (2.0 * pad_radius)
    slope = np.arctan(np.hypot(grad[:, 0], grad[:, 1]))
    azimuth = np.arctan2(-grad[:, 1], -grad[:, 0])
    misfit = 0.25 * (z[:, 0] - z[:, 1] + z[:, 2] - z[:, 3])
    # square sample grid of spacing radius/rings clipped to the disc (uniform area weight)
    g = radius * np.arange(-rings, rings + 1) / rings
    gx, gy = np.meshgrid(g, g)
    inside = gx ** 2 + gy ** 2 <= radius ** 2 * (1 + 1e-12)
    ox, oy = gx[inside], gy[inside]
    h = surface.height(s[:, :1] + ox, s[:, 1:] + oy)  # (n, k)
    a = np.column_stack((np.ones_like(ox), ox, oy))
    coef, *_ = np.linalg.lstsq(a, h.T, rcond=None)  # (3, n)
    resid = h - (a @ coef).T
    return SiteStats(slope=slope, downhill_azimuth=azimuth, misfit=misfit, pad_heights=z,
                     roughness=np.sqrt(np.mean(resid ** 2, axis=1)), relief=h.max(1) - h.min(1),
                     local_slope=np.arctan(np.hypot(coef[1], coef[2])))
