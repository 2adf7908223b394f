"""Controller arms of the campaign (issue 15): the paper's law, the flight GNC, none, a user's
Python class by dotted path or entry point, over the same samples; the controller's config and
source in the arm's fingerprint; pairwise statistics; schema-1 run directories."""
from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from mars_lander_sim.campaign.analysis import compare
from mars_lander_sim.campaign.config import load_campaign_config
from mars_lander_sim.campaign.controllers import resolve_arms
from mars_lander_sim.campaign.replay import commands, sample_landing
from mars_lander_sim.campaign.runner import run_campaign
from mars_lander_sim.campaign.table import OUTPUT_FIELDS, read_manifest
from mars_lander_sim.cli.main import build_parser, main
from mars_lander_sim.common.errors import CampaignError

T_END = 1.0
USER = '''
import numpy as np
from mars_lander_gnc.law import PaperAttitudeLaw


class ScaledLaw:
    """The paper's law times a gain (a user's controller through the Controller interface)."""

    def __init__(self, gain=1.0):
        self.law = PaperAttitudeLaw()
        self.gain = float(gain)

    def __call__(self, t, attitude, rates, active):
        return self.gain * np.asarray(self.law(t, attitude, rates, active))
'''


@pytest.fixture
def user_module(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    pkg = tmp_path / "usergnc"
    pkg.mkdir()
    (pkg / "user_ctrl_mod.py").write_text(USER)
    # an installed distribution with an entry point of the group mars_lander.controllers
    dist = pkg / "usergnc-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: usergnc\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[mars_lander.controllers]\nscaled = user_ctrl_mod:ScaledLaw\n")
    monkeypatch.delitem(sys.modules, "user_ctrl_mod", raising=False)  # this test's copy
    monkeypatch.syspath_prepend(str(pkg))
    monkeypatch.setenv("PYTHONPATH", str(pkg))  # spawn workers find it too
    return pkg / "user_ctrl_mod.py"


def _cfg(arms: list, **kw: object):
    return load_campaign_config(None, **{"samples": 3, "t_end_s": T_END, "batch_size": 3,
                                         "workers": 1, "arms": arms, **kw})


def test_arm_defaults_and_names() -> None:
    cfg = load_campaign_config(None)
    assert [a.controller for a in cfg.arm_list()] == ["paper", "none"]  # Section 6.3's pair
    assert [a.controller for a in load_campaign_config(None, paired=False).arm_list()] == ["paper"]
    assert [a.controller for a in load_campaign_config(None, controller="flight").arm_list()] == ["flight", "none"]
    arms = resolve_arms(load_campaign_config(None, arms=["paper", "strong=paper", "none"]))
    assert [a.name for a in arms] == ["paper", "strong", "none"]
    assert arms[0].fingerprint["hash"] == arms[1].fingerprint["hash"]  # same controller, same config


@pytest.mark.parametrize("arms,match", [
    (["no_such_mod_xyz:Cls"], "cannot import no_such_mod_xyz"),
    (["json:NoSuchClass"], "json has no NoSuchClass"),
    (["bogus"], "expected paper, flight, none, pkg.mod:Class"),
    (["paper", "paper"], "two arms are named 'paper'"),
    (["ros:no_such_gnc_exe"], "executable 'no_such_gnc_exe' not found"),
])
def test_bad_arms_are_one_line(arms: list, match: str, capsys: pytest.CaptureFixture,
                               tmp_path: Path) -> None:
    with pytest.raises(Exception, match=match):
        resolve_arms(load_campaign_config(None, arms=arms))
    assert main(["campaign", "--out", str(tmp_path / "x"), "--arms", ",".join(arms), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]
    assert not (tmp_path / "x").exists()  # refused before the run directory is made


def test_bad_controller_params_name_the_field() -> None:
    from mars_lander_gnc.errors import GncConfigError

    cfg = load_campaign_config(None, arms=[{"controller": "paper", "params": {"a_nm_per_deg": -1}}])
    with pytest.raises(GncConfigError, match="a_nm_per_deg"):
        resolve_arms(cfg)


def test_user_class_by_path_and_entry_point_equals_the_paper_arm(user_module: Path, tmp_path: Path) -> None:
    arms = ["paper", "mine=user_ctrl_mod:ScaledLaw", "scaled", "flight", "none"]
    out = tmp_path / "run"
    summary = run_campaign(_cfg(arms), out, progress=False)
    assert summary.arms == ("paper", "mine", "scaled", "flight", "none")
    t = pq.read_table(out / "results.parquet")
    rows = {a: [r for r in t.to_pylist() if r["arm"] == a] for a in summary.arms}
    for a in ("mine", "scaled"):  # gain 1: the paper's law through the user path, bit for bit
        for p, u in zip(rows["paper"], rows[a]):
            assert [u[f] for f in OUTPUT_FIELDS] == [p[f] for f in OUTPUT_FIELDS]
    # common random numbers: every arm has the same sites and conditions
    for a in summary.arms:
        assert [r["site_x_m"] for r in rows[a]] == [r["site_x_m"] for r in rows["paper"]]
        assert [r["v_x"] for r in rows[a]] == [r["v_x"] for r in rows["paper"]]
    assert any(f["l_min_m"] != p["l_min_m"] for f, p in zip(rows["flight"], rows["paper"]))
    assert all(not r["thrusters_on"] for r in rows["none"])
    man = read_manifest(out)
    assert man["arms"]["mine"]["source_sha256"] == man["arms"]["scaled"]["source_sha256"]
    assert man["arms"]["scaled"]["target"] == "user_ctrl_mod:ScaledLaw"
    # the report compares every pair and its re-run commands parse
    from mars_lander_sim.campaign.report import write_report

    text = write_report(out, _cfg(arms), t).read_text()
    for a, b in (("paper", "flight"), ("flight", "none"), ("mine", "scaled")):
        assert f"### {a} versus {b}" in text
    assert (out / "fig_pairs.png").stat().st_size > 10_000
    row = sample_landing(out, 0, arm="flight")["recorded"]
    cmds = commands(out, _cfg(arms), row, man["arms"])
    assert set(cmds) == {"campaign_rerun", "graph_campaign", "graph"}  # land runs the paper law only
    for line in cmds.values():
        args = build_parser().parse_args(shlex.split(line)[1:])
        assert args.command in ("campaign", "graph")
        if args.command == "graph":
            assert args.gnc == "flight_gnc_node"
    # re-running the user arm's sample alone gives its recorded numbers
    from mars_lander_sim.campaign.runner import rerun_sample

    res = rerun_sample(out, 1, "mine")
    assert [res["rerun"][f] for f in OUTPUT_FIELDS] == [res["recorded"][f] for f in OUTPUT_FIELDS]


def test_changed_user_source_or_params_refuse_that_arm(user_module: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    run_campaign(_cfg(["mine=user_ctrl_mod:ScaledLaw"], samples=1, t_end_s=0.3), out, progress=False)
    other = [{"name": "mine", "controller": "user_ctrl_mod:ScaledLaw", "params": {"gain": 2.0}}]
    with pytest.raises(CampaignError, match="arm 'mine' of .* another controller"):
        run_campaign(_cfg(other, samples=1, t_end_s=0.3), out, progress=False)
    user_module.write_text(USER + "\n# edited\n")
    with pytest.raises(CampaignError, match="arm 'mine' of .* another controller"):
        run_campaign(_cfg(["mine=user_ctrl_mod:ScaledLaw"], samples=1, t_end_s=0.3), out, progress=False)
    # a new arm over the same samples is added to the directory (the old arm's parts are kept)
    s = run_campaign(_cfg(["mine2=user_ctrl_mod:ScaledLaw"], samples=1, t_end_s=0.3), out, progress=False)
    assert s.computed == 1 and set(read_manifest(out)["arms"]) == {"mine", "mine2"}


def test_a_raising_user_controller_is_one_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    mod = tmp_path / "raising_ctrl_mod.py"
    mod.write_text("class Boom:\n    def __call__(self, t, a, r, act):\n        raise ZeroDivisionError('no')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(CampaignError, match="controller raising_ctrl_mod:Boom raised ZeroDivisionError"):
        run_campaign(_cfg(["raising_ctrl_mod:Boom"], samples=1, t_end_s=0.3), tmp_path / "o", progress=False)


def test_pairwise_statistics_by_hand() -> None:
    n = 10
    ok_a = np.array([1, 1, 1, 1, 0, 1, 1, 1, 1, 0], dtype=bool)
    ok_b = np.array([1, 0, 0, 1, 1, 1, 0, 1, 1, 0], dtype=bool)

    def tab(ok: np.ndarray, name: str) -> pa.Table:
        return pa.table({"sample": np.arange(n), "arm": [name] * n, "stable": ok,
                         "failure": np.where(ok, "none", "overturning")})

    p = compare(tab(ok_a, "a"), tab(ok_b, "b"), "a", "b")
    assert (p.mcnemar.b, p.mcnemar.c) == (3, 1) and p.only_a == [1, 2, 6] and p.only_b == [4]
    assert p.mcnemar.p_value == pytest.approx(0.625)  # 2 * P(Bin(4, 1/2) <= 1) = 2 * 5/16
    assert p.mcnemar.diff == pytest.approx(0.2)


def test_schema_1_directory_is_reported_not_resumed(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "run"
    run_campaign(_cfg(["paper", "none"], samples=2, t_end_s=0.3), out, progress=False)
    # make it look like a directory of the older campaign: no arm / fault columns, no digests
    t = pq.read_table(out / "results.parquet")
    old = t.drop_columns(["arm", "gnc_missed", "gnc_rejected", "gnc_exit", "gnc_status"])
    pq.write_table(old, out / "results.parquet")
    man = json.loads((out / "manifest.json").read_text())
    for k in ("schema", "arms", "parts", "results"):
        man.pop(k)
    (out / "manifest.json").write_text(json.dumps(man))
    from mars_lander_sim.campaign.table import read_results

    assert read_results(out).equals(t)  # read as arms paper / none, faults ok
    assert main(["campaign", "--out", str(out), "--report-only", "--samples", "2"]) == 0
    assert "### paper versus none" in (out / "report.md").read_text()
    capsys.readouterr()
    assert main(["campaign", "--out", str(out), "--samples", "2", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "older campaign (schema 1" in err and "--report-only" in err
