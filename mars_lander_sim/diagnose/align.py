"""Time alignment of a recording with its simulation, noise floors, condition estimation.

1. Touchdown in the recording: the first sample where the accelerometer (or, without one, the
   strokes, the touchdown switches, then the pose) leaves its free-flight level by more than
   ``k_sigma`` noise floors for ``n_hold`` samples in a row. The same detector runs on the
   noiseless prediction, so its small lag cancels.
2. Clock offset c (s): t_recording = t_sim + c, from the two touchdown instants, then refined by
   a 1-D search (+-``refine_s``) minimising the normalised residual of the first 15 ms of contact
   (short, so that a missing effect has little time to pull the clock).
3. Resampling: the prediction is interpolated at the recording's own sample times.
4. Noise floor per signal: sigma = 1.4826 MAD(second difference) / sqrt(6) over the free-flight
   segment (a smooth signal plus white noise of std sigma has second differences of std
   sqrt(6) sigma), at least a tenth of the profile's stated noise. Bias per signal: the mean residual over the free-flight segment.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from scipy.spatial.transform import Rotation

from mars_lander_sim.diagnose.recording import Recording, plane_normal
from mars_lander_sim.common.frames import control_angles_from_R, control_rates_from_body
from mars_lander_sim.common.errors import DiagnoseError

FloatArray = NDArray[np.float64]

#: Order of preference of the channels for touchdown detection.
DETECT_ORDER = ("accel", "imu", "strokes", "touchdown", "pose")


def noise_floor(x: FloatArray) -> FloatArray:
    """Per-column white-noise std (T, n) -> (n,) from second differences (robust, MAD)."""
    if x.shape[0] < 8:
        raise DiagnoseError(f"too few samples ({x.shape[0]}) to estimate a noise floor")
    d2 = np.diff(x, n=2, axis=0)
    mad = np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0)
    return np.maximum(1.4826 * mad / np.sqrt(6.0), 1e-12)


def _detect_signal(name: str, sig: FloatArray) -> FloatArray:
    """The scalar used to detect touchdown on channel ``name`` (T,)."""
    if name == "accel":
        return sig[:, 2]
    if name == "imu":
        return sig[:, 8]
    if name == "strokes":
        return np.nanmax(sig, axis=1)
    if name == "touchdown":
        return sig.max(axis=1)
    return -sig[:, 2]  # pose: minus H_M's second difference is used below


def detect_touchdown(name: str, t: FloatArray, sig: FloatArray, sigma: float | None,
                     t_guess_end: float, k_sigma: float = 6.0, n_hold: int = 3) -> float:
    """Touchdown time (s, the channel's clock) on channel ``name``.

    The free-flight level is the median of the scalar over the first 10 % of the samples (a
    recording starts in free flight); ``sigma`` None means noiseless (then a tiny threshold
    relative to the signal range is used). ``t_guess_end``: no touchdown is searched after it.
    """
    x = _detect_signal(name, sig)
    if name == "pose":
        x = np.concatenate([[0.0, 0.0], np.diff(sig[:, 2], n=2)])
    n_ref = max(8, int(0.1 * len(t)))
    ref = np.median(x[:n_ref])
    if name == "touchdown":
        thr = 0.5
    elif sigma is None:
        thr = max(1e-9, 1e-4 * float(np.nanmax(np.abs(x - ref))))
    else:
        thr = k_sigma * sigma * (np.sqrt(6.0) if name == "pose" else 1.0)
    over = np.abs(x - ref) > thr
    run = np.convolve(over.astype(int), np.ones(n_hold, dtype=int), mode="full")[n_hold - 1:]
    idx = np.flatnonzero(run >= n_hold)
    idx = idx[(idx >= n_ref) & (t[idx] <= t_guess_end)]
    if idx.size == 0:
        raise DiagnoseError(f"no touchdown found on channel {name} (the recording may stop before contact)")
    return float(t[idx[0]])


@dataclass
class Alignment:
    """Result of aligning one recording with one prediction.

    Attributes:
        offset: clock offset c, s (t_recording = t_sim + c).
        t_touch_rec: touchdown on the recording clock, s; t_touch_sim: on the sim clock, s.
        sigma: channel -> noise floor per signal (n,).
        detect_channel: channel used for touchdown detection.
    """

    offset: float
    t_touch_rec: float
    t_touch_sim: float
    sigma: dict[str, FloatArray] = field(default_factory=dict)
    detect_channel: str = ""
    offset_detect: float = 0.0


def residuals(rec: Recording, pred: dict[str, tuple[FloatArray, FloatArray]], offset: float,
              t_touch_rec: float, guard_s: float = 0.005) -> dict[str, FloatArray]:
    """Channel -> residual (T, n) = recording - prediction resampled at the recording's times,
    each signal's free-flight mean (before touchdown - guard_s) removed (sensor bias)."""
    out = {}
    for name, data in rec.channels.items():
        if name not in pred or not rec.profile.channels[name].fitted:
            continue
        ts, ps = pred[name]
        t_sim = data.t - offset
        if t_sim[0] < ts[0] - 1e-9 or t_sim[-1] > ts[-1] + 1e-9:
            inside = (t_sim >= ts[0]) & (t_sim <= ts[-1])
        else:
            inside = np.ones(len(t_sim), dtype=bool)
        p = np.column_stack([np.interp(t_sim, ts, ps[:, j]) for j in range(ps.shape[1])])
        r = rec.signals(name) - p
        r[~inside] = np.nan
        pre = (data.t < t_touch_rec - guard_s) & inside
        if pre.sum() >= 3:
            r = r - np.nanmean(r[pre], axis=0)
        out[name] = r
    return out


def align(rec: Recording, pred: dict[str, tuple[FloatArray, FloatArray]],
          refine_s: float = 0.0015, window_s: float = 0.015) -> Alignment:
    """Align ``rec`` with ``pred`` (channel -> (t sim clock, signals)); see the module docstring."""
    names = [n for n in DETECT_ORDER if n in rec.channels and n in pred]
    if not names:
        raise DiagnoseError("the recording shares no channel with the prediction")
    det = names[0]
    data = rec.channels[det]
    sig = rec.signals(det)
    t_end_guess = data.t[0] + 0.8 * (data.t[-1] - data.t[0])
    # a first noise estimate on the earliest 20 % (free flight in any sane recording)
    n_head = max(10, len(data.t) // 5)
    sig_scalar = _detect_signal(det, sig)[:n_head, None] if det != "pose" else sig[:n_head, 2:3]
    sigma0 = float(noise_floor(sig_scalar)[0]) if det != "touchdown" else None
    t_rec = detect_touchdown(det, data.t, sig, sigma0, t_end_guess)
    ts, ps = pred[det]
    t_sim = detect_touchdown(det, ts, ps, None, ts[0] + 0.8 * (ts[-1] - ts[0]))
    # noise floors on the free-flight part
    sigma: dict[str, FloatArray] = {}
    for name, d in rec.channels.items():
        if not rec.profile.channels[name].fitted:
            continue
        pre = d.t < t_rec - 0.005
        if pre.sum() < 8:
            raise DiagnoseError(
                f"channel {name} has only {int(pre.sum())} samples before touchdown; need >= 8 to estimate its noise")
        # never below a tenth of the profile's stated noise: a quantised or noiseless channel has a
        # zero MAD, and a zero floor turns every model-numerics difference into a mismatch
        sigma[name] = np.maximum(noise_floor(rec.signals(name)[pre]),
                                 0.1 * np.asarray(rec.profile.channels[name].noise, dtype=float))
    c0 = t_rec - t_sim
    # refine the offset: the early contact is where timing errors show most
    cands = c0 + np.linspace(-refine_s, refine_s, 33)
    costs = []
    for c in cands:
        res = residuals(rec, pred, c, t_rec)
        tot = 0.0
        for name, r in res.items():
            w = (rec.channels[name].t >= t_rec - 0.005) & (rec.channels[name].t <= t_rec + window_s)
            tot += float(np.nansum((r[w] / sigma[name]) ** 2))
        costs.append(tot)
    costs_a = np.asarray(costs)
    i = int(np.argmin(costs_a))
    c_best = float(cands[i])
    if 0 < i < len(cands) - 1:  # parabolic refinement
        y0, y1, y2 = costs_a[i - 1], costs_a[i], costs_a[i + 1]
        den = y0 - 2 * y1 + y2
        if den > 0:
            c_best += 0.5 * (y0 - y2) / den * (cands[1] - cands[0])
    return Alignment(offset=c_best, t_touch_rec=t_rec, t_touch_sim=t_rec - c_best, sigma=sigma,
                     detect_channel=det, offset_detect=c0)


#: 1-sigma uncertainty of planned (log-sheet) conditions, user units: the rig's dispersion.
PLANNED_STD = {"v_x": 0.02 * 3.0, "v_h": 0.03, "beta_v_deg": 2.0, "theta_x_deg": 0.3, "theta_y_deg": 0.3,
               "theta_z_deg": 0.3, "omega_x_dps": 0.3, "omega_y_dps": 0.3, "omega_z_dps": 0.3}


def conditions_std(rec: Recording, t_start_rec: float, t_touch_rec: float, est: dict[str, float],
                   g: float = 9.81) -> dict[str, float]:
    """1-sigma uncertainty (user units) of :func:`estimate_conditions`: least-squares covariance
    of the free-flight fits with the pose noise floors, plus the camera's attitude bias (profile)."""
    if "pose" not in rec.channels:
        return _imu_conditions_std(rec, t_touch_rec) if "imu" in rec.channels else dict(PLANNED_STD)
    d = rec.channels["pose"]
    pre = d.t < t_touch_rec - 0.004
    if pre.sum() < 10:
        return dict(PLANNED_STD)
    tt = d.t[pre] - t_start_rec
    A = np.column_stack([np.ones_like(tt), tt])
    cov = np.linalg.inv(A.T @ A)
    sig = noise_floor(rec.signals("pose")[pre])
    bias = np.asarray(rec.profile.channels["pose"].bias)
    s_pos = float(np.sqrt(cov[1, 1]) * sig[:3].max())
    # the start is matched by height (start_at_height): a height bias b_z moves it by b_z / v_x,
    # i.e. v_x by g b_z / v_x
    s_vx = float(np.hypot(s_pos, g * bias[2] / max(est.get("v_x", 1.0), 0.1)))
    out = {"v_x": s_vx, "v_h": s_pos, "beta_v_deg": float(np.rad2deg(s_pos / max(est.get("v_h", 1.0), 0.05)))}
    for k, j in (("theta_x_deg", 3), ("theta_y_deg", 4), ("theta_z_deg", 5)):
        out[k] = float(np.rad2deg(np.hypot(np.sqrt(cov[0, 0]) * sig[j], bias[j])))
    for k, j in (("omega_x_dps", 3), ("omega_y_dps", 4), ("omega_z_dps", 5)):
        out[k] = float(np.rad2deg(np.sqrt(cov[1, 1]) * sig[j]))
    return out


def _imu_conditions_std(rec: Recording, t_touch_rec: float) -> dict[str, float]:
    """Flight profile: planned velocities; attitude and rates from the IMU (noise floor and the
    profile's bias spread)."""
    out = dict(PLANNED_STD)
    d = rec.channels["imu"]
    pre = d.t < t_touch_rec - 0.004
    n = int(pre.sum())
    if n < 10:
        return out
    sig = noise_floor(rec.signals("imu")[pre])
    bias = np.asarray(rec.profile.channels["imu"].bias)
    for i, ax in enumerate("xyz"):
        out[f"theta_{ax}_deg"] = float(np.rad2deg(np.hypot(sig[i] / np.sqrt(n / 4), bias[i])))
        out[f"omega_{ax}_dps"] = float(np.rad2deg(np.hypot(sig[3 + i] / np.sqrt(n), bias[3 + i])))
    return out


def start_at_height(rec: Recording, t_touch_rec: float, g: float, h0: float) -> float | None:
    """Recording time (s) at which the free-flight CoM is at height h0 (m) above the plane.

    The simulator starts its lander at a fixed clearance above the ground, i.e. at a known
    height H_M(0) = h0; the recording's free flight, fitted as p(tau) = a + b tau - g tau^2/2 e_z
    (tau = t - t_touch_rec), passes that height once on the way down: that instant is where the
    simulator's initial state must be read off the recording. It does not depend on the clock
    offset (which a missing effect in the first milliseconds of contact can pull, and which the
    detected touchdown only knows to the 1 ms sampling phase: 1 ms of clock is g x 1 ms =
    10 mm/s of v_x). None without a usable pose channel.
    """
    if "pose" not in rec.channels:
        return None
    d = rec.channels["pose"]
    pre = d.t < t_touch_rec - 0.004
    if pre.sum() < 10:
        return None
    tau = d.t[pre] - t_touch_rec
    n = plane_normal(*rec.plane())
    h = d.raw["pos"][pre] @ n + 0.5 * g * n[2] * tau * tau
    b, a = np.polyfit(tau, h, 1)  # n . p = a + b tau - g n_z tau^2 / 2
    roots = np.roots([-0.5 * g * n[2], b, a - h0])
    roots = roots[np.isreal(roots)].real
    roots = roots[(roots <= 0.05) & (roots >= tau[0] - 1.0)]
    if roots.size == 0:
        return None
    return float(t_touch_rec + roots[np.argmin(np.abs(roots))])


def _attitude_fit(quat: FloatArray, tt: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(R at tt = 0 (3, 3), body rates (3,) rad/s) of log(R_ref^T R(t)) = a + omega_B t fitted
    by least squares, R_ref the middle sample."""
    rots = Rotation.from_quat(quat)
    ref = rots[len(rots) // 2]
    rv = (ref.inv() * rots).as_rotvec()
    A = np.column_stack([np.ones_like(tt), tt])
    ca, *_ = np.linalg.lstsq(A, rv, rcond=None)
    return (ref * Rotation.from_rotvec(ca[0])).as_matrix(), ca[1]


def estimate_conditions(rec: Recording, t_start_rec: float, t_touch_rec: float,
                        planned: dict[str, float], g: float) -> dict[str, float]:
    """Touchdown conditions (LandingConditions fields, user units) from the free flight.

    Drop rig (pose channel): position by a least-squares fit of p(t) = p0 + v t - g t^2 / 2 e_z
    (world, m) evaluated at ``t_start_rec`` (the recording time of the simulator's start).
    Attitude and rates on the rotation group: with R_ref the mid-flight pose,
    log(R_ref^T R(t)) = a + omega_B t (body axes, rad; constant body rate over the ~0.1 s of
    free flight) is fitted by least squares, R(t_start) = R_ref exp(a); omega_B goes to the
    control axes. (Straight-line fits of the Z-X-Y angles are not the body rates once
    theta_X is tens of degrees: on drop-rig recordings with theta_X ~ 40 deg they put
    omega_Y off by 0.3-0.6 deg/s, ten times its noise, which showed as attitude drift on clean
    recordings.) Flight (IMU, no pose): the attitude the same way from the IMU's attitude
    estimate, the rates as the mean of its gyros; the velocities stay the planned ones (the
    flight profile has no position sensor). Without either, the planned conditions are used.
    """
    out = dict(planned)
    src = next((n for n in ("pose", "imu") if n in rec.channels), None)
    if src is None:
        return out
    d = rec.channels[src]
    pre = d.t < t_touch_rec - 0.004
    if pre.sum() < 10:
        return out
    tt = d.t[pre] - t_start_rec
    R0, w_b = _attitude_fit(d.raw["quat"][pre], tt)
    if src == "imu":  # the gyros measure the body rates directly
        w_b = d.raw["w"][pre].mean(axis=0)
    else:
        A = np.column_stack([np.ones_like(tt), tt])
        pos = d.raw["pos"][pre].copy()
        pos[:, 2] += 0.5 * g * tt * tt
        coef, *_ = np.linalg.lstsq(A, pos, rcond=None)
        v = coef[1]
        out["v_x"] = float(-v[2])
        out["v_h"] = float(np.hypot(v[0], v[1]))
        if out["v_h"] > 1e-3:
            out["beta_v_deg"] = float(np.rad2deg(np.arctan2(v[1], v[0])))
    ang = control_angles_from_R(R0)
    w_c = control_rates_from_body(w_b)
    out["theta_x_deg"], out["theta_y_deg"], out["theta_z_deg"] = (float(np.rad2deg(a)) for a in ang)
    out["omega_x_dps"], out["omega_y_dps"], out["omega_z_dps"] = (float(np.rad2deg(a)) for a in w_c)
    return out


def summary(al: Alignment) -> dict[str, Any]:
    """JSON-ready summary of an alignment."""
    return {"clock_offset_s": al.offset, "touchdown_recording_s": al.t_touch_rec,
            "touchdown_sim_s": al.t_touch_sim, "detected_on": al.detect_channel,
            "noise_floor": {k: v.tolist() for k, v in al.sigma.items()}}
