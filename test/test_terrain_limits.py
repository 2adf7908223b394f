"""Regression tests of issue 11 in the terrain core: no crash where no feature lies under the
queried points, sites off the field refused, sizes validated before any work, progress."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mars_lander_terrain.errors import TerrainConfigError, TerrainQueryError
from mars_lander_terrain.features import FeatureTerrain
from mars_lander_terrain.generate import DEFAULT_MAX_FEATURES, expected_features, feature_limit, generate_terrain
from mars_lander_terrain.presets import load_preset
from mars_lander_terrain.surface import GridSurface, PlaneSurface, check_sites

SLOPE = PlaneSurface(math.radians(5.0), math.radians(30.0), 0.1, 5.0, 5.0)


@pytest.mark.parametrize("craters, rocks", [([], []), ([[5.0, 5.0, 1.0]], []), ([], [[5.0, 5.0, 0.4]]),
                                            ([[5.0, 5.0, 1.0]], [[2.0, 2.0, 0.4]])])
def test_no_feature_under_the_points_gives_the_plane(craters, rocks) -> None:
    """Issue 11 item 1: np.bincount of no pairs is int64 and `gx += plane.gx` raised."""
    t = FeatureTerrain(SLOPE, craters, rocks, (0.0, 10.0, 0.0, 10.0))
    x = np.array([100.0, -50.0, 9.9])  # off the field, and a point on it but away from every feature
    y = np.array([100.0, 3.0, 9.9])
    z, n = t.height_normal(x, y)
    z_p, n_p = SLOPE.height_normal(x, y)
    assert z.dtype == np.float64 and n.dtype == np.float64
    np.testing.assert_allclose(z, z_p, rtol=0, atol=1e-15)
    np.testing.assert_allclose(n, n_p, rtol=0, atol=1e-15)
    zg, gx, gy = t.height_gradient(x, y)
    np.testing.assert_allclose(gx, SLOPE.gx, atol=1e-15)
    np.testing.assert_allclose(gy, SLOPE.gy, atol=1e-15)


def test_sparse_field_is_answered_everywhere() -> None:
    """A generated field with few features, queried on a grid that mostly misses them."""
    t = generate_terrain("mars-insight-k03", seed=3, size=(8.0, 8.0), alpha_s=0.05)
    xs, ys = np.meshgrid(np.linspace(-20, 28, 60), np.linspace(-20, 28, 60))
    z, n = t.height_normal(xs, ys)
    assert np.all(np.isfinite(z)) and np.allclose(np.linalg.norm(n, axis=-1), 1.0)


def test_sites_off_the_field_are_refused_in_one_line() -> None:
    t = generate_terrain("paper-lunar", seed=1)
    t.check_sites([[25.0, 25.0]], 1.9)  # the centre is fine
    with pytest.raises(TerrainQueryError, match=r"landing site \(0, 0\) m puts the footpads .* off the terrain "
                                                r"field \[0, 50\] x \[0, 50\] m; choose x in \[1.9, 48.1\]") as info:
        t.check_sites([[0.0, 0.0]], 1.9)
    assert "\n" not in str(info.value)
    with pytest.raises(TerrainQueryError, match=r"landing site 1 \(49, 25\)"):
        check_sites(t, [[25.0, 25.0], [49.0, 25.0]], 1.9)
    with pytest.raises(TerrainQueryError, match="not finite"):
        check_sites(t, [[np.nan, 25.0]], 1.9)
    check_sites(SLOPE, [[1e6, -1e6]], 1.9)  # a plane has no edge
    grid = GridSurface(0.0, 0.0, 0.5, 0.5, np.zeros((11, 11)))
    with pytest.raises(TerrainQueryError, match=r"field \[0, 5\] x \[0, 5\]"):
        check_sites(grid, [4.0, 2.5], 1.5)


def test_a_huge_field_is_refused_before_any_drawing() -> None:
    """Issue 11 item 10: a 1e7 m field ran without limit; now one line, at once."""
    with pytest.raises(TerrainConfigError, match=r"would hold about .* over the limit of 1,000,000 features "
                                                 r"\(.*--max-features, the preset field max_features"):
        generate_terrain("paper-lunar", seed=0, size=(1e7, 1e7))
    with pytest.raises(TerrainConfigError, match=r"index cells, over the limit"):
        generate_terrain("paper-lunar", seed=0, size=(1e5, 1e5), max_features=10**20)


def test_a_dense_law_is_refused_and_the_limit_can_be_raised(monkeypatch: pytest.MonkeyPatch) -> None:
    p = load_preset("paper-lunar")
    n_c, n_b = expected_features(p, 2500.0)
    assert 6000 < n_c < 6500 and 4500 < n_b < 5000  # S N(d_min), Eq. 8-9 (docs/terrain.md: 6249, 4732)
    with pytest.raises(TerrainConfigError, match="over the limit of 10,000 features"):
        generate_terrain(p, seed=0, max_features=10_000)
    monkeypatch.setenv("MARS_LANDER_MAX_FEATURES", "5000")
    assert feature_limit(p) == 5000
    with pytest.raises(TerrainConfigError, match="over the limit of 5,000"):
        generate_terrain(p, seed=0)
    dense = p.model_copy(update={"max_features": 20_000})
    assert feature_limit(dense) == 20_000  # the preset field wins over the environment
    monkeypatch.setenv("MARS_LANDER_MAX_FEATURES", "many")
    with pytest.raises(TerrainConfigError, match="MARS_LANDER_MAX_FEATURES='many' is not a number"):
        feature_limit(p)
    monkeypatch.delenv("MARS_LANDER_MAX_FEATURES")
    assert feature_limit(p) == DEFAULT_MAX_FEATURES
    with pytest.raises(TerrainConfigError, match="positive integer"):
        feature_limit(p, True)  # type: ignore[arg-type]


def test_a_loaded_file_with_a_huge_field_is_refused() -> None:
    with pytest.raises(TerrainQueryError, match="index cells, over the limit"):
        FeatureTerrain(SLOPE, [], [], (0.0, 1e6, 0.0, 1e6))
    with pytest.raises(TerrainQueryError, match="cover .* index cells"):
        craters = np.column_stack([np.full(20_000, 100.0), np.full(20_000, 100.0), np.full(20_000, 10.0)])
        FeatureTerrain(SLOPE, craters, [], (0.0, 200.0, 0.0, 200.0))  # 20,000 x 6,400 cells


@pytest.mark.parametrize("sampler", ["algorithm1", "exact"])
def test_progress_reaches_the_drawn_counts(sampler: str) -> None:
    seen: dict[str, list[tuple[int, int]]] = {}
    t = generate_terrain("paper-lunar", seed=2, size=(30.0, 30.0), sampler=sampler,
                         progress=lambda stage, done, total: seen.setdefault(stage, []).append((done, total)))
    assert set(seen) == {"craters", "rocks"}
    for stage, n in (("craters", t.n_craters), ("rocks", t.n_rocks)):
        done = [d for d, _ in seen[stage]]
        assert done == sorted(done) and done[-1] == min(n, seen[stage][-1][1])
    if sampler == "algorithm1":
        assert len(seen["craters"]) > 1  # reported during the loop, not only at the end


def _generate_on_a_terminal(tmp_path, *extra: str) -> tuple[int, str]:
    """Run `mars-lander terrain generate` with stderr on a pseudo-terminal (100 columns)."""
    import fcntl
    import os
    import shutil
    import struct
    import subprocess
    import sys
    import termios

    exe = shutil.which("mars-lander") or str(Path(sys.executable).with_name("mars-lander"))
    master, slave = os.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))
    try:
        res = subprocess.run([exe, "terrain", "generate", "--size", "70", "70", "--seed", "3", "--out",
                              str(tmp_path / f"t{len(extra)}.npz"), *extra],
                             stdout=subprocess.PIPE, stderr=slave, timeout=120)
        os.close(slave)
        chunks = []
        while True:
            try:
                data = os.read(master, 65536)
            except OSError:
                break
            if not data:
                break
            chunks.append(data)
    finally:
        os.close(master)
    return res.returncode, b"".join(chunks).decode(errors="replace")


def test_progress_shows_on_a_terminal_and_not_with_quiet(tmp_path) -> None:
    """Issue 11 item 14: terrain generation showed no progress."""
    code, err = _generate_on_a_terminal(tmp_path)
    assert code == 0 and "terrain craters:" in err and "terrain rocks:" in err and "features/s" in err
    code, err = _generate_on_a_terminal(tmp_path, "--quiet")
    assert code == 0 and "terrain craters" not in err


def test_generate_refuses_an_existing_out_unless_forced(tmp_path, capsys) -> None:
    """Issue 11 item 12: `terrain generate --out EXISTING` overwrote silently."""
    from mars_lander_sim.cli.main import main

    out = tmp_path / "t.npz"
    argv = ["terrain", "generate", "--preset", "mars-k05", "--size", "10", "10", "--out", str(out), "--quiet"]
    assert main([*argv, "--seed", "1"]) == 0
    first = out.read_bytes()
    assert main([*argv, "--seed", "2"]) == 2
    assert "exists already; not overwriting (use --force)" in capsys.readouterr().err
    assert out.read_bytes() == first
    assert main([*argv, "--seed", "2", "--force"]) == 0
    assert out.read_bytes() != first
