"""Tests of the paper's attitude law (Eq. 3-4, Table 2) in mars_lander_gnc.law."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mars_lander_gnc.errors import GncConfigError, GncInputError
from mars_lander_gnc.law import (
    THRUSTER_NAMES,
    PaperAttitudeLaw,
    PaperGains,
    applied_torque,
    gains_from_mapping,
    load_gnc_config,
    thrusts_eq4,
    torque_directions,
    torques_eq3,
)

DEG = math.pi / 180.0


@pytest.fixture()
def gains() -> PaperGains:
    return load_gnc_config()


def test_table2_values_loaded_and_converted_to_si(gains: PaperGains) -> None:
    assert gains.a_nm_per_deg == 17.45 and gains.f_m2_n == 200.0 and gains.l1_m == 1.21
    # 17.45 N m/deg ~ 1000 N m/rad, 12.21 ~ 700, 26.18 ~ 1500 (Table 2 read per degree)
    assert gains.a == pytest.approx(1000.0, rel=1e-3)
    assert gains.b == pytest.approx(700.0, rel=1e-3)
    assert gains.k1 == pytest.approx(1500.0, rel=1e-3)
    assert gains.k2 == pytest.approx(1000.0, rel=1e-3)
    assert gains.control_period_s == pytest.approx(0.01)


def test_eq3_known_numbers_by_hand(gains: PaperGains) -> None:
    att = np.array([[1.0 * DEG, -2.0 * DEG, 0.5 * DEG]])
    rates = np.array([[0.1 * DEG, 0.3 * DEG, -1.0 * DEG]])
    T = torques_eq3(att, rates, gains)
    # T_X = 17.45*1 + 26.18*0.1 ; T_Y = 12.21*(-2) + 17.45*0.3 ; T_Z = 12.21*0.5 - 17.45*1
    np.testing.assert_allclose(T[0], [20.068, -19.185, -11.345], rtol=1e-12)


def test_eq4_known_numbers_below_saturation(gains: PaperGains) -> None:
    f = thrusts_eq4(np.array([[-12.1, 46.0, -23.0]]), gains)[0]
    expect = dict.fromkeys(THRUSTER_NAMES, 0.0)
    expect["A1"] = 12.1 / 1.21  # 10 N, T_X < 0
    expect["B1"] = expect["B2"] = 46.0 / 2.3  # 20 N each, T_Y >= 0
    expect["B3"] = expect["B4"] = 23.0 / 2.3  # 10 N each, T_Z < 0
    np.testing.assert_allclose(f, [expect[n] for n in THRUSTER_NAMES], rtol=1e-12)


def test_eq4_other_signs_and_zero_goes_to_the_ge_branch(gains: PaperGains) -> None:
    f = thrusts_eq4(np.array([[12.1, -46.0, 23.0], [0.0, 0.0, 0.0]]), gains)
    np.testing.assert_allclose(f[0], [0, 10, 0, 0, 0, 0, 20, 20, 10, 10], rtol=1e-12)
    np.testing.assert_array_equal(f[1], np.zeros(10))


def test_eq4_saturates_at_fm1_fm2(gains: PaperGains) -> None:
    f = thrusts_eq4(np.array([[-1e6, 1e6, 1e6], [1e6, -1e6, -1e6]]), gains)
    np.testing.assert_allclose(f[0], [20, 0, 200, 200, 0, 0, 0, 0, 200, 200])
    np.testing.assert_allclose(f[1], [0, 20, 0, 0, 200, 200, 200, 200, 0, 0])
    # just below and above the knee of A: |T_X| = F_M1 L1 = 24.2 N m
    knee = thrusts_eq4(np.array([[24.19, 0, 0], [24.21, 0, 0]]), gains)[:, 1]
    np.testing.assert_allclose(knee, [24.19 / 1.21, 20.0])


def test_one_way_never_negative_and_opposite_pairs_exclusive(gains: PaperGains) -> None:
    rng = np.random.default_rng(3)
    T = rng.normal(scale=300.0, size=(2000, 3))
    f = thrusts_eq4(T, gains)
    assert (f >= 0).all()
    assert (f <= gains.thrust_limits()).all()
    for i, j in [(0, 1), (2, 6), (4, 8)]:  # A1/A2, B1/B5, B3/B7 never fire together
        assert not ((f[:, i] > 0) & (f[:, j] > 0)).any()


def test_torque_directions_table() -> None:
    d = torque_directions()
    assert d.shape == (10, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    np.testing.assert_array_equal(d[0], [1, 0, 0])  # A1 +X_c
    np.testing.assert_array_equal(d[1], [-1, 0, 0])  # A2 -X_c
    np.testing.assert_array_equal(d[2], [0, -1, 0])  # B1 -Y_c
    np.testing.assert_array_equal(d[6], [0, 1, 0])  # B5 +Y_c
    np.testing.assert_array_equal(d[4], [0, 0, 1])  # B3 +Z_c
    np.testing.assert_array_equal(d[8], [0, 0, -1])  # B7 -Z_c
    d[0, 0] = 99.0  # a copy: the module's table is not changed
    assert torque_directions()[0, 0] == 1.0


def test_applied_torque_is_minus_T_below_saturation(gains: PaperGains) -> None:
    rng = np.random.default_rng(7)
    T = rng.uniform(-20.0, 20.0, size=(500, 3))  # |T_X| < 24.2, |T_Y|, |T_Z| < 460 N m
    np.testing.assert_allclose(applied_torque(thrusts_eq4(T, gains), gains), -T, atol=1e-12)


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("sign", [-1.0, 1.0])
@pytest.mark.parametrize("magnitude_deg", [0.05, 1.0, 30.0])
def test_restoring_against_attitude_error_and_rate(gains: PaperGains, axis: int, sign: float, magnitude_deg: float) -> None:
    law = PaperAttitudeLaw(gains)
    e = np.zeros((1, 3))
    e[0, axis] = sign * magnitude_deg * DEG
    for att, rate in [(e, np.zeros((1, 3))), (np.zeros((1, 3)), e)]:
        tau = applied_torque(law(0.0, att, rate, np.array([True])), gains)[0]
        assert tau[axis] * sign < 0.0, f"axis {axis} sign {sign}: applied {tau} not restoring"
        off = [k for k in range(3) if k != axis]
        assert np.all(tau[off] == 0.0)


def test_law_zero_where_inactive_and_batch_equals_single(gains: PaperGains) -> None:
    law = PaperAttitudeLaw(gains)
    rng = np.random.default_rng(11)
    att = rng.normal(scale=0.05, size=(6, 3))
    rates = rng.normal(scale=0.05, size=(6, 3))
    act = np.array([True, False, True, True, False, True])
    f = law(0.5, att, rates, act)
    assert f.shape == (6, 10)
    np.testing.assert_array_equal(f[~act], 0.0)
    for k in np.flatnonzero(act):
        np.testing.assert_array_equal(f[k], law(0.5, att[k : k + 1], rates[k : k + 1], [True])[0])
    assert (f[act].sum(axis=1) > 0).all()


def test_law_input_errors(gains: PaperGains) -> None:
    law = PaperAttitudeLaw(gains)
    with pytest.raises(GncInputError, match=r"attitude must have shape \(N, 3\)"):
        law(0.0, np.zeros((2, 2)), np.zeros((2, 3)), [True, True])
    with pytest.raises(GncInputError, match="active has 1 samples"):
        law(0.0, np.zeros((2, 3)), np.zeros((2, 3)), [True])
    with pytest.raises(GncInputError, match="non-finite attitude or rate in active sample 1"):
        law(0.0, [[0, 0, 0], [np.nan, 0, 0]], np.zeros((2, 3)), [True, True])
    # NaN in an inactive sample is ignored (zero thrust there)
    f = law(0.0, [[0, 0, 0], [np.nan, 0, 0]], np.zeros((2, 3)), [True, False])
    np.testing.assert_array_equal(f[1], 0.0)


def test_config_errors_name_the_field(tmp_path: Path) -> None:
    bad = tmp_path / "gnc.yaml"
    bad.write_text("a_nm_per_deg: -1.0\n")
    with pytest.raises(GncConfigError, match=r"field 'a_nm_per_deg': Input should be greater than or equal to 0"):
        load_gnc_config(bad)
    bad.write_text("a_nm_per_deg: 17.45\nbogus: 1\n")
    with pytest.raises(GncConfigError, match="field 'bogus': Extra inputs are not permitted"):
        load_gnc_config(bad)
    bad.write_text("l2_m: 0\n")
    with pytest.raises(GncConfigError, match="field 'l2_m'"):
        load_gnc_config(bad)
    bad.write_text("[1, 2]\n")
    with pytest.raises(GncConfigError, match="expected a mapping"):
        load_gnc_config(bad)
    bad.write_text("a: [\n")
    with pytest.raises(GncConfigError, match="not valid YAML"):
        load_gnc_config(bad)
    with pytest.raises(GncConfigError, match="file not found"):
        load_gnc_config(tmp_path / "missing.yaml")
    with pytest.raises(GncConfigError, match="field 'f_m1_n'"):
        gains_from_mapping({"f_m1_n": float("nan")})


def test_gains_frozen(gains: PaperGains) -> None:
    with pytest.raises(Exception, match="frozen"):
        gains.a_nm_per_deg = 1.0  # type: ignore[misc]


def test_the_gnc_imports_and_answers_an_imu_sample_without_scipy() -> None:
    """scipy (0.7-1.6 s of a node's start-up) is imported only where a function needs it
    (slope_reference, the flight GNC's attitude_error), not by loading the GNC nor on the
    paper law's per-Imu path (frames.control_angles_from_quat is written out)."""
    import subprocess
    import sys

    code = ("import sys\n"
            "import mars_lander_gnc.law as law, mars_lander_gnc.flight, mars_lander_gnc.runtime as rt, "
            "mars_lander_gnc.conformance\n"
            "assert 'scipy' not in sys.modules, 'scipy imported by loading the GNC'\n"
            "core = rt.PaperImuCore(law.PaperAttitudeLaw(law.load_gnc_config()))\n"
            "f = core.compute(1.0, [0.0, 0.1, 0.0, 0.995], [0.0, 0.0, 0.0], True)\n"
            "assert f.shape == (10,) and f.max() > 0.0\n"
            "assert 'scipy' not in sys.modules, 'scipy imported by the per-Imu path'\n"
            "law.slope_reference([[0.1, 0.0, 0.99]])\n"
            "assert 'scipy.spatial' in sys.modules\n")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_imu_core_outside_the_window_is_the_laws_zero_and_latches_nothing(gains: PaperGains) -> None:
    """PaperImuCore skips the sensing when inactive: the same zeros the law gives, the input still
    checked, and a window_start law latches at its first active call as before."""
    from mars_lander_gnc.runtime import PaperImuCore

    q, w = [0.0, 0.2, 0.0, math.sqrt(1.0 - 0.04)], [0.1, -0.2, 0.05]
    core = PaperImuCore(PaperAttitudeLaw(gains, reference="window_start"))
    assert np.array_equal(core.compute(0.0, q, w, False), np.zeros(10))
    with pytest.raises(GncInputError, match="not a unit quaternion"):
        core.compute(0.0, [0.0, 0.0, 0.0, 2.0], w, False)
    assert core.law._latched is None  # nothing latched while inactive
    fresh = PaperImuCore(PaperAttitudeLaw(gains, reference="window_start"))
    assert np.array_equal(core.compute(0.01, q, w, True), fresh.compute(0.01, q, w, True))
    world = PaperImuCore(PaperAttitudeLaw(gains))
    assert world.compute(0.0, q, w, True).max() > 0.0
