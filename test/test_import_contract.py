"""The layering is a checked contract (.importlinter, docs/architecture.md).

The real tree keeps every contract; a copy of the tree with one upward import added, inside a
function as the hidden ones were, breaks the layers contract, and a cycle breaks the acyclic one.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("mars_lander_sim", "mars_lander_gnc", "mars_lander_terrain")
LINT = Path(sys.executable).with_name("lint-imports")


def _lint(root: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(root)}
    return subprocess.run([str(LINT), "--no-cache", "--config", str(root / ".importlinter")],
                          cwd=root, env=env, capture_output=True, text=True, timeout=120)


def _copy(tmp: Path) -> Path:
    root = tmp / "tree"
    root.mkdir()
    for pkg in PACKAGES:
        shutil.copytree(REPO / pkg, root / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(REPO / ".importlinter", root / ".importlinter")
    return root


def test_the_tree_keeps_every_contract() -> None:
    res = _lint(REPO)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-2000:]
    assert "0 broken" in res.stdout


@pytest.mark.parametrize("target, line, contract", [
    # the stepper reaching for the GNC law inside a function (the old hidden import)
    ("mars_lander_sim/core/stepper.py", "def _x():\n    from mars_lander_gnc.law import PaperAttitudeLaw\n",
     "never import a controller"),
    # the core reaching up into the diagnosis
    ("mars_lander_sim/core/landing.py", "def _x():\n    import mars_lander_sim.diagnose.fitting\n", "Layers"),
    # the terrain core importing the simulator's core
    ("mars_lander_terrain/surface.py", "def _x():\n    import mars_lander_sim.core.config\n", "Layers"),
    # rclpy below the ROS layer
    ("mars_lander_sim/campaign/stats.py", "def _x():\n    import rclpy\n", "No ROS"),
])
def test_an_upward_import_breaks_the_contract(tmp_path: Path, target: str, line: str, contract: str) -> None:
    root = _copy(tmp_path)
    f = root / target
    f.write_text(f.read_text() + "\n\n" + line)
    res = _lint(root)
    assert res.returncode != 0
    broken = res.stdout.split("Broken contracts", 1)[-1]
    assert contract in broken, res.stdout[-3000:]


def test_a_cycle_breaks_the_acyclic_contract(tmp_path: Path) -> None:
    root = _copy(tmp_path)
    f = root / "mars_lander_sim/common/frames.py"
    f.write_text(f.read_text() + "\n\ndef _x():\n    from mars_lander_sim.common import paths\n")
    f = root / "mars_lander_sim/common/paths.py"
    f.write_text(f.read_text() + "\n\ndef _y():\n    from mars_lander_sim.common import frames\n")
    res = _lint(root)
    assert res.returncode != 0
    assert "No import cycles" in res.stdout.split("Broken contracts", 1)[-1], res.stdout[-3000:]
