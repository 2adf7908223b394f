"""Child processes bounded by the CPU they use, not by the wall clock (the tests' cold compiles).

On this 2-core machine a cold numba compile takes ~10 CPU min; run beside other work (load 7-9)
that is 30-40 min of wall. A wall-clock timeout then fails a healthy compile (session 14's warm-up,
session 16's slow `test_plain_install`), while a hung one is what burns CPU.
"""
from __future__ import annotations

import os
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any


def cpu_s(pid: int) -> float | None:
    """User + system CPU s of a live process (Linux /proc), None where that cannot be read."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def run_cpu_bounded(argv: list[str], cpu_limit_s: float, wall_limit_s: float, **kw: Any) -> subprocess.CompletedProcess:
    """subprocess.run(argv, capture_output=True, text=True, **kw), stopped (subprocess.TimeoutExpired)
    once the child has used ``cpu_limit_s`` of CPU or ``wall_limit_s`` have passed, whichever first."""
    t0 = time.monotonic()
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:  # files: never block
        p = subprocess.Popen(argv, stdout=out, stderr=err, text=True, **kw)
        while p.poll() is None:
            used = cpu_s(p.pid)
            wall = time.monotonic() - t0
            if wall > wall_limit_s or (used if used is not None else wall) > cpu_limit_s:
                p.kill()
                p.wait()
                raise subprocess.TimeoutExpired(argv, wall, output=f"stopped after {wall:.0f} s wall, "
                                                f"{used if used is not None else float('nan'):.0f} CPU s")
            time.sleep(0.2)
        out.seek(0)
        err.seek(0)
        return subprocess.CompletedProcess(argv, p.returncode, out.read(), err.read())
