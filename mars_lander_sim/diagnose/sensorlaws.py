"""Non-linear sensor laws of one recorded channel: the proposal bases (never named; issue 16).

"The sensor is wrong, the lander is right" for a transducer whose reading is not linear in what it
reads: an accelerometer axis that saturates (its range is too small for the impact), one with a
dead band about zero, one with a cubic gain error, one whose gain differs for negative readings,
and a stroke transducer that saturates at the end of its travel. Each is a sensor-only term (the
plug-in API's sensor hook, core/extensions/plugins.py), read off the nominal simulation without
re-simulating; its parameter ``null`` means "no effect" (a clip at 10^4 m/s^2 or at 1 m of stroke
reads everything as it is). Body axes x, y, z = 0, 1, 2; struts 1-8 leg-major (leg i's struts
2i - 1, 2i; the stroke channel's columns strut - 1). The fits and scores are in lawpropose.py.
"""
from __future__ import annotations

import numpy as np

from mars_lander_sim.core.extensions.plugins import FloatArray, Param, Term

#: Reference level of the cubic law (m/s^2): k3 = 0.1 reads 10 % high at 50 m/s^2.
CUBIC_REF = 50.0
#: "No clip" levels (the clip laws' null): far above any reading of this rig.
NO_CLIP_ACCEL = 1.0e4
NO_CLIP_STROKE = 1.0


class _AccelAxisLaw(Term):
    """An accelerometer law acting on one body axis (theta[k, 1] = 0, 1, 2)."""

    def _law(self, f: FloatArray, p: float) -> FloatArray:
        raise NotImplementedError

    def _inactive(self, p: float) -> bool:
        return bool(p == self.params[0].null)

    def sensor(self, channel: str, t: FloatArray, raw: dict[str, FloatArray], k: int, t_touch: float) -> dict[str, FloatArray]:
        p = float(self.theta[k, 0])
        if channel not in ("accel", "imu") or self._inactive(p):
            return raw
        ax = int(round(float(self.theta[k, 1])))
        f = raw["f"].copy()
        f[:, ax] = self._law(raw["f"][:, ax], p)
        return {**raw, "f": f}


class AccelClipLaw(_AccelAxisLaw):
    """An accelerometer axis saturates at +-c (a range too small for the impact):
        f_read = clip(f, -c, c)   (c m/s^2 > 0; null 10^4 m/s^2: nothing clipped)."""

    name = "accel_clip_law"
    params = (Param("c", "m/s^2", 0.0, NO_CLIP_ACCEL, 10.0, null=NO_CLIP_ACCEL), Param("axis", "1", 0.0, 2.0, 1.0, null=2.0))

    def _inactive(self, p: float) -> bool:
        return p >= NO_CLIP_ACCEL

    def _law(self, f: FloatArray, p: float) -> FloatArray:
        return np.clip(f, -p, p)


class AccelDeadbandLaw(_AccelAxisLaw):
    """An accelerometer axis reads nothing within +-b of zero and |f| - b beyond:
        f_read = sign(f) max(|f| - b, 0)   (b m/s^2 >= 0; null 0)."""

    name = "accel_deadband_law"
    params = (Param("b", "m/s^2", 0.0, 20.0, 1.0, null=0.0), Param("axis", "1", 0.0, 2.0, 1.0, null=2.0))

    def _inactive(self, p: float) -> bool:
        return p <= 0.0

    def _law(self, f: FloatArray, p: float) -> FloatArray:
        return np.sign(f) * np.maximum(np.abs(f) - p, 0.0)


class AccelCubicLaw(_AccelAxisLaw):
    """An accelerometer axis with a cubic gain error: f_read = f + k3 f^3 / CUBIC_REF^2
    (k3 dimensionless, null 0; linear in k3)."""

    name = "accel_cubic_law"
    params = (Param("k3", "1", -1.0, 1.0, 0.05), Param("axis", "1", 0.0, 2.0, 1.0, null=2.0))

    def _law(self, f: FloatArray, p: float) -> FloatArray:
        return f + p * f ** 3 / CUBIC_REF ** 2


class AccelAsymLaw(_AccelAxisLaw):
    """An accelerometer axis whose gain differs for negative readings: f_read = f + a min(f, 0)
    (a dimensionless, null 0; linear in a; with the axis' scale s it is (1 + s) f for f > 0 and
    (1 + s + a) f for f < 0)."""

    name = "accel_asym_law"
    params = (Param("a", "1", -1.0, 1.0, 0.05), Param("axis", "1", 0.0, 2.0, 1.0, null=2.0))

    def _law(self, f: FloatArray, p: float) -> FloatArray:
        return f + p * np.minimum(f, 0.0)


class StrokeClipLaw(Term):
    """One stroke transducer saturates at the end of its travel: D_read,j = min(D_j, c)
    (c m; null 1 m: nothing clipped; theta[k, 1] the strut 1-8)."""

    name = "stroke_clip_law"
    params = (Param("c", "m", 0.0, NO_CLIP_STROKE, 0.005, null=NO_CLIP_STROKE), Param("strut", "1", 1.0, 8.0, 1.0, null=1.0))

    def sensor(self, channel: str, t: FloatArray, raw: dict[str, FloatArray], k: int, t_touch: float) -> dict[str, FloatArray]:
        c = float(self.theta[k, 0])
        if channel != "strokes" or c >= NO_CLIP_STROKE:
            return raw
        j = int(round(float(self.theta[k, 1]))) - 1
        D = raw["stroke"].copy()
        D[:, j] = np.minimum(raw["stroke"][:, j], c)
        return {**raw, "stroke": D}


#: Every law class by name.
LAWS: dict[str, type[Term]] = {c.name: c for c in (AccelClipLaw, AccelDeadbandLaw, AccelCubicLaw, AccelAsymLaw, StrokeClipLaw)}
