"""FeatureTerrain: datum plane + craters (Eq. 10-11) + rocks (Eq. 12), analytic and indexed.

Heights are the linear (vertical) superposition of Section 4:
    z(x, y) = z_plane(x, y) + sum_craters z_c + sum_rocks z_b,
    z_c = -D_c^2 / (12 pi r) sin(2 pi r / D_c) = -(D_c/6) sinc(2 pi r / D_c)   for r < D_c  (Eq. 10)
    z_b = -2 r^2 / D_b + D_b / 2                                              for r < D_b/2 (Eq. 12)
with r the horizontal distance to the feature centre (Eq. 11). A crater is a bowl of depth
D/6 at its centre, crossing the datum at r = D/2, with a raised rim (max +0.0362 D at
r = 0.715 D) that returns to the datum at r = D. A rock is a paraboloid cap of height D/2.
Gradients are analytic:
    crater: grad z_c = -(2 pi^2 / (3 D)) f(x) (dx, dy),  f(x) = (x cos x - sin x)/x^3, x = 2 pi r/D
    rock:   grad z_b = -(4 / D) (dx, dy)
and the outward normal is (-z_x, -z_y, 1)/|.|. Both features have a slope kink at their edge
(crater: dz/dr jumps from -1/6 to 0 at r = D; rock: from -2 to 0 at r = D/2); a point exactly
on the edge counts as outside.

Spatial index: a uniform grid of square cells (default 0.25 m) over the field grown by the
largest influence radius; each feature is listed in every cell its influence disc's bounding
box touches. A query looks only at the features listed in its point's cell, so its cost
depends on the local feature density, not on the total number of features. Results are
exact to the analytic superposition (no approximation is made by the index).
"""
from __future__ import annotations

import math
import os
import sys
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mars_lander_terrain.errors import TerrainQueryError
from mars_lander_terrain.surface import GridSurface, PlaneSurface, as_points, check_sites, normals_from_gradient

FloatArray = NDArray[np.float64]
CRATER, ROCK = 0, 1
_SERIES_X = 0.05
MAX_PATCH_NODES = 1_000_000
_CHUNK = 262_144  # points per internal batch
#: Largest spatial index (cells, and feature-cell entries) built without being asked: at 8 bytes
#: per entry 2e7 cells is 320 MB with counts and starts. A 1000 m x 1000 m field at the default
#: 0.25 m cell needs 1.6e7 cells. Raise with $MARS_LANDER_MAX_INDEX_CELLS (or use a larger cell).
MAX_INDEX_CELLS = 20_000_000
ENV_MAX_INDEX_CELLS = "MARS_LANDER_MAX_INDEX_CELLS"


def env_limit(name: str, error: type[Exception]) -> int | None:
    """A positive size limit from the environment variable ``name`` (None if unset); ``error``
    with one line naming the variable if it is not a positive number."""
    env = os.environ.get(name)
    if not env:
        return None
    try:
        value = int(float(env))
    except ValueError as err:
        raise error(f"{name}={env!r} is not a number") from err
    if value <= 0:
        raise error(f"{name}={env!r} must be positive")
    return value


def max_index_cells() -> int:
    """The index size limit (cells and entries): $MARS_LANDER_MAX_INDEX_CELLS or MAX_INDEX_CELLS."""
    value = env_limit(ENV_MAX_INDEX_CELLS, TerrainQueryError)
    return MAX_INDEX_CELLS if value is None else value


def _sum_by_point(pt: NDArray[np.intp], weights: FloatArray, m: int) -> FloatArray:
    """Sum of ``weights`` per point index (m,), always float64.

    ``np.bincount`` returns int64 zeros when it is given no pairs (no feature under any of the
    queried points: a sparse preset, a site off the field, a lander moving up), and adding the
    plane's float gradient to that in place would fail; the cast keeps one dtype.
    """
    return np.bincount(pt, weights=weights, minlength=m).astype(np.float64, copy=False)


def crater_height(r: ArrayLike, d: ArrayLike, extent: float = 1.0) -> FloatArray:
    """Eq. 10: crater relief z_c(r) = -(D/6) sin(x)/x, x = 2 pi r / D, for r < extent D (as
    printed extent = 1: bowl and rim; 0.5: the bowl only); else 0 (m)."""
    r_a, d_a = np.broadcast_arrays(np.asarray(r, dtype=float), np.asarray(d, dtype=float))
    z = -(d_a / 6.0) * np.sinc(2.0 * r_a / d_a)  # numpy sinc(t) = sin(pi t)/(pi t)
    return np.where(r_a < extent * d_a, z, 0.0)


def rock_height(r: ArrayLike, d: ArrayLike) -> FloatArray:
    """Eq. 12: rock relief z_b(r) = -2 r^2 / D + D/2 for r < D/2; else 0 (m)."""
    r_a, d_a = np.broadcast_arrays(np.asarray(r, dtype=float), np.asarray(d, dtype=float))
    return np.where(r_a < 0.5 * d_a, -2.0 * r_a * r_a / d_a + 0.5 * d_a, 0.0)


def check_index_size(width: float, height: float, grow: float, cell: float) -> tuple[float, float]:
    """Cells along x and y of the index of a width x height field (m) grown by ``grow`` m.

    TerrainQueryError (before any allocation) when the count exceeds `max_index_cells()`.
    """
    fx = (width + 2 * grow) / cell
    fy = (height + 2 * grow) / cell
    limit = max_index_cells()
    if not (fx + 2) * (fy + 2) <= limit:
        raise TerrainQueryError(
            f"feature terrain: a field of {width:g} x {height:g} m at {cell:g} m cells needs "
            f"{(fx + 2) * (fy + 2):.3g} index cells, over the limit {limit:.3g} "
            f"(use a smaller field or a larger cell, or raise ${ENV_MAX_INDEX_CELLS})")
    return fx, fy


class _CellIndex:
    """Uniform-grid bucket index of discs (centres x, y and radii R, m)."""

    def __init__(self, x: FloatArray, y: FloatArray, radius: FloatArray,
                 bounds: tuple[float, float, float, float], cell: float) -> None:
        grow = float(radius.max()) if radius.size else 0.0
        self.x0 = bounds[0] - grow - cell
        self.y0 = bounds[2] - grow - cell
        self.inv = 1.0 / cell
        fx, fy = check_index_size(bounds[1] - bounds[0], bounds[3] - bounds[2], grow, cell)
        limit = max_index_cells()
        self.nx = max(1, int(math.ceil(fx)) + 2)
        self.ny = max(1, int(math.ceil(fy)) + 2)
        ix0 = np.clip(np.floor((x - radius - self.x0) * self.inv), 0, self.nx - 1).astype(np.intp)
        ix1 = np.clip(np.floor((x + radius - self.x0) * self.inv), 0, self.nx - 1).astype(np.intp)
        iy0 = np.clip(np.floor((y - radius - self.y0) * self.inv), 0, self.ny - 1).astype(np.intp)
        iy1 = np.clip(np.floor((y + radius - self.y0) * self.inv), 0, self.ny - 1).astype(np.intp)
        wx = ix1 - ix0 + 1
        per = wx * (iy1 - iy0 + 1)
        entries = int(per.sum())
        if entries > limit:
            raise TerrainQueryError(
                f"feature terrain: {x.size} features cover {entries:.3g} index cells of {cell:g} m, over the "
                f"limit {limit:.3g} (use a larger cell, or raise ${ENV_MAX_INDEX_CELLS})")
        feat = np.repeat(np.arange(x.size), per)
        k = np.arange(int(per.sum())) - np.repeat(np.cumsum(per) - per, per)
        cells = (iy0[feat] + k // wx[feat]) * self.nx + ix0[feat] + k % wx[feat]
        order = np.argsort(cells, kind="stable")
        self.items = feat[order].astype(np.intp)
        counts = np.bincount(cells, minlength=self.nx * self.ny)
        self.counts = counts.astype(np.intp)
        self.starts = (np.cumsum(counts) - counts).astype(np.intp)

    def pairs(self, xf: FloatArray, yf: FloatArray) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """(point index, feature index) for every feature listed in each point's cell."""
        fx = (xf - self.x0) * self.inv
        fy = (yf - self.y0) * self.inv
        ok = (fx >= 0) & (fx < self.nx) & (fy >= 0) & (fy < self.ny)
        pidx = np.flatnonzero(ok)
        cell = fy[pidx].astype(np.intp) * self.nx + fx[pidx].astype(np.intp)
        cnt = self.counts[cell]
        total = int(cnt.sum())
        pt = np.repeat(pidx, cnt)
        base = np.repeat(self.starts[cell] - (np.cumsum(cnt) - cnt), cnt)
        feat = self.items[base + np.arange(total)]
        return pt, feat


class FeatureTerrain:
    """Datum plane + craters + rocks, with analytic heights/normals and a spatial index.

    plane: the datum PlaneSurface; craters, rocks: arrays (n, 3) of (x0, y0, D) in m;
    bounds: the field (x_min, x_max, y_min, y_max), m (queries outside it are still answered;
    the node refuses them); cell: index cell size, m; metadata: free dict saved with the file;
    crater_extent: Eq. 10 applies for r < crater_extent D (1.0 as printed, 0.5 the bowl only;
    None: metadata's 'crater_extent', else its preset's, else 1.0), kept in metadata.
    """

    def __init__(self, plane: PlaneSurface, craters: ArrayLike, rocks: ArrayLike,
                 bounds: tuple[float, float, float, float], cell: float = 0.25,
                 metadata: dict[str, Any] | None = None, crater_extent: float | None = None) -> None:
        c = np.asarray(craters, dtype=float).reshape(-1, 3)
        b = np.asarray(rocks, dtype=float).reshape(-1, 3)
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(b))):
            raise TerrainQueryError("feature terrain: feature arrays must be finite")
        if np.any(c[:, 2] <= 0) or np.any(b[:, 2] <= 0):
            raise TerrainQueryError("feature terrain: diameters must be > 0 m")
        if not (bounds[1] > bounds[0] and bounds[3] > bounds[2] and cell > 0):
            raise TerrainQueryError(f"feature terrain: bad bounds {bounds} or cell {cell}")
        self.plane = plane
        self.craters = np.ascontiguousarray(c)
        self.rocks = np.ascontiguousarray(b)
        self.bounds: tuple[float, float, float, float] = (float(bounds[0]), float(bounds[1]),
                                                          float(bounds[2]), float(bounds[3]))
        self.cell = float(cell)
        self.metadata: dict[str, Any] = dict(metadata or {})
        if crater_extent is None:
            crater_extent = self.metadata.get(
                "crater_extent", (self.metadata.get("preset_data") or {}).get("crater_extent", 1.0))
        if not 0.5 <= float(crater_extent) <= 1.0:
            raise TerrainQueryError(f"feature terrain: crater_extent must be in [0.5, 1] (got {crater_extent})")
        self.crater_extent = float(crater_extent)
        self.metadata["crater_extent"] = self.crater_extent
        self._fx = np.concatenate((c[:, 0], b[:, 0]))
        self._fy = np.concatenate((c[:, 1], b[:, 1]))
        self._fd = np.concatenate((c[:, 2], b[:, 2]))
        self._kind = np.concatenate((np.full(len(c), CRATER, np.int8), np.full(len(b), ROCK, np.int8)))
        self._radius = np.where(self._kind == CRATER, self.crater_extent * self._fd, 0.5 * self._fd)
        self._r2 = self._radius ** 2
        self._is_crater: NDArray[np.bool_] | None = None  # built on the first compiled query
        self._index = _CellIndex(self._fx, self._fy, self._radius, self.bounds, self.cell)

    @property
    def n_craters(self) -> int:
        """Number of craters."""
        return len(self.craters)

    @property
    def n_rocks(self) -> int:
        """Number of rocks."""
        return len(self.rocks)

    def _touching(self, xf: FloatArray, yf: FloatArray):
        """Pairs (point, feature) with the point strictly inside the feature's influence disc.

        Compiled (index_kernels.touching_pairs, the same arrays) when numba is already imported
        in this process, so that a process without numba does not pay its import here."""
        if "numba" in sys.modules:
            from mars_lander_terrain.index_kernels import touching_pairs

            ix = self._index
            return touching_pairs(np.ascontiguousarray(xf, dtype=np.float64), np.ascontiguousarray(yf, dtype=np.float64),
                                  ix.x0, ix.y0, ix.inv, ix.nx, ix.ny, ix.counts, ix.starts, ix.items,
                                  self._fx, self._fy, self._r2)
        pt, feat = self._index.pairs(xf, yf)
        dx = xf[pt] - self._fx[feat]
        dy = yf[pt] - self._fy[feat]
        r2 = dx * dx + dy * dy
        keep = np.flatnonzero(r2 < self._r2[feat])
        return pt[keep], feat[keep], dx[keep], dy[keep], r2[keep]

    def _relief(self, x: ArrayLike, y: ArrayLike, with_gradient: bool):
        xa, ya = as_points(x, y)
        xf, yf = xa.ravel(), ya.ravel()
        if xf.size > _CHUNK:  # bound the memory of the pair arrays (~5 pairs per point)
            parts = [self._relief_flat(xf[k:k + _CHUNK], yf[k:k + _CHUNK], with_gradient)
                     for k in range(0, xf.size, _CHUNK)]
            z = np.concatenate([q[0] for q in parts])
            if not with_gradient:
                return xa.shape, z, None, None
            return xa.shape, z, np.concatenate([q[1] for q in parts]), np.concatenate([q[2] for q in parts])
        z, gx, gy = self._relief_flat(xf, yf, with_gradient)
        return xa.shape, z, gx, gy

    def _relief_flat(self, xf: FloatArray, yf: FloatArray, with_gradient: bool):
        m = xf.size
        pt, feat, dx, dy, r2 = self._touching(xf, yf)
        if "numba" in sys.modules:  # the same arithmetic compiled, sin and cos still numpy's
            return self._relief_compiled(xf, yf, pt, feat, dx, dy, r2, with_gradient)
        is_c = self._kind[feat] == CRATER
        ci, bi = np.flatnonzero(is_c), np.flatnonzero(~is_c)
        # craters, Eq. 10: z = -(D/6) sin(u)/u, u = 2 pi r / D (u = 0 -> -D/6)
        dc = self._fd[feat[ci]]
        u = (2.0 * math.pi) * np.sqrt(r2[ci]) / dc
        small = u < _SERIES_X
        us = np.where(small, 1.0, u)  # safe divisor where the series is used instead
        sn = np.sin(u)
        u2 = u * u
        sinc = np.where(u > 0.0, sn / np.where(u > 0.0, u, 1.0), 1.0)  # no cancellation: exact
        # rocks, Eq. 12: z = D/2 - 2 r^2 / D
        db = self._fd[feat[bi]]
        pl = self.plane
        z = pl.z0 + pl.gx * (xf - pl.x_ref) + pl.gy * (yf - pl.y_ref)
        z += _sum_by_point(pt[ci], -(dc / 6.0) * sinc, m)
        z += _sum_by_point(pt[bi], 0.5 * db - 2.0 * r2[bi] / db, m)
        if not with_gradient:
            return z, None, None
        cs = np.cos(u)
        f = np.where(small, -1.0 / 3.0 + u2 * (1.0 / 30.0 + u2 * (-1.0 / 840.0 + u2 / 45360.0)),
                     (u * cs - sn) / (us * us * us))
        kc = -(2.0 * math.pi ** 2 / 3.0) * f / dc  # grad z_c = kc (dx, dy)
        kb = -4.0 / db                              # grad z_b = kb (dx, dy)
        gx = _sum_by_point(pt[ci], kc * dx[ci], m)
        gx += _sum_by_point(pt[bi], kb * dx[bi], m)
        gx += self.plane.gx
        gy = _sum_by_point(pt[ci], kc * dy[ci], m)
        gy += _sum_by_point(pt[bi], kb * dy[bi], m)
        gy += self.plane.gy
        return z, gx, gy

    def _relief_compiled(self, xf: FloatArray, yf: FloatArray, pt: NDArray[np.intp], feat: NDArray[np.intp],
                         dx: FloatArray, dy: FloatArray, r2: FloatArray, with_gradient: bool):
        """`_relief_flat`'s sums by index_kernels.relief_sums: the same numbers (its docstring)."""
        from mars_lander_terrain.index_kernels import crater_u, relief_sums

        if self._is_crater is None:
            self._is_crater = np.ascontiguousarray(self._kind == CRATER)
        u = crater_u(feat, r2, self._is_crater, self._fd, 2.0 * math.pi)
        sn = np.sin(u)
        cs = np.cos(u) if with_gradient else sn
        pl = self.plane
        z, gx, gy = relief_sums(np.ascontiguousarray(xf, dtype=np.float64), np.ascontiguousarray(yf, dtype=np.float64),
                                pt, feat, dx, dy, r2, u, sn, cs, self._is_crater, self._fd, pl.z0, pl.gx, pl.gy,
                                pl.x_ref, pl.y_ref, with_gradient, _SERIES_X, -(2.0 * math.pi ** 2 / 3.0),
                                -1.0 / 3.0, 1.0 / 30.0, -1.0 / 840.0)
        return (z, gx, gy) if with_gradient else (z, None, None)

    def height(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """Ground height z(x, y), m, shape of x (Eq. 10-12 superposed on the datum plane)."""
        shape, z, _gx, _gy = self._relief(x, y, with_gradient=False)
        return z.reshape(shape)

    def gradient(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Analytic gradient (dz/dx, dz/dy), dimensionless, shape of x."""
        shape, _z, gx, gy = self._relief(x, y, with_gradient=True)
        return gx.reshape(shape), gy.reshape(shape)

    def height_normal(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Heights (m, shape of x) and analytic outward unit normals (shape of x + (3,))."""
        shape, z, gx, gy = self._relief(x, y, with_gradient=True)
        return z.reshape(shape), normals_from_gradient(gx, gy).reshape(shape + (3,))

    def height_gradient(self, x: ArrayLike, y: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(z, dz/dx, dz/dy), each of shape of x."""
        shape, z, gx, gy = self._relief(x, y, with_gradient=True)
        return z.reshape(shape), gx.reshape(shape), gy.reshape(shape)

    def feature_mask(self, center_xy: ArrayLike, radius: float) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """Boolean masks (craters, rocks) of features whose influence disc meets the disc."""
        cx, cy = (float(v) for v in np.asarray(center_xy, dtype=float).reshape(2))
        if not (math.isfinite(cx) and math.isfinite(cy) and radius > 0 and math.isfinite(radius)):
            raise TerrainQueryError(f"local query: need a finite centre and radius > 0 m (got {center_xy!r}, {radius})")
        dist = np.hypot(self._fx - cx, self._fy - cy)
        hit = dist < self._radius + radius
        nc = len(self.craters)
        return hit[:nc], hit[nc:]

    def local_surface(self, center_xy: ArrayLike, radius: float) -> FeatureTerrain:
        """A FeatureTerrain holding only the features that can touch the disc (exact inside it)."""
        mc, mb = self.feature_mask(center_xy, radius)
        cx, cy = (float(v) for v in np.asarray(center_xy, dtype=float).reshape(2))
        meta = dict(self.metadata, local_center=[cx, cy], local_radius=float(radius))
        return FeatureTerrain(self.plane, self.craters[mc], self.rocks[mb],
                              (cx - radius, cx + radius, cy - radius, cy + radius), self.cell, meta)

    def local_patch(self, center_xy: ArrayLike, half_size: float, resolution: float) -> GridSurface:
        """Height grid (m) of the square [c - h, c + h]^2 with node spacing `resolution` (m).

        Node heights and gradients are the analytic ones; between nodes GridSurface
        interpolates bilinearly (so the patch is exact at the nodes only).
        """
        if not (half_size > 0 and resolution > 0 and math.isfinite(half_size) and math.isfinite(resolution)):
            raise TerrainQueryError(f"patch: need half_size > 0 and resolution > 0 m (got {half_size}, {resolution})")
        n = int(round(2.0 * half_size / resolution)) + 1
        if n < 2 or n * n > MAX_PATCH_NODES:
            raise TerrainQueryError(f"patch: {n}x{n} nodes is outside 2x2 .. {MAX_PATCH_NODES} nodes")
        cx, cy = (float(v) for v in np.asarray(center_xy, dtype=float).reshape(2))
        local = self.local_surface((cx, cy), half_size * math.sqrt(2.0) + resolution)
        step = 2.0 * half_size / (n - 1)
        xs = cx - half_size + step * np.arange(n)
        ys = cy - half_size + step * np.arange(n)
        gx_, gy_ = np.meshgrid(xs, ys)
        z, gx, gy = local.height_gradient(gx_, gy_)
        return GridSurface(xs[0], ys[0], step, step, z, gx, gy)

    def check_sites(self, sites_xy: ArrayLike, reach: float = 0.0) -> None:
        """TerrainQueryError unless every site's footprint (radius ``reach``, m) is on the field."""
        check_sites(self, sites_xy, reach)

    def in_field(self, x: ArrayLike, y: ArrayLike) -> NDArray[np.bool_]:
        """True where (x, y) is finite and inside the field bounds."""
        xa, ya = as_points(x, y)
        x0, x1, y0, y1 = self.bounds
        return np.isfinite(xa) & np.isfinite(ya) & (xa >= x0) & (xa <= x1) & (ya >= y0) & (ya <= y1)
