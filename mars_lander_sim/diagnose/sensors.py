"""Sensor-side and leg-local terms: candidates and the truth effects they stand for.

"The lander is right, the sensor is not": a sensor candidate has only the sensor hook of the
plug-in API (core/extensions/plugins.py) and changes what one recorded channel reads; the
diagnosis evaluates it on the nominal simulation, without re-simulating. Leg-local candidates
(``strut_friction_leg<i>``, ``pad_friction_leg<i>``) are the library terms confined to one leg
or footpad; the diagnosis adds them for the leg whose strokes mismatch most (fitting.py).

The truth effects (corpus rotation) differ in form from the candidates where a form can
differ: the mount is simulated on the truth's finer output grid; the drift starts at a drawn
instant the candidate must find; one-leg friction is a Stribeck curve against Coulomb + viscous.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from mars_lander_sim.core.extensions.plugins import FloatArray, Param, Term
from mars_lander_sim.diagnose.candidates import PadFrictionOffset, SoilStiffnessScale, StrutFriction
from mars_lander_sim.diagnose.truth import mount_filter


class AccelScale(Term):
    """Accelerometer scale factors: each axis reads (1 + s_i) times the specific force.

        f_read,i = (1 + s_i) f_i,   i = x, y, z (body axes), s_i dimensionless.
    """

    name = "accel_scale"
    onset_after_contact = staticmethod(lambda theta: 0.0)  # s: it shows from the first load on
    params = (Param("s_x", "1", -0.2, 0.2, 0.05), Param("s_y", "1", -0.2, 0.2, 0.05),
              Param("s_z", "1", -0.2, 0.2, 0.05))

    def sensor(self, channel: str, t: FloatArray, raw: dict[str, FloatArray], k: int, t_touch: float) -> dict[str, FloatArray]:
        if channel not in ("accel", "imu"):
            return raw
        return {**raw, "f": raw["f"] * (1.0 + self.theta[k])}


class AccelMount(Term):
    """Accelerometer on a resonant mount: it reads the specific force through a second-order filter,
        f_read = (1 - a) f + a H(f),   H: y'' + 2 zeta w y' + w^2 y = w^2 f,  w = 2 pi f_n,
    a in [0, 1] (0 = rigid mount, 1 = the mount's response), f_n Hz, zeta dimensionless.
    f_n is a shape parameter (searched on a geometric grid, a solved linearly at each value).
    """

    name = "accel_mount"
    onset_after_contact = staticmethod(lambda theta: 0.0)
    # a = 1 is the whole reading through the mount (truth.TrueAccelMount): a value, not an edge
    params = (Param("a", "1", 0.0, 1.0, 0.5, attainable=(1.0,)), Param("f_n", "Hz", 20.0, 400.0, 100.0, null=100.0, grid=16),
              Param("zeta", "1", 0.01, 0.5, 0.05, null=0.05, grid=1))

    def sensor(self, channel: str, t: FloatArray, raw: dict[str, FloatArray], k: int, t_touch: float) -> dict[str, FloatArray]:
        a = float(self.theta[k, 0])
        if channel not in ("accel", "imu") or a == 0.0:
            return raw
        f = raw["f"]
        return {**raw, "f": (1.0 - a) * f + a * mount_filter(t, f, float(self.theta[k, 1]), float(self.theta[k, 2]))}


class AccelBiasDrift(Term):
    """Accelerometer bias that starts drifting t_d after touchdown (thermal, a loose mount):
        f_read,i = f_i + r_i (t - t_touch - t_d)  for t > t_touch + t_d,   r_i m/s^3, t_d s.
    t_d is a shape parameter (grid), the rates are solved linearly at each value.
    """

    name = "accel_bias_drift"
    onset_after_contact = staticmethod(lambda theta: float(theta[3]))  # s: the drift's start t_d
    params = (Param("r_x", "m/s^3", -6.0, 6.0, 0.5), Param("r_y", "m/s^3", -6.0, 6.0, 0.5),
              Param("r_z", "m/s^3", -6.0, 6.0, 0.5), Param("t_d", "s", 0.0, 0.9, 0.3, null=0.3, grid=19))

    def sensor(self, channel: str, t: FloatArray, raw: dict[str, FloatArray], k: int, t_touch: float) -> dict[str, FloatArray]:
        if channel not in ("accel", "imu"):
            return raw
        ramp = np.maximum(t - t_touch - self.theta[k, 3], 0.0)[:, None]
        return {**raw, "f": raw["f"] + ramp * self.theta[k, :3]}


class AccelDelay(Term):
    """The accelerometer reads late by tau on all three axes (a proposal basis, never named):
        f_read(t) = f(t - tau)   (linear interpolation on the sim output grid; tau s, < 0 reads early),
    to first order f_read - f = -tau df/dt: the time derivative of the channel itself.
    """

    name = "accel_delay_basis"
    params = (Param("tau", "s", -0.02, 0.02, 0.002),)

    def sensor(self, channel: str, t: FloatArray, raw: dict[str, FloatArray], k: int, t_touch: float) -> dict[str, FloatArray]:
        tau = float(self.theta[k, 0])
        if channel not in ("accel", "imu") or tau == 0.0:
            return raw
        f = raw["f"]
        return {**raw, "f": np.column_stack([np.interp(t - tau, t, f[:, j]) for j in range(f.shape[1])])}


class ClockShift(Term):
    """Every channel reads late by tau against the model (a proposal basis, never named): the clock
    offset of the alignment off by tau (align.py takes the touchdown from the accelerometer, so an
    accelerometer that reads late shifts every other channel early against the model):
        y_read(t) = y(t - tau)   for every channel (simchannels.resample_raw; tau s).
    With :class:`AccelDelay` it spans a delay between the accelerometer and the other channels."""

    name = "clock_shift_basis"
    params = (Param("tau", "s", -0.02, 0.02, 0.002),)

    def sensor(self, channel: str, t: FloatArray, raw: dict[str, FloatArray], k: int, t_touch: float) -> dict[str, FloatArray]:
        from mars_lander_sim.diagnose.recording import ChannelData
        from mars_lander_sim.diagnose.simchannels import resample_raw

        tau = float(self.theta[k, 0])
        if tau == 0.0:
            return raw
        return resample_raw(ChannelData(t=t, raw=raw), t - tau)


#: The off-diagonal pairs (i reads part of j) of :class:`AccelCrossAxis`, body axes x, y, z = 0, 1, 2.
CROSS_PAIRS = ((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1))


class AccelCrossAxis(Term):
    """Accelerometer axis misalignment or cross-coupling (a proposal basis, never named):
        f_read,i = f_i + sum_j m_ij f_j   (i != j, dimensionless; a small rotation eps about an axis
    is m_ij = -m_ji = eps), body axes."""

    name = "accel_cross_axis"
    params = tuple(Param(f"m_{'xyz'[i]}{'xyz'[j]}", "1", -0.2, 0.2, 0.02) for i, j in CROSS_PAIRS)

    def sensor(self, channel: str, t: FloatArray, raw: dict[str, FloatArray], k: int, t_touch: float) -> dict[str, FloatArray]:
        if channel not in ("accel", "imu") or not np.any(self.theta[k]):
            return raw
        f = raw["f"]
        g = f.copy()
        for q, (i, j) in enumerate(CROSS_PAIRS):
            g[:, i] = g[:, i] + self.theta[k, q] * f[:, j]
        return {**raw, "f": g}


class StrokeWindowForce(Term):
    """A friction-like strut force on one leg's struts over a stroke window (a proposal basis, never named):
        F = F_w tanh(v / 0.005) b(D),   b(D) = clip((D - D_lo) / 0.5 mm + 1/2, 0, 1) clip((D_hi - D) / 0.5 mm + 1/2, 0, 1)
    (N, + resists compression, Eq. (1)'s crush force plus this; F_w N, D the strut's stroke m, v = dD/dt
    m/s); a sum of windows is any force-versus-stroke profile that follows the motion's sign: a binding
    past a stroke, a crush-force peak over a stroke range.
    """

    name = "stroke_window_force"
    params = (Param("F_w", "N", -1e4, 1e4, 500.0), Param("D_lo", "m", 0.0, 1.0, 0.005),
              Param("D_hi", "m", 0.0, 1.0, 0.005), Param("leg", "1", 0.0, 4.0, 1.0))

    def strut_force(self, t: float, s: dict[str, Any]) -> FloatArray:
        D = np.asarray(s["stroke"], dtype=float)                          # (N, 4, 2) m
        v = self.rate("stroke", t, D)
        lo, hi = self.p("D_lo")[:, None, None], self.p("D_hi")[:, None, None]
        b = np.clip((D - lo) / 0.0005 + 0.5, 0.0, 1.0) * np.clip((hi - D) / 0.0005 + 0.5, 0.0, 1.0)
        legs = np.zeros(D.shape[:2])
        leg = self.p("leg").astype(int)
        ok = (leg >= 1) & (leg <= 4)
        legs[np.flatnonzero(ok), leg[ok] - 1] = 1.0
        return self.p("F_w")[:, None, None] * np.tanh(v / 0.005) * b * legs[..., None]


class _StrokeSensor(Term):
    """A per-strut law of the stroke transducers (the proposal bases below): each strut j (0-7, the
    stroke channel's columns) whose parameter is non-zero reads ``_column`` of its true stroke."""

    def _struts(self, k: int) -> FloatArray:
        """Sample k's per-strut parameters (8,) whose non-zero entries select the struts."""
        return self.theta[k, :8]

    def _column(self, t: FloatArray, x: FloatArray, p: float, k: int, t_touch: float) -> FloatArray:
        raise NotImplementedError

    def sensor(self, channel: str, t: FloatArray, raw: dict[str, FloatArray], k: int, t_touch: float) -> dict[str, FloatArray]:
        if channel != "strokes":
            return raw
        D = raw["stroke"].copy()
        for j in np.flatnonzero(self._struts(k)):
            D[:, j] = self._column(t, raw["stroke"][:, j], float(self.theta[k, j]), k, t_touch)
        return {**raw, "stroke": D}


class StrokeScale(_StrokeSensor):
    """A stroke transducer's gain error, per strut (a proposal basis, never named):
        D_read,j = (1 + s_j) D_j   (about the stroke zero; s_j dimensionless, D_j m; struts j = 1-8
    leg-major, leg i's struts 2i - 1 and 2i, the stroke channel's columns j - 1)."""

    name = "stroke_scale_basis"
    params = tuple(Param(f"s_{j}", "1", -0.5, 0.5, 0.05) for j in range(1, 9))

    def _column(self, t: FloatArray, x: FloatArray, p: float, k: int, t_touch: float) -> FloatArray:
        return (1.0 + p) * x


class StrokeDelay(_StrokeSensor):
    """A stroke transducer reads late, per strut (a proposal basis, never named):
        D_read,j(t) = D_j(t - tau_j)   (linear interpolation on the sim output grid; tau_j s),
    to first order D_read - D = -tau dD/dt, which is also a first-order lag tau dy/dt + y = D's
    (a signal conditioner's) to first order in tau."""

    name = "stroke_delay_basis"
    params = tuple(Param(f"tau_{j}", "s", -0.02, 0.02, 0.002) for j in range(1, 9))

    def _column(self, t: FloatArray, x: FloatArray, p: float, k: int, t_touch: float) -> FloatArray:
        return np.interp(t - p, t, x)


def first_order_lag(t: FloatArray, x: FloatArray, tau: float) -> FloatArray:
    """x (T,) read through a first-order lag tau dy/dt + y = x (tau s > 0; exact for a sample-held
    input on the grid t, s; y starts at x[0])."""
    dt = np.diff(t)
    if dt.size and np.allclose(dt, dt[0], rtol=1e-9, atol=0.0):  # a uniform grid: the same recursion as a filter
        from scipy.signal import lfilter

        e = float(np.exp(-dt[0] / tau))
        return np.asarray(x[0] + lfilter([0.0, 1.0 - e], [1.0, -e], x - x[0]), dtype=float)
    y = np.empty_like(x)
    y[0] = x[0]
    ed = np.exp(-dt / tau)
    for i in range(1, len(t)):
        y[i] = ed[i - 1] * y[i - 1] + (1.0 - ed[i - 1]) * x[i - 1]
    return y


class StrokeLag(_StrokeSensor):
    """A stroke transducer reads through a first-order lag, per strut (a proposal basis, never named):
        tau_j dy_j/dt + y_j = D_j   (a signal conditioner; tau_j s >= 0, 0 = no lag; exact for a
    sample-held input on the sim output grid). To first order in tau it is :class:`StrokeDelay`'s
    -tau dD/dt; at a tau comparable with the stroke's rise (a few ms at touchdown) it is not."""

    name = "stroke_lag_basis"
    params = tuple(Param(f"tau_{j}", "s", 0.0, 0.05, 0.002) for j in range(1, 9))

    def _struts(self, k: int) -> FloatArray:
        return np.maximum(self.theta[k], 0.0)

    def _column(self, t: FloatArray, x: FloatArray, p: float, k: int, t_touch: float) -> FloatArray:
        return first_order_lag(t, x, p)


class StrokeStep(_StrokeSensor):
    """A stroke transducer's zero steps by b_j at t_s after touchdown and stays, per strut (a
    proposal basis, never named): D_read,j = D_j + b_j H(t - t_touch - t_s)   (b_j m, t_s s >= 0;
    the free-flight mean is removed from every residual (align.residuals), so an offset present
    before touchdown is no mismatch)."""

    name = "stroke_step_basis"
    params = (*(Param(f"b_{j}", "m", -0.01, 0.01, 0.0005) for j in range(1, 9)),
              Param("t_s", "s", 0.0, 2.0, 0.05, null=0.0))

    def _column(self, t: FloatArray, x: FloatArray, p: float, k: int, t_touch: float) -> FloatArray:
        return x + p * (t >= t_touch + self.theta[k, 8]).astype(float)


def _leg_mask(n: int, leg: int) -> FloatArray:
    m = np.zeros((n, 4))
    m[:, leg - 1] = 1.0
    return m


def _leg_classes(base: type[Term], hook: str, label: str) -> list[type[Term]]:
    """``base`` confined to one leg (its hook's output zero on the other legs), legs 1-4."""
    out = []
    for leg in range(1, 5):
        def masked(self: Any, t: float, s: dict[str, Any], _leg: int = leg, _h: str = hook) -> FloatArray:
            F = getattr(base, _h)(self, t, s)
            m = _leg_mask(F.shape[0], _leg)
            return F * m.reshape(m.shape + (1,) * (F.ndim - 2))
        cls = type(f"{base.__name__}Leg{leg}", (base,), {
            hook: masked, "name": f"{base.name}_leg{leg}", "leg": leg, "config_equivalent": None,
            "fast_law": vars(base).get("fast_law"),  # the base's compiled law on one leg (fastlaws.py)
            "__doc__": f"{label} on leg {leg} only (the other legs as modelled).\n\n" + (base.__doc__ or ""),
            "__module__": __name__})
        cls.__qualname__ = cls.__name__
        out.append(cls)
    return out


class GearSpring(Term):
    """An elastic gear force, k times the stroke, along every secondary strut (a rival form, never named):
        F_s = k D   (N; k N/m, D the strut's stroke m; + resists compression; docs/contracts.md strut_force).
    Against friction (F_c sign(v)): the same sign while the strut compresses, but it stays when the
    stroke stops and grows with D, where friction vanishes with the velocity.
    """

    name = "gear_spring"
    fast_law = "gear_spring"  # its compiled law (fastlaws.py; this class only, not a subclass)
    params = (Param("k", "N/m", -1e6, 1e6, 1e5),)

    def strut_force(self, t: float, s: dict[str, Any]) -> FloatArray:
        return self.p("k")[:, None, None] * np.asarray(s["stroke"], dtype=float)


class StrutBindPast(Term):
    """A dry friction in the struts present only past a stroke D_b (a rival form, never named): a
    binding bore, a burr,
        F = F_b tanh(v / v_e) clip((D - D_b) / 1 mm, 0, 1)   (N, + resists compression; F_b N, D_b m,
    D the strut's stroke, v = dD/dt, v_e = 0.005 m/s). Against strut_friction (F_c tanh(v / v_e) + c_v v
    over the whole stroke): nothing over the first D_b (D_b >= 2 mm, so it never nests the library term)."""

    name = "strut_bind_past"
    fast_law = "strut_bind"  # its compiled law (fastlaws.py; this class only, not a subclass)
    params = (Param("F_b", "N", 0.0, 6000.0, 500.0), Param("D_b", "m", 0.002, 0.04, 0.004, null=0.006))
    #: Where this rival becomes the library form it stands against (rivalfit.rival_at_library_limit):
    #: at D_b = 2 mm, its lower bound, it is a dry friction over all but the first 2 mm of the stroke
    #: (reached ~7 ms into a 0.3 m/s crush), i.e. the library's strut_friction with c_v = 0: reported
    #: with the rival and in the reason, not a decision (rivalfit.rival_at_library_limit says why).
    library_limit = {"D_b": 0.002}
    #: Further starts of the rival's fit (rivalfit.rival_starts): a binding deeper than the strokes
    #: reached has no force and no Jacobian, so the depth starts at 3, 6 (null) and 12 mm, a factor
    #: 2 apart over the crush strokes (2-40 mm range).
    starts = {"D_b": (0.003, 0.012)}

    def strut_force(self, t: float, s: dict[str, Any]) -> FloatArray:
        D = np.asarray(s["stroke"], dtype=float)
        v = self.rate("stroke", t, D)
        on = np.clip((D - self.p("D_b")[:, None, None]) / 0.001, 0.0, 1.0)
        return self.p("F_b")[:, None, None] * np.tanh(v / 0.005) * on


STRUT_FRICTION_LEG = _leg_classes(StrutFriction, "strut_force", "Strut friction")
PAD_FRICTION_LEG = _leg_classes(PadFrictionOffset, "pad_force", "Footpad friction offset")
#: Rival leg-local forms (acceptance.py): fitted against a named leg-local term, never named themselves.
GEAR_SPRING_LEG = _leg_classes(GearSpring, "strut_force", "Gear spring")
PAD_SOIL_LEG = _leg_classes(SoilStiffnessScale, "pad_force", "Soil stiffness")
STRUT_BIND_LEG = _leg_classes(StrutBindPast, "strut_force", "Strut binding past a stroke")
for _c in STRUT_FRICTION_LEG + PAD_FRICTION_LEG + GEAR_SPRING_LEG + PAD_SOIL_LEG + STRUT_BIND_LEG:
    globals()[_c.__name__] = _c

#: Leg-local candidates by leg (1-4): added by the diagnosis for the leg whose strokes mismatch most.
LEG_CANDIDATES: dict[int, tuple[type[Term], ...]] = {
    leg: (STRUT_FRICTION_LEG[leg - 1], PAD_FRICTION_LEG[leg - 1]) for leg in range(1, 5)}
SENSOR_CANDIDATES: tuple[type[Term], ...] = (AccelScale, AccelMount, AccelBiasDrift)
#: Rival forms by leg: a leg's extra spring (force proportional to stroke) and its pad's softer or
#: stiffer soil (normal force scaled), against the leg-local friction terms (acceptance.py).
LEG_RIVALS: dict[int, tuple[type[Term], ...]] = {
    leg: (GEAR_SPRING_LEG[leg - 1], PAD_SOIL_LEG[leg - 1], STRUT_BIND_LEG[leg - 1]) for leg in range(1, 5)}



def full_candidate_library(extra: list[str] | None = None) -> dict[str, type[Term]]:
    """The candidate library with the sensor candidates (the leg-local ones are added per recording)."""
    from mars_lander_sim.diagnose.candidates import candidate_library

    lib = {c.name: c for c in SENSOR_CANDIDATES}
    lib.update(candidate_library(extra))
    return lib
