"""`simulate()`: run N touchdowns to the end with an in-process controller.

The stepper itself takes its thrust commands from its caller; this module is where the default
controller, the paper's attitude law (Eq. 3-4, `mars_lander_gnc.law.PaperAttitudeLaw`), is
chosen, so the stepper never imports the GNC.
"""

from __future__ import annotations

import time
from typing import Any, Callable, Sequence

import numpy as np

from mars_lander_gnc.law import PaperAttitudeLaw
from mars_lander_sim.core.config import LanderConfig
from mars_lander_sim.core.protocols import Controller, Extension, Surface
from mars_lander_sim.core.stepper import Stepper
from mars_lander_sim.core.trajectory import Trajectory


def default_controller() -> Controller:
    return PaperAttitudeLaw()


def simulate(cfg: LanderConfig, conditions: Any, surface: Surface, sites_xy: Any = None, *,
             controller: Controller | None = None, thrusters_on: bool = True, t_end: float | None = None,
             extensions: Sequence[Extension] = (), progress: Callable[[float], None] | None = None,
             timing: dict[str, float] | None = None) -> Trajectory:
    """Simulate N touchdowns with the in-process controller (default: the paper's Eq. 3-4).

    timing: if given, the CPU seconds (time.process_time) of each part are added to it under
    'setup' (initial state, terrain patches, output arrays), 'kernel' (the compiled step,
    patch re-centring included), 'control' (attitude sensing and the controller) and
    'trajectory' (the recorded outputs as a Trajectory, phases)."""
    clock = time.process_time
    t0 = clock()
    st = Stepper(cfg, conditions, surface, sites_xy, thrusters_on=thrusters_on, extensions=extensions, t_end=t_end)
    ctrl = controller if controller is not None else (default_controller() if thrusters_on else None)
    zero = np.zeros((st.n, 10))
    t_setup = clock() - t0
    t_ctrl = 0.0
    t1 = clock()
    while not st.done:
        if ctrl is not None and thrusters_on and np.any(st.active()):
            tc = clock()
            att, rates, active = st.sensors()  # only inside a thruster window (attitude sensing is costly)
            thr = ctrl(st.t, att, rates, active)
            t_ctrl += clock() - tc
        else:
            thr = zero
        st.advance(thr)
        if progress is not None:
            progress(st.t)
    t2 = clock()
    traj = st.trajectory()
    if timing is not None:
        for key, dt in (("setup", t_setup), ("kernel", t2 - t1 - t_ctrl), ("control", t_ctrl),
                        ("trajectory", clock() - t2)):
            timing[key] = timing.get(key, 0.0) + dt
    return traj
