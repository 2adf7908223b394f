"""Named errors of the terrain package (mars_lander_terrain), under one base, TerrainError."""
from __future__ import annotations


class TerrainError(Exception):
    """Base of every error raised by mars_lander_terrain."""
