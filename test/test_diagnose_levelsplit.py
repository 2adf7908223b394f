"""Check 7 (diagnose/levelsplit.py): a sensor law's constants alike at high and low signal levels."""
from __future__ import annotations

import numpy as np
import pytest

from mars_lander_sim.diagnose.levelsplit import LEVEL_Z, applies, level_check


def _case(read, seed: int = 3, sigma: float = 0.3):
    """A 1 s accelerometer record at 1 kHz (a 80 m/s^2 impact over 3.7 m/s^2 of standing), read by
    ``read``, fitted with a scale factor s: J = f / sigma, z the residual at the least-squares s."""
    t = np.arange(0.0, 1.0, 1e-3)
    f = 3.7 + 76.0 * np.exp(-0.5 * ((t - 0.05) / 0.012) ** 2)
    rec = read(f) + np.random.default_rng(seed).normal(0.0, sigma, t.size)
    J = (f / sigma)[:, None]
    s = float(np.linalg.lstsq(J, (rec - f) / sigma, rcond=None)[0][0])
    z = (f * (1.0 + s) - rec) / sigma
    blocks = np.floor(t / 0.02)
    return level_check(J, z, blocks, None, ["s_z"]), s


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_true_scale_factor_passes(seed):
    out, s = _case(lambda f: 1.12 * f, seed)
    assert s == pytest.approx(0.12, abs=0.01)
    assert out["ok"] and out["max_abs_z"] < 3.0


def test_a_saturated_channel_fails_though_a_scale_fits_its_peak():
    out, s = _case(lambda f: np.minimum(f, 0.7 * f.max()))
    assert s < -0.05                             # the scale factor "explains" the clipped peak
    assert not out["ok"] and out["max_abs_z"] > LEVEL_Z
    p = out["params"]["s_z"]
    assert p["step_high"] < 0.0 < p["step_low"]  # the peak wants less scale, the standing part none


def test_conditions_error_common_to_both_levels_is_allowed_for():
    t = np.arange(0.0, 1.0, 1e-3)
    f = 3.7 + 76.0 * np.exp(-0.5 * ((t - 0.05) / 0.012) ** 2)
    J = (f / 0.3)[:, None]
    u = J[:, 0] * 0.02 * (t < 0.1)               # a basis column that looks like a scale at the peak only
    z = u.copy()
    blocks = np.floor(t / 0.02)
    without = level_check(J, z, blocks, None, ["s_z"])
    with_u = level_check(J, z, blocks, u[:, None], ["s_z"])
    assert with_u["params"]["s_z"]["sd_difference"] > without["params"]["s_z"]["sd_difference"]


def test_only_sensor_terms_are_judged():
    from mars_lander_sim.diagnose.candidates import candidate_library
    from mars_lander_sim.diagnose.sensors import SENSOR_CANDIDATES

    assert all(applies(c) for c in SENSOR_CANDIDATES)
    assert not any(applies(c) for c in candidate_library().values())
