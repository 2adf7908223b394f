"""The campaign with a GNC that is a ROS 2 node (`--gnc EXE`, arm `ros:EXE`), through the
lockstep graph: the paper's law as a node (gnc_node) gives every sample's numbers of the
in-process `paper` arm exactly, two graphs run in parallel on their own domain ids, a faulty
node (silent, NaN thrusts, crashing) is recorded as such per sample and never stalls the run,
and a graph campaign resumes like the in-process one. Real processes: marker `ros`."""
from __future__ import annotations

import json
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

from mars_lander_sim.campaign.config import config_dir, load_campaign_config
from mars_lander_sim.campaign.runner import run_campaign
from mars_lander_sim.campaign.table import OUTPUT_FIELDS, part_files

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]
BROKEN = REPO / "test" / "broken_gnc_node.py"
#: Short landings: the impact and the start of the thruster window (the GNC acts) are inside.
T_END = 1.0


def _rows(out: Path, arm: str) -> list[dict]:
    t = pq.read_table(out / "results.parquet").to_pylist()
    return sorted((r for r in t if r["arm"] == arm), key=lambda r: r["sample"])


def test_gnc_node_arm_equals_the_in_process_paper_arm(tmp_path: Path, ros_env: dict[str, str]) -> None:
    cfg = load_campaign_config(None, samples=2, t_end_s=T_END, batch_size=2, workers=2,
                               arms=["paper", "ros:gnc_node", "none"])
    out = tmp_path / "run"
    t0 = time.monotonic()
    summary = run_campaign(cfg, out, progress=False)
    wall = time.monotonic() - t0
    assert summary.table is not None and summary.arms == ("paper", "gnc_node", "none")
    paper, node, none = _rows(out, "paper"), _rows(out, "gnc_node"), _rows(out, "none")
    assert [r["sample"] for r in node] == [0, 1]
    for p, g in zip(paper, node):
        for f in OUTPUT_FIELDS:
            assert g[f] == p[f], (p["sample"], f, g[f], p[f])  # bit for bit
        assert (g["stable"], g["failure"]) == (p["stable"], p["failure"])
        assert (g["gnc_status"], g["gnc_missed"], g["gnc_rejected"], g["gnc_exit"]) == ("ok", 0, 0, -1)
    # the GNC acted: the law changed sample 0 against no thrusters
    assert paper[0]["l_min_m"] != none[0]["l_min_m"]
    # one part per graph landing, each graph's logs kept
    assert len([p for p in part_files(out) if p.name.startswith("gnc_node-")]) == 2
    assert (out / "graph" / "gnc_node" / "000001" / "log" / "dynamics_node.log").is_file()
    man = json.loads((out / "manifest.json").read_text())
    fp = man["arms"]["gnc_node"]
    assert fp["kind"] == "ros" and len(fp["executable_sha256"]) == 64
    print(f"2 graph + 4 in-process landings, workers 2: {wall:.1f} s wall")


def _faulty_config(tmp: Path) -> Path:
    data = yaml.safe_load((config_dir() / "campaign.yaml").read_text())
    exe = f"ros:{BROKEN}"
    # 1 s, not less: a NaN-answering node on a loaded 2-core machine must not miss a period (it
    # did once at 0.3 s in CI); the silent arm still costs only gnc_lost_after x 1 s per landing
    data.update(samples=2, t_end_s=0.6, batch_size=2, workers=2, gnc_timeout_s=1.0,
                dispersions_file=str(config_dir() / "dispersions.yaml"),
                arms=[{"name": "silent", "controller": exe, "params": {"mode": "silent", "fault_at_s": 0.0}},
                      {"name": "nan", "controller": exe, "params": {"mode": "nan", "fault_at_s": 0.0}},
                      {"name": "crash", "controller": exe, "params": {"mode": "crash", "fault_at_s": 0.2}},
                      "none"])
    path = tmp / "faulty.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_faulty_gnc_nodes_are_recorded_per_sample_and_never_stall(tmp_path: Path,
                                                                  ros_env: dict[str, str]) -> None:
    cfg = load_campaign_config(_faulty_config(tmp_path))
    out = tmp_path / "faulty"
    t0 = time.monotonic()
    summary = run_campaign(cfg, out, progress=False)
    wall = time.monotonic() - t0
    assert summary.table is not None and summary.table.num_rows == 8
    none = _rows(out, "none")
    periods = round(0.6 / 0.01) + 1  # control periods of a 0.6 s landing (100 Hz), with t = 0
    for r in _rows(out, "silent"):
        assert r["gnc_status"] == "silent" and r["gnc_missed"] >= periods - 1 and r["gnc_rejected"] == 0
        # no command at all: the dynamics applied zero thrust, the landing is the unpowered one
        assert r["l_min_m"] == pytest.approx(none[r["sample"]]["l_min_m"], abs=1e-9)
    for r in _rows(out, "nan"):
        assert r["gnc_status"] == "rejected" and r["gnc_rejected"] >= periods - 1 and r["gnc_missed"] == 0
        assert r["l_min_m"] == pytest.approx(none[r["sample"]]["l_min_m"], abs=1e-9)
    for r in _rows(out, "crash"):
        assert "crashed" in r["gnc_status"] and r["gnc_exit"] == 3 and r["gnc_missed"] > 0
    # five misses of 1 s and then no more waiting (gnc_lost_after): bounded, never stalled
    assert wall < 300, wall
    from mars_lander_sim.campaign.report import write_report

    text = write_report(out, cfg, summary.table).read_text()
    faults = text.split("## GNC faults")[1].split("## ")[0]
    assert "| silent | 2 of 2 |" in faults and "| nan | 2 of 2 |" in faults and "| none | 0 of 2 |" in faults


def test_graph_campaign_resumes_without_recomputing(tmp_path: Path, ros_env: dict[str, str]) -> None:
    base = dict(samples=1, t_end_s=0.3, batch_size=1, workers=1, arms=["ros:gnc_node"])
    out = tmp_path / "resume"
    first = run_campaign(load_campaign_config(None, **base), out, progress=False)
    assert first.computed == 1
    before = pq.read_table(out / "results.parquet")
    more = run_campaign(load_campaign_config(None, **{**base, "samples": 2}), out, progress=False)
    assert (more.computed, more.reused) == (1, 1)
    after = pq.read_table(out / "results.parquet")
    assert after.slice(0, 1).equals(before)


def test_gnc_node_arm_runs_the_campaigns_model_extensions(tmp_path: Path, ros_env: dict[str, str]) -> None:
    """A campaign with model extensions: the graph's dynamics_node loads the same file, so the
    ros: arm gives the in-process paper arm's numbers with the term acting in both."""
    from mars_lander_sim.core.extensions.extfile import extension_entry, write_extensions
    from mars_lander_sim.diagnose.candidates import candidate_library

    ext = write_extensions(tmp_path / "model_extensions.yaml",
                           [extension_entry(candidate_library()["strut_friction"], {"F_c": 400.0, "c_v": 0.0})])
    kw = dict(samples=1, t_end_s=T_END, batch_size=1, workers=1)
    plain = tmp_path / "plain"
    run_campaign(load_campaign_config(None, arms=["paper"], **kw), plain, progress=False)
    out = tmp_path / "ext"
    summary = run_campaign(load_campaign_config(None, arms=["paper", "ros:gnc_node"], extensions=str(ext), **kw),
                           out, progress=False)
    assert summary.arms == ("paper", "gnc_node")
    (p,), (g,), (q,) = _rows(out, "paper"), _rows(out, "gnc_node"), _rows(plain, "paper")
    assert p["d_s_max_m"] != pytest.approx(q["d_s_max_m"], rel=1e-3)  # the term acts
    for f in OUTPUT_FIELDS:
        assert g[f] == pytest.approx(p[f], rel=1e-9, abs=1e-12), f
    assert g["gnc_status"] == "ok"
