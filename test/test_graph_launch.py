"""launch/landing.launch.py and `mars-lander graph` start the same executables and parameters,
and the launch's end rule (clean end after dynamics and recorder; a failed node fails it)."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from mars_lander_sim.core.landing_spec import LandingSpec
from mars_lander_sim.ros.graph import dynamics_params, landing_nodes

REPO = Path(__file__).resolve().parents[1]


def _launch_module():
    spec = importlib.util.spec_from_file_location("landing_launch", REPO / "launch" / "landing.launch.py")
    mod = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(mod)  # ros2launch is not needed to build the node list
    return mod


def test_launch_file_and_graph_command_agree(tmp_path: Path) -> None:
    specs = _launch_module().node_specs({"case": "nominal", "t_end": "2.0", "record": str(tmp_path)})
    lg = LandingSpec.resolve("nominal", t_end=2.0)
    want = landing_nodes(dynamics_params(lg, timeout_policy="zero"), bag=tmp_path,
                         custom_data=lg.to_custom_data())
    assert [(s.name, s.exe) for s in specs] == [("recorder", "recorder"), ("gnc", "gnc_node"),
                                               ("dynamics_node", "dynamics_node")]
    assert [s.params for s in specs] == [s.params for s in want]
    assert specs[-1].params["wait_for_recorder"] is True
    assert specs[-1].params["v_x"] == lg.conditions.v_x
    assert all(s.params["use_sim_time"] is True for s in specs[:-1])  # every node on the sim clock
    assert LandingSpec.from_params(specs[-1].params) == lg


def test_launch_generated_terrain_adds_terrain_node() -> None:
    specs = _launch_module().node_specs({"case": "near-tip", "terrain": "generated", "gnc": "none"})
    names = [s.name for s in specs]
    assert names == ["terrain_node", "dynamics_node"]
    assert specs[-1].params["terrain"] == "service" and specs[-1].params["wait_for_gnc"] is False
    assert specs[0].params["slope_deg"] == LandingSpec.resolve("near-tip").conditions.alpha_s_deg


def test_launch_ends_after_dynamics_and_recorder_and_fails_on_a_failed_node() -> None:
    end_cls = _launch_module().LandingEnd
    end = end_cls(["recorder", "gnc", "dynamics_node"])
    assert end("recorder", 0) is False        # the recorder may close its bag first ...
    assert end("dynamics_node", 0) is True    # ... the launch ends once both are done
    assert end("gnc", -2) is False            # SIGINT at shutdown: not a failure
    end = end_cls(["recorder", "gnc", "dynamics_node"])
    with pytest.raises(RuntimeError, match="recorder exited with code 2"):
        end("recorder", 2)                    # e.g. refuses an existing bag
    end = end_cls(["gnc", "dynamics_node"])
    assert end("gnc", 3) is False             # a crashed GNC: the landing goes on ...
    with pytest.raises(RuntimeError, match="gnc exited with code 3; dynamics_node exited with code 3"):
        end("dynamics_node", 3)               # ... and the launch fails at its end
