"""The exact cull of a footpad disc clear of the ground (issue 13, session 6).

`patch.block_max` keeps the highest node of each 4 x 4-cell block of a terrain patch;
`patch.disc_clear` says a disc cannot touch when its lowest point is above the block maxima
under its bounding box. The kernel then skips the disc's points, so the cull must never fire
for a disc any of whose points is below the bilinear ground (that would drop a contact force).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from mars_lander_sim.core.model.patch import PATCH_BLOCK, _patch_h, block_max, disc_clear

RES = 0.0125
NODES = 49


def _patch(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    H = np.cumsum(np.cumsum(rng.normal(0.0, 2e-3, (NODES, NODES)), axis=0), axis=1) * 0.2
    H += 0.05 * np.exp(-((np.arange(NODES)[:, None] - 30) ** 2 + (np.arange(NODES)[None, :] - 18) ** 2) / 20.0)
    return H, np.array([-0.3, -0.3])


@njit(cache=False)
def _lowest_gap(H: np.ndarray, org: np.ndarray, off: np.ndarray, p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    g = 1e300
    for m in range(off.shape[0]):
        x = p[0] + off[m, 0] * a[0] + off[m, 1] * b[0]
        y = p[1] + off[m, 0] * a[1] + off[m, 1] * b[1]
        z = p[2] + off[m, 0] * a[2] + off[m, 1] * b[2]
        h = _patch_h(H, org, RES, x, y)[0]
        g = min(g, z - h)
    return g


@njit(cache=False)
def _clear(Hb: np.ndarray, org: np.ndarray, disc_r: float, p: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    return disc_clear(disc_r, Hb, 0, 0, org[0], org[1], RES, NODES, NODES, p[0], p[1], p[2], a[0], a[1], a[2],
                      b[0], b[1], b[2])


def _disc(radius: float = 0.1) -> np.ndarray:
    ang = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    ring = np.column_stack([np.cos(ang), np.sin(ang)])
    return np.vstack([np.zeros((1, 2)), 0.5 * radius * ring[::2], radius * ring])


def test_block_max_bounds_every_bilinear_height() -> None:
    H, org = _patch(1)
    Hb = block_max(H)
    assert Hb.shape == ((NODES - 2) // PATCH_BLOCK + 1,) * 2
    rng = np.random.default_rng(2)
    for x, y in rng.uniform(-0.3, 0.3 - 1e-9, (2000, 2)):
        h, _, i, j = _patch_h(H, org, RES, x, y)[:4]
        assert h <= Hb[j // PATCH_BLOCK, i // PATCH_BLOCK] + 1e-15


def test_cull_never_fires_for_a_touching_disc_and_fires_for_clear_ones() -> None:
    off = _disc()
    disc_r = float(np.max(np.hypot(off[:, 0], off[:, 1])))
    rng = np.random.default_rng(3)
    fired = touching = 0
    for seed in range(4):
        H, org = _patch(seed)
        Hb = block_max(H)[None, None]
        for _ in range(1500):
            tilt = rng.normal(0.0, 0.3, 2)
            ax = np.array([tilt[0], tilt[1], 1.0]) / np.linalg.norm([tilt[0], tilt[1], 1.0])
            a = np.cross(ax, [0.0, 1.0, 0.0])
            a /= np.linalg.norm(a)
            b = np.cross(ax, a)
            xy = rng.uniform(-0.15, 0.15, 2)
            h0 = _patch_h(H, org, RES, xy[0], xy[1])[0]
            p = np.array([xy[0], xy[1], h0 + rng.uniform(-0.02, 0.12)])
            gap = _lowest_gap(H, org, off, p, a, b)
            clear = _clear(Hb, org, disc_r, p, a, b)
            touching += gap < 0.0
            fired += clear
            assert not (clear and gap < 0.0), f"culled a touching disc (lowest gap {gap:.3g} m)"
    assert touching > 500 and fired > 500  # both kinds of discs were tried


def test_no_cull_near_the_patch_edge() -> None:
    """A disc whose box leaves the patch is never culled (its points would be clamped)."""
    H, org = _patch(5)
    Hb = block_max(H)[None, None]
    a = np.array([1.0, 0.0, 0.0]); b = np.array([0.0, 1.0, 0.0])  # noqa: E702
    assert _clear(Hb, org, 0.1, np.array([0.0, 0.0, 10.0]), a, b)
    assert not _clear(Hb, org, 0.1, np.array([0.25, 0.0, 10.0]), a, b)
