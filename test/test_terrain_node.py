"""Graph test: terrain_node in one process answers GetHeights/GetPatch called from another.

The pytest process never imports rclpy: the node and the client are both subprocesses.
"""
from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO
from mars_lander_terrain.generate import generate_terrain

CLIENT = r"""
import json, math, sys, time
import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from geometry_msgs.msg import Point
from mars_lander_msgs.msg import TerrainDescription
from mars_lander_msgs.srv import GetHeights, GetPatch

rclpy.init()
node = Node("terrain_test_client")
out = {}
qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
got = []
node.create_subscription(TerrainDescription, "/terrain/description", got.append, qos)
heights = node.create_client(GetHeights, "/terrain/get_heights")
patch = node.create_client(GetPatch, "/terrain/get_patch")
if not (heights.wait_for_service(timeout_sec=30.0) and patch.wait_for_service(timeout_sec=10.0)):
    print(json.dumps({"error": "services not available"})); sys.exit(1)

def call(client, req):
    fut = client.call_async(req)
    rclpy.spin_until_future_complete(node, fut, timeout_sec=15.0)
    return fut.result()

pts = json.loads(sys.argv[1])
r = call(heights, GetHeights.Request(points=[Point(x=a, y=b, z=0.0) for a, b in pts]))
out["ok"] = [r.success, r.message, list(r.heights), [[v.x, v.y, v.z] for v in r.normals]]
for name, bad in (("empty", []), ("nan", [(1.0, float("nan"))]), ("outside", [(1.0, 1.0), (-5.0, 3.0)])):
    r = call(heights, GetHeights.Request(points=[Point(x=a, y=b, z=0.0) for a, b in bad]))
    out[name] = [r.success, r.message]
req = GetPatch.Request(center=Point(x=10.0, y=8.0, z=0.0), size_x=1.0, size_y=0.5, resolution=0.25)
r = call(patch, req)
out["patch"] = [r.success, r.message, r.origin_x, r.origin_y, r.nx, r.ny, r.resolution, list(r.heights)]
r = call(patch, GetPatch.Request(center=Point(x=10.0, y=8.0, z=0.0), size_x=19.0, size_y=15.0, resolution=0.001))
out["patch_big"] = [r.success, r.message]
r = call(patch, GetPatch.Request(center=Point(x=10.0, y=8.0, z=0.0), size_x=-1.0, size_y=1.0, resolution=0.1))
out["patch_neg"] = [r.success, r.message]
t0 = time.monotonic()
while not got and time.monotonic() - t0 < 10.0:
    rclpy.spin_once(node, timeout_sec=0.2)
if got:
    d = got[0]
    out["desc"] = [d.preset, d.seed, d.length_x, d.length_y, len(d.crater_d), len(d.rock_d), d.header.frame_id]
print(json.dumps(out))
node.destroy_node()
rclpy.try_shutdown()
"""


def _stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


@pytest.mark.ros
@pytest.mark.timeout(120)
def test_terrain_service_answers_batch_query_from_another_process(ros_env: dict[str, str],
                                                                  tmp_path: Path) -> None:
    env = dict(ros_env, PYTHONPATH=str(REPO) + ":" + ros_env.get("PYTHONPATH", ""))
    params = ["seed:=3", "size_x:=20.0", "size_y:=16.0", "preset:=paper-lunar", "sampler:=exact",
              "slope_deg:=5.0", "slope_azimuth_deg:=30.0"]
    args = [sys.executable, "-m", "mars_lander_sim.ros.nodes.terrain_node", "--ros-args"]
    for p in params:
        args += ["-p", p]
    log = open(tmp_path / "terrain_node.log", "wb")  # noqa: SIM115 - closed with the process
    server = subprocess.Popen(args, env=env, stdout=log, stderr=subprocess.STDOUT, cwd=REPO)
    rng = np.random.default_rng(0)
    pts = np.column_stack((rng.uniform(0, 20, 50), rng.uniform(0, 16, 50)))
    try:
        res = subprocess.run([sys.executable, "-c", CLIENT, json.dumps(pts.tolist())], env=env,
                             capture_output=True, text=True, timeout=90, cwd=REPO)
    finally:
        _stop(server)
        log.close()
    assert res.returncode == 0, f"{res.stdout}\n{res.stderr}\n{(tmp_path / 'terrain_node.log').read_text()}"
    out = json.loads(res.stdout.strip().splitlines()[-1])
    t = generate_terrain("paper-lunar", 3, (20.0, 16.0), "exact", np.radians(5.0), np.radians(30.0))
    z, n = t.height_normal(pts[:, 0], pts[:, 1])
    ok, _msg, heights, normals = out["ok"]
    assert ok
    np.testing.assert_array_equal(heights, z)  # same seed, same terrain, in another process
    np.testing.assert_allclose(normals, n, rtol=0, atol=1e-15)
    assert out["empty"] == [False, "no points in the request"]
    assert out["nan"][0] is False and "not finite" in out["nan"][1]
    assert out["outside"][0] is False and "point 1" in out["outside"][1] and "outside the field" in out["outside"][1]
    p_ok, _m, ox, oy, nx, ny, resol, ph = out["patch"]
    assert p_ok and (nx, ny, resol) == (5, 3, 0.25) and (ox, oy) == (9.5, 7.75)
    gx, gy = np.meshgrid(ox + 0.25 * np.arange(nx), oy + 0.25 * np.arange(ny))
    np.testing.assert_allclose(ph, t.height(gx, gy).ravel(), atol=1e-12)
    assert out["patch_big"][0] is False and "too large" in out["patch_big"][1]
    assert out["patch_neg"][0] is False and "size_x > 0" in out["patch_neg"][1]
    assert out["desc"] == ["paper-lunar", 3, 20.0, 16.0, t.n_craters, t.n_rocks, "world"]
    assert server.returncode in (0, -signal.SIGINT)
