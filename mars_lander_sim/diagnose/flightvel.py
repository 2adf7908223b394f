"""Touchdown velocity of a recording without a position sensor (flight profile: IMU + switches).

A drop rig's camera gives the velocity from the free flight's ballistic fit (align.py). A flight
recording has only an IMU (attitude estimate, rates, specific force f in body axes) and the
touchdown switches, so the velocity was the log sheet's (0.06 m/s in v_x, 0.03 m/s in v_h,
align.PLANNED_STD). The IMU integrates to it: from a free-flight instant t_a just before
touchdown to the end of the record, where the lander has come to rest,

    v(t_a) = v(t_end) - int_{t_a}^{t_end} (R f + g_vec) dt.

The same integral over the nominal simulation at the recording's own sample times, subtracted,
cancels gravity, the rest velocity (both at rest: the soil creep, a few mm/s, is in both) and,
to first order, the error of integrating a 200 Hz point-sampled impact pulse:

    dv = v_rec(t_a) - v_sim(t_a) = -int (R_rec (f_rec - b) - R_sim f_sim) dt,

b the specific-force bias (body, the free-flight mean of f_rec - f_sim). Its 1-sigma error:
horizontal g sigma_theta T (the IMU attitude bias tilts the 1 g of the rest) and, every axis,
sigma_f / sqrt(n_free) T (the bias estimate) plus ``REST_STD`` (the two rests differ), T the
integration span. The measurement is combined with the log sheet by inverse variances (the log
sheet is the prior), per world axis, and iterated against the re-simulated nominal.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mars_lander_sim.diagnose.align import PLANNED_STD
from mars_lander_sim.diagnose.recording import Recording
from mars_lander_sim.diagnose.simchannels import SimRun, raw_channels, resample_raw

FloatArray = NDArray[np.float64]

#: 1-sigma difference of the recording's and the simulation's velocity at the record's end, m/s
#: (both at rest; the soil creep, ~2-6 mm/s, is in both models).
REST_STD = 0.005
#: the integral starts this long before the detected touchdown (free flight), s
LEAD_S = 0.01


def imu_velocity_difference(rec: Recording, run: SimRun, offset: float, t_touch_rec: float,
                            pre_s: float) -> tuple[FloatArray, FloatArray] | None:
    """(dv (3,) world m/s = recording - simulation velocity just before touchdown, its 1-sigma
    (3,) m/s), from the IMU (module docstring); None without an IMU or its free flight."""
    if "imu" not in rec.channels:
        return None
    d = rec.channels["imu"]
    sim = raw_channels(run, 0, rec.profile, pre_s)["imu"]
    ts = d.t - offset
    inside = (ts >= sim.t[0]) & (ts <= sim.t[-1])
    pre = inside & (d.t < t_touch_rec - 0.004)
    span = inside & (d.t >= t_touch_rec - LEAD_S)
    if pre.sum() < 10 or span.sum() < 10:
        return None
    s = resample_raw(sim, ts[inside])
    f_rec = np.asarray(d.raw["f"], dtype=float)[inside]
    q_rec = np.asarray(d.raw["quat"], dtype=float)[inside]
    pre_i, span_i = pre[inside], span[inside]
    bias = np.mean(f_rec[pre_i] - s["f"][pre_i], axis=0)
    a_rec = Rotation.from_quat(q_rec).apply(f_rec - bias)
    a_sim = Rotation.from_quat(s["quat"]).apply(s["f"])
    t = d.t[inside][span_i]
    diff = (a_rec - a_sim)[span_i]
    integral = np.sum(0.5 * (diff[1:] + diff[:-1]) * np.diff(t)[:, None], axis=0)
    T = float(t[-1] - t[0])
    spec = rec.profile.channels["imu"]
    sig = dict(zip(spec.signals, spec.noise))
    bias_att = dict(zip(spec.signals, spec.bias))
    g = float(run.ctx.g)
    s_f = max(sig["f_x"], sig["f_y"], sig["f_z"]) / np.sqrt(pre.sum()) * T
    s_theta = float(np.hypot(max(bias_att["theta_x"], bias_att["theta_y"]), sig["theta_x"] / np.sqrt(pre.sum())))
    s_h = float(np.sqrt((g * s_theta * T) ** 2 + s_f ** 2 + REST_STD ** 2))
    s_v = float(np.hypot(s_f, REST_STD))
    return -integral, np.array([s_h, s_h, s_v])


def fused_velocity(planned: dict[str, float], current: dict[str, float], dv: FloatArray,
                   std: FloatArray) -> tuple[dict[str, float], dict[str, float]]:
    """Velocity conditions (v_x, v_h, beta_v_deg) and their 1-sigma from the IMU measurement
    (``current`` + dv, current the simulated conditions) and the log sheet (``planned``, the
    prior with align.PLANNED_STD), combined by inverse variances per world axis."""
    def world(c: dict[str, float]) -> FloatArray:
        b = np.deg2rad(c.get("beta_v_deg", 0.0))
        return np.array([c.get("v_h", 0.0) * np.cos(b), c.get("v_h", 0.0) * np.sin(b), -c["v_x"]])

    prior = world(planned)
    s_p = np.array([PLANNED_STD["v_h"], PLANNED_STD["v_h"], PLANNED_STD["v_x"]])
    meas = world(current) + dv
    w = s_p ** 2 / (s_p ** 2 + std ** 2)
    v = prior + w * (meas - prior)
    s_post = np.sqrt(s_p ** 2 * std ** 2 / (s_p ** 2 + std ** 2))
    v_h = float(np.hypot(v[0], v[1]))
    out = {"v_x": float(-v[2]), "v_h": v_h}
    if v_h > 1e-3:
        out["beta_v_deg"] = float(np.rad2deg(np.arctan2(v[1], v[0])))
    sd = {"v_x": float(s_post[2]), "v_h": float(max(s_post[0], s_post[1])),
          "beta_v_deg": float(np.rad2deg(max(s_post[0], s_post[1]) / max(v_h, 0.05)))}
    return out, sd


def refine(diag: Any, planned: dict[str, float], est: dict[str, float], n_iter: int = 2) -> dict[str, float]:
    """Iterate the fused velocity against the re-simulated nominal of a Diagnoser (its cfg_run_,
    plane_, recording_ and alignment_); returns the conditions with the fused velocities and
    stores their 1-sigma in ``diag.velocity_std_`` (empty when the IMU gives nothing)."""
    from mars_lander_sim.core.conditions import LandingConditions
    from mars_lander_sim.diagnose import align as al

    diag.velocity_std_ = {}
    out = dict(est)
    for _ in range(n_iter):
        run = diag._run([], 1)
        diag.alignment_ = al.align(diag.recording_, diag._pred(run, 0))
        res = imu_velocity_difference(diag.recording_, run, diag.alignment_.offset, diag.alignment_.t_touch_rec,
                                      diag.pre_s_)
        if res is None:
            return out
        upd, sd = fused_velocity(planned, out, *res)
        out.update(upd)
        diag.velocity_std_ = sd
        diag.cond_ = LandingConditions(**out)
    return out
