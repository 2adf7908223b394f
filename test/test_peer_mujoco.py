"""The MuJoCo peer lander (mars_lander_sim/peer, docs/peer_mujoco.md): built from the config,
the same masses, closed loops that hold, physical landings, and a diagnosis recording from it.

Skipped when mujoco (requirements-bench.txt) is not installed.
"""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from mars_lander_sim.core.conditions import LandingConditions  # noqa: E402
from mars_lander_sim.core.config import load_lander_config  # noqa: E402
from mars_lander_sim.core.model.geometry import build_geometry  # noqa: E402
from mars_lander_sim.peer import PeerError  # noqa: E402
from mars_lander_sim.peer.mujoco_lander import (  # noqa: E402
    MujocoLander, PeerSettings, main_body_inertial, slope_rotations,
)

TABLE4_1 = LandingConditions(v_h=0.99, beta_v_deg=180.0, v_x=2.86, theta_x_deg=45.12,
                             theta_y_deg=-0.09, theta_z_deg=0.16)


@pytest.fixture(scope="module")
def rig_cfg():
    return load_lander_config().with_updates(**{"planet.gravity": 9.81, "main_engine.thrust_to_weight": 0.0})


@pytest.fixture(scope="module")
def rig_run(rig_cfg):
    return MujocoLander(rig_cfg).simulate([TABLE4_1], t_end=1.0)


def test_same_mass_com_and_inertia_as_the_project(rig_cfg):
    import mujoco

    lander = MujocoLander(rig_cfg)
    m, d = lander.model, lander.data
    geo = build_geometry(rig_cfg)
    assert m.body_mass.sum() == pytest.approx(geo.m_total, rel=1e-12)
    mujoco.mj_resetData(m, d)
    mujoco.mj_forward(m, d)
    # whole-lander CoM: the project's body CoM (origin) shifted by the four footpad points
    com = (geo.m_body * np.zeros(3) + geo.m_pad * geo.pad0.sum(axis=0)) / geo.m_total + np.array([0, 0, 1.0])
    assert d.subtree_com[1] == pytest.approx(com, abs=1e-9)
    m_main, c_main, I_main = main_body_inertial(rig_cfg, geo)
    assert m_main < geo.m_body and np.all(np.linalg.eigvalsh(I_main) > 0)


def test_closed_loops_hold_in_free_fall(rig_cfg):
    import mujoco

    lander = MujocoLander(rig_cfg)
    m = lander.model
    d = mujoco.MjData(m)
    d.qpos[2] = 5.0
    for _ in range(300):
        mujoco.mj_step(m, d)
    assert np.abs(d.qpos[7:]).max() < 1e-4  # no joint moves: the gears neither fold nor spin
    assert d.qvel[2] == pytest.approx(-9.81 * 0.3, rel=1e-3)


def test_drop_case_is_physical(rig_run):
    tr, o = rig_run.traj, rig_run.obs
    assert np.isfinite(tr.t_contact[0]) and 0.0 < tr.t_contact[0] < 0.02
    assert rig_run.energy[0, -1] < rig_run.energy[0, 0] - 3000.0  # J: the crush, the rods and the soil dissipate
    assert np.linalg.norm(tr.vel[0, -1]) < 0.05
    assert 0.002 < o.d_s_max[0] < 0.13 and np.deg2rad(1.0) < o.alpha_e_max[0] < np.deg2rad(30.0)
    assert rig_run.max_penetration[0] < 0.05
    assert np.all(np.diff(tr.stroke[0], axis=0) >= 0.0)  # the crush never springs back
    # at the end the soil carries the weight
    assert tr.pad_force[0, -1, :, 2].sum() == pytest.approx(tr.m_body * 9.81 + 4 * tr.m_pad * 9.81, rel=0.1)
    assert o.stable[0]


def test_slope_is_the_conditions_plane(rig_cfg):
    cond = LandingConditions(alpha_s_deg=8.0, beta_s_deg=30.0, v_x=2.0)
    run = MujocoLander(rig_cfg).simulate([cond], t_end=0.6)
    tr = run.traj
    n = np.array([np.sin(np.deg2rad(8)) * np.cos(np.deg2rad(30)), np.sin(np.deg2rad(8)) * np.sin(np.deg2rad(30)),
                  np.cos(np.deg2rad(8))])
    assert 0.0 < tr.t_contact[0] < 0.02  # the plane is where the initial clearance put it
    sole = tr.pad_pos[0, -1] @ n
    assert np.all(np.abs(sole) < 0.03)  # every footpad rests on the tilted plane
    R = slope_rotations(n[None, :])[0]
    assert R @ np.array([0, 0, 1.0]) == pytest.approx(n)


def test_batch_matches_single_samples(rig_cfg):
    lander = MujocoLander(rig_cfg)
    c2 = LandingConditions(v_x=2.5, v_h=0.5, beta_v_deg=90.0)
    both = lander.simulate([TABLE4_1, c2], t_end=0.3).traj
    one = lander.simulate([c2], t_end=0.3).traj
    assert both.pos[1] == pytest.approx(one.pos[0], abs=1e-9)


def test_settings_refuse_an_output_step_between_steps(rig_cfg):
    with pytest.raises(PeerError, match="whole number of MuJoCo steps"):
        MujocoLander(rig_cfg, PeerSettings(dt=3e-4))


@pytest.mark.slow
def test_peer_recording_has_the_corpus_channels():
    from mars_lander_sim.diagnose.peer_corpus import peer_recording
    from mars_lander_sim.diagnose.profiles import DROP_RIG

    rec = peer_recording(load_lander_config(), TABLE4_1, DROP_RIG, seed=3)
    assert set(rec.channels) == set(DROP_RIG.channels)
    for name, spec in DROP_RIG.channels.items():
        ch = rec.channels[name]
        assert np.median(np.diff(ch.t)) == pytest.approx(1.0 / spec.rate_hz, rel=1e-6)
        assert rec.signals(name).shape[1] == len(spec.signals)
    assert rec.setup["environment"] == {"gravity": 9.81, "engine": False}
    f = rec.signals("accel")
    assert np.median(np.linalg.norm(f[:50], axis=1)) < 1.5  # free fall before touchdown: ~0 specific force
    assert rec.signals("strokes").max() > 0.002


def test_missing_mujoco_is_one_clear_error(monkeypatch):
    import sys

    from mars_lander_sim.peer.mujoco_lander import import_mujoco

    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco now raises ImportError
    with pytest.raises(PeerError, match=r"pip install -r requirements-bench.txt"):
        import_mujoco()


def test_unknown_plastic_law_is_refused(rig_cfg):
    with pytest.raises(PeerError, match="plastic must be 'friction' or 'spring'"):
        MujocoLander(rig_cfg, PeerSettings(plastic="viscous"))


def test_a_tipped_sample_stops_and_is_recorded_frozen(rig_cfg):
    # on a 16 deg slope the body settles tilted ~16 deg: past a 12 deg 'tipped' limit
    cfg = rig_cfg.with_updates(**{"criteria.tipped_deg": 12.0})
    run = MujocoLander(cfg).simulate([LandingConditions(alpha_s_deg=16.0, v_x=2.0)], t_end=1.5)
    tr = run.traj
    assert int(tr.status[0]) == 2 and run.obs.failure[0] == "overturning"
    assert np.all(tr.pos[0, -50:] == tr.pos[0, -1])
