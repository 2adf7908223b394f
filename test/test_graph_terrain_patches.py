"""FetchingSurface: terrain patches fetched on demand and cached (the dynamics' service terrain)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mars_lander_sim.ros.terrain_patches import FetchingSurface
from mars_lander_terrain.surface import GridSurface, PlaneSurface


class _Server:
    """A stand-in for GetPatch: samples `truth` on a grid, counts the calls."""

    def __init__(self, truth) -> None:
        self.truth, self.calls = truth, []

    def __call__(self, cx, cy, sx, sy, res):
        self.calls.append((cx, cy, sx, sy))
        nx, ny = int(math.ceil(sx / res)) + 1, int(math.ceil(sy / res)) + 1
        x0, y0 = cx - 0.5 * (nx - 1) * res, cy - 0.5 * (ny - 1) * res
        gx, gy = np.meshgrid(x0 + res * np.arange(nx), y0 + res * np.arange(ny))
        return GridSurface(x0, y0, res, res, self.truth.height(gx, gy))


def test_plane_is_reproduced_and_patches_are_cached() -> None:
    plane = PlaneSurface(math.radians(10.0), math.radians(30.0))
    server = _Server(plane)
    surf = FetchingSurface(server, resolution=0.05)
    # four footpad-like clusters 3 m apart: one patch each, not one huge box
    pads = np.array([[1.6, 0.0], [0.0, 1.6], [-1.6, 0.0], [0.0, -1.6]])
    x = pads[:, None, 0] + np.linspace(-0.3, 0.3, 7)[None, :]
    y = pads[:, None, 1] + np.linspace(-0.3, 0.3, 7)[None, :]
    h, n = surf.height_normal(x, y)
    assert h.shape == x.shape and n.shape == x.shape + (3,)
    want_h, want_n = plane.height_normal(x, y)
    np.testing.assert_allclose(h, want_h, atol=1e-12)  # bilinear is exact on a plane
    np.testing.assert_allclose(n, want_n, atol=1e-12)
    assert 2 <= len(server.calls) <= 4 and all(max(c[2], c[3]) <= 2.5 for c in server.calls)
    calls = len(server.calls)
    surf.height(x[:, ::2], y[:, ::2])  # covered points: no new fetch
    assert len(server.calls) == calls


def test_point_outside_cached_patches_triggers_one_fetch() -> None:
    server = _Server(PlaneSurface(0.0, 0.0, z0=-1.0))
    surf = FetchingSurface(server)
    surf.height(np.array([0.0]), np.array([0.0]))
    surf.height(np.array([10.0, 10.1]), np.array([-5.0, -5.1]))
    assert len(server.calls) == 2
    assert surf.height(np.array([10.05]), np.array([-5.05]))[0] == pytest.approx(-1.0)


def test_plane_attribute_for_psi() -> None:
    plane = PlaneSurface(0.1, 0.2)
    assert FetchingSurface(_Server(plane), plane=plane).plane is plane
    assert not hasattr(FetchingSurface(_Server(plane)), "plane")
