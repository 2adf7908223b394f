"""Development effects of session 11 (issue 16: the leg of a small gear-local change), written
outside the library through the plug-in API (docs/diagnose.md, "Session 11: the library misses and
the leg of a small gear change").

Two kinds, each confined to ONE secondary strut (struts 1-8 leg-major: leg i's struts are 2i - 1
and 2i), acting only while that strut compresses, so the change is small (tenths of a mm to ~2 mm
of stroke) and local to one leg:

* ``StrutCrushWaviness``: the strut's honeycomb crushes cell row by cell row, its crush force
  carrying a ripple F = A cos(2 pi D / lam + phi) tanh(max(v, 0) / 0.002) (N; A 1.0-2.5 kN,
  lam 3-6 mm, phi 0-2 pi; D the stroke m, v = dD/dt m/s): oscillatory in stroke, from the stroke's
  start;
* ``StrutCrushSoftBand``: a weaker band of honeycomb between the strokes D_a and D_a + W, its crush
  force lower by dF there, F = -dF s(D) tanh(max(v, 0) / 0.002), s a plateau with 0.5 mm linear
  edges (dF 1.0-2.5 kN, D_a 1-6 mm, W 2-5 mm): one-signed, over a stroke window.

Both log |F| (the key's onset: truth.TruthEffect.onset) and give the leg (``leg_for``). Corpus:
``mars-lander corpus --n 12 --seed S --truth-effect outside_dev_effects11g:StrutCrushWaviness
--truth-effect outside_dev_effects11g:StrutCrushSoftBand`` with test/ on PYTHONPATH; development seeds
117-120 (session 11).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import Param
from mars_lander_sim.diagnose.truth import TruthEffect


def _strut_mask(strut: np.ndarray) -> np.ndarray:
    """(N, 4, 2) one-hot of strut numbers 1..8 (leg-major)."""
    j = np.clip(np.asarray(strut, dtype=float).astype(int), 1, 8) - 1
    m = np.zeros((j.shape[0], 4, 2))
    m[np.arange(j.shape[0]), j // 2, j % 2] = 1.0
    return m


class _OneStrut(TruthEffect):
    """A truth effect on one strut (parameter ``strut``, 1-8): its leg for the answer key."""

    @classmethod
    def leg_for(cls, theta_row: np.ndarray) -> int | None:
        names = [p.name for p in cls.params]
        return (int(theta_row[names.index("strut")]) - 1) // 2 + 1


class StrutCrushWaviness(_OneStrut):
    """One secondary strut's crush force ripples with its stroke (cell rows buckling):
        F = A cos(2 pi D / lam + phi) tanh(max(v, 0) / 0.002)   (N, + resists compression;
    A N, lam m, phi rad; D stroke m, v = dD/dt m/s): added to Eq. (1)'s crush force while compressing."""

    name = "strut_crush_waviness"
    answer = "unexplained"
    params = (Param("A", "N", 0.0, 5000.0, 1000.0), Param("lam", "m", 0.001, 0.02, 0.002, null=0.004),
              Param("phi", "rad", 0.0, 6.3, 1.0), Param("strut", "1", 1.0, 8.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(1000.0, 2500.0), rng.uniform(0.003, 0.006), rng.uniform(0.0, 2 * np.pi),
                         float(rng.integers(1, 9))])

    def strut_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        D = np.asarray(s["stroke"], dtype=float)                               # (N, 4, 2) m
        v = self.rate("stroke", t, D)
        lam = np.maximum(self.p("lam"), 1e-4)[:, None, None]
        F = self.p("A")[:, None, None] * np.cos(2.0 * np.pi * D / lam + self.p("phi")[:, None, None]) \
            * np.tanh(np.maximum(v, 0.0) / 0.002) * _strut_mask(self.theta[:, 3])
        self.log(t, np.abs(F).max(axis=(1, 2)))
        return F


class StrutCrushSoftBand(_OneStrut):
    """One secondary strut crushes through a weaker honeycomb band [D_a, D_a + W]:
        F = -dF s(D) tanh(max(v, 0) / 0.002),  s = clip(min(D - D_a, D_a + W - D) / 0.0005, 0, 1)
    (N; dF N, D_a m, W m; D stroke m, v = dD/dt m/s): the crush force lower by dF inside the band."""

    name = "strut_crush_soft_band"
    answer = "unexplained"
    params = (Param("dF", "N", 0.0, 5000.0, 1000.0), Param("D_a", "m", 0.0, 0.03, 0.002, null=0.003),
              Param("W", "m", 0.0005, 0.02, 0.002, null=0.003), Param("strut", "1", 1.0, 8.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(1000.0, 2500.0), rng.uniform(0.001, 0.006), rng.uniform(0.002, 0.005),
                         float(rng.integers(1, 9))])

    def strut_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        D = np.asarray(s["stroke"], dtype=float)                               # (N, 4, 2) m
        v = self.rate("stroke", t, D)
        a = self.p("D_a")[:, None, None]
        w = self.p("W")[:, None, None]
        band = np.clip(np.minimum(D - a, a + w - D) / 0.0005, 0.0, 1.0)
        F = -self.p("dF")[:, None, None] * band * np.tanh(np.maximum(v, 0.0) / 0.002) * _strut_mask(self.theta[:, 3])
        self.log(t, np.abs(F).max(axis=(1, 2)))
        return F


NEW11G = (StrutCrushWaviness, StrutCrushSoftBand)
