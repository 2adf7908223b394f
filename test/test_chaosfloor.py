"""The chaotic floor (diagnose/chaosfloor.py): the split of an ensemble's spread into the part the
single-axis pairs predict and the unpredictable rest, the horizon, the config. Fast (no simulation):

    python -m pytest test/test_chaosfloor.py -q
"""
from __future__ import annotations

from dataclasses import asdict

import numpy as np
import pytest

from mars_lander_sim.common.errors import ConfigError, DiagnoseError
from mars_lander_sim.core.conditions import LandingConditions
from mars_lander_sim.diagnose import chaosfloor as cf
from mars_lander_sim.diagnose.uncertainty import ENSEMBLE_SEED, ensemble_coefficients, perturbed_conditions

CFG = cf.FloorConfig(scale=1.0, frac=0.5, noise_units=1.0, hold_s=0.1, smooth_s=0.02)


def _ensemble(n_fields: int = 4, K: int = 16, T: int = 1000, chaos_from: int | None = None, seed: int = 0):
    """A synthetic ensemble on T samples of 1 ms: a smooth response (linear + quadratic per axis) and,
    from ``chaos_from`` on, a growing part of its own per draw / pair (independent directions)."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) * 1e-3
    J = np.stack([np.sin(2 * np.pi * (i + 1) * t) * 5.0 for i in range(n_fields)])   # (n, T)
    H = np.stack([np.cos(2 * np.pi * (i + 2) * t) * 0.5 for i in range(n_fields)])
    z = rng.standard_normal((K, n_fields))

    def resp(c: np.ndarray) -> np.ndarray:
        return c @ J + (c ** 2) @ H

    plus = np.stack([resp(np.eye(n_fields)[i]) for i in range(n_fields)])
    minus = np.stack([resp(-np.eye(n_fields)[i]) for i in range(n_fields)])
    draws = np.stack([resp(zj) for zj in z])
    if chaos_from is not None:
        g = np.where(np.arange(T) >= chaos_from, np.expm1((np.arange(T) - chaos_from) * 0.02), 0.0)
        plus = plus + g * rng.standard_normal((n_fields, 1)) * np.sin(7 * t + rng.uniform(0, 6, (n_fields, 1)))
        minus = minus + g * rng.standard_normal((n_fields, 1)) * np.sin(7 * t + rng.uniform(0, 6, (n_fields, 1)))
        draws = draws + g * rng.standard_normal((K, 1)) * np.sin(7 * t + rng.uniform(0, 6, (K, 1)))
    return t, plus[..., None], minus[..., None], draws[..., None], z


def test_linear_quadratic_ensemble_has_no_unexplained_spread():
    t, p, m, d, z = _ensemble()
    v_u, v_d = cf.split_spread(p, m, d, z)
    assert v_d.max() > 10.0
    assert v_u.max() < 1e-20 * v_d.max() + 1e-20  # a second-order response without cross terms is predicted exactly


def test_chaotic_part_is_unexplained_and_sets_the_horizon():
    t, p, m, d, z = _ensemble(chaos_from=600)
    v_u, v_d = cf.split_spread(p, m, d, z)
    assert np.all(v_u[:600] < 1e-20)
    assert v_u[900:].min() > 1.0
    u, dt = {"c": v_u[:, 0]}, {"c": v_d[:, 0]}
    t_h, bad = cf.horizon(t, u, dt, 0.0, CFG)
    assert t_h is not None and 0.6 < t_h < 0.9
    assert not bad[:600].any()


def test_linear_ensemble_has_no_horizon_and_zero_floor():
    t, p, m, d, z = _ensemble()
    v_u, v_d = cf.split_spread(p, m, d, z)
    t_h, bad = cf.horizon(t, {"c": v_u[:, 0]}, {"c": v_d[:, 0]}, 0.0, CFG)
    assert t_h is None and not bad.any()


def test_a_transient_burst_shorter_than_the_hold_sets_no_horizon():
    t = np.arange(1000) * 1e-3
    u = np.where((t > 0.27) & (t < 0.30), 50.0, 0.0)   # a 30 ms micro-slip burst in some draws only
    t_h, _ = cf.horizon(t, {"c": u}, {"c": u + 1.0}, 0.0, CFG)
    assert t_h is None


def test_ensemble_coefficients_are_the_draws_of_perturbed_conditions():
    cond = LandingConditions(v_x=2.8, v_h=1.0, theta_x_deg=45.0)
    std = {"v_x": 0.05, "v_h": 0.03, "theta_x_deg": 0.3, "omega_x_dps": 0.0}
    conds, n_fields = perturbed_conditions(cond, std, 5)
    z = ensemble_coefficients(n_fields, 5, ENSEMBLE_SEED)
    fields = [f for f in std if std[f] > 0]
    base = asdict(cond)
    got = np.array([[(asdict(c)[f] - base[f]) / std[f] for f in fields] for c in conds[1 + 2 * n_fields:]])
    np.testing.assert_allclose(got, z, rtol=1e-9, atol=1e-9)


def test_split_spread_refuses_mismatched_shapes():
    with pytest.raises(DiagnoseError, match="split_spread: pairs"):
        cf.split_spread(np.zeros((3, 5)), np.zeros((3, 5)), np.zeros((4, 5)), np.zeros((4, 2)))


def test_shipped_config_present_and_valid():
    c = cf.load_floor()
    assert c.scale > 0 and 0 < c.frac < 1 and c.hold_s > 0 and isinstance(c.enabled, bool)
    assert "calibrate_chaosfloor.py fit" in c.calibration


def test_bad_config_is_one_line_naming_the_field(tmp_path):
    p = tmp_path / "f.yaml"
    p.write_text("scale: -1\nfrac: 0.5\nnoise_units: 1\nhold_s: 0.1\nsmooth_s: 0.02\n")
    with pytest.raises(ConfigError, match="scale"):
        cf.load_floor(p)
