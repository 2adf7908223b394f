"""The Surface protocol (docs/contracts.md) and two simple surfaces: a plane and a height grid.

World frame ENU, z up, metres. A surface answers heights z(x, y) and outward unit normals
n = (-dz/dx, -dz/dy, 1) / sqrt(1 + |grad z|^2) for batches of points of any shape.
The feature terrain (datum plane + craters + rocks, Eq. 10-12) lives in features.py.
"""
from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mars_lander_terrain.errors import TerrainQueryError

FloatArray = NDArray[np.float64]


@runtime_checkable
class Surface(Protocol):
    """Ground heights and outward normals at arbitrary batches of points (world ENU, m)."""

    def height(self, x: FloatArray, y: FloatArray) -> FloatArray:
        """z of the ground at (x, y), m, shape of x."""
        ...

    def height_normal(self, x: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Heights (shape of x, m) and outward unit normals (shape of x + (3,))."""
        ...


def as_points(x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Broadcast x, y (m) to float64 arrays of one shape."""
    xa = np.asarray(x, dtype=float)
    ya = np.asarray(y, dtype=float)
    if xa.shape != ya.shape:
        xa, ya = np.broadcast_arrays(xa, ya)
    return xa, ya


def normals_from_gradient(gx: FloatArray, gy: FloatArray) -> FloatArray:
    """Outward unit normals (..., 3) of z(x, y) from its gradient (dz/dx, dz/dy)."""
    inv = 1.0 / np.sqrt(1.0 + gx * gx + gy * gy)
    out = np.empty(np.shape(inv) + (3,))
    np.multiply(gx, -inv, out=out[..., 0])
    np.multiply(gy, -inv, out=out[..., 1])
    out[..., 2] = inv
    return out


class PlaneSurface:
    """Datum plane of slope alpha_s (rad) whose steepest descent points at azimuth beta_s (rad).

    beta_s is measured from ENU +x towards +y (docs/contracts.md), so moving along
    (cos beta_s, sin beta_s) goes downhill: z = z0 - tan(alpha_s) ((x - x_ref) cos beta_s +
    (y - y_ref) sin beta_s), m. Outward normal (sin a cos b, sin a sin b, cos a).
    """

    def __init__(self, alpha_s: float, beta_s: float, z0: float = 0.0,
                 x_ref: float = 0.0, y_ref: float = 0.0) -> None:
        if not (0.0 <= alpha_s < 0.5 * math.pi) or not all(
                math.isfinite(v) for v in (beta_s, z0, x_ref, y_ref)):
            raise TerrainQueryError(f"plane: need 0 <= alpha_s < pi/2 rad and finite values (got alpha_s={alpha_s})")
        self.alpha_s = float(alpha_s)
        self.beta_s = float(beta_s)
        self.z0 = float(z0)
        self.x_ref = float(x_ref)
        self.y_ref = float(y_ref)
        t = math.tan(self.alpha_s)
        self.gx = -t * math.cos(self.beta_s)  # dz/dx
        self.gy = -t * math.sin(self.beta_s)  # dz/dy

    def height(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """z of the plane at (x, y), m."""
        xa, ya = as_points(x, y)
        return self.z0 + self.gx * (xa - self.x_ref) + self.gy * (ya - self.y_ref)

    def gradient(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(dz/dx, dz/dy), shape of x (constant)."""
        xa, _ya = as_points(x, y)
        return np.full(xa.shape, self.gx), np.full(xa.shape, self.gy)

    def height_normal(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Heights (m) and the plane's outward unit normal broadcast to shape of x + (3,)."""
        z = self.height(x, y)
        n = normals_from_gradient(np.full(z.shape, self.gx), np.full(z.shape, self.gy))
        return z, n


class GridSurface:
    """Height grid z[j, i] at x = x0 + i dx, y = y0 + j dy (m), bilinear heights.

    Normals: if gradient grids gx, gy (dz/dx, dz/dy at the nodes, e.g. from the analytic
    terrain) are given they are interpolated bilinearly; otherwise the exact gradient of the
    bilinear height interpolant is used (continuous inside a cell, kinks at cell edges).
    Points outside the grid are extrapolated from the edge cells (bilinear formula with the
    cell coordinate outside [0, 1]); `contains` tells whether points are inside.
    """

    def __init__(self, x0: float, y0: float, dx: float, dy: float, z: ArrayLike,
                 gx: ArrayLike | None = None, gy: ArrayLike | None = None) -> None:
        za = np.ascontiguousarray(z, dtype=float)
        if za.ndim != 2 or za.shape[0] < 2 or za.shape[1] < 2:
            raise TerrainQueryError(f"grid: z must be 2-D with at least 2x2 nodes (got shape {za.shape})")
        if not (dx > 0 and dy > 0) or not np.all(np.isfinite(za)):
            raise TerrainQueryError("grid: need dx > 0, dy > 0 and finite heights")
        if (gx is None) != (gy is None):
            raise TerrainQueryError("grid: give both gradient grids gx, gy or neither")
        self.x0, self.y0, self.dx, self.dy = float(x0), float(y0), float(dx), float(dy)
        self.z = za
        self.gx = None if gx is None else np.ascontiguousarray(gx, dtype=float)
        self.gy = None if gy is None else np.ascontiguousarray(gy, dtype=float)
        for g in (self.gx, self.gy):
            if g is not None and g.shape != za.shape:
                raise TerrainQueryError(f"grid: gradient grid shape {g.shape} != height grid {za.shape}")
        self.ny, self.nx = za.shape

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the nodes, m."""
        return (self.x0, self.x0 + (self.nx - 1) * self.dx, self.y0, self.y0 + (self.ny - 1) * self.dy)

    def contains(self, x: ArrayLike, y: ArrayLike) -> NDArray[np.bool_]:
        """True where (x, y) lies inside the grid's extent."""
        xa, ya = as_points(x, y)
        x_min, x_max, y_min, y_max = self.extent
        return (xa >= x_min) & (xa <= x_max) & (ya >= y_min) & (ya <= y_max)

    def _cell(self, x: ArrayLike, y: ArrayLike):
        xa, ya = as_points(x, y)
        fx = (xa - self.x0) / self.dx
        fy = (ya - self.y0) / self.dy
        i = np.clip(np.floor(fx), 0, self.nx - 2).astype(np.intp)
        j = np.clip(np.floor(fy), 0, self.ny - 2).astype(np.intp)
        return i, j, fx - i, fy - j

    @staticmethod
    def _bilinear(g: FloatArray, i, j, tx, ty) -> FloatArray:
        g00 = g[j, i]
        g10 = g[j, i + 1]
        g01 = g[j + 1, i]
        g11 = g[j + 1, i + 1]
        return (g00 * (1 - tx) + g10 * tx) * (1 - ty) + (g01 * (1 - tx) + g11 * tx) * ty

    def height(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """Bilinear height at (x, y), m."""
        i, j, tx, ty = self._cell(x, y)
        return self._bilinear(self.z, i, j, tx, ty)

    def height_normal(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Bilinear heights (m) and outward unit normals (shape of x + (3,))."""
        i, j, tx, ty = self._cell(x, y)
        z = self._bilinear(self.z, i, j, tx, ty)
        if self.gx is not None and self.gy is not None:
            gx = self._bilinear(self.gx, i, j, tx, ty)
            gy = self._bilinear(self.gy, i, j, tx, ty)
        else:
            zg = self.z
            z00, z10, z01, z11 = zg[j, i], zg[j, i + 1], zg[j + 1, i], zg[j + 1, i + 1]
            gx = ((z10 - z00) * (1 - ty) + (z11 - z01) * ty) / self.dx
            gy = ((z01 - z00) * (1 - tx) + (z11 - z10) * tx) / self.dy
        return z, normals_from_gradient(gx, gy)


def field_bounds(surface: object) -> tuple[float, float, float, float] | None:
    """(x_min, x_max, y_min, y_max) in m of a bounded surface, None for an unbounded one.

    FeatureTerrain has ``bounds`` (its generated field), GridSurface an ``extent`` (its
    nodes); a PlaneSurface extends without limit.
    """
    b = getattr(surface, "bounds", None)
    if b is None and isinstance(surface, GridSurface):
        b = surface.extent
    return None if b is None else tuple(float(v) for v in b)  # type: ignore[return-value]


def check_sites(surface: object, sites_xy: ArrayLike, reach: float = 0.0, what: str = "landing site") -> None:
    """Refuse landing sites whose footprint leaves the field of a bounded surface.

    sites_xy: (N, 2) or (2,) world m; reach: the horizontal distance from a site to the
    farthest point of the lander that touches the ground (footpads), m. Outside the field a
    FeatureTerrain is the bare datum plane (no crater or rock was generated there), so a
    landing there would silently ignore the terrain; TerrainQueryError names the first bad
    site and the allowed range. Unbounded surfaces (planes) accept every finite site.
    """
    xy = np.asarray(sites_xy, dtype=float).reshape(-1, 2)
    if not np.all(np.isfinite(xy)):
        k = int(np.flatnonzero(~np.all(np.isfinite(xy), axis=1))[0])
        raise TerrainQueryError(f"{what} {k} ({xy[k, 0]}, {xy[k, 1]}) m is not finite")
    b = field_bounds(surface)
    if b is None:
        return
    x0, x1, y0, y1 = b
    r = float(reach)
    ok = (xy[:, 0] - r >= x0) & (xy[:, 0] + r <= x1) & (xy[:, 1] - r >= y0) & (xy[:, 1] + r <= y1)
    if not np.all(ok):
        k = int(np.flatnonzero(~ok)[0])
        label = f"{what} ({xy[k, 0]:g}, {xy[k, 1]:g}) m" if len(xy) == 1 else f"{what} {k} ({xy[k, 0]:g}, {xy[k, 1]:g}) m"
        raise TerrainQueryError(
            f"{label} puts the footpads ({r:.3g} m from the site) off the terrain field "
            f"[{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] m; choose x in [{x0 + r:g}, {x1 - r:g}], "
            f"y in [{y0 + r:g}, {y1 - r:g}]")
