"""Session-4 readings of the thrusters' efficacy (issue 14, docs/fidelity.md): which way the B
thrusters push, what Eq. 3's attitude is measured from, when the 2 s window opens."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mars_lander_gnc.errors import GncInputError
from mars_lander_gnc.law import PaperAttitudeLaw, relative_angles, slope_reference, torque_directions
from mars_lander_sim.campaign import calibfit
from mars_lander_sim.campaign import calibrate as cal
from mars_lander_sim.common import frames
from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.core.model import kernel as K
from mars_lander_sim.core.model.geometry import build_geometry

PAIRS = [(2, 3), (4, 5), (6, 7), (8, 9)]


def _layout(b_push: str) -> tuple[np.ndarray, np.ndarray]:
    """(unit torque (10, 3) on the control axes, N m per N; unit force (10, 3), body)."""
    geo = build_geometry(load_lander_config().with_updates(**{"thrusters.b_push": b_push}))
    return frames.control_rates_from_body(np.cross(geo.thruster_pos, geo.thruster_dir)), geo.thruster_dir


@pytest.mark.parametrize("b_push", ["ground", "couple", "up"])
def test_every_b_push_gives_the_eq4_torque(b_push: str) -> None:
    tau, _ = _layout(b_push)
    ref, _ = _layout("ground")
    np.testing.assert_allclose(tau, ref, atol=1e-12)  # same torque about the CoM, thruster by thruster
    along = np.einsum("ij,ij->i", tau, torque_directions())
    np.testing.assert_allclose(along[2:], 1.15, rtol=1e-9)


@pytest.mark.parametrize(("b_push", "net_z"), [("ground", -2.0), ("couple", 0.0), ("up", 2.0)])
def test_b_push_differs_in_the_net_force_of_a_pair(b_push: str, net_z: float) -> None:
    _, d = _layout(b_push)
    for i, j in PAIRS:
        np.testing.assert_allclose(d[i] + d[j], [0.0, 0.0, net_z], atol=1e-12)


def test_b_push_is_a_named_config_choice() -> None:
    from mars_lander_sim.common.errors import ConfigError

    with pytest.raises(ConfigError, match="b_push"):
        load_lander_config().with_updates(**{"thrusters.b_push": "sideways"})


def test_relative_angles_zero_reference_is_identity_and_self_is_zero() -> None:
    th = np.array([[0.1, 0.05, -0.03], [-0.2, 0.01, 0.02]])
    np.testing.assert_allclose(relative_angles(th, np.zeros((2, 3))), th, atol=1e-12)
    np.testing.assert_allclose(relative_angles(th, th), 0.0, atol=1e-12)


def test_slope_reference_puts_the_symmetry_axis_on_the_normal() -> None:
    n = np.array([[0.1, -0.05, 1.0], [0.0, 0.0, 1.0]])
    ref = slope_reference(n)
    R = frames.R_world_from_body_zxy(ref[:, 2], ref[:, 0], ref[:, 1])
    np.testing.assert_allclose(R[:, :, 2], n / np.linalg.norm(n, axis=1, keepdims=True), atol=1e-12)
    np.testing.assert_allclose(ref[1], 0.0, atol=1e-12)
    tilt = math.degrees(math.acos(1.0 / math.sqrt(1.0 + 0.1**2 + 0.05**2)))
    assert abs(math.degrees(math.hypot(ref[0, 1], ref[0, 2])) - tilt) < 0.01


def test_references_change_only_the_attitude_term() -> None:
    th = np.radians([[0.0, 4.0, -3.0]])
    om = np.radians([[0.0, 2.0, 1.0]])
    world = PaperAttitudeLaw()(0.0, th, om, [True])
    held = PaperAttitudeLaw(reference=th)(0.0, th, om, [True])       # reference = the attitude itself
    rate_only = PaperAttitudeLaw()(0.0, np.zeros((1, 3)), om, [True])
    np.testing.assert_allclose(held, rate_only, atol=1e-9)
    assert not np.allclose(world, held)


def test_window_start_latches_each_sample_at_its_first_active_call() -> None:
    law = PaperAttitudeLaw(reference="window_start")
    zero = np.zeros((2, 3))
    a0 = np.radians([[0.0, 5.0, 0.0], [0.0, -5.0, 0.0]])
    out = law(0.0, a0, zero, [True, False])
    assert np.all(out[0] == 0.0)                                   # the latched attitude: no error
    a1 = np.radians([[0.0, 7.0, 0.0], [0.0, -4.0, 0.0]])
    out = law(0.01, a1, zero, [True, True])
    expect0 = PaperAttitudeLaw()(0.0, np.radians([[0.0, 2.0, 0.0]]), np.zeros((1, 3)), [True])[0]
    np.testing.assert_allclose(out[0], expect0, atol=1e-9)         # 2 deg from the latch
    assert np.all(out[1] == 0.0)                                   # sample 1 latched only now
    with pytest.raises(GncInputError, match="reference must be"):
        PaperAttitudeLaw(reference="moon")


def test_engine_profile_hook_reproduces_the_configured_engine() -> None:
    hook = cal.EngineProfile(0.1, 0.1)
    t0 = 3400.0
    tc = np.array([0.05, np.inf])
    s = {"t_contact": tc}
    hook.engine_thrust(0.0, s, np.full(2, t0))
    for t in (0.0, 0.1, 0.16, 0.2, 0.3, 1.0):
        got = hook.engine_thrust(t, s, np.zeros(2))
        want = [K.engine_thrust(t, float(c), t0, 0.1, 0.1) for c in tc]
        np.testing.assert_allclose(got, want, atol=1e-9)


def test_gnc_reading_is_validated_and_enters_the_hash(tmp_path: Path) -> None:
    from mars_lander_sim.campaign.config import code_fingerprint, load_campaign_config
    from mars_lander_sim.common.errors import ConfigError

    d = cal.load_design()
    assert set(d.on_arm_only) <= set(d.readings)
    base = dict(com_height="body_datum", crater_extent="D/2", contact="si", shutdown_delay="0.1s",
                b_push="ground", thruster_window="engine_off", gear_unloading="elastic_slope",
                strut_scale="x1.0", rod_scale="x1.0", unloading="x1")
    cands = cal.discrete_candidates(d, base)
    assert [dict(c.choice)["eq3_reference"] for c in cands] == ["world", "window_start", "local_slope"]
    assert cal.candidate_gnc(d, cands[2]).reference == "local_slope"
    cfg = load_campaign_config(samples=2)
    code = code_fingerprint()
    h = {cal.physics_hash(cfg, code, cal.candidate_gnc(d, c)) for c in cands}
    assert len(h) == 3
    assert cal.physics_hash(cfg, code, cal.GncReading()) == cal.physics_hash(cfg, code)
    with pytest.raises(ConfigError, match="reference"):
        cal.validate(cal.GncReading, {"reference": "moon"}, "x", ConfigError)


def test_off_twin_pairs_an_on_arm_only_reading_with_its_first_option(tmp_path: Path) -> None:
    d = cal.load_design()
    choice = dict(com_height="body_datum", crater_extent="D/2", contact="si", shutdown_delay="0.1s",
                  b_push="ground", eq3_reference="world", thruster_window="engine_off")
    dirs = []
    for b in ("ground", "up"):
        c = dict(choice, b_push=b)
        cdir = tmp_path / b
        (cdir / "parts").mkdir(parents=True)
        for arm in (("on", "off") if b == "ground" else ("on",)):
            np.savez(cdir / "parts" / f"{arm}-000000-1.npz", sample=np.zeros(1))
        dirs.append((cdir, {"choice": c, "values": {}, "terrain_seed": 2022}))
    assert calibfit._off_twin(d, dirs[1][1], dirs) == tmp_path / "ground"
    only_up = [dirs[1], (tmp_path / "ground", {**dirs[0][1], "choice": dict(choice, b_push="couple")})]
    (tmp_path / "ground" / "parts" / "on-000000-1.npz").unlink()
    assert calibfit._off_twin(d, dirs[1][1], only_up) == tmp_path / "ground"   # any sibling's off arm
    other = dict(dirs[1][1], choice=dict(dirs[1][1]["choice"], contact="mm"))
    assert calibfit._off_twin(d, other, dirs) is None


def test_config_post_is_the_lander_configs_criteria_readings() -> None:
    post = calibfit.config_post()
    assert post in calibfit.post_combos(cal.load_design())
    assert set(post) == {"psi_plane", "h_min_window", "a_max_kind", "nozzle_counts_as_failure"}
