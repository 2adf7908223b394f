"""Touchdown dynamics against known answers (issue 3): rest sinkage, energy, convergence, tipping."""

from __future__ import annotations

import numpy as np
import pytest

from mars_lander_sim.core.conditions import ConditionsBatch, LandingConditions, case
from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.core.criteria import observations
from mars_lander_sim.core.stepper import Stepper
from mars_lander_sim.core.simulate import simulate
from mars_lander_terrain.surface import PlaneSurface


def _case(name: str, **updates):
    cond, ov = case(name)
    cfg = load_lander_config().with_updates(**ov, **updates)
    surf = PlaneSurface(np.deg2rad(cond.alpha_s_deg), np.deg2rad(cond.beta_s_deg))
    return cond, cfg, surf


def _obs_vector(o) -> np.ndarray:
    return np.array([o.l_min[0], o.h_min[0], o.alpha_e_max[0], o.d_s_max[0], o.a_max[0], o.psi[0]])


def test_static_rest_matches_eq2_sinkage():
    """Symmetric rest on flat ground: delta = (m g / 4 K)^(1/eps) (Eq. 2, damping gone at rest)."""
    cfg = load_lander_config().with_updates(**{
        "main_engine.thrust_to_weight": 0.0, "sim.initial_clearance": 0.0, "contact.C_n": 2.0e4})
    st = Stepper(cfg, LandingConditions(v_x=0.0), PlaneSurface(0.0, 0.0), thrusters_on=False, t_end=4.0)
    while not st.done:
        st.advance(np.zeros((1, 10)))
    c = cfg.contact
    expected = (st.geo.m_total * cfg.planet.gravity / (4 * c.K)) ** (1 / c.eps)
    sink = -st.p[0, :, 2]
    assert expected == pytest.approx(0.0408, abs=5e-4)  # 41 mm for 918 kg on Mars, Table 1
    np.testing.assert_allclose(sink, expected, rtol=0.01)


def test_slow_touchdown_crushes_nothing():
    cond, cfg, surf = _case("slow")
    tr = simulate(cfg, cond, surf, thrusters_on=False, t_end=3.0)
    o = observations(tr, surf, cfg)
    assert o.d_s_max[0] < 0.5e-3
    assert np.rad2deg(o.alpha_e_max[0]) < 0.5
    assert o.stable[0]


def test_steep_downhill_touchdown_overturns():
    cond, cfg, surf = _case("tip-over")
    tr = simulate(cfg, cond, surf, thrusters_on=False)
    o = observations(tr, surf, cfg)
    assert o.l_min[0] < 0.0
    assert o.failure[0] == "overturning"


def test_thrusters_raise_l_min_near_tipping():
    cond, cfg, surf = _case("near-tip")
    on = observations(simulate(cfg, cond, surf, thrusters_on=True), surf, cfg)
    off = observations(simulate(cfg, cond, surf, thrusters_on=False), surf, cfg)
    assert on.l_min[0] > off.l_min[0] + 0.05  # at least 50 mm more margin


def test_batch_of_one_equals_sample_inside_a_batch():
    cfg = load_lander_config()
    items = [LandingConditions(v_h=0.5, beta_v_deg=30.0, v_x=2.0, theta_y_deg=2.0),
             LandingConditions(v_h=1.0, beta_v_deg=200.0, v_x=2.5, theta_z_deg=-3.0, omega_x_dps=2.0),
             LandingConditions(v_x=1.5, theta_x_deg=10.0)]
    surf = PlaneSurface(np.deg2rad(6.0), 0.4)
    batch = simulate(cfg, ConditionsBatch.from_conditions(items), surf, np.array([[0, 0], [3, 1], [-2, 5]]), t_end=2.5)
    one = simulate(cfg, items[1], surf, np.array([[3, 1]]), t_end=2.5)
    for name in ("pos", "quat", "stroke", "alpha_e", "pad_force", "thrust", "accel"):
        np.testing.assert_array_equal(getattr(batch, name)[1], getattr(one, name)[0], err_msg=name)


@pytest.mark.parametrize("name", ["table4-1", "table4-2", "hard-tip"])
def test_energy_ledger_closes(name):
    """E0 = E + crush + rod + primary + soil work - engine/thruster work, to 1 % of the initial KE."""
    cond, cfg, surf = _case(name)
    st = Stepper(cfg, cond, surf, thrusters_on=False, t_end=4.0)
    while not st.done:
        st.advance(np.zeros((1, 10)))
    ledger = st.energy_ledger()
    ke0 = 0.5 * st.geo.m_total * (cond.v_x**2 + cond.v_h**2)
    assert ledger["struts"][0] > 0.05 * ke0  # the cushions do absorb
    assert abs(ledger["residual"][0]) < 0.01 * ke0


_CONSERVATIVE = {
    "main_engine.thrust_to_weight": 0.0, "contact.C_n": 0.0, "contact.mu": 0.0, "contact.c_t": 0.0,
    "secondary_strut.rigid": True, "buffer_rod.rigid": True, "secondary_strut.structural_damping_ratio": 0.0,
    "primary_strut.damping_ratio": 0.0, "buffer_rod.damping_ratio": 0.0}


@pytest.mark.parametrize("gear", [{"sim.integrator": "explicit", "sim.dt": 2e-4}, {}])
def test_conservative_drop_conserves_energy(gear):
    """Engine, thrusters, damping and friction off, cushions rigid: the work ledger closes to 0.1 %
    over the bounces, with the explicit gear throughout and with the default steps (the fine step
    in flight, the stiff-implicit gear and the settled step between; the fine-step bar and strut
    work at the start-of-step rates drifted by 8.5 % of KE0 on the persisting undamped bar mode)."""
    cfg = load_lander_config().with_updates(**_CONSERVATIVE, **gear)
    st = Stepper(cfg, LandingConditions(v_x=2.0), PlaneSurface(0.0, 0.0), thrusters_on=False, t_end=3.0)
    bounces = 0
    in_contact = False
    while not st.done:
        st.advance(np.zeros((1, 10)))
        touching = bool(np.any(st.p[0, :, 2] < 0.0))
        bounces += touching and not in_contact
        in_contact = touching
    ke0 = 0.5 * st.geo.m_total * 2.0**2
    assert bounces >= 2
    assert abs(st.energy_ledger()["residual"][0]) < 1e-3 * ke0


@pytest.mark.parametrize("name", ["table4-1", "table4-2", "hard-tip"])
def test_halving_the_step_converges(name):
    """Every observation moves by < 1 % (or 0.2 mm, 0.05 deg) when dt is halved."""
    cond, cfg, surf = _case(name)
    res = []
    for dt in (cfg.sim.dt, cfg.sim.dt / 2):
        c = cfg.with_updates(**{"sim.dt": dt})
        res.append(_obs_vector(observations(simulate(c, cond, surf, thrusters_on=False), surf, c)))
    a, b = res
    floor = np.array([0.2e-3, 0.2e-3, np.deg2rad(0.05), 0.2e-3, 0.0, np.deg2rad(0.05)])
    assert np.all(np.abs(b - a) <= np.maximum(0.01 * np.abs(b), floor)), (a, b)


def test_hard_tip_case_crushes_hard_and_tips_past_20_deg():
    cond, cfg, surf = _case("hard-tip")
    tr = simulate(cfg, cond, surf, thrusters_on=False)
    tilt = np.rad2deg(np.arccos(1 - 2 * (tr.quat[0, :, 0] ** 2 + tr.quat[0, :, 1] ** 2)))
    assert tilt.max() > 20.0
    assert tr.stroke[0].max() > 0.08


def test_runaway_penetration_is_a_named_error():
    """A soil that cannot hold the lander lets the footpads sink without bound: PhysicsError."""
    from mars_lander_sim.common.errors import PhysicsError

    cfg = load_lander_config().with_updates(**{"contact.K": 1.0, "contact.C_n": 0.0, "contact.c_t": 0.0})
    with pytest.raises(PhysicsError, match="runaway footpad penetration"):
        simulate(cfg, LandingConditions(v_x=2.0), PlaneSurface(0.0, 0.0), thrusters_on=False, t_end=3.0)



def test_recorded_outputs_are_read_only_views_of_the_stepper() -> None:
    """Stepper.recorded / record_at: what lockstep and the diagnosis read, without internals."""
    cond, over = case("table4-1")
    cfg = load_lander_config().with_updates(**over) if over else load_lander_config()
    st = Stepper(cfg, ConditionsBatch.from_conditions([cond]), PlaneSurface(0.0, 0.0), np.zeros((1, 2)),
                 thrusters_on=False, t_end=0.05)
    st.advance(np.zeros((1, 10)))
    n = st.n_recorded
    assert n == int(round(cfg.sim.control_period / cfg.sim.output_dt)) + 1
    rec = st.recorded()
    assert rec["pos"].shape[:2] == (1, n)
    assert np.array_equal(st.record_at(n - 1)["pos"], rec["pos"][:, -1])
    with pytest.raises(ValueError):
        rec["pos"][0, 0, 0] = 1.0  # read-only
    with pytest.raises(IndexError):
        st.recorded(0, n + 1)
    traj_pos = st.trajectory().pos
    assert np.array_equal(traj_pos[:, :n], rec["pos"])
