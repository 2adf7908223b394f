"""A Surface that fetches height patches on demand and caches them (pure, no rclpy).

The dynamics node's terrain when the terrain comes from ``terrain_node``: every query is
answered from cached ``GridSurface`` patches (bilinear heights, normals of the bilinear
interpolant); points no cached patch covers are grouped into boxes of at most ``max_size``
m (split along the longer side at the median until they fit: one box per footpad or nozzle
cluster), and each box is fetched once with ``fetch(cx, cy, size_x, size_y, resolution)``,
which must return a GridSurface (the GetPatch service). The Stepper queries its footpad
patches once at start and the criteria query the nozzle track at the end, so a landing asks
for a handful of patches.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

Fetch = Callable[[float, float, float, float, float], Any]


class FetchingSurface:
    """Surface (heights m, normals world ENU) from patches fetched around the queried points.

    Args:
        fetch: (centre x, centre y, size x, size y, resolution), m -> GridSurface.
        resolution: patch grid spacing, m.
        margin: extra border around each box of points, m.
        max_size: largest box side fetched at once, m.
        plane: the terrain's datum plane (PlaneSurface), if known (kept as ``surface.plane``
            for users of the datum; psi uses the local slope, ``criteria.local_slope_normal``).
    """

    def __init__(self, fetch: Fetch, resolution: float = 0.0125, margin: float = 0.25,
                 max_size: float = 2.5, plane: Any = None) -> None:
        self.fetch, self.res, self.margin, self.max_size = fetch, resolution, margin, max_size
        if plane is not None:
            self.plane = plane
        self.patches: list[Any] = []

    def _which(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Index of the first cached patch holding each point (-1: none)."""
        idx = np.full(x.shape, -1, dtype=np.intp)
        for i, p in enumerate(self.patches):
            free = idx < 0
            if not free.any():
                break
            inside = np.asarray(p.contains(x[free], y[free]), dtype=bool)
            sub = idx[free]
            sub[inside] = i
            idx[free] = sub
        return idx

    def _cover(self, x: np.ndarray, y: np.ndarray) -> None:
        if x.size == 0:
            return
        wx, wy = x.max() - x.min(), y.max() - y.min()
        if max(wx, wy) + 2 * self.margin > self.max_size and x.size > 1:
            key = x if wx >= wy else y
            cut = np.median(key)
            lo = key <= cut
            if lo.all() or not lo.any():
                lo = key < cut
            if lo.any() and not lo.all():
                self._cover(x[lo], y[lo])
                self._cover(x[~lo], y[~lo])
                return
        cx, cy = 0.5 * (x.max() + x.min()), 0.5 * (y.max() + y.min())
        self.patches.append(self.fetch(float(cx), float(cy), float(wx + 2 * self.margin),
                                       float(wy + 2 * self.margin), self.res))

    def ensure(self, x: Any, y: Any) -> np.ndarray:
        """Fetch patches so every point (x, y) is covered; returns the patch index per point."""
        xa = np.asarray(x, dtype=float).ravel()
        ya = np.asarray(y, dtype=float).ravel()
        idx = self._which(xa, ya)
        miss = idx < 0
        if miss.any():
            self._cover(xa[miss], ya[miss])
            idx = self._which(xa, ya)
        return idx

    def height_normal(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        """Heights (shape of x), m, and outward unit normals (shape of x + (3,))."""
        xa, ya = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        idx = self.ensure(xa, ya)
        h = np.empty(xa.size)
        n = np.empty((xa.size, 3))
        fx, fy = xa.ravel(), ya.ravel()
        for i in np.unique(idx):
            sel = idx == i  # every point is covered after ensure (extrapolated if not)
            hh, nn = self.patches[int(max(i, 0))].height_normal(fx[sel], fy[sel])
            h[sel], n[sel] = np.ravel(hh), np.reshape(nn, (-1, 3))
        return h.reshape(xa.shape), n.reshape(xa.shape + (3,))

    def height(self, x: Any, y: Any) -> np.ndarray:
        """Heights (shape of x), m."""
        return self.height_normal(x, y)[0]
