"""Bilinear lookups in the footpad and nozzle terrain patches, and the exact cull of a footpad
disc clear of the ground (numba inlines them into `kernel.advance`).

A patch is a grid of terrain heights H (m) and gradients GX, GY (-) with corner org (m) and
spacing res (m), as the stepper builds them (docs/model.md, "Terrain patches"); the footpad
patches come as (N, 4, ny, nx) stacks, indexed in place by sample n and footpad k (an array
view per call costs a reference-count increment and decrement in the step's hot loop).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit

Arr = npt.NDArray[Any]

#: fast-math flags without nnan/ninf, so the divergence checks stay
FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}

#: cells per side of the blocks of a patch's block maxima (`block_max`, `disc_clear`)
PATCH_BLOCK = 4


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _cell(u: float, v: float, nx: int, ny: int) -> tuple[int, int, int, float, float, float, float]:
    """Grid coordinates (u, v) (cells) clamped into an (ny, nx) grid: (out = 1 if clamped, cell
    i, j, bilinear weights w00, w10, w01, w11), shared by `_patch_h` and `_patch_h_at`."""
    out = 0
    if u < 0.0:
        u = 0.0; out = 1
    elif u > nx - 1.000001:
        u = nx - 1.000001; out = 1
    if v < 0.0:
        v = 0.0; out = 1
    elif v > ny - 1.000001:
        v = ny - 1.000001; out = 1
    i = int(u); j = int(v)
    fu = u - i; fv = v - j
    w00 = (1 - fu) * (1 - fv); w10 = fu * (1 - fv); w01 = (1 - fu) * fv; w11 = fu * fv
    return out, i, j, w00, w10, w01, w11


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _patch_h(H: Arr, org: Arr, res: float, x: float, y: float) -> tuple[float, int, int, int, float, float, float, float]:
    """Bilinear height only, and the bilinear weights and cell (for `_patch_grad`)."""
    ny, nx = H.shape
    u = (x - org[0]) / res
    v = (y - org[1]) / res
    out, i, j, w00, w10, w01, w11 = _cell(u, v, nx, ny)
    h = w00 * H[j, i] + w10 * H[j, i + 1] + w01 * H[j + 1, i] + w11 * H[j + 1, i + 1]
    return h, out, i, j, w00, w10, w01, w11


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _patch_grad(G: Arr, i: int, j: int, w00: float, w10: float, w01: float, w11: float) -> float:
    """Bilinear value of a gradient grid with the weights of `_patch_h`."""
    return float(w00 * G[j, i] + w10 * G[j, i + 1] + w01 * G[j + 1, i] + w11 * G[j + 1, i + 1])


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _patch_h_at(H: Arr, n: int, k: int, o0: float, o1: float, res: float, x: float,
                y: float) -> tuple[float, int, int, int, float, float, float, float]:
    """`_patch_h` on patch H[n, k] of a (N, 4, ny, nx) stack with corner (o0, o1) m, indexed in
    place: no array view is made (a view costs a reference-count increment and decrement)."""
    ny = H.shape[2]; nx = H.shape[3]
    u = (x - o0) / res
    v = (y - o1) / res
    out, i, j, w00, w10, w01, w11 = _cell(u, v, nx, ny)
    h = w00 * H[n, k, j, i] + w10 * H[n, k, j, i + 1] + w01 * H[n, k, j + 1, i] + w11 * H[n, k, j + 1, i + 1]
    return h, out, i, j, w00, w10, w01, w11


@njit(cache=True, inline="always", fastmath=FASTMATH)
def _patch_grad_at(G: Arr, n: int, k: int, i: int, j: int, w00: float, w10: float, w01: float, w11: float) -> float:
    """`_patch_grad` on grid G[n, k] of a (N, 4, ny, nx) stack, indexed in place."""
    return float(w00 * G[n, k, j, i] + w10 * G[n, k, j, i + 1] + w01 * G[n, k, j + 1, i] + w11 * G[n, k, j + 1, i + 1])


@njit(cache=True, inline="always", fastmath=FASTMATH)
def disc_clear(disc_r: float, Hb: Arr, n: int, ip: int, o0: float, o1: float, res: float, nx: int, ny: int,
               px: float, py: float, pz: float, a0: float, a1: float, a2: float, b0: float, b1: float, b2: float) -> bool:
    """True if no point of a footpad disc (radius disc_r, m; centre p, unit in-plane axes a, b)
    can touch the ground: its lowest point is above the highest node of every block of
    PATCH_BLOCK x PATCH_BLOCK cells (Hb, `block_max`) its bounding box covers, the box a cell
    inside the patch (so no point is clamped). A bilinear height never exceeds its cell's nodes,
    so every point of such a disc is off the ground and Eq. 2 gives no force (the cull is exact).
    Hb: the (N, 4, nbj, nbi) stack, footpad ip of sample n; (o0, o1): its patch corner, m."""
    rz = disc_r * math.sqrt(a2 * a2 + b2 * b2)
    rx = disc_r * math.sqrt(a0 * a0 + b0 * b0)
    ry = disc_r * math.sqrt(a1 * a1 + b1 * b1)
    u0 = (px - rx - o0) / res - 1.0; u1 = (px + rx - o0) / res + 1.0
    v0 = (py - ry - o1) / res - 1.0; v1 = (py + ry - o1) / res + 1.0
    if not (u0 >= 0.0 and v0 >= 0.0 and u1 < nx - 1.0 and v1 < ny - 1.0):
        return False
    zlo = pz - rz - 1e-9  # 1 nm below: the rounding of the points' z is ~1e-16 m
    for bj in range(int(v0) // PATCH_BLOCK, int(v1) // PATCH_BLOCK + 1):
        for bi in range(int(u0) // PATCH_BLOCK, int(u1) // PATCH_BLOCK + 1):
            if Hb[n, ip, bj, bi] >= zlo:
                return False
    return True


def block_max(H: Arr) -> Arr:
    """Highest node (m) of each block of PATCH_BLOCK x PATCH_BLOCK cells of the height grids H
    (..., ny, nx): block (bj, bi) holds nodes PATCH_BLOCK bj .. PATCH_BLOCK (bj + 1), both ends
    (a bilinear height in any of its cells is at most that), for `disc_clear`."""
    B = PATCH_BLOCK
    ny, nx = H.shape[-2:]
    nbj = (ny - 2) // B + 1; nbi = (nx - 2) // B + 1
    out = np.empty(H.shape[:-2] + (nbj, nbi))
    for bj in range(nbj):
        for bi in range(nbi):
            out[..., bj, bi] = H[..., B * bj:B * bj + B + 1, B * bi:B * bi + B + 1].max(axis=(-2, -1))
    return out
