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


@pytest.mark.parametrize("load, error", LOADERS)
def test_binary_file_is_one_line(tmp_path: Path, load, error) -> None:
    """Issue 11 item 8: a binary file gave a UnicodeDecodeError traceback."""
    p = tmp_path / "c.yaml"
    p.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)))
    with pytest.raises(error, match=r"c\.yaml: not a text file \(byte 0x89 at offset 0 is not UTF-8\)"):
        load(p)


def _lander_yaml(tmp_path: Path, edit) -> Path:
    import yaml

    from mars_lander_sim.common.paths import config_file

    data = yaml.safe_load(config_file("lander.yaml").read_text())
    edit(data)
    p = tmp_path / "lander.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["planet"].__setitem__("gravity", True), r"field 'planet.gravity': a number is needed, got the boolean True"),
    (lambda d: d["contact"].__setitem__("disc_rings", False), r"field 'contact.disc_rings': a number is needed, got the boolean False"),
    (lambda d: d["mass"].__setitem__("inertia_diag", [3000.0, True, 3000.0]), r"field 'mass.inertia_diag.1': a number"),
    (lambda d: d["criteria"].__setitem__("l_min", float("nan")), r"field 'criteria.l_min': must be a finite number, got nan"),
    (lambda d: d["criteria"].__setitem__("h_min", float("inf")), r"field 'criteria.h_min': must be a finite number, got inf"),
])
def test_bool_and_nonfinite_numbers_are_refused(tmp_path: Path, edit, message: str) -> None:
    """Issue 11 item 9: `gravity: true` ran at 1.0 m/s^2."""
    with pytest.raises(ConfigError, match=message):
        load_lander_config(_lander_yaml(tmp_path, edit))


def test_a_real_bool_field_still_takes_a_bool(tmp_path: Path) -> None:
    cfg = load_lander_config(_lander_yaml(tmp_path, lambda d: d["sim"].__setitem__("stop_at_rest", False)))
    assert cfg.sim.stop_at_rest is False


def test_bool_refused_in_terrain_gnc_and_campaign_configs(tmp_path: Path) -> None:
    import yaml

    from mars_lander_gnc.law import load_gnc_config
    from mars_lander_sim.common.paths import config_file

    cases = [("terrain_paper-lunar.yaml", lambda d: d.__setitem__("size_x", True), load_preset, TerrainConfigError,
              "field 'size_x': a number"),
             ("gnc.yaml", None, load_gnc_config, GncConfigError, "a number is needed, got the boolean True"),
             ("campaign.yaml", None, load_campaign_config, ConfigError, "a number is needed, got the boolean True")]
    for name, edit, load, error, message in cases:
        data = yaml.safe_load(config_file(name).read_text())
        if edit is None:  # the first numeric leaf of the file
            node = data
            while True:
                key = next(k for k, v in node.items() if isinstance(v, dict) or
                           (isinstance(v, (int, float)) and not isinstance(v, bool)))
                if isinstance(node[key], dict):
                    node = node[key]
                else:
                    node[key] = True
                    break
        else:
            edit(data)
        p = tmp_path / name
        p.write_text(yaml.safe_dump(data))
        with pytest.raises(error, match=message):
            load(p)


def test_cases_file_refusals(tmp_path: Path) -> None:
    from mars_lander_sim.common.errors import ConditionsError
    from mars_lander_sim.core.conditions import case, load_cases

    p = tmp_path / "cases.yaml"
    p.write_text("cases:\n  a: {conditions: {v_x: true}}\n  b: [1, 2]\n")
    with pytest.raises(ConditionsError, match=r"case 'b' must be a mapping"):
        load_cases(p)
    p.write_text("cases:\n  a: {conditions: {v_x: true}}\n")
    with pytest.raises(ConditionsError, match=r"case a: condition v_x must be a number, got the boolean True"):
        case("a", p)
    p.write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(ConditionsError, match=r"cases\.yaml: not a text file"):
        load_cases(p)
    p.write_text("cases:\n  a: {overrides: [planet.gravity]}\n")
    with pytest.raises(ConditionsError, match=r"case 'a': 'overrides' must be a mapping"):
        load_cases(p)
