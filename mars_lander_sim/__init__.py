"""Physics core of the Mars lander touchdown simulation (no rclpy here).

Frames, configuration, landing conditions, the multibody model, the stepper and the stability
criteria (Dong et al. 2022). ROS nodes live in mars_lander_sim.ros.nodes only.
"""
from __future__ import annotations

import os as _os

#: One path per source file, whichever route imported the package: a colcon build's symlink
#: (build/mars_lander/<package> -> the sources, on the graph nodes' PYTHONPATH) or the editable
#: install. numba keys its on-disk cache by the source file's path as imported, so the nodes,
#: imported through the symlink, compiled the step a second time (~100 s on their first landing:
#: the graph tests timed out at 120 s in session 11's first CI run).
__path__ = [_os.path.realpath(p) for p in __path__]

__version__ = "0.1.0"
