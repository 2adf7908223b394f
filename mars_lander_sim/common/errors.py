"""Named errors of the simulation package (mars_lander_sim), under one base, LanderError.

The `mars-lander` command prints any of them as one line and exits with code 2.
"""
from __future__ import annotations


class LanderError(Exception):
    """Base of every error raised by mars_lander_sim."""


class ConfigError(LanderError):
    """A configuration file is missing, unreadable, or has a field out of range."""


class ConditionsError(LanderError):
    """Landing conditions that are not finite or not of the expected shape."""


class PhysicsError(LanderError):
    """The simulated state diverged (NaN, runaway penetration, ...)."""


class BagError(LanderError):
    """A rosbag2/MCAP recording cannot be written or read."""


class CampaignError(LanderError):
    """A Monte Carlo campaign cannot be set up, run or resumed."""


class DiagnoseError(LanderError):
    """The sim-versus-real tool cannot align, fit or report."""


class GraphError(LanderError):
    """The node graph cannot be started, or a node failed."""


class PeerError(LanderError):
    """The independent (MuJoCo) peer model cannot be built or run (mars_lander_sim.peer)."""
