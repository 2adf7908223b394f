"""The packages' modules have one path whichever route imports them (a colcon build's symlink
build/mars_lander/<package> on the graph nodes' PYTHONPATH, the editable install): numba keys its
on-disk cache by the source path as imported, so a second route meant a second cold compile of
the step in every graph node (~100 s: the graph tests timed out)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_a_symlinked_import_caches_the_step_where_the_tests_do(tmp_path: Path) -> None:
    for pkg in ("mars_lander_sim", "mars_lander_terrain", "mars_lander_gnc"):
        (tmp_path / pkg).symlink_to(REPO / pkg)
    code = ("import mars_lander_sim.core.model.forces as f, mars_lander_terrain.index_kernels as t, "
            "mars_lander_gnc, numba.core.caching as c\n"
            "print(f.__file__); print(t.__file__)\n"
            "print(c._CacheLocator.get_suitable_cache_subpath(f.__file__))")
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=120, check=True).stdout.split()
    assert out[0] == str(REPO / "mars_lander_sim" / "core" / "model" / "forces.py")
    assert out[1] == str(REPO / "mars_lander_terrain" / "index_kernels.py")
    from numba.core.caching import _CacheLocator

    assert out[2] == _CacheLocator.get_suitable_cache_subpath(
        str(REPO / "mars_lander_sim" / "core" / "model" / "forces.py"))
