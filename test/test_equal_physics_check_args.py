"""Bad arguments to scripts/equal_physics_check.py end in one clear line and exit status 2,
before any landing is simulated (a developer's command, but a traceback is not an answer)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("args, says", [
    (["--samples", "0:x"], "is not lo:hi or k1,k2,..."),
    (["--samples", "5,400"], "out of range: [400]"),
    (["--samples", "3:3"], "none given"),
    (["--named", "--overrides", "{bad"], "--overrides: not JSON"),
    (["--named", "--overrides", "[1]"], "must be a JSON object"),
    (["--samples", "1", "--arms", "up"], "arms are on and / or off"),
])
def test_a_malformed_argument_is_one_line_and_status_2(args: list[str], says: str) -> None:
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "equal_physics_check.py"), *args],
                       capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    assert says in r.stderr.strip().splitlines()[-1]
    assert r.stdout == ""  # nothing run
