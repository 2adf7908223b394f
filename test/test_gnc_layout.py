"""The dynamics' thruster layout (mars_lander_sim.core.model.geometry) against the law's sign contract.

For each thruster, the torque of a unit thrust about the main body's centre of mass, r x d, is
projected on the paper's control axes (X_c, Y_c, Z_c); its component along
`law.torque_directions()` must be the Eq. 4 arm (L1 for A, L2 for B), and the two thrusters of a
B pair must cancel each other's off-axis torque. Then the law, fed through the real layout,
must be restoring about every axis (Eq. 3-4 with the applied torque r x F).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mars_lander_gnc.law import PaperAttitudeLaw, load_gnc_config, torque_directions
from mars_lander_sim.common import frames
from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.core.model.geometry import build_geometry

PAIRS = [(2, 3), (4, 5), (6, 7), (8, 9)]  # B1/B2, B3/B4, B5/B6, B7/B8


@pytest.fixture(scope="module")
def unit_torques() -> np.ndarray:
    """Torque (10, 3) N m per N of each thruster on (X_c, Y_c, Z_c), about the CoM."""
    geo = build_geometry(load_lander_config())
    tau_body = np.cross(geo.thruster_pos, geo.thruster_dir)
    return frames.control_rates_from_body(tau_body)  # the body -> control-axes projection


def test_main_axis_component_is_the_eq4_arm(unit_torques: np.ndarray) -> None:
    gains = load_gnc_config()
    along = np.einsum("ij,ij->i", unit_torques, torque_directions())
    np.testing.assert_allclose(along, gains.torque_arms(), rtol=1e-9)


def test_b_pairs_cancel_off_axis_torque(unit_torques: np.ndarray) -> None:
    dirs = torque_directions()
    for i, j in PAIRS:
        pair = unit_torques[i] + unit_torques[j]
        off = pair - np.dot(pair, dirs[i]) * dirs[i]
        np.testing.assert_allclose(off, 0.0, atol=1e-9)


def test_a_thrusters_cross_coupling_is_bounded(unit_torques: np.ndarray) -> None:
    # A1/A2 push tangentially above the CoM, so they also tilt the lander (r_z x F): measured
    # here and bounded to below the yaw arm; Eq. 4 ignores it (as the paper does).
    dirs = torque_directions()
    for i in (0, 1):
        off = unit_torques[i] - np.dot(unit_torques[i], dirs[i]) * dirs[i]
        assert np.linalg.norm(off) < 1.21


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("sign", [-1.0, 1.0])
def test_law_through_the_real_layout_is_restoring(unit_torques: np.ndarray, axis: int, sign: float) -> None:
    law = PaperAttitudeLaw(load_gnc_config())
    e = np.zeros((1, 3))
    e[0, axis] = sign * math.radians(2.0)
    for att, rate in [(e, np.zeros((1, 3))), (np.zeros((1, 3)), e)]:
        tau = law(0.0, att, rate, [True])[0] @ unit_torques
        assert tau[axis] * sign < 0.0, f"axis {axis} sign {sign}: applied {tau}"
