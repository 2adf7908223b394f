"""Shared set-up of the compiled-law exactness tests (test_diagnose_hold18.py, test_diagnose_padnormal19.py):
the drop rig on a tilted plane and one touchdown, run through the numpy hooks and through fastlaws' law."""
from __future__ import annotations

from collections.abc import Callable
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


def step_both(cls: type, rows: np.ndarray, on_interval: Callable[[Any], None] | None = None) -> tuple[Any, float, int]:
    """Step term ``cls`` (``rows``) on the generic path (its hook) to 0.2 s; at every output interval apply
    the compiled law of a second copy to the same state into extension inputs of its own. Returns (the
    law, the largest |law - hook| over every force, moment and pad force (N, N m), the intervals seen);
    ``on_interval(st)`` sees the Stepper after each interval's hook forces (for the caller's peaks)."""
    c = rig_cfg(0.2)
    n = len(rows)
    ctx = sc.make_context(c, PLANE, n)
    st = sc._stepper_class()(c, sc._batch_of([cond()] * n), sc._plane_surface(PLANE), np.zeros((n, 2)),
                             thrusters_on=False, extensions=[cls(rows, ctx)], t_end=c.sim.t_end)
    st._laws = None  # the generic path
    law = fastlaws._make(cls(rows.copy(), ctx), st)
    generic = st._apply_extensions
    worst, seen = [0.0], [0]

    class _Out:  # the Stepper's state, extension inputs of its own
        def __init__(self) -> None:
            self.out, self.k_out = st.out, st.k_out
            self.ext_F, self.ext_M, self.ext_pad = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 4, 3))

    def both() -> None:
        generic()
        px = _Out()
        law.apply(px, st.t, None)
        for a, b in ((px.ext_F, st.ext_F), (px.ext_M, st.ext_M), (px.ext_pad, st.ext_pad)):
            worst[0] = max(worst[0], float(np.max(np.abs(a - b))))
        if on_interval is not None:
            on_interval(st)
        seen[0] += 1

    if law is not None:
        st._apply_extensions = both
        while not st.done:
            st.advance(np.zeros((n, 10)))
    return law, worst[0], seen[0]
