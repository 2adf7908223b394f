"""`mars-lander land`: named cases, JSON, plots, and one clear line for bad input."""

from __future__ import annotations

import json

import pytest

from mars_lander_sim.cli.main import main


def test_land_case_json(capsys, tmp_path):
    png = tmp_path / "h.png"
    assert main(["land", "--case", "slow", "--json", "--t-end", "2", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["stable"] is True and out["failure"] == "none"
    assert set(out["observations"]) == {"l_min_m", "h_min_m", "alpha_e_max_deg", "d_s_max_m", "a_max_m_s2", "psi_deg"}
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize("argv, message", [
    (["land", "--v-x", "nan"], "v_x is not finite"),
    (["land", "--case", "table4-1", "--set", "mass.main_body=-5"], "mass.main_body"),
    (["land", "--case", "table4-1", "--set", "buffer_rod.moment_kNm=[0,2,1,3,4,5,6,7,8]"], "must rise with angle"),
    (["land", "--case", "no-such-case"], "unknown case"),
    (["land", "--case", "table4-1", "--set", "sim.nonsense=1"], "unknown config field"),
    (["land"], "give --case"),
    (["land", "--case", "table4-1", "--config", "/nonexistent.yaml"], "cannot read lander config"),
])
def test_land_bad_input_is_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mars-lander: error:") and message in err[0]


def test_land_reruns_a_campaign_sample(tmp_path, capsys):
    """`land --campaign DIR --sample K` reproduces the recorded outcome of sample K."""
    out = tmp_path / "camp"
    assert main(["campaign", "--samples", "2", "--workers", "1", "--no-paired", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["land", "--campaign", str(out), "--sample", "1", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    rec = d["campaign_recorded"]
    assert d["observations"]["l_min_m"] == pytest.approx(rec["l_min_m"], rel=1e-9)
    assert d["observations"]["h_min_m"] == pytest.approx(rec["h_min_m"], rel=1e-9)
    assert d["stable"] == rec["stable"]
    assert main(["land", "--campaign", str(out), "--sample", "7"]) == 2
    assert "no sample 7" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["land", "--case", "near-tip", "--t-end", "-1"], "--t-end must be > 0 s, got -1"),
    (["land", "--case", "near-tip", "--t-end", "1e9"], "t_end must be in (0, 600] s"),
    (["land", "--case", "near-tip", "--plot", "{tmp}/x.txt"], "unsupported file type '.txt'"),
    (["land", "--case", "near-tip", "--plot", "/sys/x.png"], "cannot write in /sys"),
    (["land", "--case", "near-tip", "--plot", "{tmp}/no/such/dir/x.png"], "does not exist"),
    (["land", "--case", "near-tip", "--plot", "{tmp}"], "is a directory"),
    (["land", "--case", "near-tip", "--set", "sim.dt"], "--set expects KEY=VALUE"),
    (["graph", "--case", "near-tip", "--t-end", "-1", "--record", "{tmp}/r"], "--t-end must be > 0 s"),
    (["graph", "--case", "near-tip", "--record", "/sys/rec"], "cannot write in /sys"),
    (["graph", "--case", "near-tip", "--record", "{tmp}/full"], "is not empty"),
    (["graph", "--case", "near-tip", "--record", "{tmp}/afile"], "is a file"),
    (["graph", "--case", "near-tip", "--gnc-timeout", "0", "--record", "{tmp}/r"], "--gnc-timeout must be > 0"),
])
def test_land_and_graph_bad_outputs_are_one_line_and_change_nothing(argv, message, capsys, tmp_path):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "keep").write_text("keep")
    (tmp_path / "afile").write_text("keep")
    before = sorted((p.relative_to(tmp_path), p.stat().st_mtime_ns) for p in tmp_path.rglob("*"))
    assert main([a.replace("{tmp}", str(tmp_path)) for a in argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mars-lander: error:") and message in err[0], err
    assert sorted((p.relative_to(tmp_path), p.stat().st_mtime_ns) for p in tmp_path.rglob("*")) == before
