"""The spatial index's point-feature pairs, compiled (numba): `features.FeatureTerrain` uses it
when numba is already imported in the process (a campaign worker, whose physics kernel imports
it); otherwise the numpy form in features.py does the same work.

Both give the same arrays, element for element: the pairs in the same order (points ascending,
each point's features in the order its index cell lists them), and dx, dy, r^2 from the same
IEEE operations (no fastmath, so no fused multiply-add), so every height and gradient built on
them is bit for bit the same (test/test_terrain_index_kernels.py). The gain is the pair
arrays: the numpy form builds them with repeat / cumsum / fancy indexing over all listed
features and then drops the ones not touching; this one keeps only the touching ones.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def touching_pairs(xf: np.ndarray, yf: np.ndarray, x0: float, y0: float, inv: float, nx: int, ny: int,
                   counts: np.ndarray, starts: np.ndarray, items: np.ndarray, ffx: np.ndarray,
                   ffy: np.ndarray, fr2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                              np.ndarray, np.ndarray]:
    """(point, feature, dx, dy, r^2) for every feature listed in each point's index cell whose
    influence disc holds the point strictly (r^2 < fr2 of the feature). xf, yf (m,) query points,
    m; x0, y0 the index origin, m; inv 1 / cell, 1/m; nx, ny cells; counts, starts (cells,) and
    items (entries,) the index; ffx, ffy (features,) centres, m; fr2 squared influence radii, m^2."""
    m = xf.size
    cap = 0
    for p in range(m):
        fx = (xf[p] - x0) * inv
        fy = (yf[p] - y0) * inv
        if fx >= 0 and fx < nx and fy >= 0 and fy < ny:
            cap += counts[int(fy) * nx + int(fx)]
    pt = np.empty(cap, dtype=np.intp)
    feat = np.empty(cap, dtype=np.intp)
    dxs = np.empty(cap)
    dys = np.empty(cap)
    r2s = np.empty(cap)
    k = 0
    for p in range(m):
        fx = (xf[p] - x0) * inv
        fy = (yf[p] - y0) * inv
        if not (fx >= 0 and fx < nx and fy >= 0 and fy < ny):
            continue
        c = int(fy) * nx + int(fx)
        for j in range(starts[c], starts[c] + counts[c]):
            f = items[j]
            dx = xf[p] - ffx[f]
            dy = yf[p] - ffy[f]
            r2 = dx * dx + dy * dy
            if r2 < fr2[f]:
                pt[k] = p
                feat[k] = f
                dxs[k] = dx
                dys[k] = dy
                r2s[k] = r2
                k += 1
    return pt[:k], feat[:k], dxs[:k], dys[:k], r2s[:k]
