"""`mars-lander campaign` edges, re-running one sample alone, and the calibration scoring."""
from __future__ import annotations

import json
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

from mars_lander_sim.campaign.analysis import PAPER
from mars_lander_sim.campaign.calibrate import score, with_law
from mars_lander_sim.campaign.config import config_dir, load_campaign_config
from mars_lander_sim.campaign.replay import commands, sample_landing
from mars_lander_sim.campaign.runner import run_campaign
from mars_lander_sim.cli.main import main
from mars_lander_sim.common.errors import CampaignError

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def small_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two samples per arm, 1 s landings, in-process."""
    out = tmp_path_factory.mktemp("small") / "run"
    cfg = load_campaign_config(None, samples=2, workers=1, batch_size=2, t_end_s=1.0)
    run_campaign(cfg, out, progress=False)
    return out


def test_bad_config_exits_2_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    data = yaml.safe_load((config_dir() / "campaign.yaml").read_text())
    data["batch_size"] = -3
    data["dispersions_file"] = str(config_dir() / "dispersions.yaml")
    bad = tmp_path / "c.yaml"
    bad.write_text(yaml.safe_dump(data))
    assert main(["campaign", "--config", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "field 'batch_size'" in err[0]


def test_report_only_needs_results(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["campaign", "--out", str(tmp_path), "--report-only"]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_sample_landing_and_missing_sample(small_run: Path) -> None:
    s = sample_landing(small_run, 1, thrusters_on=False)
    row = s["recorded"]
    assert row["sample"] == 1 and row["thrusters_on"] is False
    assert s["terrain_file"].is_file() and s["t_end_s"] == 1.0
    assert s["conditions"]["v_x"] == row["v_x"]
    with pytest.raises(CampaignError, match="no sample 7"):
        sample_landing(small_run, 7)


def test_explicit_land_command_reproduces_the_sample(small_run: Path) -> None:
    """The report's `mars-lander land ...` line re-runs sample 0 alone and gets its numbers."""
    row = sample_landing(small_run, 0, thrusters_on=False)["recorded"]
    cfg = load_campaign_config(None, t_end_s=1.0)
    cmd = shlex.split(commands(small_run, cfg, row)["land"])
    assert cmd[:2] == ["mars-lander", "land"]
    res = subprocess.run([sys.executable, "-m", "mars_lander_sim.cli.main", *cmd[1:], "--json"],
                         capture_output=True, text=True, cwd=REPO, timeout=300)
    assert res.returncode == 0, res.stderr
    got = json.loads(res.stdout)
    assert got["thrusters_on"] is False
    obs = got["observations"]
    # bit for bit: batch of one equals in-batch, and terrain.npz round-trips exactly
    for key in ("l_min_m", "h_min_m", "d_s_max_m"):
        assert obs[key] == row[key]
    assert got["failure"] == row["failure"]


def test_calibration_with_law_and_score(small_run: Path) -> None:
    cfg = load_campaign_config()
    moved = with_law(cfg, {"v_x.mean": 2.0, "v_h.sigma": 0.1})
    assert moved.dispersions.v_x.mean == 2.0 and moved.dispersions.v_h.sigma == 0.1
    assert moved.dispersions.theta_z_deg == cfg.dispersions.theta_z_deg
    field = with_law(cfg, {"terrain.seed": 7.0, "terrain.sampler": "exact"}).terrain
    assert (field.seed, field.sampler) == (7, "exact")
    with pytest.raises(CampaignError, match="unknown grid key"):
        with_law(cfg, {"v_q.mean": 1.0})
    res = score(pq.read_table(small_run / "results.parquet"))
    assert res["n"] == 2 and 0.0 <= res["stable"] <= 1.0
    # J is zero only at the paper's numbers: check its two parts by hand
    j = sum((res[m] / PAPER["on"][m] - 1) ** 2
            for m in ("L_min", "alpha_Emax", "D_Smax", "A_max", "psi"))
    j += sum(((res[r] - PAPER["on"][r]) / 0.02) ** 2 for r in ("stable", "overturning", "other"))
    assert res["J"] == pytest.approx(j) and np.isfinite(res["J"])


def test_every_printed_rerun_command_parses(small_run: Path) -> None:
    """The report's commands are real: each parses with the CLI's own parser."""
    from mars_lander_sim.campaign.table import read_manifest
    from mars_lander_sim.cli.main import build_parser

    cfg = load_campaign_config(None, t_end_s=1.0)
    arms = read_manifest(small_run)["arms"]
    for on in (True, False):
        row = sample_landing(small_run, 0, thrusters_on=on)["recorded"]
        cmds = commands(small_run, cfg, row, arms)
        assert set(cmds) == {"campaign_rerun", "land_campaign", "land", "graph_campaign", "graph"}
        for name, line in cmds.items():
            args = build_parser().parse_args(shlex.split(line)[1:])
            assert args.command in ("land", "graph", "campaign"), name
            if args.command == "campaign":
                assert (args.rerun, args.arm) == (0, "paper" if on else "none")
                continue
            assert args.thrusters is (None if name == "land_campaign" and on else on), name
            if args.command == "graph":
                assert args.gnc == ("gnc_node" if on else "none"), name


def test_graph_campaign_options_are_checked_before_ros(small_run: Path, tmp_path: Path,
                                                       capsys: pytest.CaptureFixture) -> None:
    assert main(["graph", "--sample", "1", "--record", str(tmp_path / "r")]) == 2
    assert "--campaign DIR and --sample K go together" in capsys.readouterr().err
    assert main(["graph", "--campaign", str(small_run), "--sample", "0", "--terrain", "generated",
                 "--record", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "drop --terrain" in err[0]
    assert not (tmp_path / "r").exists()
