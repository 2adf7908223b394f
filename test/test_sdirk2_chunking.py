"""sdirk2's velocity history is state (issue 13, session 11; docs/performance.md, "The fine step,
session 11 (kern11)"): a trajectory does not depend on how the caller chunks time into kernel
calls, and a state restored from a checkpoint (diagnose/prefix.py) continues as the run it was
taken from.

`sim.fine_scheme: sdirk2` takes its forces at velocities extrapolated to the middle of the step
from the last two steps (core/model/kick.py `extrapolate`). Until session 11 that history lived
in `kernel.advance`'s locals and was reset at every call, so the diagnosis (one call per 0.5 ms
output interval) and a nominal run (one call per 10 ms control period) integrated different
trajectories. The history is now the Stepper's `kick_hist` (N, 20), passed to the kernel.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.core.stepper import Stepper

#: the state arrays a landing ends in (the kernel's in-place arguments)
STATE = ("r", "v", "q", "w", "p", "pv", "al", "ald", "alp", "dmax", "t_contact", "t_fine", "n_steps", "status",
         "rest_clock", "out_flag", "work", "kick_hist")
T_END = 0.3  # s: the table4-1 drop's impact and rebound (first contact at ~0.02 s)


def _cfg(scheme: str = "sdirk2", dt: float = 1.25e-4) -> Any:
    from mars_lander_sim.core.conditions import case

    cond, ov = case("table4-1")
    cfg = load_lander_config().with_updates(**ov, **{"sim.fine_scheme": scheme, "sim.dt_impact": dt,
                                                     "sim.output_dt": 5e-4, "sim.dt": 5e-4,
                                                     "sim.control_period": 0.01})
    return cfg, cond


def _surface(cond: Any) -> Any:
    from mars_lander_terrain.surface import PlaneSurface

    return PlaneSurface(np.deg2rad(cond.alpha_s_deg), np.deg2rad(cond.beta_s_deg))


def _run(chunk: int | None, scheme: str = "sdirk2", forget: bool = False) -> Stepper:
    """The drop stepped in kernel calls of `chunk` output intervals (None: one call for all);
    forget: the history cleared after every call (the behaviour before session 11)."""
    cfg, cond = _cfg(scheme)
    st = Stepper(cfg, cond, _surface(cond), thrusters_on=False, t_end=T_END)
    total = st.n_periods * st.n_ctrl
    step = total if chunk is None else chunk
    zero = np.zeros((1, 10))
    while st.interval < total:
        st._kernel(min(step, total - st.interval), zero)
        if forget:
            st.kick_hist[:] = 0.0
    assert st.out_flag[0] == 0  # every footpad inside its patch (a single call never re-centres one)
    return st


def _differences(a: Stepper, b: Stepper) -> list[str]:
    """Names of the outputs and state arrays that are not bit-identical."""
    bad = [k for k in a.out if not np.array_equal(a.out[k], b.out[k], equal_nan=True)]
    bad += [k for k in STATE if not np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True)]
    return bad


@pytest.mark.timeout(900)
def test_sdirk2_trajectory_does_not_depend_on_the_call_chunking() -> None:
    """One call for the whole 0.3 s, one call per 10 ms and one per 0.5 ms output interval give
    bit-identical outputs and final states; clearing the history after each 0.5 ms call (what the
    kernel did before) changes them, so the comparison can fail."""
    one = _run(None)
    assert one.n_steps[0, 0] > 1000  # on the fine step (sdirk2) through the impact
    assert one.kick_hist[0, 19] == 1.0 and one.kick_hist[0, 18] == pytest.approx(1.25e-4)
    for chunk in (20, 1):
        assert _differences(one, _run(chunk)) == [], chunk
    forgot = _run(1, forget=True)
    assert "pos" in _differences(one, forgot)
    assert np.abs(forgot.out["pos"] - one.out["pos"]).max() > 1e-9


@pytest.mark.timeout(900)
def test_euler_history_stays_empty() -> None:
    """The default scheme (euler) never writes a history (the slot stays 0) and is chunking-free too."""
    one = _run(None, "euler")
    assert not one.kick_hist[0, 19] and not np.any(one.kick_hist[0, :18])
    assert _differences(one, _run(1, "euler")) == []


@pytest.mark.timeout(900)
def test_checkpoint_restart_continues_the_run() -> None:
    """The diagnosis' shared prefix (diagnose/prefix.py) restores a chunk's Stepper from the
    nominal's state at a control period inside the impact (kick_hist among the arrays it copies):
    the restarted run ends bit-identical to the nominal; restored without the history it does not."""
    from mars_lander_sim.core.conditions import ConditionsBatch
    from mars_lander_sim.diagnose import prefix
    from mars_lander_sim.diagnose.simchannels import _stepper_class

    cfg, cond = _cfg()
    cfg = cfg.with_updates(**{"sim.t_end": T_END})
    cls = _stepper_class()
    batch = ConditionsBatch.from_conditions([cond])
    nom = prefix.Nominal(cls, cfg, batch, _surface(cond))
    c = 120  # output intervals: t = 0.06 s, on the fine step inside the crush
    assert c % nom.n_ctrl == 0 and nom.states[c]["kick_hist"][0, 19] == 1.0
    zero = np.zeros((1, 10))
    for keep in (True, False):
        st = cls(cfg, batch, _surface(cond), np.zeros((1, 2)), thrusters_on=False, extensions=[prefix._Absent()],
                 t_end=T_END)
        assert prefix.start_from(nom, st, c)
        if not keep:
            st.kick_hist[:] = 0.0
        while not st.done:
            st.advance(zero)
        same = all(np.array_equal(st.out[k], nom.final_out[k], equal_nan=True) for k in st.out)
        assert same == keep
