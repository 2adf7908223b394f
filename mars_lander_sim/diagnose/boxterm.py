"""The body-force box term: the late body-force box's form (boxpropose.py's proposal, acceptance's
box rivals) and the force scan's vertical elements (forcevert.VerticalBoxes) share it; kept here,
below both, so that neither has to import the other (forcescan -> forcevert -> boxpropose -> latebody
-> forcescan was an import cycle). Also the two body-force proposal families' (boxpropose.py, holdpropose.py)
shared result pieces: the wrench's label and the not-proposed result."""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from mars_lander_sim.core.extensions.plugins import Param, Term

FloatArray = NDArray[np.float64]

#: Edge of the proposed box, s: a smooth start for the finite differences in t_0 and T over the
#: model's 0.5 ms step after the impact window (a sharper edge moves the response in steps).
EDGE_S = 0.005
NAME = "body_force_box"


class BodyForceBoxTerm(Term):
    """The proposal's form (module doc), never named: F_W = F w(t - t_0; T) (N, world),
    M_B = M w(t - t_0; T) (N m, body); t_0 sim clock, s; T s. F = M = 0 is absent."""

    name = NAME
    params = (Param("F_x", "N", -5000.0, 5000.0, 100.0), Param("F_y", "N", -5000.0, 5000.0, 100.0),
              Param("F_z", "N", -5000.0, 5000.0, 100.0), Param("M_x", "N m", -8000.0, 8000.0, 100.0),
              Param("M_y", "N m", -8000.0, 8000.0, 100.0), Param("M_z", "N m", -8000.0, 8000.0, 100.0),
              Param("t_0", "s", -1.0, 1e4, 0.01, null=0.0), Param("T", "s", 0.01, 0.6, 0.02, null=0.1))

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[FloatArray, FloatArray]:
        tau = t - self.theta[:, 6]
        w = np.clip(np.minimum(tau, self.theta[:, 7] - tau) / EDGE_S, 0.0, 1.0)
        return self.theta[:, 0:3] * w[:, None], self.theta[:, 3:6] * w[:, None]


HOLD_NAME = "body_force_hold"


class BodyForceHoldTerm(Term):
    """A late body force that holds (a gust; boxpropose's hold family, session 17), never named:
    F_W = F h(t - t_0; T) (N, world), M_B = M h(t - t_0; T) (N m, body), h(tau; T) = clip(tau / T, 0, 1):
    a linear rise over T (s) from t_0 (sim clock, s), then held to the end of the record (the body's
    Newton-Euler equations take it as any body wrench, the paper's Eq. 7-8). T >= EDGE_S (a step's
    rise: smooth over the model's step for the finite differences in t_0). F = M = 0 is absent."""

    name = HOLD_NAME
    params = (Param("F_x", "N", -5000.0, 5000.0, 100.0), Param("F_y", "N", -5000.0, 5000.0, 100.0),
              Param("F_z", "N", -5000.0, 5000.0, 100.0), Param("M_x", "N m", -8000.0, 8000.0, 100.0),
              Param("M_y", "N m", -8000.0, 8000.0, 100.0), Param("M_z", "N m", -8000.0, 8000.0, 100.0),
              Param("t_0", "s", -1.0, 1e4, 0.01, null=0.0), Param("T", "s", EDGE_S, 0.6, 0.02, null=0.1))

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[FloatArray, FloatArray]:
        w = np.clip((t - self.theta[:, 6]) / np.maximum(self.theta[:, 7], EDGE_S), 0.0, 1.0)
        return self.theta[:, 0:3] * w[:, None], self.theta[:, 3:6] * w[:, None]


def wrench_label(vals: dict[str, Any]) -> str:
    """"body force (F_x, F_y, F_z) N (world) with moment (M_x, M_y, M_z) N m (body)" of a fitted body-force row."""
    return (f"body force ({vals['F_x']:.4g}, {vals['F_y']:.4g}, {vals['F_z']:.4g}) N (world) with moment "
            f"({vals['M_x']:.4g}, {vals['M_y']:.4g}, {vals['M_z']:.4g}) N m (body)")


def not_proposed(base: dict[str, Any], share: float | None, excess: float, n: float, min_share: float,
                 what: str) -> dict[str, Any] | None:
    """A fitted family's result ``base`` when it is not proposed: the window's excess within the noise's own
    spread (``share`` None), or ``what`` (e.g. "a body-force box") reproducing less than ``min_share`` of it
    out of sample; None when it is proposed (boxpropose.py, holdpropose.py)."""
    if share is None:
        return {**base, "status": f"the window's excess over its noise ({excess:.0f} over n = {n:.0f}) is within the "
                                  "noise's own spread: nothing to regress", "terms": []}
    if share < min_share:
        return {**base, "status": f"nothing sensible found: {what} reproduces {100 * share:.0f} % of the "
                                  f"window's excess out of sample (< {100 * min_share:.0f} %)", "terms": []}
    return None
