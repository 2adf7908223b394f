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


@njit(cache=True)
def crater_u(feat: np.ndarray, r2: np.ndarray, is_crater: np.ndarray, fd: np.ndarray,
             two_pi: float) -> np.ndarray:
    """Eq. 10's argument u = 2 pi r / D (pairs,) of each crater pair (0 for a rock pair):
    ((2 pi) sqrt(r^2)) / D, as features.py's numpy form orders it."""
    u = np.zeros(r2.size)
    for k in range(r2.size):
        f = feat[k]
        if is_crater[f]:
            u[k] = two_pi * np.sqrt(r2[k]) / fd[f]
    return u


@njit(cache=True)
def relief_sums(xf: np.ndarray, yf: np.ndarray, pt: np.ndarray, feat: np.ndarray, dx: np.ndarray,
                dy: np.ndarray, r2: np.ndarray, u: np.ndarray, sn: np.ndarray, cs: np.ndarray,
                is_crater: np.ndarray, fd: np.ndarray, z0: float, pgx: float, pgy: float, x_ref: float,
                y_ref: float, with_gradient: bool, series_x: float, kc0: float, c1: float, c2: float,
                c3: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Heights (m) and gradients of the datum plane + craters (Eq. 10) + rocks (Eq. 12) at the
    points xf, yf from their touching pairs, sn = sin(u), cs = cos(u) (numpy's, passed in): the
    arithmetic of features.FeatureTerrain._relief_flat operation for operation, each sum in
    pair order as np.bincount adds it (craters and rocks summed apart, then added), so the
    numbers are its numbers. kc0 = -(2 pi^2 / 3); c1, c2, c3 the small-u series' constants."""
    m = xf.size
    sz_c = np.zeros(m)
    sz_b = np.zeros(m)
    sgx_c = np.zeros(m)
    sgx_b = np.zeros(m)
    sgy_c = np.zeros(m)
    sgy_b = np.zeros(m)
    for k in range(pt.size):
        p = pt[k]
        f = feat[k]
        d = fd[f]
        if is_crater[f]:
            uk = u[k]
            sinc = sn[k] / uk if uk > 0.0 else 1.0
            sz_c[p] += -(d / 6.0) * sinc
            if with_gradient:
                if uk < series_x:
                    u2 = uk * uk
                    fk = c1 + u2 * (c2 + u2 * (c3 + u2 / 45360.0))
                else:
                    fk = (uk * cs[k] - sn[k]) / (uk * uk * uk)
                kc = kc0 * fk / d
                sgx_c[p] += kc * dx[k]
                sgy_c[p] += kc * dy[k]
        else:
            sz_b[p] += 0.5 * d - 2.0 * r2[k] / d
            if with_gradient:
                kb = -4.0 / d
                sgx_b[p] += kb * dx[k]
                sgy_b[p] += kb * dy[k]
    z = np.empty(m)
    gx = np.empty(m if with_gradient else 0)
    gy = np.empty(m if with_gradient else 0)
    for p in range(m):
        z[p] = ((z0 + pgx * (xf[p] - x_ref)) + pgy * (yf[p] - y_ref) + sz_c[p]) + sz_b[p]
        if with_gradient:
            gx[p] = (sgx_c[p] + sgx_b[p]) + pgx
            gy[p] = (sgy_c[p] + sgy_b[p]) + pgy
    return z, gx, gy
