"""The session-8 switches of the fine step (docs/performance.md, "The fine step, session 8"):
sim.fine_scheme (euler | verlet: drift-kick-drift on the explicit-gear steps) and
sim.recontact_tol (m/s: the recontact step's local error bound on the body's velocity)."""

from __future__ import annotations


import numpy as np
import pytest

from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.core.model.geometry import build_geometry
from test_kernel_switches import _drop  # the table4-1 drop with config updates, 1.5 s


def test_fine_step_switches_fill_their_slots() -> None:
    """The defaults are the session-7 stepping (euler, no bound); the switches fill slots 62-63;
    an unknown scheme or a negative bound is one ConfigError naming the field."""
    from mars_lander_sim.common.errors import ConfigError
    from mars_lander_sim.core.model.forces import P_HOLD_TOL, P_VERLET
    from mars_lander_sim.core.model.params import fill

    cfg = load_lander_config()
    par = fill(cfg, build_geometry(cfg), True, 0.1)
    assert (par[P_VERLET], par[P_HOLD_TOL]) == (0.0, 0.0)
    cfg = cfg.with_updates(**{"sim.fine_scheme": "verlet", "sim.recontact_tol": 2e-5})
    par = fill(cfg, build_geometry(cfg), True, 0.1)
    assert (par[P_VERLET], par[P_HOLD_TOL]) == (1.0, 2e-5)
    with pytest.raises(ConfigError, match="fine_scheme"):
        load_lander_config().with_updates(**{"sim.fine_scheme": "rk4"})
    with pytest.raises(ConfigError, match="recontact_tol"):
        load_lander_config().with_updates(**{"sim.recontact_tol": -1e-5})


#: a recontact step four fine steps long on the rest of the window past 0.05 s (table4-1)
SHORT = {"sim.impact_fine_window": 0.05, "sim.recontact_dt": 2e-4}


def test_recontact_tol_puts_the_error_back_on_the_fine_step() -> None:
    """A bound far above every step's error (10 m/s) leaves the recontact stepping exactly as it
    is without one (same steps, same trajectory); below the fine step's own local error (1e-6 m/s)
    every recontact step goes back on dt_impact; in between (4e-5 m/s) part of them, the crush
    no farther from the all-fine stepping's than without the bound; the work ledger closes to 1 %
    of the initial kinetic energy."""
    off, cond = _drop(SHORT)
    loose, _ = _drop({**SHORT, "sim.recontact_tol": 10.0})
    mid, _ = _drop({**SHORT, "sim.recontact_tol": 4e-5})
    tight, _ = _drop({**SHORT, "sim.recontact_tol": 1e-6})
    fine, _ = _drop({})
    assert np.array_equal(off.n_steps, loose.n_steps)
    assert np.array_equal(off.r, loose.r) and np.array_equal(off.dmax, loose.dmax)
    assert off.n_steps[0, 3] > 1000 and tight.n_steps[0, 3] == 0
    assert 0.1 * off.n_steps[0, 3] < mid.n_steps[0, 3] < 0.95 * off.n_steps[0, 3]
    # each recontact step not taken is four fine steps (2e-4 / 5e-5)
    assert mid.n_steps[0, 0] - off.n_steps[0, 0] == 4 * (off.n_steps[0, 3] - mid.n_steps[0, 3])
    assert abs(mid.dmax.max() - fine.dmax.max()) <= abs(off.dmax.max() - fine.dmax.max())
    ke0 = 0.5 * mid.geo.m_total * (cond.v_x ** 2 + cond.v_h ** 2)
    assert abs(mid.energy_ledger()["residual"][0]) < 0.01 * ke0


def test_verlet_fine_step_keeps_the_ledger_and_the_crush() -> None:
    """The drift-kick-drift fine step on the table4-1 drop: the work ledger closes to 1 % of the
    initial kinetic energy (measured: 6e-6 of it, Euler 1.6e-4) and the crush is within 1 mm of the
    semi-implicit Euler step's."""
    euler, cond = _drop({})
    verlet, _ = _drop({"sim.fine_scheme": "verlet"})
    ke0 = 0.5 * verlet.geo.m_total * (cond.v_x ** 2 + cond.v_h ** 2)
    assert abs(verlet.energy_ledger()["residual"][0]) < 0.01 * ke0
    assert abs(verlet.dmax.max() - euler.dmax.max()) < 1e-3
    assert not np.array_equal(verlet.r, euler.r)
