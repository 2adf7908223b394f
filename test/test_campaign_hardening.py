"""Campaign faults (issue 11): a killed worker is retried and the table is identical, digests of
the parts and of results.parquet refuse tampered files by name, bad --out directories and
corrupt run directories are one line and exit 2 with nothing changed, runs.jsonl logs every
invocation (interrupted and failed too)."""
from __future__ import annotations

import json
import multiprocessing
import os
import signal
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

import mars_lander_sim.campaign.runner as runner
from mars_lander_sim.campaign.config import load_campaign_config
from mars_lander_sim.campaign.runner import WorkersLost, run_campaign
from mars_lander_sim.campaign.table import part_files
from mars_lander_sim.cli.main import main
from mars_lander_sim.common.errors import CampaignError

SAMPLES = 4
T_END = 0.5


def _cfg(**kw: object):
    return load_campaign_config(None, **{"samples": SAMPLES, "t_end_s": T_END, "batch_size": 1,
                                         "workers": 1, **kw})


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("href") / "run"
    summary = run_campaign(_cfg(), out, progress=False)
    assert summary.computed == 2 * SAMPLES
    return out


def _runs(out: Path) -> list[dict]:
    return [json.loads(x) for x in (out / "runs.jsonl").read_text().splitlines()]


def _snapshot(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}


def test_killed_worker_is_retried_and_the_table_is_identical(reference: Path, tmp_path: Path) -> None:
    killed: list[int] = []

    def kill_one(_path: Path) -> None:
        if not killed:  # after the first finished batch, SIGKILL a busy worker process
            procs = multiprocessing.active_children()
            assert procs, "no worker processes to kill"
            killed.append(procs[0].pid)
            os.kill(procs[0].pid, signal.SIGKILL)

    out = tmp_path / "killed"
    summary = run_campaign(_cfg(workers=2), out, progress=False, on_part=kill_one)
    assert killed and summary.restarts >= 1 and not summary.interrupted
    assert summary.table.equals(pq.read_table(reference / "results.parquet"))
    assert pq.read_table(out / "results.parquet").equals(pq.read_table(reference / "results.parquet"))
    log = _runs(out)[-1]
    assert log["status"] == "complete" and log["worker_restarts"] >= 1 and log["lost_batches"]


def test_a_batch_that_keeps_losing_its_worker_stops_with_one_line(tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(runner, "MAX_RETRIES", 0)

    def kill_all(_path: Path) -> None:
        for proc in multiprocessing.active_children():
            os.kill(proc.pid, signal.SIGKILL)

    out = tmp_path / "lost"
    with pytest.raises(WorkersLost, match="lost its worker process 1 times.*run the same command again"):
        run_campaign(_cfg(workers=2), out, progress=False, on_part=kill_all)
    kept = len(part_files(out))
    assert kept >= 1  # what was done is kept
    log = _runs(out)[-1]
    assert log["status"].startswith("failed: WorkersLost") and log["computed"] == kept


def test_interrupted_and_failed_invocations_are_logged(tmp_path: Path) -> None:
    def interrupt(_path: Path) -> None:
        raise KeyboardInterrupt

    out = tmp_path / "i"
    summary = run_campaign(_cfg(), out, progress=False, on_part=interrupt)
    assert summary.interrupted and summary.computed == 1
    assert _runs(out)[-1]["status"] == "interrupted" and _runs(out)[-1]["computed"] == 1

    def fail(_path: Path) -> None:
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError):
        run_campaign(_cfg(), out, progress=False, on_part=fail)
    assert _runs(out)[-1]["status"] == "failed: RuntimeError: disk on fire"
    assert len(_runs(out)) == 2


def _yaml(tmp: Path, **fields: object) -> Path:
    """The campaign config of `_cfg()` (with `fields`) as a file, for the CLI."""
    import yaml

    from mars_lander_sim.campaign.config import config_dir

    data = yaml.safe_load((config_dir() / "campaign.yaml").read_text())
    data.update(samples=SAMPLES, t_end_s=T_END, batch_size=1, workers=1,
                dispersions_file=str(config_dir() / "dispersions.yaml"))
    data.update(fields)
    path = tmp / "campaign.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _copy(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst)
    return dst


def test_tampered_part_is_refused_by_name_on_resume_and_report(tmp_path: Path,
                                                               capsys: pytest.CaptureFixture) -> None:
    from mars_lander_sim.campaign.table import consolidate, done_samples

    cfg_file = _yaml(tmp_path, samples=2, t_end_s=0.3)
    out = tmp_path / "t"
    assert main(["campaign", "--config", str(cfg_file), "--out", str(out), "--no-progress",
                 "--no-report"]) == 0
    capsys.readouterr()
    victim = part_files(out)[2]
    data = bytearray(victim.read_bytes())
    data[len(data) // 2] ^= 0xFF
    victim.write_bytes(bytes(data))
    (out / "results.parquet").unlink()
    before = _snapshot(out)
    # resume (the same command) and the consolidation for a report both verify every part
    _one_line_exit_2(capsys, ["campaign", "--config", str(cfg_file), "--out", str(out),
                              "--no-progress"], f"{victim.name} does not match its sha256")
    assert _snapshot(out) == before  # refused before anything was written
    with pytest.raises(CampaignError, match=f"part file .*{victim.name} does not match its sha256"):
        done_samples(out)
    with pytest.raises(CampaignError, match=f"{victim.name} does not match its sha256"):
        consolidate(out, 2, ("paper", "none"))
    # a part that is not listed in the manifest is refused by name as well
    victim.unlink()
    stranger = out / "parts" / "paper-000099-00001-deadbeef.parquet"
    stranger.write_bytes(part_files(out)[0].read_bytes())
    with pytest.raises(CampaignError, match=f"{stranger.name} is not listed"):
        done_samples(out)


def _one_line_exit_2(capsys: pytest.CaptureFixture, argv: list[str], match: str) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0], err
    assert "Traceback" not in err[0]


def test_report_only_on_corrupt_results_or_manifest(reference: Path, tmp_path: Path,
                                                   capsys: pytest.CaptureFixture) -> None:
    out = _copy(reference, tmp_path / "r")
    res = out / "results.parquet"
    res.write_bytes(res.read_bytes()[:-40] + b"\0" * 40)
    before = _snapshot(out)
    _one_line_exit_2(capsys, ["campaign", "--out", str(out), "--report-only"],
                     "does not match its sha256")
    assert _snapshot(out) == before
    # garbage that no manifest lists (a schema-1 run has no digest): unreadable, one line
    man = json.loads((out / "manifest.json").read_text())
    man.pop("results")
    (out / "manifest.json").write_text(json.dumps(man))
    res.write_bytes(b"PAR1 this is not parquet PAR1")
    before = _snapshot(out)
    _one_line_exit_2(capsys, ["campaign", "--out", str(out), "--report-only"],
                     "is not a readable Parquet file")
    assert _snapshot(out) == before
    out2 = _copy(reference, tmp_path / "m")
    (out2 / "manifest.json").write_bytes(b"\xff\xfe\x00garbage")
    before = _snapshot(out2)
    _one_line_exit_2(capsys, ["campaign", "--out", str(out2), "--report-only"], "manifest.json is corrupt")
    _one_line_exit_2(capsys, ["campaign", "--out", str(out2), "--samples", "2", "--no-progress"],
                     "manifest.json is corrupt")
    assert _snapshot(out2) == before


def test_out_at_a_file_or_unwritable(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    f = tmp_path / "a_file"
    f.write_text("keep me")
    _one_line_exit_2(capsys, ["campaign", "--out", str(f), "--samples", "1", "--no-progress"],
                     "is a file, not a directory")
    _one_line_exit_2(capsys, ["campaign", "--out", str(f), "--report-only"], "is a file")
    assert f.read_text() == "keep me"
    if sys.platform.startswith("linux") and Path("/sys/kernel").is_dir():  # read-only even for root
        _one_line_exit_2(capsys, ["campaign", "--out", "/sys/kernel", "--samples", "1",
                                  "--no-progress"], "cannot write to --out /sys/kernel")
        _one_line_exit_2(capsys, ["campaign", "--out", "/sys/mars-lander-x/run", "--samples", "1",
                                  "--no-progress"], "cannot write to --out")
    if os.geteuid() != 0:  # a plain read-only directory (root ignores the mode bits)
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        try:
            _one_line_exit_2(capsys, ["campaign", "--out", str(ro / "run"), "--samples", "1",
                                      "--no-progress"], "cannot write to --out")
        finally:
            ro.chmod(0o700)
