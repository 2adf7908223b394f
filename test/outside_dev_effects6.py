"""Development effects of session 6, written outside the library through the plug-in API (issue 16).

Five kinds a lander test team meets, physically different from test_diagnose_outside.py's and
outside_dev_effects.py's (a pulse, a gear spring, a pad's soil scale, a strut spring, hinge
stiction, a rock face, a gust, a ringing mount):

* ``BufferRodStick``: one leg's buffer rods stick at first, then release (a seized bushing that
  breaks free after t_r of stroking): a resisting force on both struts of that leg;
* ``CrustPocket``: one footpad breaks through a hard crust into a soft pocket t_b after it lands:
  its normal force drops by a fraction s from then on (a late, one-pad change);
* ``LateSideJet``: a side attitude jet on the top deck opens late after touchdown (a stuck valve):
  a body-fixed horizontal force with the moment of its lever arm, for a window;
* ``StrutBreak``: one secondary strut's honeycomb fails t_b after its leg lands: its crush force
  drops by F_d while it compresses (a late, one-strut change);
* ``StrokeLag``: one leg's two stroke transducers read through a signal conditioner's time lag
  (a first-order filter of time constant tau): the lander is right, the sensor is not.

Each gives the leg (``leg_for``, from its ``leg`` parameter) where one is local, and logs |effect| so the key's onset is the
first instant the effect exceeds 5 % of its peak (truth.TruthEffect.onset). Corpus:
``generate(12, 53, effects=list(NEW6))`` (test/ on PYTHONPATH), 2 of each and 2 clean.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import Param
from mars_lander_sim.diagnose.truth import TruthEffect, _SensorTruth


def _leg_onehot(leg: np.ndarray, n_legs: int = 4) -> np.ndarray:
    """(N, 4) one-hot of leg numbers 1..4 (float)."""
    m = np.zeros((leg.shape[0], n_legs))
    m[np.arange(leg.shape[0]), np.clip(leg.astype(int), 1, 4) - 1] = 1.0
    return m


class _LegClock(TruthEffect):
    """Remembers, per sample and leg, the first instant (s) its footpad carries a normal force."""

    def leg_contact_time(self, t: float, s: dict[str, Any]) -> np.ndarray:
        """(N, 4) first-contact time of each footpad (s, sim clock; inf before it lands)."""
        tl = self.__dict__.setdefault("_t_leg", np.full((self.ctx.n_samples, 4), np.inf))
        fn = np.asarray(s["pad_force"], dtype=float) @ self.ctx.normal
        tl[:] = np.where(np.isinf(tl) & (fn > 1.0), t, tl)
        return tl


class BufferRodStick(_LegClock):
    """One leg's buffer rods stick, then break free: while that leg strokes in compression during
    its first t_r after its pad lands, each of its struts carries an extra resisting force
        F = F_s tanh(max(v, 0) / 0.002),   0 <= t - t_leg < t_r    (N, v = dD/dt m/s),
    and none after (released)."""

    name = "buffer_rod_stick"
    answer = "unexplained"
    params = (Param("F_s", "N", 0.0, 6000.0, 1000.0), Param("t_r", "s", 0.0, 0.1, 0.02), Param("leg", "1", 1.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(1500.0, 3000.0), rng.uniform(0.015, 0.035), float(rng.integers(1, 5))])

    def strut_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        tl = self.leg_contact_time(t, s)
        v = self.rate("stroke", t, np.asarray(s["stroke"], dtype=float))
        tau = t - tl
        on = (tau >= 0) & (tau < self.p("t_r")[:, None]) & (_leg_onehot(self.theta[:, 2]) > 0)
        F = self.p("F_s")[:, None, None] * np.tanh(np.maximum(v, 0.0) / 0.002) * on[..., None]
        self.log(t, np.abs(F).max(axis=(1, 2)))
        return F


class CrustPocket(_LegClock):
    """One footpad breaks through a crust into a soft pocket t_b after it lands: from then on its
    normal force is scaled by (1 - s ramp), ramp rising from 0 to 1 over 5 ms (N, world):
        dF = -s ramp(t - t_leg - t_b) F_n n."""

    name = "crust_pocket"
    answer = "unexplained"
    params = (Param("s", "1", 0.0, 0.8, 0.3), Param("t_b", "s", 0.0, 0.2, 0.05), Param("leg", "1", 1.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(0.35, 0.6), rng.uniform(0.02, 0.08), float(rng.integers(1, 5))])

    def pad_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        n = self.ctx.normal
        tl = self.leg_contact_time(t, s)
        fn = np.maximum(np.asarray(s["pad_force"], dtype=float) @ n, 0.0)
        ramp = np.clip((t - tl - self.p("t_b")[:, None]) / 0.005, 0.0, 1.0) * _leg_onehot(self.theta[:, 2])
        dF = (-self.p("s")[:, None] * ramp * fn)[..., None] * n
        self.log(t, np.abs(dF).max(axis=(1, 2)))
        return dF


class LateSideJet(TruthEffect):
    """A side attitude jet on the top deck, h above the CoM, opens late: a body-fixed horizontal
    force of P along body azimuth psi, rising and falling with a 3 ms time constant, for L from t_s
    after first contact, and its moment r x F about the CoM (r = (0, 0, h) body):
        F_B = P a(t) (cos psi, sin psi, 0),  F_world = R F_B,  M_B = r x F_B."""

    name = "late_side_jet"
    answer = "unexplained"
    params = (Param("P", "N", 0.0, 1000.0, 300.0), Param("psi", "rad", 0.0, 6.3, 1.0),
              Param("t_s", "s", 0.0, 0.5, 0.1), Param("L", "s", 0.0, 0.3, 0.1), Param("h", "m", 0.0, 1.5, 0.5))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(250.0, 450.0), rng.uniform(0, 2 * np.pi), rng.uniform(0.06, 0.25),
                         rng.uniform(0.06, 0.15), rng.uniform(0.5, 1.0)])

    def body_wrench(self, t: float, s: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        from scipy.spatial.transform import Rotation

        tau = t - np.asarray(s["t_contact"], dtype=float) - self.p("t_s")
        L = self.p("L")
        a = np.where(tau < 0, 0.0, np.where(tau < L, 1 - np.exp(-np.clip(tau, 0, None) / 0.003),
                                             (1 - np.exp(-L / 0.003)) * np.exp(-np.clip(tau - L, 0, None) / 0.003)))
        a = np.where(self.p("P") != 0, a, 0.0)
        FB = np.zeros((self.ctx.n_samples, 3))
        FB[:, 0], FB[:, 1] = self.p("P") * a * np.cos(self.p("psi")), self.p("P") * a * np.sin(self.p("psi"))
        R = Rotation.from_quat(np.asarray(s["quat"], dtype=float))
        r = np.zeros_like(FB)
        r[:, 2] = self.p("h")
        self.log(t, np.abs(self.p("P") * a))
        return R.apply(FB), np.cross(r, FB)


class StrutBreak(_LegClock):
    """One secondary strut's honeycomb fails t_b after its leg lands: while it compresses from
    then on its crush force is lower by F_d (N, + = resisting compression; v = dD/dt m/s):
        dF = -F_d tanh(max(v, 0) / 0.002),  t - t_leg >= t_b."""

    name = "strut_break"
    answer = "unexplained"
    params = (Param("F_d", "N", 0.0, 6000.0, 1000.0), Param("t_b", "s", 0.0, 0.2, 0.05),
              Param("leg", "1", 1.0, 4.0, 1.0), Param("strut", "1", 0.0, 1.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(1500.0, 3000.0), rng.uniform(0.01, 0.05), float(rng.integers(1, 5)),
                         float(rng.integers(0, 2))])

    def strut_force(self, t: float, s: dict[str, Any]) -> np.ndarray:
        tl = self.leg_contact_time(t, s)
        v = self.rate("stroke", t, np.asarray(s["stroke"], dtype=float))
        mask = np.zeros(v.shape)
        idx = np.arange(v.shape[0])
        mask[idx, np.clip(self.theta[:, 2].astype(int), 1, 4) - 1, self.theta[:, 3].astype(int)] = 1.0
        on = (t - tl >= self.p("t_b")[:, None])[..., None] * mask
        F = -self.p("F_d")[:, None, None] * np.tanh(np.maximum(v, 0.0) / 0.002) * on
        self.log(t, np.abs(F).max(axis=(1, 2)))
        return F


class StrokeLag(_SensorTruth):
    """One leg's stroke transducers read through a signal conditioner's first-order lag tau (s):
        tau dy/dt + y = D   (that leg's two strokes, m), exact for a sample-held input."""

    name = "stroke_lag"
    answer = "unexplained"
    params = (Param("tau", "s", 0.0, 0.02, 0.005), Param("leg", "1", 1.0, 4.0, 1.0))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> np.ndarray:
        return np.array([rng.uniform(0.003, 0.008), float(rng.integers(1, 5))])

    def sensor(self, channel: str, t: np.ndarray, raw: dict[str, np.ndarray], k: int, t_touch: float) -> dict[str, np.ndarray]:
        tau = float(self.theta[k, 0])
        if channel != "strokes" or tau <= 0.0:
            return raw
        leg = int(self.theta[k, 1]) - 1
        D = raw["stroke"].copy()  # (T, 8): leg i's struts in columns 2i, 2i + 1
        x = D[:, 2 * leg:2 * leg + 2]
        y = np.empty_like(x)
        y[0] = x[0]
        dts = np.diff(t)
        for i in range(1, len(t)):
            e = np.exp(-dts[i - 1] / tau)
            y[i] = e * y[i - 1] + (1 - e) * x[i - 1]
        dev = np.abs(y - x).max(axis=1)
        on = np.flatnonzero(dev > 0.05 * dev.max()) if dev.max() > 0 else np.array([], dtype=int)
        self.mark(k, float(t[on[0]]) if on.size else t_touch)
        D[:, 2 * leg:2 * leg + 2] = y
        return {**raw, "stroke": D}


NEW6 = (BufferRodStick, CrustPocket, LateSideJet, StrutBreak, StrokeLag)
