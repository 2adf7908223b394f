"""The readings of Section 6.1 (issue 14): psi plane, H_min window, A_max kind, whether a
nozzle-clearance failure counts; the default reading is the former behaviour."""
from __future__ import annotations

import numpy as np
import pytest

from mars_lander_sim.common.errors import ConfigError
from mars_lander_sim.core import criteria as cr
from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.core.landing import run_landing, setup_landing


@pytest.fixture(scope="module")
def slope_landing():
    """A slow touchdown on a 12 deg plane, 1.5 s (the lander ends standing on the slope)."""
    spec = setup_landing("nominal", conditions={"alpha_s_deg": 12.0, "beta_s_deg": 30.0}, t_end=1.5)
    traj, obs = run_landing(spec)
    return spec, traj, obs


def test_psi_planes_on_a_plane(slope_landing) -> None:
    spec, traj, obs = slope_landing
    fit = cr.psi_angle(traj, spec.surface, "terrain_fit")
    pads = cr.psi_angle(traj, spec.surface, "footpads")
    hor = cr.psi_angle(traj, spec.surface, "horizontal")
    assert obs.psi[0] == fit[0]  # the default reading
    # on a plane the terrain fit is the plane; the pads sit on it (within their sinkage)
    assert abs(np.degrees(pads[0] - fit[0])) < 0.5
    # against the horizontal the standing lander reads about the slope
    assert abs(np.degrees(hor[0]) - 12.0) < 1.5
    with pytest.raises(ValueError, match="unknown psi plane"):
        cr.psi_angle(traj, spec.surface, "sky")


def test_footpad_plane_normal_of_a_tilted_square() -> None:
    a = np.radians(20.0)
    pads = np.array([[[1.0, 0, np.tan(a)], [0, 1.0, 0], [-1.0, 0, -np.tan(a)], [0, -1.0, 0]]])
    n = cr.footpad_plane_normal(pads)[0]
    assert np.degrees(np.arccos(n[2])) == pytest.approx(20.0)
    assert n[0] < 0 and abs(n[1]) < 1e-12


def test_accelerometer_reads_gravity_at_rest(slope_landing) -> None:
    spec, traj, _ = slope_landing
    still = type(traj)(**{**traj.__dict__, "accel": np.zeros_like(traj.accel)})
    g = spec.cfg.planet.gravity
    assert cr.peak_acceleration(still, g, "accelerometer")[0] == pytest.approx(g)
    assert cr.peak_acceleration(still, g, "kinematic")[0] == 0.0
    kin = cr.peak_acceleration(traj, g, "kinematic")[0]
    acc = cr.peak_acceleration(traj, g, "accelerometer")[0]
    assert abs(acc - kin) <= g + 1e-9 and acc != kin
    with pytest.raises(ValueError, match="unknown A_max kind"):
        cr.peak_acceleration(traj, g, "jerk")


def test_h_min_window(slope_landing) -> None:
    spec, traj, obs = slope_landing
    whole = cr.h_min(traj, spec.surface)
    assert whole[0] == obs.h_min[0]
    assert cr.h_min(traj, spec.surface, window=100.0)[0] == whole[0]
    short = cr.h_min(traj, spec.surface, window=0.05)[0]
    assert short >= whole[0]
    # the nozzle keeps sinking with the soil after 50 ms, so the short window reads higher
    assert short > whole[0] + 1e-4


def test_observations_follow_the_config_readings(slope_landing) -> None:
    spec, traj, _ = slope_landing
    cfg = spec.cfg.with_updates(**{"criteria.psi_plane": "horizontal", "criteria.a_max_kind": "accelerometer",
                                   "criteria.h_min_window": 0.05})
    obs = cr.observations(traj, spec.surface, cfg)
    assert obs.psi[0] == cr.psi_angle(traj, spec.surface, "horizontal")[0]
    assert obs.a_max[0] == cr.peak_acceleration(traj, cfg.planet.gravity, "accelerometer")[0]
    assert obs.h_min[0] == cr.h_min(traj, spec.surface, window=0.05)[0]
    var = cr.reading_variants(traj, spec.surface, cfg, h_windows=(None, 0.05))
    assert var["psi_horizontal"][0] == obs.psi[0] and var["h_min_0.05s"][0] == obs.h_min[0]


def test_nozzle_failure_switch() -> None:
    base = load_lander_config().criteria.model_copy(update={"nozzle_counts_as_failure": True})
    one = np.ones(3)
    args = (one, np.array([0.1, 0.3, 0.1]), 0.01 * one, 0.01 * one, 10.0 * one, 0.01 * one,
            np.array([False, False, True]))
    assert cr.verdict(*args, base).tolist() == ["nozzle_clearance", "none", "overturning"]
    off = base.model_copy(update={"nozzle_counts_as_failure": False})
    assert cr.verdict(*args, off).tolist() == ["none", "none", "overturning"]


def test_bad_reading_is_one_config_line() -> None:
    cfg = load_lander_config()
    with pytest.raises(ConfigError, match="psi_plane"):
        cfg.with_updates(**{"criteria.psi_plane": "sky"})
    with pytest.raises(ConfigError, match="h_min_window"):
        cfg.with_updates(**{"criteria.h_min_window": -1.0})


def test_h_m_is_the_body_origins_clearance_not_the_raised_coms() -> None:
    """Table 4's H_M: O_m = CoM - R com_offset; a level plane at z = 0, an upright body."""
    from types import SimpleNamespace

    import numpy as np

    from mars_lander_sim.core.criteria import h_m

    traj = SimpleNamespace(pos=np.array([[[0.0, 0.0, 1.5], [0.0, 0.0, 1.3], [0.0, 0.0, 1.4]]]),
                           quat=np.tile([0.0, 0.0, 0.0, 1.0], (1, 3, 1)))
    plane = SimpleNamespace(alpha_s=0.0, height=lambda x, y: np.zeros_like(x))
    assert h_m(traj, plane, [0.0, 0.0, 0.0]) == pytest.approx([1.3])
    assert h_m(traj, plane, [0.0, 0.0, 0.5]) == pytest.approx([0.8])
