"""Shared set-up of the compiled-law exactness tests (test_diagnose_hold18.py, test_diagnose_padnormal19.py):
the drop rig on a tilted plane and one touchdown, run through the numpy hooks and through fastlaws' law."""
from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from mars_lander_sim.core.conditions import LandingConditions
from mars_lander_sim.core.config import load_lander_config
from mars_lander_sim.diagnose import fastlaws
from mars_lander_sim.diagnose import simchannels as sc
from mars_lander_sim.diagnose.simcount import SimCount

ENV = {"environment": {"gravity": 9.81, "engine": False}}
#: every trajectory field compared to the bit
KEYS = ("pos", "quat", "vel", "omega", "stroke", "accel", "pad_force", "alpha_e", "shift_e", "pad_pos",
        "t_contact", "status", "engine")
PLANE = (0.05, 0.3)  # rad: a tilted plane (n not along any axis)


def rig_cfg(t_end: float) -> Any:
    """The rig at the diagnosis' numerics (5e-5 / 5e-4 s) up to t_end s."""
    return sc.rig_config(load_lander_config(), ENV, 5e-5, 5e-4, t_end, 5e-4)


def cond() -> LandingConditions:
    return LandingConditions(v_x=3.0, v_h=0.8, theta_y_deg=3.0, omega_x_dps=4.0)


def runs(mp: pytest.MonkeyPatch, t_end: float, cls: type, rows: np.ndarray, chunk: int = 0) -> tuple[Any, Any]:
    """((run, sample-steps) on the hooks, the same on the law) of term ``cls`` with ``rows``."""
    c = rig_cfg(t_end)
    out = []
    for on in (False, True):
        mp.setattr(fastlaws, "ENABLED", on)
        with SimCount() as cnt:
            out.append((sc.run_terms(c, cond(), PLANE, [(cls, rows)], len(rows), chunk=chunk,
                                     parallel=False), cnt.tally["all"]))
    mp.setattr(fastlaws, "ENABLED", True)
    return out[0], out[1]
