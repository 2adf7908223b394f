"""One seed, split per sample: the random draws of Section 6.2 (Fig. 13) for sample k.

Sample k's generator is `default_rng(SeedSequence(seed, spawn_key=(k,)))`, which is the k-th
child of `SeedSequence(seed).spawn(...)`. Its numbers depend on (seed, k) alone, never on the
batch, the worker or how many workers run: a campaign of any shape gives the same table.
The terrain (Algorithm 1) takes its own seed and is regenerated identically in each worker.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mars_lander_sim.campaign.config import DISPERSED_FIELDS, CampaignConfig, Dispersion

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def sample_rng(seed: int, k: int) -> np.random.Generator:
    """Generator of sample k: SeedSequence(seed, spawn_key=(k,)) (k-th spawned child)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(int(k),)))


def _draw(rng: np.random.Generator, law: Dispersion) -> float:
    if law.dist == "uniform":
        assert law.low is not None and law.high is not None
        value = float(rng.uniform(law.low, law.high))
    else:
        assert law.mean is not None and law.sigma is not None
        value = float(rng.normal(law.mean, law.sigma))
    if law.clip_min is not None:
        value = max(value, law.clip_min)
    if law.clip_max is not None:
        value = min(value, law.clip_max)
    return value


@dataclass(frozen=True)
class SampleDraws:
    """Draws of a set of samples: `index` (N,), `site_xy` (N, 2) world m, and one array per
    dispersed field (user units: deg, deg/s, m/s), plus the datum slope (deg) of the terrain."""

    index: IntArray
    site_xy: FloatArray
    values: dict[str, FloatArray]

    def __len__(self) -> int:
        return int(self.index.shape[0])


def draw_samples(cfg: CampaignConfig, indices: IntArray | list[int]) -> SampleDraws:
    """Draw site and touchdown conditions of each sample index (Fig. 13, steps 2-3).

    Site: uniform over the field, kept `site_margin_m` (m) from every edge so that the
    footpads (about 1.6 m from the centre, Table 3: d = 2.23 m between adjacent pads) stay on
    the generated terrain. Then the nine dispersed conditions in `DISPERSED_FIELDS` order.
    """
    assert cfg.dispersions is not None
    idx = np.asarray(indices, dtype=np.int64)
    t, m = cfg.terrain, cfg.site_margin_m
    sites = np.empty((idx.size, 2))
    values = {f: np.empty(idx.size) for f in DISPERSED_FIELDS}
    laws = {f: getattr(cfg.dispersions, f) for f in DISPERSED_FIELDS}
    for j, k in enumerate(idx):
        rng = sample_rng(cfg.seed, int(k))
        sites[j, 0] = rng.uniform(m, t.length_m - m)
        sites[j, 1] = rng.uniform(m, t.width_m - m)
        for f in DISPERSED_FIELDS:
            values[f][j] = _draw(rng, laws[f])
    values["alpha_s_deg"] = np.full(idx.size, t.alpha_s_deg)
    values["beta_s_deg"] = np.full(idx.size, t.beta_s_deg)
    return SampleDraws(index=idx, site_xy=sites, values=values)
