"""The dynamics node's start rule on the recorder's /recorder/ready (lockstep.recorder_missing).

terrain_node publishes its latched /terrain/description once, before the run. A matched
publisher on that topic proved nothing (the dynamics' own publisher on it matches too), and a
recorder may discover terrain_node only at its next discovery announcement, ~2-3 s after that
node started: after a short landing and the recorder's drain, so the bag lacked terrain_node's
description (fresh-clone CI, test_graph). The dynamics now waits until the recorder reports that
message received.
"""
from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from mars_lander_sim.core.landing_spec import LandingSpec
from mars_lander_sim.ros.graph import dynamics_params, executable, write_params
from mars_lander_sim.ros.lockstep import recorder_missing

PUBLISHED = ["/clock", "/lander/imu", "/lander/pose", "/lander/state", "/lander/phase",
             "/lander/observations", "/terrain/description"]
RECORDED = [*PUBLISHED, "/gnc/thrust_cmd"]
DESC = "/terrain/description"


def test_no_report_and_unmatched_topics_are_named() -> None:
    assert recorder_missing({}, PUBLISHED) == "no recorder seen"
    assert recorder_missing({"topics": [], "matched": []}, PUBLISHED) == "it records no topics"
    report = {"topics": RECORDED, "matched": PUBLISHED[:-2]}
    assert recorder_missing(report, PUBLISHED) == \
        "no publisher matched on ['/lander/observations', '/terrain/description']"
    assert recorder_missing({"topics": RECORDED, "matched": PUBLISHED}, PUBLISHED) == ""
    # only recorded topics are required
    assert recorder_missing({"topics": ["/clock"], "matched": ["/clock"]}, PUBLISHED, [DESC]) == ""


def test_terrain_node_description_must_be_received_not_only_matched() -> None:
    """The failing CI run's report: every topic matched (the description by the dynamics' own
    publisher), nothing received on it yet: not ready."""
    matched = {"topics": RECORDED, "matched": RECORDED}
    for received in (None, {}, {DESC: 0}, [DESC]):  # a recorder of before this rule has none
        report = dict(matched) if received is None else {**matched, "received": received}
        assert recorder_missing(report, PUBLISHED, [DESC]) == \
            "nothing received yet on the latched ['/terrain/description'] of the terrain node"
        assert recorder_missing(report, PUBLISHED) == ""  # a local terrain: nothing to wait for
    assert recorder_missing({**matched, "received": {DESC: 1}}, PUBLISHED, [DESC]) == ""
    both = recorder_missing({"topics": RECORDED, "matched": ["/clock"]}, ["/clock", "/lander/imu"], [DESC])
    assert both == ("no publisher matched on ['/lander/imu']; "
                    "nothing received yet on the latched ['/terrain/description'] of the terrain node")


#: a recorder that reports every topic matched and nothing received (the failing run's report)
FAKE_RECORDER = f"""
import json, rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("recorder")
qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
pub = node.create_publisher(String, "/recorder/ready", qos)
pub.publish(String(data=json.dumps({{"topics": {RECORDED!r}, "matched": {RECORDED!r}, "received": {{}}}})))
print("fake recorder ready", flush=True)
try:
    rclpy.spin(node)
except BaseException:
    pass
"""


@pytest.mark.ros
def test_dynamics_waits_for_the_terrain_description_in_the_recorder(
        tmp_path: Path, ros_env: dict[str, str], node_groups: dict[str, subprocess.Popen[bytes]]) -> None:
    """Real terrain_node and dynamics_node (terrain: service), a recorder whose report lacks the
    description: the dynamics does not start the landing and stops with one line."""
    spec = LandingSpec.resolve("near-tip", terrain="service", site=(25.0, 25.0), t_end=0.2)
    params = dynamics_params(spec, wait_for_recorder=True, wait_for_gnc=False, expect_commands=False,
                             discovery_timeout_s=10.0)

    procs = node_groups

    def start(name: str, cmd: list[str]) -> None:
        log = (tmp_path / f"{name}.log").open("wb")
        procs[name] = subprocess.Popen(cmd, env=ros_env, stdout=log, stderr=subprocess.STDOUT,
                                       stdin=subprocess.DEVNULL, start_new_session=True)

    start("recorder", [sys.executable, "-c", FAKE_RECORDER])
    start("terrain_node", [str(executable("terrain_node")), "--ros-args", "--params-file",
                           str(write_params(tmp_path / "t.yaml", {"seed": 3, "slope_deg": 20.0}))])
    # the dynamics' own wait for the description shares discovery_timeout_s: start it once the
    # terrain is built, so that under load only the recorder's report can make it stop
    deadline = time.monotonic() + 60.0
    while "terrain ready" not in (tmp_path / "terrain_node.log").read_text(errors="replace"):
        assert time.monotonic() < deadline and procs["terrain_node"].poll() is None, \
            (tmp_path / "terrain_node.log").read_text(errors="replace")[-1500:]
        time.sleep(0.1)
    start("dynamics_node", [str(executable("dynamics_node")), "--ros-args", "--params-file",
                            str(write_params(tmp_path / "d.yaml", params))])
    assert procs["dynamics_node"].wait(timeout=90) == 2, (tmp_path / "dynamics_node.log").read_text()[-1500:]
    text = (tmp_path / "dynamics_node.log").read_text()
    assert ("dynamics_node: error: recorder not ready within 10 s (/recorder/ready says: nothing received "
            "yet on the latched ['/terrain/description'] of the terrain node)") in text, text[-1500:]
    assert "run ended" not in text and "Traceback" not in text
