"""`evaluate` uses the terrain the dynamics used (issue 11 #4): a bag holding a generated
terrain node's description beside the plane-terrain dynamics' own evaluates on the plane; a
bag with several descriptions and none from the dynamics is refused by name. No ROS processes:
the bag is written in-process with the graph's own messages (LockstepRun)."""
from __future__ import annotations

from pathlib import Path

import pytest

from mars_lander_sim.common.errors import BagError
from mars_lander_sim.core.landing_spec import LandingSpec
from mars_lander_sim.ros import bag_eval, bagio, graphmsgs as gm
from mars_lander_sim.ros.lockstep import LockstepRun, run_in_process


def _field():
    from mars_lander_terrain import service

    terrain, _ = service.build_terrain(service.TerrainParams(seed=3, size_x=50.0, size_y=50.0,
                                                             preset="paper-lunar", sampler="algorithm1",
                                                             slope_deg=0.0, slope_azimuth_deg=0.0,
                                                             terrain_file=""))
    return terrain


def _bag(path: Path, descriptions: list[tuple[object, str]]) -> LandingSpec:
    spec = LandingSpec.resolve("near-tip", overrides={"sim.output_dt": 0.01}, t_end=0.6)
    run = LockstepRun(spec.cfg, spec.conditions, spec.surface, spec.site_xy, t_end=spec.t_end)
    with bagio.BagWriter(path) as w:
        for key, value in spec.to_custom_data().items():
            w.set_custom_data(key, value)
        for surface, source in descriptions:  # the generated one last: "last by log time" is wrong
            w.write("/terrain/description", 0, gm.description_msg(0, surface, source))

        def sink(topic: str, msg: object) -> None:
            stamp = getattr(msg, "header", None) or msg.clock  # type: ignore[attr-defined]
            w.write(topic, gm.stamp_ns(stamp), msg)

        run_in_process(run, None, sink)
    return spec


def test_evaluate_uses_the_dynamics_terrain_not_the_last_description(tmp_path: Path) -> None:
    field = _field()
    spec = _bag(tmp_path / "b", [(LandingSpec.resolve("near-tip").surface, "dynamics_node:plane"),
                                 (field, "generated: preset paper-lunar, seed 3")])
    got = bag_eval.evaluate_bag(tmp_path / "b").as_records()[0]
    want = bag_eval.load_recorded_observations(tmp_path / "b")  # the run's own, on its plane
    for key in ("l_min", "h_min", "alpha_e_max", "d_s_max", "a_max", "psi"):
        assert got[key] == pytest.approx(want[key], rel=1e-9, abs=1e-12), key
    # the generated field (level) would give another landing's numbers (near-tip's plane is 20 deg)
    from mars_lander_sim.core.criteria import observations

    states = bagio.load_states(tmp_path / "b")
    wrong = observations(gm.trajectory_from_states(states, spec.cfg),
                         gm.surface_from_description(gm.description_msg(0, field, "x")), spec.cfg)
    assert abs(wrong.psi[0] - want["psi"]) > 0.1  # rad


def test_several_descriptions_and_none_from_the_dynamics_are_refused(tmp_path: Path) -> None:
    field = _field()
    _bag(tmp_path / "b", [(field, "generated: seed 3"), (LandingSpec.resolve("near-tip").surface, "plane")])
    with pytest.raises(BagError, match="2 terrain descriptions .* none from dynamics_node"):
        bag_eval.evaluate_bag(tmp_path / "b")
