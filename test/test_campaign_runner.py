"""Campaign runner with the real physics: determinism across workers and batch sizes, resume
after a kill, Ctrl-C, the Dask path, config refusal and the report (small sample counts,
short landings)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

from mars_lander_sim.campaign.config import config_dir, load_campaign_config
from mars_lander_sim.campaign.runner import run_campaign
from mars_lander_sim.campaign.table import part_files
from mars_lander_sim.common.errors import CampaignError

REPO = Path(__file__).resolve().parents[1]
SAMPLES = 6
#: Short landings keep the suite quick; the impact and the thrusters' first second are inside.
T_END = 1.0


def _config(tmp: Path, **fields: object) -> Path:
    data = yaml.safe_load((config_dir() / "campaign.yaml").read_text())
    data.update({"samples": SAMPLES, "t_end_s": T_END, "batch_size": SAMPLES, "workers": 1,
                 "dispersions_file": str(config_dir() / "dispersions.yaml"), **fields})
    path = tmp / "campaign.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """An uninterrupted in-process run: (its config file, its run directory)."""
    tmp = tmp_path_factory.mktemp("ref")
    cfg_path = _config(tmp)
    out = tmp / "run"
    summary = run_campaign(load_campaign_config(cfg_path), out, progress=False)
    assert not summary.interrupted and summary.computed == 2 * SAMPLES
    return cfg_path, out


def _table(out: Path):
    return pq.read_table(out / "results.parquet")


def test_reference_table_content(reference: tuple[Path, Path]) -> None:
    _cfg, out = reference
    t = _table(out)
    assert t.num_rows == 2 * SAMPLES
    assert t.column("thrusters_on").to_pylist() == [True] * SAMPLES + [False] * SAMPLES
    assert t.column("sample").to_pylist() == list(range(SAMPLES)) * 2
    # the paired twin: same site and conditions, thrusters off
    on, off = t.slice(0, SAMPLES), t.slice(SAMPLES)
    for col in ("site_x_m", "site_y_m", "v_x", "v_h", "theta_z_deg", "spawn_key"):
        assert on.column(col).equals(off.column(col))
    failures = set(t.column("failure").to_pylist())
    assert failures <= {"none", "overturning", "nozzle_clearance", "buffer_rod",
                        "strut_stroke", "acceleration", "attitude", "diverged"}


def test_two_spawn_workers_and_other_batches_give_identical_table(
        reference: tuple[Path, Path], tmp_path: Path) -> None:
    cfg_path, out = reference
    cfg = load_campaign_config(cfg_path, workers=2, batch_size=2)
    summary = run_campaign(cfg, tmp_path / "w2", progress=False)
    assert summary.computed == 2 * SAMPLES
    assert len(part_files(tmp_path / "w2")) == 2 * SAMPLES // 2
    assert _table(tmp_path / "w2").equals(_table(out))


def _cli(cfg_path: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "mars_lander_sim.cli.main", "campaign", "--config",
            str(cfg_path), "--out", str(out), "--no-progress", "--no-report", *extra]


#: The CLI as a terminal user runs it: SIGINT raises KeyboardInterrupt even when this test
#: runs under a harness that started it with SIGINT ignored (a shell's background job).
_INTERACTIVE = ("import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
                "from mars_lander_sim.cli.main import main; sys.exit(main(sys.argv[1:]))")


def _wait_parts(out: Path, n: int, proc: subprocess.Popen, timeout: float = 90.0) -> None:
    t0 = time.monotonic()
    while len(part_files(out)) < n:
        assert proc.poll() is None, "campaign ended before it could be interrupted"
        assert time.monotonic() - t0 < timeout, "no part files appeared"
        time.sleep(0.05)


def test_ctrl_c_then_kill_then_resume_equals_uninterrupted(reference: tuple[Path, Path],
                                                           tmp_path: Path) -> None:
    cfg_path, ref_out = reference
    out = tmp_path / "killed"
    # batches of one landing: enough parts that both interruptions land mid-run on a fast machine
    args = _cli(cfg_path, out, "--batch-size", "1", "--workers", "2")
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    # Ctrl-C: exits 130 with a one-line message, finished batches kept
    interactive = [sys.executable, "-c", _INTERACTIVE, *args[3:]]
    proc = subprocess.Popen(interactive, env=env, stderr=subprocess.PIPE, text=True, cwd=REPO)
    _wait_parts(out, 2, proc)
    proc.send_signal(signal.SIGINT)
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert "interrupted" in err and "run the same command again to resume" in err
    kept = len(part_files(out))
    assert 2 <= kept <= 2 * SAMPLES - 2
    # SIGKILL of the whole process group, no chance to clean up
    proc = subprocess.Popen(args, env=env, stderr=subprocess.DEVNULL, cwd=REPO,
                            start_new_session=True)
    _wait_parts(out, kept + 1, proc)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    assert not (out / "results.parquet").exists()
    # the same command again completes, computing only what is missing
    done = subprocess.run(args, env=env, capture_output=True, text=True, cwd=REPO, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "resumed" in done.stdout
    reused = int(done.stdout.split(" resumed")[0].rsplit(" ", 1)[-1])
    assert reused >= kept + 1
    assert _table(out).equals(_table(ref_out))
    assert not list((out / "parts").glob(".*.tmp"))


def test_batch_of_one_equals_in_batch(reference: tuple[Path, Path], tmp_path: Path) -> None:
    cfg_path, out = reference
    run_campaign(load_campaign_config(cfg_path, batch_size=1), tmp_path / "b1", progress=False)
    assert _table(tmp_path / "b1").equals(_table(out))


def test_resume_refuses_another_config(reference: tuple[Path, Path], tmp_path: Path) -> None:
    cfg_path, out = reference
    other = load_campaign_config(cfg_path, seed=12345)
    with pytest.raises(CampaignError, match="different config or physics code"):
        run_campaign(other, out, progress=False)


def test_completed_run_resumes_to_the_same_table(reference: tuple[Path, Path]) -> None:
    cfg_path, out = reference
    before = _table(out)
    summary = run_campaign(load_campaign_config(cfg_path), out, progress=False)
    assert summary.computed == 0 and summary.reused == 2 * SAMPLES
    assert _table(out).equals(before)


def test_dask_local_cluster_gives_identical_table(reference: tuple[Path, Path],
                                                  tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    cfg_path, out = reference
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        cfg = load_campaign_config(cfg_path, batch_size=4)
        summary = run_campaign(cfg, tmp_path / "dask", scheduler=cluster.scheduler_address,
                               progress=False)
    assert summary.computed == 2 * SAMPLES
    assert _table(tmp_path / "dask").equals(_table(out))


def test_unreachable_scheduler_is_one_line(reference: tuple[Path, Path], tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("distributed")
    import mars_lander_sim.campaign.runner as runner

    monkeypatch.setattr(runner, "DASK_CONNECT_TIMEOUT_S", 1.0)
    cfg_path, _out = reference
    with pytest.raises(CampaignError, match="cannot reach the Dask scheduler"):
        run_campaign(load_campaign_config(cfg_path), tmp_path / "x",
                     scheduler="tcp://127.0.0.1:9", progress=False)


def test_report_from_the_reference_run(reference: tuple[Path, Path]) -> None:
    from mars_lander_sim.campaign.report import write_report

    cfg_path, out = reference
    path = write_report(out, load_campaign_config(cfg_path), _table(out))
    text = path.read_text()
    for heading in ("## Arms", "## Table 6", "## Pairwise comparison", "### paper versus none",
                    "## GNC faults", "## Medians", "## Fig. 14", "## Fig. 15", "## Fig. 16",
                    "## Fig. 17", "## Failures explained by place", "## Worst samples"):
        assert heading in text
    assert "mars-lander land --campaign" in text and "mars-lander campaign --out" in text
    for png in ("fig10_terrain.png", "fig14_histograms.png", "fig15_sites.png",
                "fig16_boxes.png", "fig17_unstable.png", "fig_place.png", "fig_pairs.png"):
        assert (out / png).stat().st_size > 10_000
