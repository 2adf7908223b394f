"""Physics core of the Mars lander touchdown simulation (no rclpy here).

Frames, configuration, landing conditions, the multibody model, the stepper and the stability
criteria (Dong et al. 2022). ROS nodes live in mars_lander_sim.ros.nodes only.
"""
from __future__ import annotations

__version__ = "0.1.0"
