"""`mars-lander version`: the package version, Python, and the ROS 2 environment found."""
from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import sys
from importlib import metadata


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `version` subcommand."""
    parser = subparsers.add_parser(
        "version", help="print the package version and the ROS 2 environment",
        description="Print the mars_lander version, the Python interpreter, and which ROS 2 "
                    "distribution, RMW and interface package this environment provides.")
    parser.set_defaults(func=run)


def _dist_version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


def _ament_prefix(package: str) -> str:
    """Install prefix of a ROS package through the ament index, without importing rclpy."""
    if importlib.util.find_spec("ament_index_python") is None:
        return "ament_index_python not installed"
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        return get_package_prefix(package)
    except (PackageNotFoundError, ValueError, OSError):  # OSError: AMENT_PREFIX_PATH unset
        return "not found (is install/setup.bash sourced?)"


def run(args: argparse.Namespace) -> int:
    """Print one `key: value` line per item; exit code 0."""
    from mars_lander_sim import __version__

    rclpy_version = _dist_version("ros-jazzy-rclpy")
    wheels_distro = "jazzy (PyPI wheels)" if rclpy_version != "not installed" else "none found"
    lines = {
        "mars_lander": __version__,
        "python": f"{platform.python_version()} ({sys.executable})",
        "ros_distro": os.environ.get("ROS_DISTRO") or wheels_distro,
        "rclpy": rclpy_version,
        "rmw_implementation": os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp (default)"),
        "mars_lander prefix": _ament_prefix("mars_lander"),
        "mars_lander_msgs prefix": _ament_prefix("mars_lander_msgs"),
    }
    for key, value in lines.items():
        print(f"{key}: {value}")
    return 0
