"""scripts/setup.sh fails loudly: one `setup.sh: error: ...` line and a non-zero exit.

Both cases run the script from a scratch root (a copy of scripts/setup.sh) so the real tree's
stamps and build are untouched.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO


def _scratch_root(tmp_path: Path, requirements: str) -> Path:
    root = tmp_path / "root"
    (root / "scripts").mkdir(parents=True)
    shutil.copy(REPO / "scripts" / "setup.sh", root / "scripts" / "setup.sh")
    (root / "requirements.txt").write_text(requirements, encoding="utf-8")
    (root / "requirements-lock.txt").write_text("", encoding="utf-8")
    return root


def _error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith("setup.sh: error:")]


def test_missing_compiler_is_one_clear_line(tmp_path: Path) -> None:
    root = _scratch_root(tmp_path, "")
    bin_dir = tmp_path / "bin"  # a PATH with bash, dirname and python3, but no cc/gcc
    bin_dir.mkdir()
    for tool in ("bash", "dirname"):
        found = shutil.which(tool)
        assert found is not None
        os.symlink(found, bin_dir / tool)
    os.symlink(sys.executable, bin_dir / "python3")
    result = subprocess.run(["/bin/bash", str(root / "scripts" / "setup.sh")],
                            env={"PATH": str(bin_dir), "HOME": str(tmp_path)},
                            capture_output=True, text=True, timeout=30)
    assert result.returncode == 1
    assert _error_lines(result.stderr) == [
        "setup.sh: error: no C compiler (cc/gcc) found: install one "
        "(Debian: apt-get install build-essential)"]


@pytest.mark.timeout(180)
def test_failed_wheel_install_is_one_clear_line(tmp_path: Path) -> None:
    """An unsatisfiable pin stops the script before anything is built."""
    root = _scratch_root(tmp_path, "numpy==0.0.1\n")
    env = dict(os.environ, MARS_LANDER_VENV=sys.prefix)  # resolution fails: nothing installed
    result = subprocess.run(["bash", str(root / "scripts" / "setup.sh")], env=env,
                            capture_output=True, text=True, timeout=170)
    assert result.returncode == 1
    lines = _error_lines(result.stderr)
    assert len(lines) == 1
    assert lines[0].startswith("setup.sh: error: pip install of requirements.txt failed:")
    assert "numpy==0.0.1" in lines[0]
    assert not (root / "install").exists()
