"""The node's pure request checks (mars_lander_terrain.service), without ROS."""
from __future__ import annotations

import numpy as np
import pytest

from mars_lander_terrain.errors import TerrainConfigError, TerrainFileError
from mars_lander_terrain.io import save_terrain
from mars_lander_terrain.service import TerrainParams, answer_heights, answer_patch, build_terrain


def test_build_from_parameters_and_from_file(tmp_path) -> None:
    t, src = build_terrain(TerrainParams(seed=2, size_x=12.0, size_y=10.0, sampler="exact"))
    assert t.bounds == (0.0, 12.0, 0.0, 10.0) and "seed 2" in src
    path = save_terrain(t, tmp_path / "t.npz")
    u, src2 = build_terrain(TerrainParams(terrain_file=str(path)))
    assert src2 == str(path) and np.array_equal(u.rocks, t.rocks)
    with pytest.raises(TerrainFileError, match="file not found"):
        build_terrain(TerrainParams(terrain_file=str(tmp_path / "nope.npz")))
    with pytest.raises(TerrainConfigError, match="unknown terrain preset"):
        build_terrain(TerrainParams(preset="venus"))


def test_heights_and_patch_requests_are_checked() -> None:
    t, _ = build_terrain(TerrainParams(seed=1, size_x=10.0, size_y=10.0))
    ok = answer_heights(t, np.array([1.0, 9.0]), np.array([2.0, 3.0]))
    assert ok.success and ok.heights.shape == (2,) and ok.normals.shape == (2, 3)
    assert answer_heights(t, np.empty(0), np.empty(0)).message == "no points in the request"
    assert "not finite" in answer_heights(t, np.array([np.inf]), np.array([0.0])).message
    assert "outside the field" in answer_heights(t, np.array([11.0]), np.array([0.0])).message
    assert "exceed the limit" in answer_heights(t, np.zeros(5), np.zeros(5), max_points=4).message
    p = answer_patch(t, 5.0, 5.0, 2.0, 1.0, 0.5)
    assert p.success and (p.nx, p.ny) == (5, 3) and p.heights.size == 15
    assert "too large" in answer_patch(t, 5.0, 5.0, 9.0, 9.0, 0.001).message
    assert "outside the field" in answer_patch(t, 9.5, 5.0, 2.0, 2.0, 0.1).message
    assert "finite" in answer_patch(t, np.nan, 5.0, 2.0, 2.0, 0.1).message
    assert "resolution > 0" in answer_patch(t, 5.0, 5.0, 2.0, 2.0, 0.0).message
