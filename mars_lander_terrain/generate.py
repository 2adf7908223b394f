"""Random terrain generation (Algorithm 1, Steps 1-5) from a preset and a seed.

Randomness has one source: `numpy.random.SeedSequence(seed)` is spawned into four streams
(crater sizes, rock sizes, crater positions, rock positions), each a PCG64 Generator, so the
same seed gives the same terrain bit for bit in any process (with the same numpy version),
and changing the sampler of the rocks does not move the craters.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from mars_lander_terrain.errors import TerrainConfigError
from mars_lander_terrain.features import FeatureTerrain
from mars_lander_terrain.presets import TerrainPreset, load_preset
from mars_lander_terrain.sampling import get_sampler
from mars_lander_terrain.surface import PlaneSurface

GENERATOR_VERSION = 1


def generate_terrain(preset: str | TerrainPreset = "paper-lunar", seed: int = 0,
                     size: tuple[float, float] | None = None, sampler: str | None = None,
                     alpha_s: float = 0.0, beta_s: float = 0.0, cell: float = 0.25) -> FeatureTerrain:
    """A FeatureTerrain on [0, l1] x [0, l2] (m) from `preset` and `seed`.

    size: (l1, l2) in m (default the preset's); sampler: 'algorithm1' or 'exact' (default the
    preset's); alpha_s, beta_s: datum slope and its steepest-descent azimuth, rad, the plane
    passing through z = 0 at the field centre; cell: spatial index cell, m.
    """
    p = load_preset(preset) if isinstance(preset, str) else preset
    l1, l2 = (p.size_x, p.size_y) if size is None else (float(size[0]), float(size[1]))
    if not (l1 > 0 and l2 > 0 and math.isfinite(l1) and math.isfinite(l2)):
        raise TerrainConfigError(f"terrain size must be positive and finite (got {l1} x {l2} m)")
    if not (isinstance(seed, (int, np.integer)) and seed >= 0):
        raise TerrainConfigError(f"seed must be a non-negative integer (got {seed!r})")
    sampler_name = sampler or p.sampler
    draw = get_sampler(sampler_name)
    area = l1 * l2
    ss_cd, ss_rd, ss_cp, ss_rp = np.random.SeedSequence(int(seed)).spawn(4)
    c_law, r_law = p.craters.build(), p.rocks.build()
    upper_c = None if sampler_name == "algorithm1" else p.craters.d_max
    upper_r = None if sampler_name == "algorithm1" else p.rocks.d_max
    dc = draw(c_law, area, p.craters.d_min, np.random.Generator(np.random.PCG64(ss_cd)), d_max=upper_c)
    db = draw(r_law, area, p.rocks.d_min, np.random.Generator(np.random.PCG64(ss_rd)), d_max=upper_r)
    gc = np.random.Generator(np.random.PCG64(ss_cp))
    gb = np.random.Generator(np.random.PCG64(ss_rp))
    craters = np.column_stack((gc.uniform(0.0, l1, dc.size), gc.uniform(0.0, l2, dc.size), dc))
    rocks = np.column_stack((gb.uniform(0.0, l1, db.size), gb.uniform(0.0, l2, db.size), db))
    plane = PlaneSurface(alpha_s, beta_s, 0.0, 0.5 * l1, 0.5 * l2)
    meta: dict[str, Any] = {
        "preset": p.name, "preset_data": p.model_dump(mode="json"), "seed": int(seed),
        "sampler": sampler_name, "size_x": l1, "size_y": l2,
        "alpha_s": float(alpha_s), "beta_s": float(beta_s),
        "d_cmax_alg1": c_law.d_for_one(area), "d_bmax_alg1": r_law.d_for_one(area),
        "generator_version": GENERATOR_VERSION, "numpy_version": np.__version__,
    }
    return FeatureTerrain(plane, craters, rocks, (0.0, l1, 0.0, l2), cell, meta)
