"""The node graph: every node a separate process on an isolated domain, recorded, evaluated.

1. graph run == in-process run of the same landing (same conditions, same GNC law): the six
   observations agree to 1e-9 relative (lockstep makes the graph deterministic), and
   `mars-lander evaluate` of the bag gives the in-process verdict;
2. the GNC process is killed mid-landing: the dynamics applies its timeout policy (zero
   thrust, then no more waiting), the run still ends, and the bag opens.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from mars_lander_sim.core.landing_spec import LandingSpec
from mars_lander_sim.core.obs_schema import si_values
from mars_lander_sim.ros import bag_eval, bagio
from mars_lander_sim.ros.graph import Graph, dynamics_params, landing_nodes
from mars_lander_sim.ros.lockstep import EXIT_ABORTED, EXIT_MISSED

pytestmark = pytest.mark.ros

CASE, T_END = "near-tip", 2.5  # the thruster window (0.21 s .. 2.21 s) lies inside the run
SIX = ("l_min", "h_min", "alpha_e_max", "d_s_max", "a_max", "psi")


def _in_process(case: str, t_end: float) -> dict:
    from mars_lander_sim.core.criteria import observations
    from mars_lander_sim.core.simulate import simulate

    lg = LandingSpec.resolve(case, t_end=t_end)
    traj = simulate(lg.cfg, lg.conditions, lg.surface, np.array([lg.site]),
                    thrusters_on=lg.thrusters_on, t_end=lg.t_end)
    return observations(traj, lg.surface, lg.cfg).as_records()[0]


def _cli(*argv: str, env: dict[str, str], timeout: float) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "mars_lander_sim.cli.main", *argv]
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)


def _assert_same(got: dict, want: dict) -> None:
    for key in SIX:
        assert got[key] == pytest.approx(want[key], rel=1e-9, abs=1e-12), key
    assert (got["stable"], got["failure"]) == (want["stable"], want["failure"])


def test_graph_run_equals_in_process_and_bag_evaluates(tmp_path: Path, ros_env: dict[str, str]) -> None:
    want = _in_process(CASE, T_END)
    rec = tmp_path / "run"
    res = _cli("graph", "--case", CASE, "--t-end", str(T_END), "--record", str(rec), "--json",
               env=ros_env, timeout=150)
    assert res.returncode == 0, res.stderr[-2000:]
    out = json.loads(res.stdout)
    assert set(out["returncodes"]) == {"recorder", "gnc", "dynamics_node"}
    assert all(code is not None for code in out["returncodes"].values())  # all processes ended
    _assert_same(si_values(out["observations"]), want)
    # offline evaluation of the bag, and what the dynamics node itself published
    ev = _cli("evaluate", str(rec / "bag"), "--json", env=ros_env, timeout=60)
    assert ev.returncode == 0, ev.stderr
    evj = json.loads(ev.stdout)
    _assert_same(si_values({**evj["observations"], "stable": evj["stable"], "failure": evj["failure"]}), want)
    _assert_same(bag_eval.load_recorded_observations(rec / "bag"), want)
    with bagio.BagReader(rec / "bag") as reader:
        counts = reader.counts
    n_ctrl = round(T_END / 0.01)
    assert counts["/lander/imu"] == counts["/gnc/thrust_cmd"] == counts["/clock"] == n_ctrl
    assert counts["/lander/state"] == round(T_END / 0.001) + 1  # every output instant
    (mcap_file,) = (rec / "bag").glob("*.mcap")
    with mcap_file.open("rb") as fh:  # and the mcap library reads it
        assert sum(1 for _ in make_reader(fh).iter_messages()) == sum(counts.values())
    log = (rec / "log" / "dynamics_node.log").read_text()
    assert "0 missed commands, 0 rejected commands" in log
    assert out["exit_code"] == 0 and out["problems"] == [] and out["status"]["periods"] == n_ctrl
    # the dynamics node built the very landing the CLI resolved (one resolution)
    assert LandingSpec.from_params(out["status"]["spec"]) == LandingSpec.resolve(CASE, t_end=T_END)


@pytest.mark.parametrize("policy", ["zero", "hold"])
def test_gnc_killed_mid_landing(policy: str, tmp_path: Path, ros_env: dict[str, str]) -> None:
    # a 14 deg slope: the thrusters fire, and without them the lander still stands (L_min 209 mm
    # with thrusters off, 443 mm on), so the run goes to its end whatever the policy does
    lg = LandingSpec.resolve(CASE, {"alpha_s_deg": 14.0}, t_end=T_END)
    dyn = dynamics_params(lg, timeout_policy=policy, gnc_timeout_s=0.5, gnc_lost_after=3)
    graph = Graph(landing_nodes(dyn, bag=tmp_path / "bag"), tmp_path / "log", timeout_s=120)
    graph.start()
    try:
        deadline = time.monotonic() + 60
        log = graph.log_path("dynamics_node")
        while "t=0.50 s" not in log.read_text(errors="replace"):  # inside the thruster window
            assert time.monotonic() < deadline, "landing did not start"
            assert graph.procs["dynamics_node"].poll() is None, log.read_text()
            time.sleep(0.05)
        os.killpg(graph.procs["gnc"].pid, signal.SIGKILL)
        graph.wait()
    finally:
        graph.stop()
    text = log.read_text()
    assert graph.procs["dynamics_node"].returncode == EXIT_MISSED, text[-2000:]
    assert "GNC lost after 3 misses" in text and f"policy '{policy}'" in text
    assert f"run ended at t={T_END:.3f} s (complete)" in text
    with bagio.BagReader(tmp_path / "bag") as reader:  # the bag was closed and opens
        counts = reader.counts
    assert counts["/lander/state"] == round(T_END / 0.001) + 1
    assert 0 < counts["/gnc/thrust_cmd"] < counts["/lander/imu"]
    # what the lander applied after the last command, inside the window (ends ~2.21 s)
    cmds = bagio.read_messages(tmp_path / "bag", ["/gnc/thrust_cmd"])
    t_last, last = cmds[-1][1], np.asarray(cmds[-1][2].thrust)
    after = [np.asarray(m.applied_thrust) for t, m in bagio.load_states(tmp_path / "bag")
             if t_last + 20_000_000 < t < 2_100_000_000]
    assert after and last.any()
    want = last if policy == "hold" else np.zeros(10)
    assert all(np.array_equal(a, want) for a in after)
    obs = bag_eval.evaluate_bag(tmp_path / "bag")
    assert obs.as_records()[0]["l_min"] == pytest.approx(
        bag_eval.load_recorded_observations(tmp_path / "bag")["l_min"], rel=1e-12)
    assert all(p.poll() is not None for p in graph.procs.values())


def test_generated_terrain_through_terrain_node_services(tmp_path: Path, ros_env: dict[str, str]) -> None:
    """terrain_node serves patches (GetPatch); the bag's evaluation matches the run's own."""
    rec = tmp_path / "run"
    res = _cli("graph", "--case", CASE, "--t-end", "1.0", "--terrain", "generated",
               "--terrain-seed", "3", "--record", str(rec), "--json", env=ros_env, timeout=150)
    assert res.returncode == 0, res.stderr[-2000:]
    out = json.loads(res.stdout)
    assert set(out["returncodes"]) == {"terrain_node", "recorder", "gnc", "dynamics_node"}
    run_own = bag_eval.load_recorded_observations(rec / "bag")  # on the fetched grid patches
    offline = si_values(out["observations"])  # on the analytic terrain rebuilt from the description
    for key in ("l_min", "alpha_e_max", "d_s_max", "a_max"):  # the trajectory itself
        assert offline[key] == pytest.approx(run_own[key], rel=1e-12), key
    # the terrain queries of the criteria: bilinear patches in the run, analytic offline
    assert offline["h_min"] == pytest.approx(run_own["h_min"], abs=1e-3)
    assert offline["psi"] == pytest.approx(run_own["psi"], abs=1e-4)
    with bagio.BagReader(rec / "bag") as reader:
        desc = [m for _, _, m in reader.messages(["/terrain/description"])]
    # terrain_node's (latched, stamped t = 0) and the dynamics' own copy, which evaluate uses
    assert [d.source.startswith("dynamics_node:service(") for d in desc] in ([False, True], [True, False])
    assert len(desc[0].crater_d) > 100 and list(desc[0].crater_d) == list(desc[1].crater_d)
    assert all(d.header.stamp.sec == 0 and d.header.stamp.nanosec == 0 for d in desc)


def test_silent_controller_with_abort_policy_ends_the_run(tmp_path: Path, ros_env: dict[str, str]) -> None:
    """No GNC at all and timeout_policy abort: one clear log line, an ABORTED event, the
    observations of the partial landing, and a bag that opens."""
    lg = LandingSpec.resolve(CASE, t_end=T_END)
    dyn = dynamics_params(lg, timeout_policy="abort", gnc_timeout_s=0.3, expect_commands=True)
    graph = Graph(landing_nodes(dyn, gnc=None, bag=tmp_path / "bag"), tmp_path / "log", timeout_s=90)
    result = graph.run()
    assert result.returncodes == {"recorder": 0, "dynamics_node": EXIT_ABORTED}
    text = graph.log_path("dynamics_node").read_text()
    assert "t=0.000 s: no command within 0.3 s; policy 'abort'" in text
    phases = [m for _, _, m in bagio.read_messages(tmp_path / "bag", ["/lander/phase"])]
    assert phases[-1].event == 6 and "aborted at t=0.000 s" in phases[-1].description
    assert bag_eval.load_recorded_observations(tmp_path / "bag")["stable"] in (True, False)
    assert bagio.BagReader(tmp_path / "bag").counts["/lander/state"] == 1


def test_graph_reruns_a_campaign_sample_by_index(tmp_path: Path, ros_env: dict[str, str]) -> None:
    """`graph --campaign DIR --sample K`: the sample's conditions, site and t_end, the campaign
    field served by terrain_node; the outcome agrees with the campaign's in-process record (the
    graph's pads see bilinear grid patches, the campaign the analytic field: close, not equal)."""
    camp = tmp_path / "camp"
    res = _cli("campaign", "--samples", "1", "--workers", "1", "--no-paired", "--no-report", "--no-progress",
               "--out", str(camp), env=ros_env, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    from mars_lander_sim.campaign.replay import sample_landing
    want = sample_landing(camp, 0)["recorded"]
    rec = tmp_path / "run"
    res = _cli("graph", "--campaign", str(camp), "--sample", "0", "--t-end", "1.5", "--record", str(rec),
               "--json", env=ros_env, timeout=200)
    assert res.returncode == 0, res.stderr[-2000:]
    out = json.loads(res.stdout)
    assert "terrain_node" in out["returncodes"]
    assert out["campaign_recorded"]["l_min_m"] == want["l_min_m"]
    import yaml
    dyn = yaml.safe_load((rec / "log" / "dynamics_node.params.yaml").read_text())["/**"]["ros__parameters"]
    assert dyn["terrain"] == "service" and dyn["thrusters"] == "on"
    assert (dyn["site_x"], dyn["site_y"]) == (want["site_x_m"], want["site_y_m"])
    assert all(dyn[f] == want[f] for f in ("v_x", "v_h", "beta_v_deg", "theta_x_deg", "omega_y_dps"))
    tn = yaml.safe_load((rec / "log" / "terrain_node.params.yaml").read_text())["/**"]["ros__parameters"]
    assert tn["terrain_file"] == str(camp / "terrain.npz")
    # the first 1.5 s hold the impact. Measured on this sample: 26.5 mm of stroke through the
    # 12.5 mm bilinear patches against 24.0 mm on the analytic field (docs/graph.md)
    assert out["observations"]["d_s_max_m"] == pytest.approx(want["d_s_max_m"], rel=0.2)
