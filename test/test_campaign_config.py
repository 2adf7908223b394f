"""Campaign config, dispersions, per-sample seeding and the results-table files."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet  # noqa: F401 - pa.parquet
import pytest
import yaml

from mars_lander_sim.campaign.config import (DISPERSED_FIELDS, config_dir, config_hash,
                                             load_campaign_config)
from mars_lander_sim.campaign.seeds import draw_samples, sample_rng
from mars_lander_sim.campaign.table import (SCHEMA, clean_temporaries, consolidate,
                                            done_samples, to_table, write_manifest, write_part)
from mars_lander_sim.common.errors import CampaignError, ConfigError


def _write(tmp: Path, campaign: dict, dispersions: dict | None = None) -> Path:
    base = yaml.safe_load((config_dir() / "campaign.yaml").read_text())
    base.update(campaign)
    disp = yaml.safe_load((config_dir() / "dispersions.yaml").read_text())
    for k, v in (dispersions or {}).items():
        disp[k] = v
    (tmp / "dispersions.yaml").write_text(yaml.safe_dump(disp))
    (tmp / "campaign.yaml").write_text(yaml.safe_dump(base))
    return tmp / "campaign.yaml"


def test_shipped_config_is_the_papers_campaign() -> None:
    cfg = load_campaign_config()
    assert cfg.samples == 1500 and cfg.paired
    assert (cfg.terrain.length_m, cfg.terrain.width_m) == (50.0, 50.0)
    assert cfg.dispersions is not None and cfg.dispersions.beta_v_deg.dist == "uniform"
    assert all(getattr(cfg.dispersions, f).dist == "normal" for f in DISPERSED_FIELDS
               if f != "beta_v_deg")
    assert all(getattr(cfg.dispersions, f).reason for f in DISPERSED_FIELDS)


def test_overrides_replace_fields() -> None:
    cfg = load_campaign_config(None, samples=7, workers=1, batch_size=3)
    assert (cfg.samples, cfg.workers, cfg.batch_size) == (7, 1, 3)


@pytest.mark.parametrize("campaign,disp,match", [
    ({"samples": 0}, None, "field 'samples'"),
    ({"bogus": 1}, None, "field 'bogus'"),
    ({"site_margin_m": 30.0}, None, "no room for landing sites"),
    ({}, {"v_x": {"dist": "normal", "mean": 2.5}}, "field 'v_x'.*mean' and 'sigma'"),
    ({}, {"beta_v_deg": {"dist": "normal", "mean": 0, "sigma": 1}}, "beta_v_deg must be uniform"),
    ({}, {"v_h": {"dist": "uniform", "low": 1.0, "high": 0.5}}, "must exceed 'low'"),
])
def test_bad_config_is_one_named_line(tmp_path: Path, campaign: dict, disp: dict | None,
                                      match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        load_campaign_config(_write(tmp_path, campaign, disp))


def test_missing_config_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="not found"):
        load_campaign_config(tmp_path / "nope.yaml")


def test_hash_covers_physics_not_execution() -> None:
    cfg = load_campaign_config()
    h = config_hash(cfg, {"x": 1})
    assert config_hash(cfg.model_copy(update={"samples": 3, "workers": 1, "batch_size": 7}),
                       {"x": 1}) == h
    assert config_hash(cfg.model_copy(update={"seed": cfg.seed + 1}), {"x": 1}) != h
    assert config_hash(cfg, {"x": 2}) != h  # the lander config is part of it
    d = cfg.dispersions.model_copy(update={"v_x": cfg.dispersions.v_x.model_copy(
        update={"mean": 3.0})})
    assert config_hash(cfg.model_copy(update={"dispersions": d}), {"x": 1}) != h


def test_sample_k_depends_on_seed_and_k_only() -> None:
    cfg = load_campaign_config()
    whole = draw_samples(cfg, list(range(40)))
    part = draw_samples(cfg, [33, 5, 17])
    for j, k in enumerate([33, 5, 17]):
        assert np.array_equal(part.site_xy[j], whole.site_xy[k])
        for f in DISPERSED_FIELDS:
            assert part.values[f][j] == whole.values[f][k]
    spawned = np.random.SeedSequence(cfg.seed).spawn(6)[5]
    assert np.random.default_rng(spawned).random() == sample_rng(cfg.seed, 5).random()
    other = draw_samples(cfg.model_copy(update={"seed": cfg.seed + 1}), [5])
    assert other.values["v_x"][0] != whole.values["v_x"][5]


def test_draws_follow_the_laws() -> None:
    cfg = load_campaign_config()
    d = draw_samples(cfg, range(3000))
    m, t = cfg.site_margin_m, cfg.terrain
    assert d.site_xy[:, 0].min() >= m and d.site_xy[:, 0].max() <= t.length_m - m
    assert d.site_xy[:, 1].min() >= m and d.site_xy[:, 1].max() <= t.width_m - m
    assert d.values["v_h"].min() >= 0.0
    bv = d.values["beta_v_deg"]
    assert bv.min() >= 0.0 and bv.max() < 360.0
    vx = cfg.dispersions.v_x
    assert abs(d.values["v_x"].mean() - vx.mean) < 4 * vx.sigma / np.sqrt(3000)
    assert d.values["v_x"].std() == pytest.approx(vx.sigma, rel=0.06)
    assert np.all(d.values["alpha_s_deg"] == t.alpha_s_deg)


def _cols(samples: list[int], arm: str) -> dict:
    n = len(samples)
    cols = {f.name: np.zeros(n) for f in SCHEMA}
    cols.update(sample=np.array(samples), arm=np.full(n, arm), thrusters_on=np.full(n, arm != "none"),
                seed_entropy=np.zeros(n, dtype=np.int64), spawn_key=np.array(samples),
                stable=np.ones(n, dtype=bool), failure=np.array(["none"] * n),
                gnc_missed=np.zeros(n, dtype=np.int64), gnc_rejected=np.zeros(n, dtype=np.int64),
                gnc_exit=np.zeros(n, dtype=np.int64), gnc_status=np.array(["ok"] * n))
    cols["l_min_m"] = np.array(samples, dtype=float)
    return cols


def test_parts_consolidate_sorted_and_complete(tmp_path: Path) -> None:
    write_manifest(tmp_path, "abc", {}, {})
    write_part(tmp_path, to_table(_cols([2, 3], "flight")))
    write_part(tmp_path, to_table(_cols([0, 1], "flight")))
    write_part(tmp_path, to_table(_cols([3, 1, 0], "none")))
    assert done_samples(tmp_path) == {"flight": {0, 1, 2, 3}, "none": {0, 1, 3}}
    with pytest.raises(CampaignError, match="7 of 8 samples finished"):
        consolidate(tmp_path, 4, ("flight", "none"))
    write_part(tmp_path, to_table(_cols([2], "none")))
    t = consolidate(tmp_path, 4, ("none", "flight"))  # the arms in the order asked
    assert t.column("sample").to_pylist() == [0, 1, 2, 3, 0, 1, 2, 3]
    assert t.column("arm").to_pylist() == ["none"] * 4 + ["flight"] * 4
    assert t.schema.equals(SCHEMA)
    assert consolidate(tmp_path, 2, ("flight",)).num_rows == 2


def test_manifest_refuses_other_config_and_cleans(tmp_path: Path) -> None:
    write_manifest(tmp_path, "abc", {}, {"paper": {"hash": "1"}})
    write_manifest(tmp_path, "abc", {}, {"paper": {"hash": "1"}})  # same config: resume allowed
    write_manifest(tmp_path, "abc", {}, {"mine": {"hash": "2"}})  # a new arm: added
    assert set(json.loads((tmp_path / "manifest.json").read_text())["arms"]) == {"paper", "mine"}
    with pytest.raises(CampaignError, match="made with a different config or physics code"):
        write_manifest(tmp_path, "def", {}, {})
    with pytest.raises(CampaignError, match="arm 'paper' of .* another controller"):
        write_manifest(tmp_path, "abc", {}, {"paper": {"hash": "3", "controller": "paper"}})
    (tmp_path / "parts").mkdir(exist_ok=True)
    (tmp_path / "parts" / ".on-x.parquet.123.tmp").write_text("half")
    assert clean_temporaries(tmp_path) == 1


def test_bad_columns_and_orphan_parts(tmp_path: Path) -> None:
    cols = _cols([0], "paper")
    del cols["psi_deg"]
    with pytest.raises(CampaignError, match="lacks column 'psi_deg'"):
        to_table(cols)
    (tmp_path / "parts").mkdir()
    pa.parquet.write_table(to_table(_cols([0], "paper")), tmp_path / "parts" / "paper-0.parquet")
    with pytest.raises(CampaignError, match="no manifest"):
        write_manifest(tmp_path, "abc", {}, {})
    assert isinstance(to_table(_cols([0], "paper")), pa.Table)
