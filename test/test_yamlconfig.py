"""Every config loader (lander, campaign, GNC, terrain preset) reports a bad file in the same
one-line form (mars_lander_sim/common/yamlconfig.py), with its own error class."""
from __future__ import annotations

from pathlib import Path

import pytest

from mars_lander_gnc.errors import GncConfigError
from mars_lander_gnc.flight import load_flight_config
from mars_lander_sim.campaign.config import load_campaign_config
from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.common.errors import ConfigError
from mars_lander_terrain.errors import TerrainConfigError
from mars_lander_terrain.presets import load_preset

LOADERS = [(load_lander_config, ConfigError), (load_campaign_config, ConfigError),
           (load_flight_config, GncConfigError), (load_preset, TerrainConfigError)]


@pytest.mark.parametrize("load, error", LOADERS)
@pytest.mark.parametrize("text, message", [
    (None, "file not found"),
    ("a: [1, 2\n", "not valid YAML"),
    ("- 1\n- 2\n", "expected a mapping of field: value at the top level, got list"),
    ("bogus_field_xyz: 1\n", "field '"),
])
def test_bad_files_read_alike(tmp_path: Path, load, error, text: str | None, message: str) -> None:
    p = tmp_path / "c.yaml"
    if text is not None:
        p.write_text(text)
    with pytest.raises(error) as info:
        load(p)
    line = str(info.value)
    assert "\n" not in line and message in line and "c.yaml" in line
