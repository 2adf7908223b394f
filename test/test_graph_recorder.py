"""recorder and player as separate processes: a bag replayed and re-recorded keeps its values."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mars_lander_sim import bagio, graphmsgs
from mars_lander_sim.graph import executable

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
