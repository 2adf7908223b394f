"""cpu_bound.run_cpu_bounded: the CPU bound of the tests' cold compiles stops a spinning child and
lets a quiet or finished one be."""
from __future__ import annotations

import subprocess
import sys
import time

import pytest

from cpu_bound import run_cpu_bounded


def test_a_finished_child_gives_its_output() -> None:
    res = run_cpu_bounded([sys.executable, "-c", "import sys; print('out'); print('err', file=sys.stderr)"], 30.0, 60.0)
    assert res.returncode == 0 and res.stdout.strip() == "out" and res.stderr.strip() == "err"


def test_a_spinning_child_is_stopped_by_its_cpu_not_the_wall() -> None:
    t0 = time.monotonic()
    with pytest.raises(subprocess.TimeoutExpired) as err:
        run_cpu_bounded([sys.executable, "-c", "while True: pass"], 1.0, 60.0)
    assert time.monotonic() - t0 < 30.0 and "CPU s" in str(err.value.output)


def test_a_sleeping_child_is_stopped_by_the_wall_only() -> None:
    t0 = time.monotonic()
    res = run_cpu_bounded([sys.executable, "-c", "import time; time.sleep(2.0)"], 1.0, 60.0)  # 2 s wall, ~0 CPU
    assert res.returncode == 0 and time.monotonic() - t0 >= 2.0
    with pytest.raises(subprocess.TimeoutExpired):
        run_cpu_bounded([sys.executable, "-c", "import time; time.sleep(30.0)"], 100.0, 1.0)
