"""LandingSpec: one resolver, and every conversion gives back the same landing (issue 12)."""
from __future__ import annotations

import argparse
import json
import math

import pytest

from mars_lander_sim.cli.options import add_landing_options, landing_from_options, parse_set
from mars_lander_sim.common.errors import ConditionsError, ConfigError
from mars_lander_sim.core.conditions import FIELDS, case
from mars_lander_sim.core.landing import run_landing, setup_landing
from mars_lander_sim.core.landing_spec import LandingSpec


def _args(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    add_landing_options(p)
    ns = p.parse_args(list(argv))
    ns.command = "land"
    return ns


def test_resolve_takes_the_case_and_explicit_values_win() -> None:
    spec = LandingSpec.resolve("near-tip", {"v_x": 1.25}, overrides={"sim.output_dt": 0.002}, t_end=1.5)
    cond, ov = case("near-tip")
    assert spec.conditions.v_x == 1.25 and spec.conditions.theta_x_deg == cond.theta_x_deg
    assert spec.overrides_dict == {**ov, "sim.output_dt": 0.002}
    assert spec.cfg.sim.output_dt == 0.002 and spec.t_end == 1.5 and spec.case == "near-tip"
    assert LandingSpec.resolve("near-tip").t_end == spec.cfg.sim.t_end  # 0/None: the config's


@pytest.mark.parametrize("spec", [
    LandingSpec.resolve("near-tip", t_end=2.5),
    LandingSpec.resolve(None, {"v_x": 3.0, "alpha_s_deg": 10.0}, thrusters="off", site=(1.5, -2.25),
                        overrides={"sim.output_dt": 0.002}, t_end=0.75, name="mine"),
    LandingSpec.resolve("nominal", terrain="service", site=(25.0, 25.0)),
])
def test_params_custom_data_and_campaign_row_round_trip(spec: LandingSpec) -> None:
    assert LandingSpec.from_params(spec.to_params()) == spec
    assert LandingSpec.from_params(json.loads(json.dumps(spec.to_params()))) == spec  # as YAML/JSON
    assert LandingSpec.from_custom_data(spec.to_custom_data()) == spec
    row = spec.to_campaign_row()
    again = LandingSpec.from_campaign_row(row, name=spec.name)
    assert (again.conditions, again.site, again.thrusters_on, again.t_end) == \
        (spec.conditions, spec.site, spec.thrusters_on, spec.t_end)


def test_a_node_started_by_hand_with_only_a_case_gets_the_cli_landing() -> None:
    by_hand = LandingSpec.from_params({"case": "near-tip", **{f: math.nan for f in FIELDS},
                                       "thrusters": "auto", "t_end": 0.0})
    cli, _ = landing_from_options(_args("--case", "near-tip"))
    assert by_hand == cli


def test_cli_options_and_the_old_setup_agree() -> None:
    spec, row = landing_from_options(_args("--case", "near-tip", "--v-h", "0.5", "--set", "sim.output_dt=0.002",
                                           "--t-end", "1.0", "--no-thrusters", "--site", "1", "2"))
    assert row is None
    old = setup_landing("near-tip", {"sim.output_dt": 0.002}, {"v_h": 0.5}, site=(1, 2), thrusters=False, t_end=1.0)
    assert spec == old and spec.thrusters_on is False and spec.site == (1.0, 2.0)
    traj, obs = run_landing(spec.but(t_end=0.05))
    assert traj.t[-1] == pytest.approx(0.05) and obs.stable.shape == (1,)


@pytest.mark.parametrize("kwargs, error, match", [
    ({"t_end": -1.0}, ConditionsError, r"t_end must be in \(0, 600\] s, got -1"),
    ({"t_end": 1e4}, ConditionsError, "t_end must be in"),
    ({"site": (math.nan, 0.0)}, ConditionsError, "not two finite numbers"),
    ({"thrusters": "maybe"}, ConditionsError, "thrusters must be auto, on or off"),
    ({"overrides": {"sim.nonsense": 1}}, ConfigError, "unknown config field"),
])
def test_bad_specs_are_one_named_error(kwargs: dict, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        LandingSpec.resolve("near-tip", **kwargs)


def test_from_params_refuses_bad_overrides_json() -> None:
    with pytest.raises(ConfigError, match="overrides is not JSON"):
        LandingSpec.from_params({"case": "near-tip", "overrides": "{nope"})
    with pytest.raises(ConfigError, match="must be a JSON object"):
        LandingSpec.from_params({"case": "near-tip", "overrides": "[1]"})


def test_service_terrain_has_no_local_surface() -> None:
    with pytest.raises(ConditionsError, match="served by terrain_node"):
        _ = LandingSpec.resolve("near-tip", terrain="service").surface


def test_parse_set_is_the_one_set_parser() -> None:
    assert parse_set(["a.b=1", "c = [1, 2]", "d=x"]) == {"a.b": 1, "c": [1, 2], "d": "x"}
    with pytest.raises(ConfigError, match="--set expects KEY=VALUE, got 'nokey'"):
        parse_set(["nokey"])
    with pytest.raises(ConfigError, match="the value is not YAML"):
        parse_set(["a=[1, 2"])
