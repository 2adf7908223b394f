"""The delete-one-group jackknife of a whitened fit skips a group outside which the term does not act
(localfit.NO_ACTION_SHARE; session 16: an accelerometer drift's std went to 19.5 m/s^3 from 0.16
because the whitening leaked 5.7e-4 of its information into the other channels) and keeps one that
carries nearly, not all, of it (a leg friction's own strokes: the body's motion holds 0.7 %)."""
from __future__ import annotations

import numpy as np

from mars_lander_sim.diagnose.localfit import group_jackknife_cov


def _problem(leak: float, seed: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two parameters, group 0 carries them; groups 1-3 see them scaled by ``leak``."""
    rng = np.random.default_rng(seed)
    n = 400
    groups = np.repeat(np.arange(4), n // 4).astype(float)
    J = rng.normal(size=(n, 2))
    J[groups > 0] *= leak
    z = rng.normal(size=n)
    return J, z, groups


def test_a_sensor_like_term_is_not_jackknifed_over_the_whitenings_leakage() -> None:
    Jw, z, g = _problem(leak=1e-2)          # whitened: ~3e-4 of the information left without group 0
    J_raw = Jw.copy()
    J_raw[g > 0] = 0.0                      # the term itself acts on group 0 only
    naive = np.sqrt(np.diag(np.linalg.inv(Jw.T @ Jw)))
    old = group_jackknife_cov(Jw, z, g)      # without J_raw: the leakage step is taken
    new = group_jackknife_cov(Jw, z, g, J_raw=J_raw)
    assert old is not None and np.all(np.sqrt(np.diag(old)) > 10.0 * naive)
    assert new is not None and np.all(np.sqrt(np.diag(new)) < 3.0 * naive)


def test_a_group_holding_nearly_all_is_still_deleted_when_the_term_acts_elsewhere() -> None:
    Jw, z, g = _problem(leak=5e-2)          # ~0.7 % of the information outside group 0, in the physics
    with_raw = group_jackknife_cov(Jw, z, g, J_raw=Jw)
    without = group_jackknife_cov(Jw, z, g)
    assert with_raw is not None and without is not None and np.allclose(with_raw, without)


def test_groups_that_share_the_information_are_all_deleted() -> None:
    J, z, g = _problem(leak=1.0)            # four equal groups: each removal leaves 3/4
    C = group_jackknife_cov(J, z, g, J_raw=J)
    assert C is not None and np.all(np.isfinite(C)) and np.all(np.diag(C) > 0)
