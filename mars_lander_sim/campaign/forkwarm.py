"""Imported by the campaign's forkserver (runner.py) before it forks any worker: warms the
server up (engine.warm_process), so that every worker forked from it starts with the physics
imported, the compiled functions loaded and the campaign field built.

A failure here only costs the warm-up (the workers then load and build on their first batch,
with the same numbers); it must not stop the forkserver, so every exception is swallowed
(the forkserver itself ignores only ImportError from its preload)."""

from __future__ import annotations

import time

#: CPU seconds (time.process_time) of this process when the warm-up ended; None if it failed
WARM_CPU_S: float | None = None

try:
    from mars_lander_sim.campaign.engine import warm_process

    warm_process()
    WARM_CPU_S = time.process_time()
except BaseException:  # noqa: BLE001 - see the module docstring
    WARM_CPU_S = None
