"""The second-order fine kick, sim.fine_scheme: sdirk2 (core/model/kick.py; docs/performance.md,
"The fine kick, session 9"): the rule itself on a footpad's velocity equation, its slot, and on
the table4-1 drop its work ledger and its accuracy against a converged solution."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.core.model.geometry import build_geometry
from test_kernel_switches import _drop  # the table4-1 drop with config updates, 1.5 s


def _kick(m: float, c: float, dt: float, u: float, g: float) -> float:
    """sdirk2_pad on m dv/dt = g - c v along x only (frozen coefficient), m/s."""
    from mars_lander_sim.core.model.kick import sdirk2_pad

    C = np.diag([c, c, c])
    out = sdirk2_pad(np.zeros(80), np.zeros((1, 7)), 0, False, m, dt, C, np.zeros((3, 3)), u, 0.0, 0.0, g, 0.0, 0.0,
                     0.0, 0.0, 0.0)
    return float(out[0])


def _exact(m: float, c: float, dt: float, u: float, g: float) -> float:
    """The exact v(dt) of m v' = g - c v, v(0) = u (m/s)."""
    return g / c + (u - g / c) * math.exp(-c / m * dt)


def _backward_euler(m: float, c: float, dt: float, u: float, g: float) -> float:
    """The explicit gear's own kick (backward Euler in the damping), m/s."""
    return (m * u + dt * g) / (m + dt * c)


def test_kick_is_second_order_and_l_stable() -> None:
    """Without damping the kick is u + dt g / m exactly; with light damping (c dt / m = 0.1-0.4)
    its local error falls ~8x per halving of the step (third order: a second-order rule) where
    backward Euler's falls ~4x; with a stiff one (c dt / m = 1e6) the start-of-step velocity's
    transient is damped by > 1e5 (L-stable: the result is the quasi-static g / c)."""
    m, u, g = 4.0, -2.0, 3.0e3  # kg, m/s, N
    assert _kick(m, 0.0, 2e-4, u, g) == pytest.approx(u + 2e-4 * g / m, rel=1e-12)
    c = 2.0e3  # N s/m
    e = [abs(_kick(m, c, dt, u, g) - _exact(m, c, dt, u, g)) for dt in (8e-4, 4e-4, 2e-4)]
    assert 6.0 < e[0] / e[1] < 10.0 and 6.0 < e[1] / e[2] < 10.0
    be = [abs(_backward_euler(m, c, dt, u, g) - _exact(m, c, dt, u, g)) for dt in (4e-4, 2e-4)]
    assert 3.0 < be[0] / be[1] < 5.0 and e[2] < 0.1 * be[1]
    c, dt = 1.0e6 * m / 2e-4, 2e-4  # the trapezoid's factor would be -1: the transient rings
    assert abs(_kick(m, c, dt, u, g) - g / c) < 1e-5 * abs(u - g / c)


def test_sdirk2_fills_its_slot() -> None:
    """sim.fine_scheme sdirk2 is slot 62's value 2 (euler 0, verlet 1; the default euler)."""
    from mars_lander_sim.core.model.forces import P_VERLET
    from mars_lander_sim.core.model.params import fill

    cfg = load_lander_config()
    assert fill(cfg, build_geometry(cfg), True, 0.1)[P_VERLET] == 0.0
    cfg = cfg.with_updates(**{"sim.fine_scheme": "sdirk2"})
    assert fill(cfg, build_geometry(cfg), True, 0.1)[P_VERLET] == 2.0


def test_sdirk2_drop_keeps_the_ledger_and_halves_better() -> None:
    """On the table4-1 drop the sdirk2 step's work ledger closes to 1e-4 of the initial kinetic
    energy (euler's: 1.6e-4 at 5e-5 s) and halving its step (1e-4 -> 5e-5 s) moves the largest
    crush less than a third as much as it moves euler's (a first-order step's change is its whole
    error at the finer step; docs/performance.md, "The fine kick, session 9")."""
    e1, cond = _drop({"sim.dt_impact": 1e-4})
    e2, _ = _drop({})
    k1, _ = _drop({"sim.dt_impact": 1e-4, "sim.fine_scheme": "sdirk2"})
    k2, _ = _drop({"sim.fine_scheme": "sdirk2"})
    ke0 = 0.5 * k2.geo.m_total * (cond.v_x ** 2 + cond.v_h ** 2)
    for st in (k1, k2):
        assert abs(st.energy_ledger()["residual"][0]) < 1e-4 * ke0
    assert abs(k1.dmax.max() - k2.dmax.max()) < abs(e1.dmax.max() - e2.dmax.max()) / 3
    assert not np.array_equal(k2.r, e2.r)
