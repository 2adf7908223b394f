"""The compiled lander model (geometry, force laws, the step) and where numba caches it.

numba's on-disk cache checks only the stamp of the file that holds a compiled function, not of
the files whose functions it inlines: `kernel.advance` inlines the force laws of `forces.py`, so
an edit of forces.py alone (a `git pull`, a checkout) would keep running the old forces from the
cache. The cache directory is therefore keyed by the sources of this package: any edit here
compiles afresh. A user's NUMBA_CACHE_DIR stays the base directory.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path


def model_cache_dir() -> str:
    """The numba cache directory for the current sources of this package (created on use)."""
    src = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(src.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    base = os.environ.get("NUMBA_CACHE_DIR") or str(src / "__pycache__")
    return os.path.join(base, "model-" + digest.hexdigest()[:16])


def _use_model_cache_dir() -> None:
    import numba

    numba.config.CACHE_DIR = model_cache_dir()  # type: ignore[attr-defined]  # read when each cache=True function is defined


_use_model_cache_dir()
