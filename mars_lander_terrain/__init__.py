"""Terrain of the landing site: generation (Eq. 10-12), height and normal queries (pure), node."""
from __future__ import annotations
