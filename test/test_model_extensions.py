"""The improved model reaches the simulator and the campaign: model_extensions.yaml and the
config equivalents of named terms (diagnose/extfile.py, diagnose/report.py)."""
from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

from mars_lander_sim.campaign.config import load_campaign_config
from mars_lander_sim.campaign.runner import run_campaign
from mars_lander_sim.cli.main import main
from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.diagnose.candidates import candidate_library
from mars_lander_sim.core.extensions.extfile import extension_entry, read_extensions, write_extensions
from mars_lander_sim.common.errors import CampaignError, DiagnoseError

# N, N s/m: crushes visibly less. (c_v = 2e4 is unstable with forces held over 1 ms: extfile.py)
FRICTION = {"F_c": 2500.0, "c_v": 3000.0}


@pytest.fixture()
def ext_file(tmp_path: Path) -> Path:
    cls = candidate_library()["strut_friction"]
    return write_extensions(tmp_path / "model_extensions.yaml", [extension_entry(cls, FRICTION)])


def _land(argv: list[str], capsys: pytest.CaptureFixture) -> dict:
    assert main(["land", "--case", "table4-1", "--t-end", "0.6", "--json", *argv]) == 0
    return json.loads(capsys.readouterr().out)


def test_land_runs_the_fitted_term(ext_file: Path, capsys: pytest.CaptureFixture) -> None:
    plain = _land([], capsys)
    with_term = _land(["--extensions", str(ext_file)], capsys)
    assert plain["extensions"] == [] and with_term["extensions"] == ["strut_friction"]
    assert with_term["observations"]["d_s_max_m"] < plain["observations"]["d_s_max_m"] - 0.002


@pytest.mark.parametrize("text, message", [
    ("extensions: [{plugin: 'mars_lander_sim.diagnose.candidates:StrutFriction', params: {F_c: 1}}]",
     "missing parameters ['c_v']"),
    ("extensions: [{plugin: 'no.such.module:Term', params: {}}]", "cannot load plug-in"),
    ("extensions: [{plugin: 'mars_lander_sim.diagnose.candidates:MassError', params: {dm: .nan}}]", "not finite"),
    ("format_version: 9\nextensions: []", "format_version 9"),
    ("- just a list", "not a model_extensions file"),
    ("extensions: [{plugin: x", "cannot read model extensions"),
])
def test_bad_extension_files_get_one_line(tmp_path: Path, text: str, message: str,
                                          capsys: pytest.CaptureFixture) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    with pytest.raises(DiagnoseError, match=message.replace("[", r"\[").replace("]", r"\]")):
        read_extensions(bad)
    assert main(["land", "--case", "table4-1", "--extensions", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.yaml" in err[0]


def test_campaign_with_extensions_differs_and_refuses_a_changed_file(ext_file: Path, tmp_path: Path,
                                                                    capsys: pytest.CaptureFixture) -> None:
    base = dict(samples=2, workers=1, batch_size=2, t_end_s=0.6, paired=False)
    run_campaign(load_campaign_config(None, **base), tmp_path / "plain", progress=False)
    cfg = load_campaign_config(None, extensions=str(ext_file), **base)
    run_campaign(cfg, tmp_path / "ext", progress=False)
    a = pq.read_table(tmp_path / "plain" / "results.parquet").to_pydict()
    b = pq.read_table(tmp_path / "ext" / "results.parquet").to_pydict()
    assert a["v_x"] == b["v_x"]  # the same samples
    assert b["d_s_max_m"] != a["d_s_max_m"] and b["d_s_max_m"][0] < a["d_s_max_m"][0] - 0.005
    # (the graph's dynamics_node loads extensions since the LandingSpec: test_graph_extensions.py)
    # another fit written over the file: resuming the run directory is refused, nothing mixed
    write_extensions(ext_file, [extension_entry(candidate_library()["strut_friction"], {"F_c": 10.0, "c_v": 0.0})])
    with pytest.raises(CampaignError):
        run_campaign(load_campaign_config(None, extensions=str(ext_file), **base), tmp_path / "ext", progress=False)
    assert pq.read_table(tmp_path / "ext" / "results.parquet").to_pydict() == b


def test_campaign_cli_names_a_missing_extensions_file(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["campaign", "--out", str(tmp_path / "o"), "--samples", "1", "--extensions",
                 str(tmp_path / "nope.yaml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope.yaml" in err[0]


@pytest.mark.parametrize("name, params, key, expect", [
    ("mass_error", {"dm": 42.0}, "mass.main_body", lambda c: c.mass.main_body + 42.0),
    ("pad_friction", {"d_mu": -0.05}, "contact.mu", lambda c: c.contact.mu - 0.05),
    ("com_offset", {"d_x": 0.02, "d_y": -0.01}, "mass.com_offset",
     lambda c: [c.mass.com_offset[0] + 0.02, c.mass.com_offset[1] - 0.01, c.mass.com_offset[2]]),
])
def test_config_change_terms_are_written_into_the_improved_lander(tmp_path: Path, name: str, params: dict,
                                                                   key: str, expect) -> None:
    """A named term that stands for a config change gives an improved_lander.yaml with that change
    (and no extension); the file loads as a lander config."""
    from mars_lander_sim.diagnose import report

    base = load_lander_config()
    lib = candidate_library()
    d = SimpleNamespace(verdict_="named", best_={"name": name, "params": params, "param_std": {}}, library_=lib,
                        cfg_base_=base, report=lambda: "r", to_dict=lambda: {})
    orig_plot = report.plot
    report.plot = lambda d, p: Path(p)
    try:
        files = report.write_outputs(d, tmp_path / "out")
    finally:
        report.plot = orig_plot
    improved = load_lander_config(files["lander"])
    section, field = key.split(".")
    got = getattr(getattr(improved, section), field)
    assert np.allclose(np.asarray(got, dtype=float), np.asarray(expect(base), dtype=float))
    assert yaml.safe_load(Path(files["extensions"]).read_text())["extensions"] == []
