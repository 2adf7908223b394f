"""The gear's unloading stiffness (issue 14, the hop): secondary_strut.unloading_stiffness_factor
and buffer_rod.unloading_stiffness_factor. The loading curves (Eq. 1 / Fig. 4, Fig. 6) are the
same for every factor; below the crush the cushion and the rod spring back along factor x the
curve's initial slope, so a strut loaded and unloaded returns 1/factor of the elastic energy
F^2 / 2 k_s; factor 1 is the physics before the switch, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from mars_lander_sim.common.errors import ConfigError
from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.core.model.forces import _slope, _table, rod_moment, secondary_strut
from mars_lander_sim.core.model.geometry import build_geometry


def _strut_cycle(unload: float, d_peak: float = 0.020, n: int = 4001) -> tuple[float, float, float]:
    """Quasi-static cycle of one secondary strut (no damping): compression 0 -> d_peak -> 0.
    Returns the work put in on loading (J), the work given back on unloading (J) and the force at
    the peak (N); trapezoidal rule over n points per branch."""
    geo = build_geometry(load_lander_config())
    tab, xmax, ks = geo.strut.y, geo.strut.x_max, geo.strut_k
    dmax = 0.0
    up = np.linspace(0.0, d_peak, n)
    f_up = np.empty(n)
    for k, D in enumerate(up):
        f_up[k], dmax, _, _ = secondary_strut(D, dmax, 0.0, 0.0, ks, 0.0, False, tab, xmax, 2.0e7, unload * ks)
    down = up[::-1]
    f_dn = np.empty(n)
    for k, D in enumerate(down):
        f_dn[k], dmax, _, _ = secondary_strut(D, dmax, 0.0, 0.0, ks, 0.0, False, tab, xmax, 2.0e7, unload * ks)
    w_in = float(np.sum(0.5 * (f_up[1:] + f_up[:-1]) * np.diff(up)))
    w_out = float(np.sum(0.5 * (f_dn[1:] + f_dn[:-1]) * -np.diff(down)))
    return w_in, w_out, float(f_up[-1])


def test_strut_unloaded_returns_less_energy_with_the_factor() -> None:
    """Loading is the same curve; the springback energy is F^2 / (2 factor k_s) (Eq. 1 below D_max)."""
    ks = build_geometry(load_lander_config()).strut_k
    w1_in, w1_out, f1 = _strut_cycle(1.0)
    w10_in, w10_out, f10 = _strut_cycle(10.0)
    assert w10_in == w1_in and f10 == f1  # the loading curve does not depend on the factor
    assert 7.2e3 < f1 < 7.8e3  # Fig. 4 curve: 7.2 kN at 15 mm, 7.8 at 40 (7.35 at 20 mm)
    assert w1_out == pytest.approx(f1 ** 2 / (2 * ks), rel=2e-3)  # 3.8 J of about 130 J put in
    assert w10_out == pytest.approx(f1 ** 2 / (2 * 10 * ks), rel=2e-2)
    assert w10_out < 0.11 * w1_out


def test_strut_factor_one_is_the_old_formula() -> None:
    """Unloading branch: fs = F_S(D_max) - k_s (D_max - D), tangent k_s, as before (to the last
    ulp of fastmath; the call without the factor is the same bit for bit); a
    factor > 1 steepens the slope and the tangent by the factor (the stiff-implicit gear uses it)."""
    geo = build_geometry(load_lander_config())
    tab, xmax, ks = geo.strut.y, geo.strut.x_max, geo.strut_k
    for D, dmax in ((0.0199, 0.02), (0.0396, 0.04), (0.1, 0.1)):
        fs, dm, kt, _ = secondary_strut(D, dmax, 0.0, 0.0, ks, 0.0, False, tab, xmax, 0.0, 1.0 * ks)
        old = _table(tab, xmax, dmax) - ks * (dmax - D) if D < dmax else _table(tab, xmax, D)
        assert fs == pytest.approx(old, rel=1e-15, abs=1e-9) and dm == dmax  # fastmath: last ulp
        assert kt == pytest.approx(ks if D < dmax else _slope(tab, xmax, D), rel=1e-15)
        assert (fs, dm, kt) == secondary_strut(D, dmax, 0.0, 0.0, ks, 0.0, False, tab, xmax, 0.0)[:3]
    fs30, _, kt30, _ = secondary_strut(0.0399999, 0.04, 0.0, 0.0, ks, 0.0, False, tab, xmax, 0.0, 30.0 * ks)
    assert kt30 == 30.0 * ks
    assert fs30 == pytest.approx(_table(tab, xmax, 0.04) - 30.0 * ks * 1e-7, rel=1e-12)


def test_rod_unloading_slope_and_unchanged_loading_curve() -> None:
    """Fig. 6 rod: on loading M = M_E(a) for every factor; on unloading M = k_u (a - alpha_p)
    with k_u = factor k_r; factor 1 returns exactly the old M = k_r (a - alpha_p)."""
    geo = build_geometry(load_lander_config())
    tab, xmax, kr = geo.rod_moment.y, geo.rod_moment.x_max, geo.rod_k
    rev = 2.5e3
    a_up = np.radians(np.linspace(0.0, 6.0, 601))
    out: dict[float, tuple[list[float], float]] = {}
    for f in (1.0, 10.0):
        alp, m_up = 0.0, []
        for a in a_up:
            M, alp, _ = rod_moment(float(a), alp, kr, rev, False, tab, xmax, f * kr)
            m_up.append(M)
        out[f] = (m_up, alp)
        a_peak = float(a_up[-1])
        m_peak = _table(tab, xmax, a_peak)
        assert m_up[-1] == pytest.approx(m_peak, rel=1e-12)
        assert alp == pytest.approx(a_peak - m_peak / (f * kr), rel=1e-12)
        # unloading by 0.01 deg: the elastic slope is f k_r, the tangent too
        M, alp2, kt = rod_moment(a_peak - np.radians(0.01), alp, kr, rev, False, tab, xmax, f * kr)
        assert alp2 == alp and kt == f * kr
        assert M == pytest.approx(m_peak - f * kr * np.radians(0.01), rel=1e-9)
        if f == 1.0:
            assert M == kr * (a_peak - np.radians(0.01) - alp)  # the old formula, exactly
    assert np.allclose(out[1.0][0], out[10.0][0], rtol=1e-12, atol=1e-9)  # loading curve unchanged
    # springback angle (rod back to M = 0): 1/factor of the elastic one
    spring1 = a_up[-1] - out[1.0][1]
    spring10 = a_up[-1] - out[10.0][1]
    assert spring10 == pytest.approx(spring1 / 10.0, rel=1e-9)


@pytest.mark.parametrize("field", ["secondary_strut", "buffer_rod"])
def test_factor_below_one_is_refused(field: str) -> None:
    """A factor < 1 would make the unloading softer than the loading onset (more springback
    than elastic): refused with one message naming the field."""
    with pytest.raises(ConfigError, match=f"{field}.unloading_stiffness_factor"):
        load_lander_config().with_updates(**{f"{field}.unloading_stiffness_factor": 0.5})


def test_default_is_one() -> None:
    """config/lander.yaml keeps factor 1 on both (the old physics): the thrusters-on likelihood
    preferred x10 by 0.4 units only at 600 samples, below the protocol's 2 (docs/fidelity.md)."""
    cfg = load_lander_config()
    assert cfg.secondary_strut.unloading_stiffness_factor == 1.0
    assert cfg.buffer_rod.unloading_stiffness_factor == 1.0
