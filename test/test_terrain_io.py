"""Determinism, save/load, CLI, site statistics and pictures of the terrain package."""
from __future__ import annotations

import argparse
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mars_lander_terrain.errors import TerrainFileError, TerrainQueryError
from mars_lander_terrain.features import FeatureTerrain
from mars_lander_terrain.generate import generate_terrain
from mars_lander_terrain.io import load_terrain, save_terrain
from mars_lander_terrain.sitestats import PAD_RADIUS_M, footpad_points, site_stats
from mars_lander_terrain.surface import PlaneSurface
from mars_lander_sim.cli import cmd_terrain

REPO = Path(__file__).resolve().parents[1]

_CHILD = """
import sys, hashlib, numpy as np
sys.path.insert(0, {repo!r})
from mars_lander_terrain.generate import generate_terrain
t = generate_terrain("paper-lunar", seed=11, sampler={sampler!r})
x = np.linspace(0, 50, 997); z = t.height(x, x[::-1])
h = hashlib.sha256(t.craters.tobytes() + t.rocks.tobytes() + z.tobytes()).hexdigest()
print(h)
"""


@pytest.mark.parametrize("sampler", ["algorithm1", "exact"])
def test_same_seed_same_terrain_bit_for_bit_across_processes(sampler: str) -> None:
    import hashlib

    t = generate_terrain("paper-lunar", seed=11, sampler=sampler)
    x = np.linspace(0, 50, 997)
    mine = hashlib.sha256(t.craters.tobytes() + t.rocks.tobytes() + t.height(x, x[::-1]).tobytes()).hexdigest()
    out = subprocess.run([sys.executable, "-c", _CHILD.format(repo=str(REPO), sampler=sampler)],
                         capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == mine
    other = generate_terrain("paper-lunar", seed=12, sampler=sampler)
    assert not np.array_equal(other.craters[:10], t.craters[:10])


def test_save_load_round_trip_is_exact(tmp_path: Path) -> None:
    t = generate_terrain("mars-k10", seed=3, size=(30.0, 20.0), alpha_s=math.radians(5), beta_s=2.0)
    p = save_terrain(t, tmp_path / "site")
    assert p.suffix == ".npz"
    u = load_terrain(p)
    np.testing.assert_array_equal(u.craters, t.craters)
    np.testing.assert_array_equal(u.rocks, t.rocks)
    assert u.bounds == t.bounds and u.metadata == t.metadata
    x, y = np.random.default_rng(1).uniform(0, 30, (2, 500))
    np.testing.assert_array_equal(u.height_normal(x, y)[1], t.height_normal(x, y)[1])


def test_load_errors(tmp_path: Path) -> None:
    with pytest.raises(TerrainFileError, match="file not found"):
        load_terrain(tmp_path / "none.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(TerrainFileError, match=r"not a terrain file \(not an \.npz archive\)"):
        load_terrain(bad)
    cut = tmp_path / "cut.npz"
    np.savez(cut, format=np.array("mars_lander_terrain"), format_version=np.array(1), craters=np.zeros((50, 3)))
    cut.write_bytes(cut.read_bytes()[:100])
    with pytest.raises(TerrainFileError, match="not a readable terrain file"):
        load_terrain(cut)
    with pytest.raises(TerrainFileError, match="is a directory"):
        load_terrain(tmp_path)
    other = tmp_path / "other.npz"
    np.savez(other, format=np.array("something"), format_version=np.array(1))
    with pytest.raises(TerrainFileError, match="not a mars_lander_terrain file"):
        load_terrain(other)
    newer = tmp_path / "newer.npz"
    np.savez(newer, format=np.array("mars_lander_terrain"), format_version=np.array(99))
    with pytest.raises(TerrainFileError, match="format version 99"):
        load_terrain(newer)


def test_cli_generate_and_info(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    parser = argparse.ArgumentParser()
    cmd_terrain.register(parser.add_subparsers())
    out, png = tmp_path / "t.npz", tmp_path / "t.png"
    args = parser.parse_args(["terrain", "generate", "--seed", "5", "--out", str(out), "--png", str(png)])
    assert args.func(args) == 0
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    args = parser.parse_args(["terrain", "info", str(out)])
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert "D_cmax (N_c(D) S = 1) = 15.81 m" in text
    assert "largest crater" in text and "largest rock" in text
    t = load_terrain(out)
    assert f"craters: {t.n_craters}, rocks: {t.n_rocks}" in text
    assert "[    0.2,     0.5)" in text and "5250.00" in text  # expected S (N(0.2) - N(0.5))


def test_cli_main_reports_terrain_errors_in_one_line(tmp_path: Path) -> None:
    res = subprocess.run([sys.executable, "-m", "mars_lander_sim.cli.main", "terrain", "info",
                          str(tmp_path / "missing.npz")], capture_output=True, text=True, timeout=60, cwd=REPO)
    assert res.returncode == 2
    assert res.stderr.strip().startswith("mars-lander: error:") and "file not found" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_site_stats_on_plane_and_crater() -> None:
    a, b = math.radians(12.0), math.radians(40.0)
    plane = PlaneSurface(a, b)
    st = site_stats(plane, [[0.0, 0.0], [3.0, -2.0]], yaw=[0.3, 1.1])
    np.testing.assert_allclose(st.slope, a, atol=1e-12)
    np.testing.assert_allclose(st.downhill_azimuth, b, atol=1e-12)
    np.testing.assert_allclose(st.misfit, 0.0, atol=1e-12)
    np.testing.assert_allclose(st.roughness, 0.0, atol=1e-12)
    pads = footpad_points([[0.0, 0.0]], 0.0)
    np.testing.assert_allclose(np.hypot(pads[0, :, 0], pads[0, :, 1]), PAD_RADIUS_M)
    # a lander straddling the inner wall of a 6 m crater sits on a steep equivalent slope
    crater = FeatureTerrain(PlaneSurface(0, 0), [[0.0, 0.0, 6.0]], np.empty((0, 3)), (-10, 10, -10, 10))
    st = site_stats(crater, [[0.0, 0.0], [1.5, 0.0], [9.0, 9.0]])
    assert st.slope[0] == pytest.approx(0.0, abs=1e-12)  # symmetric at the centre
    assert math.degrees(st.slope[1]) > 10.0
    assert abs(math.cos(st.downhill_azimuth[1]) + 1.0) < 1e-12  # downhill towards the centre, -x
    assert st.roughness[2] == 0.0 and st.roughness[1] > 0.0
    with pytest.raises(TerrainQueryError, match="finite site"):
        site_stats(plane, [[np.nan, 0.0]])


def test_closeup_picture(tmp_path: Path) -> None:
    from mars_lander_terrain.plots import plot_closeups

    p = plot_closeups(tmp_path / "fig9.png")
    assert p.read_bytes()[:4] == b"\x89PNG" and p.stat().st_size > 20_000
