"""The footpads' mid-step velocity of sdirk2 / sdirk2w, sim.fine_pad_velocity (core/model/kick.py
`limit_pads`; docs/performance.md, "The fine step, session 12 (kern12)").

extrapolated (the default, session 9's kick) is untouched; limited takes the minmod of the last
two steps' slopes as the increment to the middle of the step, start none; limited2 (session 13) the
minmod of the last slope and twice the older, vanleer their harmonic mean. The limiter's history
is the Stepper's kick_hist like the rest of sdirk2's (a trajectory does not depend on how the
caller chunks time into kernel calls).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.core.model.kick import KICK_HIST, limit_pads
from mars_lander_sim.core.model.params import SLOT, fill


def _limit(mode: int, ok: bool, x_prev: float, x: float, s_old: float, valid: bool, dt: float = 1e-4) -> tuple[float, float]:
    """One footpad component through `extrapolate`'s formula and `limit_pads` (equal steps dt, s):
    the mid-step value (m/s) and the slope kept (m/s^2)."""
    pv = np.zeros((1, 4, 3))
    start = np.zeros(18)
    slope = np.zeros(13)
    start[6] = x
    pv[0, 0, 0] = x + (0.5 if ok else 0.0) * (x - x_prev)  # extrapolate: x + (dt / 2) (x - x_prev) / dt_prev
    slope[0] = s_old
    slope[12] = 1.0 if valid else 0.0
    limit_pads(0, pv, mode, dt, ok, start, slope)
    return float(pv[0, 0, 0]), float(slope[0])


def test_limited_keeps_a_smooth_motion_and_drops_a_jump() -> None:
    dt = 1e-4
    # a smooth deceleration, -10 m/s^2 on both steps: the full second-order increment (dt / 2) a
    mid, s = _limit(1, True, 1.0, 1.0 - 10 * dt, -10.0, True, dt)
    assert mid == pytest.approx(1.0 - 10 * dt - 0.5 * dt * 10.0, abs=1e-15) and s == pytest.approx(-10.0)
    # two slopes of the same sign: the smaller (a slope growing 4x: the last step's quarter)
    mid, _ = _limit(1, True, 1.0, 1.0 - 40 * dt, -10.0, True, dt)
    assert mid == pytest.approx(1.0 - 40 * dt - 0.5 * dt * 10.0, abs=1e-15)
    # a slaved footpad's one-step jump after a still step: nothing carried to the next step's middle
    mid, s = _limit(1, True, 0.0, -0.2, 0.0, True, dt)
    assert mid == -0.2 and s == pytest.approx(-0.2 / dt)
    # a step-to-step oscillation (opposite signs): none either
    mid, _ = _limit(1, True, 0.0, 0.05, -300.0, True, dt)
    assert mid == 0.05
    # no valid slope before (the second step of a run of sdirk2 steps), or no history at all
    assert _limit(1, True, 1.0, 1.0 - 10 * dt, -10.0, False, dt)[0] == 1.0 - 10 * dt
    mid, s = _limit(1, False, 0.0, 0.3, -10.0, True, dt)
    assert mid == 0.3 and s == 0.0
    # start: never an increment; extrapolated (mode 0) is not limit_pads' business (the kernel skips it)
    assert _limit(2, True, 1.0, 1.0 - 10 * dt, -10.0, True, dt)[0] == 1.0 - 10 * dt


def test_limited2_lets_a_slope_double_and_vanleer_takes_the_harmonic_mean() -> None:
    dt = 1e-4
    h = 0.5 * dt
    for mode in (3, 4):  # a smooth deceleration (equal slopes): the full second-order increment
        mid, s = _limit(mode, True, 1.0, 1.0 - 10 * dt, -10.0, True, dt)
        assert mid == pytest.approx(1.0 - 10 * dt - h * 10.0, abs=1e-15) and s == pytest.approx(-10.0)
    # limited2: a slope growing 1.5x keeps its increment (minmod would take the older one) ...
    mid, _ = _limit(3, True, 1.0, 1.0 - 15 * dt, -10.0, True, dt)
    assert mid == pytest.approx(1.0 - 15 * dt - h * 15.0, abs=1e-15)
    assert _limit(1, True, 1.0, 1.0 - 15 * dt, -10.0, True, dt)[0] == pytest.approx(1.0 - 15 * dt - h * 10.0, abs=1e-15)
    # ... a slope growing 4x: twice the older increment; vanleer 2 (4 x 1) / (4 + 1) = 1.6 times it
    mid, _ = _limit(3, True, 1.0, 1.0 - 40 * dt, -10.0, True, dt)
    assert mid == pytest.approx(1.0 - 40 * dt - h * 20.0, abs=1e-15)
    mid, _ = _limit(4, True, 1.0, 1.0 - 40 * dt, -10.0, True, dt)
    assert mid == pytest.approx(1.0 - 40 * dt - h * 16.0, abs=1e-15)
    for mode in (3, 4):
        # a slaved footpad's one-step jump after a still step, an oscillation, no valid slope: none
        assert _limit(mode, True, 0.0, -0.2, 0.0, True, dt)[0] == -0.2
        assert _limit(mode, True, 0.0, 0.05, -300.0, True, dt)[0] == 0.05
        assert _limit(mode, True, 1.0, 1.0 - 10 * dt, -10.0, False, dt)[0] == 1.0 - 10 * dt
        mid, s = _limit(mode, False, 0.0, 0.3, -10.0, True, dt)
        assert mid == 0.3 and s == 0.0


def test_config_value_is_its_slot() -> None:
    from mars_lander_sim.core.model.geometry import build_geometry

    for name, val in (("extrapolated", 0.0), ("limited", 1.0), ("start", 2.0), ("limited2", 3.0), ("vanleer", 4.0)):
        cfg = load_lander_config().with_updates(**{"sim.fine_pad_velocity": name})
        assert fill(cfg, build_geometry(cfg), False, 1.0)[SLOT["fine_pad_velocity"]] == val
    assert load_lander_config().sim.fine_pad_velocity == "extrapolated"
    from mars_lander_sim.common.errors import ConfigError

    with pytest.raises(ConfigError, match="fine_pad_velocity"):
        load_lander_config().with_updates(**{"sim.fine_pad_velocity": "bounded"})


T_END = 0.3  # s: the table4-1 drop's impact and rebound (first contact at ~0.02 s)


def _run(chunk: int | None, forget: bool = False) -> Any:
    """The table4-1 drop with sdirk2 at 1.25e-4 s, limited, stepped in kernel calls of `chunk` output
    intervals (None: one call); forget: the limiter's slopes cleared after every call."""
    from mars_lander_sim.core.conditions import case
    from mars_lander_sim.core.stepper import Stepper
    from mars_lander_terrain.surface import PlaneSurface

    cond, ov = case("table4-1")
    cfg = load_lander_config().with_updates(**ov, **{"sim.fine_scheme": "sdirk2", "sim.dt_impact": 1.25e-4,
                                                     "sim.fine_pad_velocity": "limited", "sim.output_dt": 5e-4,
                                                     "sim.dt": 5e-4, "sim.control_period": 0.01})
    st = Stepper(cfg, cond, PlaneSurface(np.deg2rad(cond.alpha_s_deg), np.deg2rad(cond.beta_s_deg)),
                 thrusters_on=False, t_end=T_END)
    assert st.kick_hist.shape == (1, KICK_HIST)
    total = st.n_periods * st.n_ctrl
    step = total if chunk is None else chunk
    while st.interval < total:
        st._kernel(min(step, total - st.interval), np.zeros((1, 10)))
        if forget:
            st.kick_hist[:, 20:] = 0.0
    return st


@pytest.mark.timeout(900)
def test_limited_history_is_state() -> None:
    one, fine = _run(None), _run(1)
    for name in ("r", "v", "q", "w", "p", "pv", "al", "ald", "alp", "dmax", "kick_hist", "work"):
        assert np.array_equal(getattr(one, name), getattr(fine, name)), name
    assert one.kick_hist[0, 32] == 1.0  # the slopes were in use at the end of the fine phase
    lost = _run(1, forget=True)  # the slopes forgotten at each call: another trajectory
    assert np.max(np.abs(lost.p - one.p)) > 1e-9
