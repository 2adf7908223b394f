"""recorder and player as separate processes: a bag replayed and re-recorded keeps its values."""
from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from mars_lander_sim.ros import bagio, graphmsgs
from mars_lander_sim.ros.graph import executable

pytestmark = pytest.mark.ros


def _source_bag(path: Path, n: int = 40) -> None:
    with bagio.BagWriter(path) as w:
        for k in range(n):
            t_ns = 1_000_000_000 + k * 10_000_000
            w.write("/clock", t_ns, graphmsgs.clock_msg(t_ns))
            w.write("/lander/imu", t_ns, graphmsgs.imu_msg(
                t_ns, np.array([0.0, 0.0, np.sin(k / 80), np.cos(k / 80)]),
                np.array([0.1 * k, -0.2, 0.3]), np.array([0.0, 0.0, 3.72 + k])))
            w.write("/gnc/thrust_cmd", t_ns, graphmsgs.thrust_msg(t_ns, k, np.full(10, 0.5 * k)))
        w.write("/lander/phase", t_ns, graphmsgs.phase_msg(t_ns, 5, "at rest"))


def _run(name: str, params: list[str], env: dict[str, str]) -> subprocess.Popen[bytes]:
    cmd = [str(executable(name)), "--ros-args", *sum((["-p", p] for p in params), [])]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def _wait_for_line(proc: subprocess.Popen[bytes], text: str, timeout: float = 30.0) -> None:
    """Read the process output until a line containing ``text`` (the node is up)."""
    assert proc.stdout is not None
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline().decode(errors="replace")
        if text in line:
            return
        assert line or proc.poll() is None, f"process ended before printing {text!r}"
    raise AssertionError(f"no {text!r} line within {timeout} s")


def test_player_to_recorder_roundtrip(tmp_path: Path, ros_env: dict[str, str]) -> None:
    src, out = tmp_path / "src", tmp_path / "out"
    _source_bag(src)
    rec = _run("recorder", [f"bag:={out}", "stop_topic:=/lander/phase",
                            "topics:=[/clock,/lander/imu,/gnc/thrust_cmd,/lander/phase]"], ros_env)
    play = _run("player", [f"bag:={src}", "rate:=4.0", "start_offset:=0.1"], ros_env)
    try:
        assert play.wait(timeout=60) == 0, play.stdout.read().decode() if play.stdout else ""
        assert rec.wait(timeout=30) == 0, rec.stdout.read().decode() if rec.stdout else ""
    finally:
        for p in (rec, play):
            if p.poll() is None:
                p.kill()
                p.wait()
    got = bagio.read_messages(out)
    want = [m for m in bagio.read_messages(src) if m[1] >= 1_100_000_000 and m[0] != "/clock"]
    # the player generated /clock from the log times it replayed (one per distinct time)
    clocks = [t for topic, t, _ in got if topic == "/clock"]
    assert clocks == sorted({t for _, t, _ in want})
    got = [m for m in got if m[0] != "/clock"]
    key = lambda m: (m[1], m[0])  # noqa: E731
    assert [key(m) for m in sorted(got, key=key)] == [key(m) for m in sorted(want, key=key)]
    for (_, _, a), (_, _, b) in zip(sorted(got, key=key), sorted(want, key=key)):
        assert graphmsgs.to_plain(a) == graphmsgs.to_plain(b)


def test_player_drives_gnc_open_loop_from_a_recording(tmp_path: Path, ros_env: dict[str, str]) -> None:
    """Replay /lander/imu + /lander/phase (+ /clock) of an example bag into gnc_node: its
    commands equal, value for value, the ones recorded with the same law in that landing."""
    src = Path(__file__).resolve().parents[1] / "bags" / "near-tip"
    out = tmp_path / "out"
    gnc = subprocess.Popen([str(executable("gnc_node")), "--ros-args", "-p", "use_sim_time:=true"],
                           env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    rec = _run("recorder", [f"bag:={out}", "stop_topic:=''", "topics:=[/gnc/thrust_cmd]"], ros_env)
    _wait_for_line(gnc, "ready")
    _wait_for_line(rec, "publisher matched on /gnc/thrust_cmd")  # recorder and GNC matched
    play = _run("player", [f"bag:={src}", "rate:=3.0", "topics:=[/lander/phase,/lander/imu]",
                           "wait_for_topics:=[/gnc/thrust_cmd]", "settle_s:=1.5"], ros_env)
    try:
        assert play.wait(timeout=90) == 0, play.stdout.read().decode() if play.stdout else ""
        time.sleep(1.0)  # let the last answers arrive
    finally:
        for p in (rec, gnc, play):
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in (rec, gnc, play):
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    assert rec.returncode == 0  # SIGINT: the bag is closed cleanly
    want = {t: np.asarray(m.thrust) for _, t, m in bagio.BagReader(src).messages(["/gnc/thrust_cmd"])}
    got = {t: np.asarray(m.thrust) for _, t, m in bagio.BagReader(out).messages(["/gnc/thrust_cmd"])}
    logs = {n: p.stdout.read().decode(errors="replace")[-800:] for n, p in
            (("gnc", gnc), ("recorder", rec), ("player", play)) if p.stdout}
    assert sorted(got) == sorted(want), logs
    assert any(v.any() for v in want.values())  # the window opened: real thrusts compared
    # the example bag was recorded on another CPU (an Intel Xeon): the law's numpy / libm arithmetic
    # differs in the last bits across CPUs (4 ulp at 198 N on an AMD EPYC, session 12), so "value
    # for value" is to round-off: 1e-12 relative, far below any physical thrust difference
    for t in want:
        np.testing.assert_allclose(got[t], want[t], rtol=1e-12, atol=1e-9, err_msg=f"t={t} ns")


def test_recorder_closes_the_bag_on_sigterm(tmp_path: Path, ros_env: dict[str, str]) -> None:
    src, out = tmp_path / "src", tmp_path / "out"
    _source_bag(src, n=20)
    rec = _run("recorder", [f"bag:={out}", "stop_topic:=''"], ros_env)
    play = _run("player", [f"bag:={src}", "rate:=10.0"], ros_env)
    try:
        assert play.wait(timeout=60) == 0
        time.sleep(0.5)
        rec.send_signal(signal.SIGTERM)
        assert rec.wait(timeout=20) == 0
    finally:
        for p in (rec, play):
            if p.poll() is None:
                p.kill()
                p.wait()
    with bagio.BagReader(out) as reader:  # footer and metadata.yaml written: it opens
        assert reader.counts["/lander/imu"] == 20 and reader.counts["/lander/phase"] == 1
