"""ament_python package `mars_lander`: the three Python packages and every executable.

Executables: add one line to CONSOLE_SCRIPTS ("name = module:function"). colcon installs each
to <prefix>/lib/mars_lander/<name>, which is where `ros2 run mars_lander <name>` looks.
"""
from __future__ import annotations

import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE_NAME = "mars_lander"

CONSOLE_SCRIPTS = [
    "mars-lander = mars_lander_sim.cli.main:main",
    "smoke_talker = mars_lander_sim.ros.nodes.smoke_talker:main",
    "smoke_listener = mars_lander_sim.ros.nodes.smoke_listener_node:main",
    "smoke_terrain = mars_lander_sim.ros.nodes.smoke_terrain_node:main",
    "terrain_node = mars_lander_sim.ros.nodes.terrain_node:main",
    "dynamics_node = mars_lander_sim.ros.nodes.dynamics_node:main",
    "recorder = mars_lander_sim.ros.nodes.recorder:main",
    "player = mars_lander_sim.ros.nodes.player:main",
    "gnc_node = mars_lander_sim.ros.nodes.gnc_node:main",
    "flight_gnc_node = mars_lander_sim.ros.nodes.flight_gnc_node:main",
    "gnc_conformance = mars_lander_sim.ros.nodes.conformance_node:main",
]


def _tree(src_dir: str) -> list[tuple[str, list[str]]]:
    """data_files entries installing every file under src_dir to share/mars_lander/src_dir."""
    entries: list[tuple[str, list[str]]] = []
    for root, _dirs, files in sorted(os.walk(src_dir)):
        keep = sorted(os.path.join(root, f) for f in files if not f.startswith("."))
        if keep:
            entries.append((os.path.join("share", PACKAGE_NAME, root), keep))
    return entries


setup(
    name=PACKAGE_NAME,
    version="0.1.0",
    packages=find_packages(
        include=["mars_lander_sim", "mars_lander_sim.*", "mars_lander_gnc", "mars_lander_gnc.*",
                 "mars_lander_terrain", "mars_lander_terrain.*"]),
    package_data={"": ["py.typed"], "mars_lander_sim.ros": ["fastdds_graph.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE_NAME]),
        ("share/" + PACKAGE_NAME, ["package.xml"]),
        ("share/" + PACKAGE_NAME + "/launch", sorted(glob("launch/*.py"))),
        *_tree("config"),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="Mars lander project",
    maintainer_email="mars-lander@example.invalid",
    description="Touchdown stability of a four-legged Mars lander as a ROS 2 Jazzy node graph",
    license="Apache-2.0",
    entry_points={"console_scripts": CONSOLE_SCRIPTS},
)
