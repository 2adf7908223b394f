"""A plain `colcon build` (no --symlink-install) runs a landing from the install alone.

Issue 11 item 2: modules looked for config/ in the source tree. Here the package is built
into a temporary install base without symlinks, and `mars-lander` is run from that install
with the source tree made unimportable (a sitecustomize drops the venv's editable finder and
every sys.path entry inside the repository; cwd is elsewhere): lander.yaml, cases.yaml and
the terrain presets must come from share/mars_lander/config of the install.
The build takes ~4 s; the landing test is slow (the numba kernel compiles on a cold cache).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cpu_bound import run_cpu_bounded

REPO = Path(__file__).resolve().parents[1]
SITECUSTOMIZE = f'''
import sys
REPO = {str(REPO)!r}
sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in getattr(f, "__name__", type(f).__name__)
                    and "editable" not in getattr(f, "__module__", "")]
sys.path[:] = [p for p in sys.path if not (p == REPO or p.startswith(REPO + "/")) or "/.venv/" in p]
'''
PROBE = """
import json, mars_lander_sim, mars_lander_terrain, mars_lander_gnc
from mars_lander_sim.common.paths import config_dir
from mars_lander_terrain.presets import preset_names
print(json.dumps({"sim": mars_lander_sim.__file__, "terrain": mars_lander_terrain.__file__,
                  "gnc": mars_lander_gnc.__file__, "config": str(config_dir()), "presets": preset_names()}))
"""


@pytest.fixture(scope="module")
def plain_install(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    colcon = shutil.which("colcon") or str(Path(sys.executable).with_name("colcon"))
    if not Path(colcon).exists():
        pytest.skip("colcon is not installed in this environment (make setup)")
    base = tmp_path_factory.mktemp("plain")
    t0 = time.monotonic()
    res = subprocess.run([colcon, "--log-base", str(base / "log"), "build", "--base-paths", str(REPO),
                          "--build-base", str(base / "build"), "--install-base", str(base / "install"),
                          "--packages-select", "mars_lander"],
                         cwd=base, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    build_s = time.monotonic() - t0
    prefix = base / "install" / "mars_lander"
    (site,) = (prefix / "lib").glob("python3*/site-packages")
    hide = base / "hide"
    hide.mkdir()
    (hide / "sitecustomize.py").write_text(SITECUSTOMIZE)
    work = base / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "MARS_LANDER_CONFIG_DIR", "MARS_LANDER_MSG_DEFS", "COLCON_PREFIX_PATH")}
    env["PYTHONPATH"] = os.pathsep.join([str(hide), str(site)])
    env["AMENT_PREFIX_PATH"] = os.pathsep.join([str(prefix), sys.prefix])
    env["PATH"] = os.pathsep.join([str(prefix / "bin"), str(Path(sys.executable).parent), env.get("PATH", "")])
    return {"prefix": prefix, "site": site, "env": env, "work": work, "build_s": build_s}


def _run(inst: dict, *argv: str, env: dict | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(list(argv), cwd=inst["work"], env=env or inst["env"], capture_output=True, text=True,
                          timeout=timeout)


def test_the_install_holds_no_link_into_the_source_tree(plain_install: dict) -> None:
    prefix: Path = plain_install["prefix"]
    links = [p for p in prefix.rglob("*") if p.is_symlink()]
    assert not links, f"symlinks in a plain install: {links[:3]}"
    config = prefix / "share" / "mars_lander" / "config"
    for name in ("lander.yaml", "cases.yaml", "gnc.yaml", "campaign.yaml", "terrain_paper-lunar.yaml"):
        assert (config / name).read_bytes() == (REPO / "config" / name).read_bytes(), name


@pytest.mark.parametrize("ament", [True, False], ids=["ament-index", "beside-the-package"])
def test_code_and_config_come_from_the_install(plain_install: dict, ament: bool) -> None:
    env = dict(plain_install["env"])
    if not ament:  # no ROS environment: found from the package's own install prefix
        env.pop("AMENT_PREFIX_PATH")
    res = _run(plain_install, sys.executable, "-c", PROBE, env=env)
    assert res.returncode == 0, res.stderr
    got = json.loads(res.stdout)
    prefix = str(plain_install["prefix"])
    for key in ("sim", "terrain", "gnc", "config"):
        assert got[key].startswith(prefix), (key, got[key])
    assert got["config"] == str(plain_install["prefix"] / "share" / "mars_lander" / "config")
    assert {"paper-lunar", "mars-k05"} <= set(got["presets"])


#: s, the first landing of a fresh install compiles the numba kernel on a cold cache: ~50 s on the
#: Intel machine of sessions 1-11, 350 s for both kernel copies at once on the AMD EPYC of session 13
#: (the fresh-clone CI's warm-up); session 13's slow run failed this test on the 120 s default, and
#: session 16's on a 1500 s wall bound at load 8 (two helpers running): the bound is CPU time now
#: (cpu_bound.py), with the wall clock only as a backstop
COLD_COMPILE_S = 1500
COLD_COMPILE_WALL_S = 4 * COLD_COMPILE_S


@pytest.mark.slow
@pytest.mark.timeout(COLD_COMPILE_WALL_S + 300)
def test_a_landing_and_a_terrain_from_the_install_alone(plain_install: dict) -> None:
    exe = str(plain_install["prefix"] / "lib" / "mars_lander" / "mars-lander")
    res = run_cpu_bounded([exe, "land", "--case", "table4-1", "--t-end", "0.5", "--json"], COLD_COMPILE_S,
                          COLD_COMPILE_WALL_S, cwd=plain_install["work"], env=plain_install["env"])
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["case"] == "table4-1" and set(out["observations"]) >= {"l_min_m", "h_min_m", "alpha_e_max_deg"}
    res = _run(plain_install, exe, "terrain", "generate", "--preset", "mars-k05", "--size", "12", "12",
               "--seed", "4", "--out", "t.npz", "--quiet")
    assert res.returncode == 0, res.stderr
    assert (plain_install["work"] / "t.npz").is_file()
    res = _run(plain_install, exe, "terrain", "info", "t.npz")
    assert res.returncode == 0 and "preset: mars-k05" in res.stdout, res.stderr
