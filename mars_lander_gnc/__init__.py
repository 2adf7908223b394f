"""Attitude control of the Mars lander: the paper's law (Eq. 3-4, pure) and the GNC nodes."""
from __future__ import annotations
