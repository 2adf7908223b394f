"""The physics, control-law and terrain code must work without ROS.

Every module of the three packages outside `nodes/` and `*_node.py` is imported in a fresh
interpreter in which `import rclpy` raises ImportError; new modules are covered as they appear.
A static scan also catches rclpy imports hidden inside functions.
"""
from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

from conftest import REPO

PACKAGES = ("mars_lander_sim", "mars_lander_gnc", "mars_lander_terrain")

_IMPORT_ALL = r"""
import importlib, importlib.abc, json, pkgutil, sys, traceback

class BlockRclpy(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "rclpy" or name.startswith("rclpy."):
            raise ImportError(f"rclpy is blocked in pure modules (imported: {name})")
        return None

sys.meta_path.insert(0, BlockRclpy())
sys.path.insert(0, sys.argv[1])
report = {"imported": [], "failed": {}}
for pkg_name in sys.argv[2:]:
    pkg = importlib.import_module(pkg_name)
    names = [pkg_name] + [m.name for m in pkgutil.walk_packages(pkg.__path__, pkg_name + ".")]
    for name in names:
        parts = name.split(".")
        if "nodes" in parts or parts[-1].endswith("_node"):
            continue
        try:
            importlib.import_module(name)
            report["imported"].append(name)
        except BaseException:
            report["failed"][name] = traceback.format_exc(limit=3)
print(json.dumps(report))
"""


def _is_pure(path: Path) -> bool:
    rel = path.relative_to(REPO).parts
    return "nodes" not in rel and not path.stem.endswith("_node")


def test_pure_modules_import_with_rclpy_blocked() -> None:
    result = subprocess.run([sys.executable, "-c", _IMPORT_ALL, str(REPO), *PACKAGES],
                            capture_output=True, text=True, timeout=120, cwd=REPO)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert not report["failed"], "\n".join(f"{k}:\n{v}" for k, v in report["failed"].items())
    assert {"mars_lander_sim.common.errors", "mars_lander_sim.cli.main", "mars_lander_gnc.errors",
            "mars_lander_terrain.errors"} <= set(report["imported"])
    assert not any(".nodes" in name or name.endswith("_node") for name in report["imported"])


def test_blocker_really_blocks() -> None:
    """The same harness fails on a module that imports rclpy (so the test above can fail)."""
    code = _IMPORT_ALL.replace('print(json.dumps(report))',
                               'import rclpy\nprint(json.dumps(report))')
    result = subprocess.run([sys.executable, "-c", code, str(REPO)], capture_output=True,
                            text=True, timeout=60, cwd=REPO)
    assert result.returncode != 0
    assert "rclpy is blocked in pure modules" in result.stderr


def test_no_rclpy_import_statement_outside_nodes() -> None:
    offenders = []
    for pkg in PACKAGES:
        for path in sorted((REPO / pkg).rglob("*.py")):
            if not _is_pure(path):
                continue
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
                names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                         else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
                if any(n == "rclpy" or n.startswith("rclpy.") for n in names):
                    offenders.append(f"{path.relative_to(REPO)}:{node.lineno}")
    assert not offenders, f"rclpy imported outside nodes/ and *_node.py: {offenders}"
