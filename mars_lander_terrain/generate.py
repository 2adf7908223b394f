"""Random terrain generation (Algorithm 1, Steps 1-5) from a preset and a seed.

Randomness has one source: `numpy.random.SeedSequence(seed)` is spawned into four streams
(crater sizes, rock sizes, crater positions, rock positions), each a PCG64 Generator, so the
same seed gives the same terrain bit for bit in any process (with the same numpy version),
and changing the sampler of the rocks does not move the craters.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from mars_lander_terrain.errors import TerrainConfigError, TerrainQueryError
from mars_lander_terrain.features import FeatureTerrain, check_index_size, env_limit
from mars_lander_terrain.presets import TerrainPreset, load_preset
from mars_lander_terrain.sampling import get_sampler
from mars_lander_terrain.surface import PlaneSurface

GENERATOR_VERSION = 1
#: Largest expected number of features (craters + rocks, S N(d_min)) generated without being
#: asked: the paper's lunar field holds ~11,000, a 1 km^2 lunar field ~4.4 million (so a
#: 1000 m field needs a raised limit). Raise it with the preset field ``max_features``, the
#: ``max_features`` argument (CLI ``--max-features``) or $MARS_LANDER_MAX_FEATURES.
DEFAULT_MAX_FEATURES = 1_000_000
ENV_MAX_FEATURES = "MARS_LANDER_MAX_FEATURES"

#: progress(stage, done, total): stage "craters" or "rocks", counts of features drawn so far
Progress = Callable[[str, int, int], None]


def feature_limit(preset: TerrainPreset, max_features: int | None = None) -> int:
    """The limit in force: the argument, else the preset's, else $MARS_LANDER_MAX_FEATURES, else 1e6."""
    if max_features is not None:
        if isinstance(max_features, bool) or not isinstance(max_features, (int, np.integer)) or max_features <= 0:
            raise TerrainConfigError(f"max_features must be a positive integer (got {max_features!r})")
        return int(max_features)
    if preset.max_features is not None:
        return preset.max_features
    value = env_limit(ENV_MAX_FEATURES, TerrainConfigError)
    return DEFAULT_MAX_FEATURES if value is None else value


def expected_features(preset: TerrainPreset, area: float) -> tuple[float, float]:
    """Expected numbers of craters and rocks on ``area`` m^2: S N(d_min) of each law (Eq. 8-9)."""
    return (area * float(preset.craters.build().cumulative(preset.craters.d_min)),
            area * float(preset.rocks.build().cumulative(preset.rocks.d_min)))


def generate_terrain(preset: str | TerrainPreset = "paper-lunar", seed: int = 0,
                     size: tuple[float, float] | None = None, sampler: str | None = None,
                     alpha_s: float = 0.0, beta_s: float = 0.0, cell: float = 0.25,
                     max_features: int | None = None, progress: Progress | None = None) -> FeatureTerrain:
    """A FeatureTerrain on [0, l1] x [0, l2] (m) from `preset` and `seed`.

    size: (l1, l2) in m (default the preset's); sampler: 'algorithm1' or 'exact' (default the
    preset's); alpha_s, beta_s: datum slope and its steepest-descent azimuth, rad, the plane
    passing through z = 0 at the field centre; cell: spatial index cell, m; max_features: refuse
    (TerrainConfigError, before any drawing) a field expected to hold more craters + rocks than
    this (see `feature_limit`); progress: called as features are drawn (CLI progress bars).
    """
    p = load_preset(preset) if isinstance(preset, str) else preset
    l1, l2 = (p.size_x, p.size_y) if size is None else (float(size[0]), float(size[1]))
    if not (l1 > 0 and l2 > 0 and math.isfinite(l1) and math.isfinite(l2)):
        raise TerrainConfigError(f"terrain size must be positive and finite (got {l1} x {l2} m)")
    if isinstance(seed, bool) or not (isinstance(seed, (int, np.integer)) and seed >= 0):
        raise TerrainConfigError(f"seed must be a non-negative integer (got {seed!r})")
    sampler_name = sampler or p.sampler
    draw = get_sampler(sampler_name)
    area = l1 * l2
    n_c, n_b = expected_features(p, area)
    limit = feature_limit(p, max_features)
    if not n_c + n_b <= limit:  # also refuses a NaN count
        raise TerrainConfigError(
            f"terrain {p.name} on {l1:g} x {l2:g} m would hold about {n_c:.3g} craters and {n_b:.3g} rocks, "
            f"over the limit of {limit:,} features (a smaller field, or raise it: --max-features, the "
            f"preset field max_features, or ${ENV_MAX_FEATURES})")
    if not (cell > 0 and math.isfinite(cell)):
        raise TerrainConfigError(f"index cell must be > 0 m (got {cell})")
    try:  # the index is sized before drawing: a crater reaches r < D <= d_max
        check_index_size(l1, l2, max(p.craters.d_max, 0.5 * p.rocks.d_max), cell)
    except TerrainQueryError as err:
        raise TerrainConfigError(str(err)) from err
    ss_cd, ss_rd, ss_cp, ss_rp = np.random.SeedSequence(int(seed)).spawn(4)
    c_law, r_law = p.craters.build(), p.rocks.build()
    upper_c = None if sampler_name == "algorithm1" else p.craters.d_max
    upper_r = None if sampler_name == "algorithm1" else p.rocks.d_max
    dc = draw(c_law, area, p.craters.d_min, np.random.Generator(np.random.PCG64(ss_cd)), d_max=upper_c,
              progress=None if progress is None else _stage(progress, "craters", n_c))
    db = draw(r_law, area, p.rocks.d_min, np.random.Generator(np.random.PCG64(ss_rd)), d_max=upper_r,
              progress=None if progress is None else _stage(progress, "rocks", n_b))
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


def _stage(progress: Progress, stage: str, expected: float) -> Callable[[int], None]:
    total = max(1, int(round(expected)))
    return lambda done: progress(stage, min(done, total), total)
