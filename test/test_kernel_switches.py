"""The two pieces of gear physics of issue 14 as switches: the secondary-strut end stop and the
nozzle-exit contact (config/lander.yaml: secondary_strut.end_stop_stiffness, contact.nozzle_contact)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from mars_lander_sim.core.conditions import LandingConditions
from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.core.criteria import h_min
from mars_lander_sim.core.model.forces import _table, secondary_strut
from mars_lander_sim.core.model.geometry import build_geometry
from mars_lander_sim.core.stepper import Stepper
from mars_lander_terrain.surface import normals_from_gradient


def test_strut_end_stop_holds_the_stroke_at_the_last_point() -> None:
    """Past the 130 mm of the stroke table: with the stop D_max stays 130 mm and the force rises
    with the stop's stiffness; without it the curve extrapolates and D_max follows D (Eq. 1)."""
    geo = build_geometry(load_lander_config())
    tab, xmax, ks, k_stop = geo.strut.y, geo.strut.x_max, geo.strut_k, 2.0e7
    assert xmax == pytest.approx(0.130)
    f_end = _table(tab, xmax, xmax)
    D = xmax + 2e-3
    fs, dm, kt, _ = secondary_strut(D, 0.12, 0.0, 0.0, ks, 0.0, False, tab, xmax, k_stop)
    assert dm == pytest.approx(xmax) and kt == k_stop
    assert fs == pytest.approx(f_end + k_stop * 2e-3)  # 24 kN + 40 kN
    fs_open, dm_open, kt_open, _ = secondary_strut(D, 0.12, 0.0, 0.0, ks, 0.0, False, tab, xmax, 0.0)
    assert dm_open == pytest.approx(D) and fs_open < f_end + 2e3 and kt_open < 1e6
    # unloading from the stop: elastic along k_s from the end of the curve, no further crush
    fs_u, dm_u, _, _ = secondary_strut(xmax - 1e-4, xmax, 0.0, 0.0, ks, 0.0, False, tab, xmax, k_stop)
    assert dm_u == pytest.approx(xmax) and fs_u == pytest.approx(f_end - ks * 1e-4)
    # within the table the stop changes nothing
    assert secondary_strut(0.05, 0.04, 0.0, 0.0, ks, 0.0, False, tab, xmax, k_stop) == \
        secondary_strut(0.05, 0.04, 0.0, 0.0, ks, 0.0, False, tab, xmax, 0.0)


class _RockUnderNozzle:
    """Flat ground z = 0 with a 0.5 m high, 0.4 m radius flat-topped rock at the origin (smoothed
    edge over 2 cm): the nozzle (0.5 m above the soles) lands on it, the footpads do not."""

    def height(self, x: Any, y: Any) -> np.ndarray:
        r = np.hypot(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        return np.asarray(0.5 * np.clip((0.42 - r) / 0.02, 0.0, 1.0))

    def height_normal(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        r = np.maximum(np.hypot(xa, ya), 1e-9)
        edge = (r > 0.40) & (r < 0.42)
        slope = np.where(edge, -0.5 / 0.02, 0.0)
        return self.height(xa, ya), normals_from_gradient(slope * xa / r, slope * ya / r)


def test_nozzle_contact_keeps_the_nozzle_out_of_a_rock() -> None:
    """A 3 m/s drop with the nozzle over a rock as high as the footpads' ground is 0.5 m below:
    without the contact the nozzle passes 55 mm into the rock (H_min < 0, the soil sinkage and
    the crush); with it Eq. 2 holds the body up (9 mm measured) and the work ledger still closes."""
    surf = _RockUnderNozzle()
    cond = LandingConditions(v_x=3.0)
    out = {}
    for on in (False, True):
        cfg = load_lander_config().with_updates(**{"contact.nozzle_contact": on})
        st = Stepper(cfg, cond, surf, thrusters_on=False, t_end=1.5)
        while not st.done:
            st.advance(np.zeros((1, 10)))
        out[on] = float(h_min(st.trajectory(), surf)[0])
        ke0 = 0.5 * st.geo.m_total * 9.0
        assert abs(st.energy_ledger()["residual"][0]) < 0.01 * ke0
    assert out[False] < -0.04
    assert out[True] > -0.02


def test_settled_step_takes_whole_output_steps_of_any_output_dt() -> None:
    """sim.dt_settled is an upper bound: the kernel's step spans the whole output intervals that
    fit in it (the outputs inside one repeat its end state), so no output_dt is refused."""
    from mars_lander_sim.core.model.forces import P_DT_SET
    from mars_lander_sim.core.model.params import fill, settled_step

    for upd, expected in (({"sim.dt_settled": 0.0025}, 0.002), ({"sim.output_dt": 0.01}, 0.0)):
        cfg = load_lander_config().with_updates(**upd)
        assert settled_step(cfg.sim) == pytest.approx(expected, abs=1e-15)
        assert fill(cfg, build_geometry(cfg), True, 0.1)[P_DT_SET] == pytest.approx(expected, abs=1e-15)


@pytest.mark.parametrize(("dt_settled", "output_dt", "expected"), [
    (0.005, 0.001, 0.005), (0.005, 0.002, 0.004), (0.005, 0.0025, 0.005), (0.005, 0.005, 0.0),
    (0.005, 0.01, 0.0), (0.0, 0.001, 0.0)])
def test_settled_step_is_the_whole_output_steps_that_fit(dt_settled, output_dt, expected) -> None:
    from types import SimpleNamespace

    from mars_lander_sim.core.model.params import settled_step

    assert settled_step(SimpleNamespace(dt_settled=dt_settled, output_dt=output_dt)) == pytest.approx(expected, abs=1e-15)


def _soil_points(n_pts: int) -> tuple[np.ndarray, np.ndarray]:
    """par and n_pts loaded disc points on level ground (normal +z), 80 mm deep (F_n ~ 8.5 kN in
    all), equal weights: the rows `contact_disc` stores."""
    from mars_lander_sim.core.model.forces import P_CN, P_EPS, P_K
    from mars_lander_sim.core.model.params import fill

    cfg = load_lander_config()
    par = fill(cfg, build_geometry(cfg), False, 0.1)
    pts = np.zeros((n_pts, 7))
    pts[:, 2] = 1.0                       # normal
    pts[:, 5] = 1.0 / n_pts               # weight
    pts[:, 6] = 0.08                      # penetration, m
    pts[:, 3] = par[P_K] * pts[:, 5] * 0.08 ** par[P_EPS]   # elastic force wm K delta^eps, N (Eq. 2)
    pts[:, 4] = par[P_CN] * pts[:, 5]     # normal damping wm C_n (past the ramp), N s/m
    return par, pts


def test_implicit_friction_solves_the_end_of_step_equation() -> None:
    """The footpad update with the soil's damping and friction at the END-of-step velocity
    (sim.impact_friction 'implicit'): v' satisfies m v' + dt D(v') = b to rounding, and the
    friction in D(v') is Eq. 2's mu F_n v_t / sqrt(|v_t|^2 + v0^2) + c_t delta v_t at v'."""
    from mars_lander_sim.core.model.forces import P_CT, P_MU, P_V0, implicit_friction, soil_damping_force

    par, pts = _soil_points(19)
    mp, dt = 4.0, 2e-4
    b = (mp * 1.0, mp * 0.2, mp * -0.3 + dt * 1.0e4)  # a pad sliding at 1 m/s, pushed down
    J = np.zeros((3, 3))
    v = implicit_friction(par, pts, 19, mp, dt, *b, 0.0, 0.0, 0.0, J)
    x, D = np.array(v[:3]), np.array(v[3:])
    assert np.allclose(mp * x + dt * D, b, rtol=0, atol=1e-9)
    R = np.array(soil_damping_force(par, pts, 19, *x, J))
    assert np.allclose(R, D, rtol=1e-12)
    fn = pts[:, 3] - pts[:, 4] * x[2]
    vt = np.array([x[0], x[1], 0.0])
    fric = (par[P_MU] * fn.sum() / np.sqrt(vt @ vt + par[P_V0] ** 2) + par[P_CT] * 0.08) * vt
    assert np.allclose(D[:2], fric[:2], rtol=1e-9)
    assert D[2] == pytest.approx(pts[:, 4].sum() * x[2], rel=1e-9)
    assert 0.0 < x[0] < 1.0 and fn.min() > 0.0   # friction brakes the sliding pad, still loaded


def test_implicit_friction_sticks_a_pad_that_friction_can_hold() -> None:
    """A small tangential push on a loaded pad: the end-of-step solution creeps at far below the
    smoothing speed v0 (stick), the friction balancing the push."""
    from mars_lander_sim.core.model.forces import P_V0, implicit_friction

    par, pts = _soil_points(7)
    mp, dt, push = 4.0, 1e-4, 50.0       # N, far below mu F_n
    J = np.zeros((3, 3))
    v = implicit_friction(par, pts, 7, mp, dt, dt * push, 0.0, 0.0, 0.0, 0.0, 0.0, J)
    assert 0.0 < v[0] < 0.1 * par[P_V0]
    assert v[3] == pytest.approx(push, rel=0.15)   # the friction carries the push (inertia: the rest)


def test_impact_friction_switch_from_config() -> None:
    """sim.impact_friction selects the kernel slot; an unknown reading is one ConfigError naming the field."""
    from mars_lander_sim.common.errors import ConfigError
    from mars_lander_sim.core.model.forces import P_FRIC_IMPL
    from mars_lander_sim.core.model.params import fill

    for reading, slot in (("lagged", 0.0), ("implicit", 1.0)):
        cfg = load_lander_config().with_updates(**{"sim.impact_friction": reading})
        assert fill(cfg, build_geometry(cfg), True, 0.1)[P_FRIC_IMPL] == slot
    with pytest.raises(ConfigError, match="impact_friction"):
        load_lander_config().with_updates(**{"sim.impact_friction": "newton"})


def test_recontact_step_switches_from_config() -> None:
    """sim.impact_fine_window, sim.recontact_dt and sim.recontact_integrator fill their kernel
    slots; the defaults are the fine step itself (the session-6 stepping); a step that does not
    divide sim.output_dt or an unknown integrator is one ConfigError naming the field."""
    from mars_lander_sim.common.errors import ConfigError
    from mars_lander_sim.core.model.forces import (P_CRUSH_HOLD, P_DT_FINE, P_DT_HOLD, P_FINE_WIN, P_FINE_WIN2,
                                                   P_FRIC_HOLD, P_IMPL_HOLD, P_SINK_FINE)
    from mars_lander_sim.core.model.params import fill

    cfg = load_lander_config()
    par = fill(cfg, build_geometry(cfg), True, 0.1)
    assert par[P_FINE_WIN2] == par[P_FINE_WIN] and par[P_DT_HOLD] == par[P_DT_FINE] and par[P_IMPL_HOLD] == 0.0
    assert (par[P_CRUSH_HOLD], par[P_SINK_FINE], par[P_FRIC_HOLD]) == (0.0, 0.0, 0.0)
    cfg = cfg.with_updates(**{"sim.impact_fine_window": 0.2, "sim.recontact_dt": 2.5e-4,
                              "sim.recontact_integrator": "stiff_implicit", "sim.crush_fine_hold": 0.05,
                              "sim.sink_fine": True, "sim.recontact_friction": "implicit"})
    par = fill(cfg, build_geometry(cfg), True, 0.1)
    assert (par[P_FINE_WIN2], par[P_DT_HOLD], par[P_IMPL_HOLD]) == (0.2, 2.5e-4, 1.0)
    assert (par[P_CRUSH_HOLD], par[P_SINK_FINE], par[P_FRIC_HOLD]) == (0.05, 1.0, 1.0)
    with pytest.raises(ConfigError, match="recontact_dt"):
        load_lander_config().with_updates(**{"sim.recontact_dt": 3e-4})
    with pytest.raises(ConfigError, match="recontact_integrator"):
        load_lander_config().with_updates(**{"sim.recontact_integrator": "rk4"})
    with pytest.raises(ConfigError, match="recontact_friction"):
        load_lander_config().with_updates(**{"sim.recontact_friction": "newton"})


def _drop(updates: dict[str, Any]) -> tuple[Stepper, Any]:
    from mars_lander_sim.core.conditions import case

    cond, ov = case("table4-1")
    cfg = load_lander_config().with_updates(**ov, **updates)
    from mars_lander_terrain.surface import PlaneSurface

    st = Stepper(cfg, cond, PlaneSurface(np.deg2rad(cond.alpha_s_deg), np.deg2rad(cond.beta_s_deg)),
                 thrusters_on=False, t_end=1.5)
    while not st.done:
        st.advance(np.zeros((1, 10)))
    return st, cond


def test_recontact_step_takes_the_rest_of_the_window() -> None:
    """With sim.impact_fine_window 0.1 s and sim.recontact_dt 2.5e-4 s (stiff-implicit) the fine
    step covers the first 0.1 s after first contact only (its count drops by the 0.4 s of window
    it no longer takes), the rest of the window runs on 2.5e-4 s (n_steps column 3), and the work
    ledger still closes to 1 % of the initial kinetic energy; at the defaults column 3 stays 0."""
    base, cond = _drop({})
    new, _ = _drop({"sim.impact_fine_window": 0.1, "sim.recontact_dt": 2.5e-4,
                    "sim.recontact_integrator": "stiff_implicit"})
    assert base.n_steps[0, 3] == 0
    assert base.n_steps[0, 0] - new.n_steps[0, 0] >= 0.4 / 5e-5 - 20
    assert new.n_steps[0, 3] >= 0.4 / 2.5e-4 - 4
    ke0 = 0.5 * new.geo.m_total * (cond.v_x ** 2 + cond.v_h ** 2)
    assert abs(new.energy_ledger()["residual"][0]) < 0.01 * ke0


def test_crush_and_sink_rearm_the_fine_step() -> None:
    """On the recontact step past a 0.05 s fine window, sim.crush_fine_hold (a strut crushing
    faster than sim.recontact_speed) and sim.sink_fine (a footpad on the ground sinking that fast)
    put the table4-1 drop back on dt_impact: more fine steps, fewer recontact steps, the ledger
    still closed to 1 %; and the implicit friction on that step (sim.recontact_friction) moves the
    crush by less than 1 mm."""
    short = {"sim.impact_fine_window": 0.05, "sim.recontact_dt": 2e-4}
    off, cond = _drop(short)
    on, _ = _drop({**short, "sim.crush_fine_hold": 0.05, "sim.sink_fine": True})
    fric, _ = _drop({**short, "sim.recontact_friction": "implicit"})
    assert on.n_steps[0, 0] > off.n_steps[0, 0] + 200 and on.n_steps[0, 3] < off.n_steps[0, 3]
    ke0 = 0.5 * on.geo.m_total * (cond.v_x ** 2 + cond.v_h ** 2)
    for st in (on, fric):
        assert abs(st.energy_ledger()["residual"][0]) < 0.01 * ke0
    assert abs(fric.dmax.max() - off.dmax.max()) < 1e-3


def test_the_parameter_table_of_docs_model_md_is_the_declared_one() -> None:
    """docs/model.md shows `params.markdown_table()` verbatim: a slot added without the docs fails here."""
    from pathlib import Path

    from mars_lander_sim.core.model.params import markdown_table

    doc = (Path(__file__).resolve().parents[1] / "docs" / "model.md").read_text()
    assert markdown_table().strip() in doc
