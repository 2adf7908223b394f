"""Compiled reductions of the observations (numba): the same arithmetic, in the same order, as
the numpy expressions of core/criteria.py and core/trajectory.py, without their (N, T, ...)
temporaries.

Each function reads the recorded channels once and keeps only the running extreme, so one
sample's 10 001 outputs cost one pass over its memory. The operation order of every sum is
numpy's (checked bit for bit by test/test_criteria_kernels.py):
- ``pad_pos.sum(axis=2)`` over the 4 footpads: ((p0 + p1) + p2) + p3 (a reduction over an
  outer axis adds whole rows in order);
- ``np.linalg.norm(v, axis=-1)`` of a 2- or 3-vector: sqrt((x*x + y*y) + z*z) (numpy adds a
  short inner axis in order);
- a minimum or maximum propagates NaN as numpy's does.
No fastmath: IEEE operations one by one, so the results equal numpy's to the last bit.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _lt_nan(v: float, m: float) -> bool:
    """True when v should replace the running minimum m (numpy's NaN propagation)."""
    return v < m or (v != v and m == m)


@njit(cache=True)
def l_min(pos: np.ndarray, pad_pos: np.ndarray, m_body: float, m_pad: float) -> np.ndarray:
    """min over t and the four overturning planes of L (Section 6.1, criterion 1), m (N,):
    the signed horizontal distance of the whole lander's CoM (main body + 4 footpads) from
    the vertical plane through adjacent footpad centres, positive inside. pos (N,T,3),
    pad_pos (N,T,4,3) world m; m_body, m_pad kg."""
    N, T = pos.shape[0], pos.shape[1]
    tot = m_body + 4 * m_pad
    out = np.empty(N)
    for n in range(N):
        best = np.inf
        for k in range(T):
            cx = (m_body * pos[n, k, 0] + m_pad * (((pad_pos[n, k, 0, 0] + pad_pos[n, k, 1, 0])
                                                   + pad_pos[n, k, 2, 0]) + pad_pos[n, k, 3, 0])) / tot
            cy = (m_body * pos[n, k, 1] + m_pad * (((pad_pos[n, k, 0, 1] + pad_pos[n, k, 1, 1])
                                                   + pad_pos[n, k, 2, 1]) + pad_pos[n, k, 3, 1])) / tot
            for i in range(4):
                j = (i + 1) % 4
                px, py = pad_pos[n, k, i, 0], pad_pos[n, k, i, 1]
                ex = pad_pos[n, k, j, 0] - px
                ey = pad_pos[n, k, j, 1] - py
                rx = cx - px
                ry = cy - py
                d = (ex * ry - ey * rx) / math.sqrt(ex * ex + ey * ey)
                if _lt_nan(d, best):
                    best = d
        out[n] = best
    return out


@njit(cache=True)
def norm3_max(a: np.ndarray, gz: float) -> np.ndarray:
    """max over t of |a + (0, 0, gz)| (N,) for a (N,T,3); gz = 0 for the plain norm (A_max,
    Section 6.1 criterion 5), m/s^2."""
    N, T = a.shape[0], a.shape[1]
    out = np.empty(N)
    for n in range(N):
        best = -np.inf
        for k in range(T):
            z = a[n, k, 2] + gz if gz != 0.0 else a[n, k, 2]
            s = (a[n, k, 0] * a[n, k, 0] + a[n, k, 1] * a[n, k, 1]) + z * z
            if s > best or (s != s and best == best):
                best = s
        out[n] = math.sqrt(best)  # sqrt is monotone and correctly rounded: = max of the norms
    return out


@njit(cache=True)
def max_last_axes(a: np.ndarray) -> np.ndarray:
    """max over the last two axes (N,) of a (N,T,M) array (alpha_Emax, D_Smax)."""
    N, T, M = a.shape
    out = np.empty(N)
    for n in range(N):
        best = -np.inf
        for k in range(T):
            for i in range(M):
                v = a[n, k, i]
                if v > best or (v != v and best == best):
                    best = v
        out[n] = best
    return out


@njit(cache=True)
def first_rest(vel: np.ndarray, omega: np.ndarray, ph: np.ndarray, rest_speed: float, need: int,
               done_code: int) -> np.ndarray:
    """Index (N,) of the first output where the lander has been slow (|v| and |omega| below
    rest_speed m/s, rad/s) for `need` outputs in a row and its phase code is >= done_code;
    -1 if never (trajectory.phases_from)."""
    N, T = vel.shape[0], vel.shape[1]
    out = np.full(N, -1, dtype=np.int64)
    for n in range(N):
        run = 0
        for k in range(T):
            sv = math.sqrt((vel[n, k, 0] * vel[n, k, 0] + vel[n, k, 1] * vel[n, k, 1]) + vel[n, k, 2] * vel[n, k, 2])
            sw = math.sqrt((omega[n, k, 0] * omega[n, k, 0] + omega[n, k, 1] * omega[n, k, 1])
                           + omega[n, k, 2] * omega[n, k, 2])
            run = run + 1 if (sv < rest_speed and sw < rest_speed) else 0
            if run >= need and ph[n, k] >= done_code:
                out[n] = k
                break
    return out


@njit(cache=True)
def rigid_points(pos: np.ndarray, R: np.ndarray, pts_b: np.ndarray) -> np.ndarray:
    """World points (N,K,P,3) pos + R pts_b of body points pts_b (P,3) m for the poses pos
    (N,K,3) m, R (N,K,3,3) body->world: ``pos[:, :, None] + einsum("nkij,pj->nkpi", R, pts_b)``
    with the sum over j in order (j = 0, 1, 2), as numpy's einsum adds it."""
    N, K, P = pos.shape[0], pos.shape[1], pts_b.shape[0]
    out = np.empty((N, K, P, 3))
    for n in range(N):
        for k in range(K):
            for p in range(P):
                for i in range(3):
                    s = (R[n, k, i, 0] * pts_b[p, 0] + R[n, k, i, 1] * pts_b[p, 1]) + R[n, k, i, 2] * pts_b[p, 2]
                    out[n, k, p, i] = pos[n, k, i] + s
    return out
