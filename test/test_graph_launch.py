"""launch/landing.launch.py and `mars-lander graph` start the same executables and parameters."""
from __future__ import annotations

import importlib.util
from pathlib import Path

from mars_lander_sim.ros.graph import dynamics_params, landing_nodes, resolve_landing

REPO = Path(__file__).resolve().parents[1]


def _launch_module():
    spec = importlib.util.spec_from_file_location("landing_launch", REPO / "launch" / "landing.launch.py")
    mod = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(mod)  # ros2launch is not needed to build the node list
    return mod


def test_launch_file_and_graph_command_agree(tmp_path: Path) -> None:
    specs = _launch_module().node_specs({"case": "nominal", "t_end": "2.0", "record": str(tmp_path)})
    lg = resolve_landing("nominal", t_end=2.0)
    want = landing_nodes(dynamics_params(lg, timeout_policy="zero"), bag=tmp_path)
    assert [(s.name, s.exe) for s in specs] == [("recorder", "recorder"), ("gnc", "gnc_node"),
                                               ("dynamics_node", "dynamics_node")]
    assert [s.params for s in specs if s.name != "recorder"] == \
        [s.params for s in want if s.name != "recorder"]
    assert specs[-1].params["wait_for_recorder"] is True
    assert specs[-1].params["v_x"] == lg.conditions.v_x


def test_launch_generated_terrain_adds_terrain_node() -> None:
    specs = _launch_module().node_specs({"case": "near-tip", "terrain": "generated", "gnc": "none"})
    names = [s.name for s in specs]
    assert names == ["terrain_node", "dynamics_node"]
    assert specs[-1].params["terrain"] == "service" and specs[-1].params["wait_for_gnc"] is False
    assert specs[0].params["slope_deg"] == resolve_landing("near-tip").conditions.alpha_s_deg
