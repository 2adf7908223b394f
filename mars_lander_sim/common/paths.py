"""The one locator of the shipped data: config/ (YAML) and msg_defs/ (message definitions).

Lookup order for msg_defs/ (the ``msg/*.msg`` and ``srv/*.srv`` texts of mars_lander_msgs):
``$MARS_LANDER_MSG_DEFS``; the source tree (``<repo>/msg_defs``); ``share/mars_lander_msgs`` of
the ament index and of every ``$AMENT_PREFIX_PATH`` prefix (what rosidl installs).

Lookup order for config/: ``$MARS_LANDER_CONFIG_DIR``; the source tree (``<repo>/config``, a
checkout or a ``--symlink-install``); ``share/mars_lander/config`` of an install, found through
the ament index (what ``ros2 run`` uses) or beside the running interpreter's prefix and the
package's own install prefix (a plain ``colcon build`` installs it there through setup.py's
data_files). The first directory holding ``lander.yaml`` wins.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

from mars_lander_sim.common.errors import ConfigError

PACKAGE = "mars_lander"
MSGS_PACKAGE = "mars_lander_msgs"
#: the repository root when running from a checkout (three levels above this file)
SOURCE_ROOT = Path(__file__).resolve().parents[2]
_MARKER = "lander.yaml"


def _ament_share(package: str) -> list[Path]:
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:  # no ROS on the path: a plain pip install
        return []
    try:
        return [Path(get_package_share_directory(package))]
    except (PackageNotFoundError, ValueError, OSError):  # OSError: $AMENT_PREFIX_PATH unset
        return []


def _share_candidates() -> list[Path]:
    cands: list[Path] = [p / "config" for p in _ament_share(PACKAGE)]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            cands.append(Path(prefix) / "share" / PACKAGE / "config")
    here = Path(__file__).resolve()
    cands += [p / "share" / PACKAGE / "config" for p in here.parents]
    cands.append(Path(sys.prefix) / "share" / PACKAGE / "config")
    return cands


def config_candidates() -> list[Path]:
    """Every directory looked at for config/, in order."""
    env = os.environ.get("MARS_LANDER_CONFIG_DIR")
    return ([Path(env)] if env else []) + [SOURCE_ROOT / "config"] + _share_candidates()


def config_dir() -> Path:
    """The directory of the shipped YAML files (see the module docstring for the order)."""
    env = os.environ.get("MARS_LANDER_CONFIG_DIR")
    if env:
        p = Path(env)
        if not (p / _MARKER).is_file():
            raise ConfigError(f"MARS_LANDER_CONFIG_DIR={env} holds no {_MARKER}")
        return p
    cands = config_candidates()
    for c in cands:
        if (c / _MARKER).is_file():
            return c
    raise ConfigError(f"the shipped config/ was not found (no {_MARKER} in {cands[0]}, share/{PACKAGE}/config "
                      f"of the ament index, $AMENT_PREFIX_PATH or {cands[-1].parent.parent}); "
                      "set MARS_LANDER_CONFIG_DIR")


def config_file(name: str) -> Path:
    """Path of one shipped YAML file, e.g. ``config_file("lander.yaml")``."""
    return config_dir() / name


def msg_defs_candidates() -> list[Path]:
    """Every directory looked at for the mars_lander_msgs definitions, in order."""
    cands: list[Path] = []
    if env := os.environ.get("MARS_LANDER_MSG_DEFS"):
        cands.append(Path(env))
    cands.append(SOURCE_ROOT / "msg_defs")
    cands += _ament_share(MSGS_PACKAGE)
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            cands.append(Path(prefix) / "share" / MSGS_PACKAGE)
    return cands


def msg_defs_dir() -> Path | None:
    """The directory holding ``msg/`` of mars_lander_msgs, or None if none is found."""
    for cand in msg_defs_candidates():
        if (cand / "msg").is_dir() and any((cand / "msg").glob("*.msg")):
            return cand
    return None
