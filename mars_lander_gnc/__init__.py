"""Attitude control of the Mars lander: the paper's law (Eq. 3-4, pure) and the GNC nodes."""
from __future__ import annotations

import os as _os

#: One path per source file, whichever route imported the package: a colcon build's symlink
#: (build/mars_lander/<package> -> the sources, on the graph nodes' PYTHONPATH) or the editable
#: install. numba keys its on-disk cache by the source file's path as imported, so the nodes,
#: imported through the symlink, compiled the step a second time (~100 s on their first landing:
#: the graph tests timed out at 120 s in session 11's first CI run).
__path__ = [_os.path.realpath(p) for p in __path__]
