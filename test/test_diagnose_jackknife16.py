"""The delete-one-group jackknife skips a group that carries (nearly) all of a parameter
(localfit.MIN_INFO_SHARE; session 16: an accelerometer drift's std went to 19.5 m/s^3 from 0.16
because the whitening leaked 5.7e-4 of its information into the other channels)."""
from __future__ import annotations

import numpy as np

from mars_lander_sim.diagnose.localfit import MIN_INFO_SHARE, group_jackknife_cov


def _problem(leak: float, seed: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two parameters, group 0 carries them; groups 1-3 see them scaled by ``leak``."""
    rng = np.random.default_rng(seed)
    n = 400
    groups = np.repeat(np.arange(4), n // 4).astype(float)
    J = rng.normal(size=(n, 2))
    J[groups > 0] *= leak
    z = rng.normal(size=n)
    return J, z, groups


def test_a_group_left_with_leakage_only_is_not_deleted() -> None:
    J, z, g = _problem(leak=1e-2)           # without group 0: ~3e-4 of the information left
    A = J.T @ J
    J0 = J[g == 0]
    assert np.min(np.diag(A - J0.T @ J0) / np.diag(A)) < MIN_INFO_SHARE
    C = group_jackknife_cov(J, z, g)
    naive = np.sqrt(np.diag(np.linalg.inv(A)))
    # the three leakage groups alone: their delete-one steps are tiny, so the spread stays near the fit's own
    assert C is not None and np.all(np.sqrt(np.diag(C)) < 3.0 * naive)


def test_groups_that_share_the_information_are_all_deleted() -> None:
    J, z, g = _problem(leak=1.0)            # four equal groups: each removal leaves 3/4
    C = group_jackknife_cov(J, z, g)
    assert C is not None and np.all(np.isfinite(C)) and np.all(np.diag(C) > 0)
