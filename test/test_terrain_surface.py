"""Known-answer tests of the terrain surfaces: Eq. 10-12 heights, analytic normals, index."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mars_lander_terrain.errors import TerrainQueryError
from mars_lander_terrain.features import FeatureTerrain, crater_height, rock_height
from mars_lander_terrain.generate import generate_terrain
from mars_lander_terrain.surface import GridSurface, PlaneSurface, Surface

FLAT = PlaneSurface(0.0, 0.0)
BOX = (-10.0, 10.0, -10.0, 10.0)


def _one(kind: str, x0: float, y0: float, d: float, plane: PlaneSurface = FLAT) -> FeatureTerrain:
    f = np.array([[x0, y0, d]])
    e = np.empty((0, 3))
    return FeatureTerrain(plane, f if kind == "crater" else e, f if kind == "rock" else e, BOX)


def test_single_crater_matches_eq10_exactly() -> None:
    d, x0, y0 = 3.0, 1.2, -0.7
    t = _one("crater", x0, y0, d)
    rng = np.random.default_rng(5)
    x = x0 + np.r_[rng.uniform(-1.3 * d, 1.3 * d, 2000), rng.uniform(-0.02, 0.02, 200)]
    y = y0 + np.r_[rng.uniform(-1.3 * d, 1.3 * d, 2000), rng.uniform(-0.02, 0.02, 200)]
    r = np.hypot(x - x0, y - y0)  # Eq. 11
    expect = np.where(r < d, -d ** 2 / (12 * math.pi * r) * np.sin(2 * math.pi * r / d), 0.0)  # Eq. 10
    np.testing.assert_allclose(t.height(x, y), expect, rtol=1e-14, atol=1e-15)
    assert t.height(x0, y0) == pytest.approx(-d / 6, rel=1e-15)  # bowl depth D/6 at the centre
    assert crater_height(d / 2, d) == pytest.approx(0.0, abs=1e-15)  # crosses the datum at D/2
    assert float(crater_height(0.7151 * d, d)) == pytest.approx(0.03621 * d, rel=2e-3)  # rim crest
    assert float(crater_height(d, d)) == 0.0  # edge counts as outside


def test_single_rock_matches_eq12_exactly() -> None:
    d, x0, y0 = 0.8, -2.0, 3.0
    t = _one("rock", x0, y0, d)
    rng = np.random.default_rng(6)
    x = x0 + rng.uniform(-d, d, 2000)
    y = y0 + rng.uniform(-d, d, 2000)
    r = np.hypot(x - x0, y - y0)
    expect = np.where(r < d / 2, -2 * r ** 2 / d + d / 2, 0.0)  # Eq. 12
    np.testing.assert_allclose(t.height(x, y), expect, rtol=1e-15, atol=2e-16)  # to round-off
    assert t.height(x0, y0) == d / 2
    assert float(rock_height(d / 2, d)) == 0.0


def test_plane_slope_and_azimuth_convention() -> None:
    a, b = math.radians(10.0), math.radians(30.0)
    p = PlaneSurface(a, b, z0=1.0)
    step = np.array([math.cos(b), math.sin(b)])
    assert p.height(*step) == pytest.approx(1.0 - math.tan(a))  # downhill along beta_s
    _, n = p.height_normal(0.0, 0.0)
    np.testing.assert_allclose(n, [math.sin(a) * math.cos(b), math.sin(a) * math.sin(b), math.cos(a)])
    assert isinstance(p, Surface)
    with pytest.raises(TerrainQueryError, match="alpha_s"):
        PlaneSurface(2.0, 0.0)


def _fd_normals(t, x, y, h=1e-6):
    zx = (t.height(x + h, y) - t.height(x - h, y)) / (2 * h)
    zy = (t.height(x, y + h) - t.height(x, y - h)) / (2 * h)
    n = np.stack((-zx, -zy, np.ones_like(zx)), -1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def test_normals_match_finite_differences_on_sloped_random_terrain() -> None:
    t = generate_terrain("paper-lunar", seed=2, size=(20.0, 20.0), alpha_s=math.radians(8), beta_s=1.0)
    rng = np.random.default_rng(7)
    x, y = rng.uniform(0, 20, 3000), rng.uniform(0, 20, 3000)
    _, n = t.height_normal(x, y)
    fd = _fd_normals(t, x, y)
    err = np.linalg.norm(n - fd, axis=-1)
    # away from the feature edges (slope kinks) the analytic normal equals the FD one
    assert np.median(err) < 1e-8
    assert np.mean(err < 1e-6) > 0.98
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, rtol=1e-14)
    assert np.all(n[..., 2] > 0)  # outward = up


def test_crater_normal_near_centre_uses_series() -> None:
    t = _one("crater", 0.0, 0.0, 2.0)
    x = np.array([0.0, 1e-9, 1e-4, 0.01, 0.3])
    _, n = t.height_normal(x, np.zeros_like(x))
    fd = _fd_normals(t, x[2:], np.zeros(3), h=1e-7)
    np.testing.assert_allclose(n[2:], fd, atol=1e-7)
    np.testing.assert_allclose(n[0], [0, 0, 1], atol=1e-15)
    # inside the bowl the normal tilts towards the centre (z decreasing towards it)
    assert n[4, 0] < 0


def test_index_is_exact_against_brute_force_and_any_shape() -> None:
    t = generate_terrain("paper-lunar", seed=4)
    rng = np.random.default_rng(8)
    x, y = rng.uniform(-5, 55, (40, 25)), rng.uniform(-5, 55, (40, 25))
    brute = t.plane.height(x, y)
    for x0, y0, d in t.craters:
        brute = brute + crater_height(np.hypot(x - x0, y - y0), d)
    for x0, y0, d in t.rocks:
        brute = brute + rock_height(np.hypot(x - x0, y - y0), d)
    z, n = t.height_normal(x, y)
    assert z.shape == (40, 25) and n.shape == (40, 25, 3)
    np.testing.assert_allclose(z, brute, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(t.height(x, y), z)
    far = t.height(np.array([-100.0]), np.array([0.0]))  # outside the index: only the plane
    assert far[0] == 0.0


def test_local_surface_and_patch_agree_with_full_terrain() -> None:
    t = generate_terrain("paper-lunar", seed=4)
    c = (23.0, 31.0)
    loc = t.local_surface(c, 3.0)
    assert loc.n_craters + loc.n_rocks < t.n_craters + t.n_rocks
    rng = np.random.default_rng(9)
    ang, rad = rng.uniform(0, 2 * np.pi, 500), 3.0 * np.sqrt(rng.uniform(0, 1, 500))
    x, y = c[0] + rad * np.cos(ang), c[1] + rad * np.sin(ang)
    z1, n1 = t.height_normal(x, y)
    z2, n2 = loc.height_normal(x, y)
    np.testing.assert_allclose(z2, z1, atol=1e-13)
    np.testing.assert_allclose(n2, n1, atol=1e-13)
    patch = t.local_patch(c, 2.0, 0.01)
    assert isinstance(patch, GridSurface)
    xs = c[0] + np.linspace(-2, 2, 401)
    np.testing.assert_allclose(patch.height(xs, np.full_like(xs, c[1] - 2.0)),
                               t.height(xs, np.full_like(xs, c[1] - 2.0)), atol=1e-12)  # at nodes
    zi = patch.height(x[rad < 1.9], y[rad < 1.9])
    err = np.abs(zi - z1[rad < 1.9])  # bilinear between 1 cm nodes; worst at small-rock edges
    assert np.median(err) < 1e-4 and np.max(err) < 3e-3
    with pytest.raises(TerrainQueryError, match="nodes"):
        t.local_patch(c, 20.0, 0.001)
    with pytest.raises(TerrainQueryError, match="radius"):
        t.local_surface((float("nan"), 0.0), 1.0)


def test_grid_surface_bilinear_and_gradient() -> None:
    xs, ys = np.arange(5.0), np.arange(4.0)
    gx, gy = np.meshgrid(xs, ys)
    z = 0.5 * gx - 0.25 * gy + 2.0  # a plane is reproduced exactly by bilinear interpolation
    g = GridSurface(0.0, 0.0, 1.0, 1.0, z)
    zq, n = g.height_normal(np.array([0.3, 3.7]), np.array([2.9, 0.1]))
    np.testing.assert_allclose(zq, [0.5 * 0.3 - 0.25 * 2.9 + 2, 0.5 * 3.7 - 0.25 * 0.1 + 2])
    expect = np.array([-0.5, 0.25, 1.0]) / math.sqrt(1 + 0.25 + 0.0625)
    np.testing.assert_allclose(n, np.vstack([expect, expect]))
    with pytest.raises(TerrainQueryError, match="2-D"):
        GridSurface(0, 0, 1, 1, np.zeros(4))


def test_chunked_queries_give_identical_results(monkeypatch: pytest.MonkeyPatch) -> None:
    from mars_lander_terrain import features

    t = generate_terrain("paper-lunar", seed=6, size=(20.0, 20.0))
    x, y = np.random.default_rng(3).uniform(0, 20, (2, 3000))
    z1, n1 = t.height_normal(x, y)
    monkeypatch.setattr(features, "_CHUNK", 777)
    z2, n2 = t.height_normal(x, y)
    np.testing.assert_array_equal(z2, z1)
    np.testing.assert_array_equal(n2, n1)
    np.testing.assert_array_equal(t.height(x, y), z1)
