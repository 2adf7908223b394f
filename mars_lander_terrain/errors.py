"""Named errors of the terrain package (mars_lander_terrain), under one base, TerrainError."""
from __future__ import annotations


class TerrainError(Exception):
    """Base of every error raised by mars_lander_terrain."""


class TerrainConfigError(TerrainError):
    """A terrain preset file is missing, unreadable, or has a field out of range."""


class TerrainSamplerError(TerrainError):
    """An unknown sampler name, or a sampler that cannot run with the given law and area."""


class TerrainQueryError(TerrainError):
    """A height/normal/patch query with bad points (none, NaN, outside the field, too large)."""


class TerrainFileError(TerrainError):
    """A saved terrain file cannot be written or read (missing, corrupt, wrong version)."""
