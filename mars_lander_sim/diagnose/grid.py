"""The coarse (global) stage of the fit: grid points of a candidate's parameters.

Each candidate is first evaluated on a grid (docs/diagnose.md, step 4); the best distinct
points start the local stage (scipy.optimize.least_squares, localfit.py). Terms with shape
parameters (``Param.grid``) are searched by variable projection: the shape parameters on their
grids, the amplitude parameters solved linearly at each point.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from mars_lander_sim.core.extensions.plugins import Term

FloatArray = NDArray[np.float64]


def grid_points(cls: type[Term], n1: int) -> list[FloatArray]:
    """Grid points of a candidate: n1 values (k = 1) or a 3^k design (k >= 2), null excluded
    (coarse: the best two distinct starts of each leading candidate go to the local stage)."""
    axes = []
    for p in cls.params:
        axes.append(axis_values(p, n1 if len(cls.params) == 1 else 3))
    pts = np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(cls.params), -1).T
    null = np.array([p.null for p in cls.params])
    keep = [x for x in pts if not np.allclose(x, null)]
    return keep


def axis_values(p: Any, m: int) -> FloatArray:
    """m grid values of parameter p over [lo, hi]: geometric for a positive scale parameter."""
    if p.lo > 0 and p.hi / p.lo > 5:  # a positive scale parameter (a frequency): geometric
        return np.geomspace(p.lo, p.hi, m)
    return np.linspace(p.lo, p.hi, m)


def shape_points(cls: type[Term]) -> tuple[list[FloatArray], list[int]] | None:
    """Coarse search by variable projection for a term with shape parameters (``Param.grid``).

    Returns the shape points (shape parameters on their grids, ``grid == 1`` ones and the
    ordinary ones at null) and the indices of the ordinary (amplitude) parameters, which are
    solved linearly at each point; None for a term without shape parameters.
    """
    grids = [int(getattr(p, "grid", 0) or 0) for p in cls.params]
    if not any(g > 1 for g in grids):
        return None
    axes = [axis_values(p, g) if g > 1 else np.array([p.null]) for p, g in zip(cls.params, grids)]
    pts = np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(cls.params), -1).T
    return [x.astype(float) for x in pts], [j for j, g in enumerate(grids) if g == 0]
