"""Named errors of the GNC package (mars_lander_gnc), under one base."""

from __future__ import annotations


class GncError(Exception):
    """Base of every error raised by mars_lander_gnc."""


class GncConfigError(GncError):
    """A GNC configuration file is missing, unreadable, or has a field out of range."""


class GncInputError(GncError):
    """Controller input of the wrong shape or with non-finite values."""


class ConformanceError(GncError):
    """The conformance checker could not run (executable missing, ROS unavailable, ...)."""
