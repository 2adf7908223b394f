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
