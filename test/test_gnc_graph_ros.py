"""The flight-like GNC as a separate process in the lockstep graph equals it in-process (marker ros).

dynamics_node + flight_gnc_node + recorder on an isolated domain; the bag evaluated offline must
give the six observations of `simulate(..., controller=FlightGnc())` to 1e-9 relative, and the
recorded commands must be on/off-valve averages (multiples of level x PWM quantum / period).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mars_lander_gnc.flight import FlightGnc, load_flight_config
from mars_lander_sim.ros.bag_eval import evaluate_bag
from mars_lander_sim.ros.bagio import read_messages
from mars_lander_sim.core.conditions import ConditionsBatch
from mars_lander_sim.core.criteria import observations
from mars_lander_sim.ros.graph import resolve_landing, run_landing_graph
from mars_lander_sim.core.simulate import simulate

pytestmark = pytest.mark.ros

FIELDS = ("l_min", "h_min", "alpha_e_max", "d_s_max", "a_max", "psi")


def test_flight_gnc_graph_equals_in_process(tmp_path: Path, ros_env: dict[str, str]) -> None:
    landing = resolve_landing("near-tip", t_end=3.0)  # engine off ~0.2 s, window to ~2.2 s
    run_landing_graph(landing, tmp_path / "rec", gnc="flight_gnc_node",
                      domain_id=int(ros_env["ROS_DOMAIN_ID"]), timeout_s=300)
    bag = tmp_path / "rec" / "bag"
    graph = evaluate_bag(bag, landing.cfg)
    surf = landing.plane()
    tr = simulate(landing.cfg, ConditionsBatch.from_conditions([landing.conditions]), surf,
                  np.array([landing.site]), controller=FlightGnc(), thrusters_on=True, t_end=landing.t_end)
    inproc = observations(tr, surf, landing.cfg)
    for f in FIELDS:
        np.testing.assert_allclose(getattr(graph, f), getattr(inproc, f), rtol=1e-9, err_msg=f)
    cmds = np.array([list(m.thrust) for topic, _, m in read_messages(bag) if topic == "/gnc/thrust_cmd"])
    assert cmds.shape[1] == 10 and cmds.any()
    cfg = load_flight_config()
    quanta = cmds / (cfg.levels() * cfg.pwm_resolution_s / cfg.control_period_s)  # on-time in PWM steps
    np.testing.assert_allclose(quanta, np.round(quanta), atol=1e-9)
    assert quanta.max() <= round(cfg.control_period_s / cfg.pwm_resolution_s)
