"""Development effects of session 16 (strib16): one-leg strut frictions with a break-away curve
that is NOT the corpus truth's (truth.OneLegStribeck: v_s 0.03 m/s, ratio 1.6, Gaussian shape,
tanh width 0.002 m/s), written through the plug-in API, so that a library friction law is checked
on Stribeck forms it was not written from (docs/diagnose.md, "The one-leg friction, session 16").

Both are library answers (strut_friction_legN): a Coulomb + Stribeck + viscous friction on one
leg's two secondary struts (Armstrong-Helouvry, Dupont and Canudas de Wit 1994, Automatica 30(7),
"A survey of models, analysis tools and compensation methods for the control of machines with
friction": F = F_c + (F_s - F_c) exp(-|v / v_s|^delta) + c_v v, delta 0.5-2 found in practice):

* ``OneLegStribeckSlow``: v_s = 0.01 m/s, delta = 1 (an exponential decay), F_s / F_c drawn 1.3-2.0,
  tanh width 0.001 m/s;
* ``OneLegStribeckFast``: v_s = 0.1 m/s, delta = 2, F_s / F_c drawn 1.3-2.0, tanh width 0.003 m/s.

Each logs its leg's |F| (the key's onset). Corpus: ``generate(n, seed, effects=list(NEW16S))``
(test/ on PYTHONPATH; kinds rotate clean, slow, fast), e.g.
``mars-lander corpus --n 6 --seed 241 --truth-effect outside_dev_effects16s:OneLegStribeckSlow
--truth-effect outside_dev_effects16s:OneLegStribeckFast --out DIR``.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import Param
from mars_lander_sim.diagnose.truth import TruthEffect


class _OneLegBreakaway(TruthEffect):
    """F = tanh(v / v_t) [F_c + (ratio - 1) F_c exp(-|v / v_s|^delta)] + c_v v on one leg's struts
    (N, + resists compression; v = dD/dt m/s; F_c N, c_v N s/m, ratio = F_s / F_c)."""

    answer = "strut_friction_leg"
    primary = ("F_c",)
    scored = {"F_at_1mps": {"F_c": 1.0, "c_v": 1.0}}
    params = (Param("F_c", "N", 400.0, 1500.0, 500.0), Param("c_v", "N s/m", 0.0, 4000.0, 1000.0),
              Param("ratio", "1", 1.0, 2.5, 1.5), Param("leg", "1", 1.0, 4.0, 1.0))
    V_S = 0.03    # m/s, Stribeck velocity
    DELTA = 2.0   # 1, Stribeck exponent
    V_T = 0.002   # m/s, tanh width of the sign function

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(600.0, 1500.0), rng.uniform(500.0, 4000.0), rng.uniform(1.3, 2.0),
                         float(rng.integers(1, 5))])

    @classmethod
    def answer_for(cls, theta_row: np.ndarray) -> str:
        return f"strut_friction_leg{int(theta_row[3])}"

    @classmethod
    def answer_params(cls, theta_row: np.ndarray) -> dict[str, float]:
        return {"F_c": float(theta_row[0]), "c_v": float(theta_row[1])}

    def strut_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        v = self.rate("stroke", t, np.asarray(s["stroke"], dtype=float))        # (N, 4, 2) m/s
        fc = self.p("F_c")[:, None, None]
        brk = (self.p("ratio")[:, None, None] - 1.0) * fc * np.exp(-np.abs(v / self.V_S) ** self.DELTA)
        F = np.tanh(v / self.V_T) * (fc + brk) + self.p("c_v")[:, None, None] * v
        mask = np.zeros(F.shape[:2])
        mask[np.arange(F.shape[0]), self.theta[:, 3].astype(int) - 1] = 1.0
        F = F * mask[..., None]
        self.log(t, np.abs(F).max(axis=(1, 2)))
        return F


class OneLegStribeckSlow(_OneLegBreakaway):
    """A break-away over the slowest speeds: v_s = 0.01 m/s, exponential (delta 1), tanh width 1 mm/s."""

    name = "one_leg_stribeck_slow"
    V_S, DELTA, V_T = 0.01, 1.0, 0.001


class OneLegStribeckFast(_OneLegBreakaway):
    """A break-away reaching the crush speeds: v_s = 0.1 m/s, Gaussian (delta 2), tanh width 3 mm/s."""

    name = "one_leg_stribeck_fast"
    V_S, DELTA, V_T = 0.1, 2.0, 0.003


NEW16S = (OneLegStribeckSlow, OneLegStribeckFast)
