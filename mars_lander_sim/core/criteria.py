"""The six stability observations of Section 6.1 and the verdict: the only home of them.

From any Trajectory (in-process or read from a bag) and the terrain it landed on:
1. L_min (> 50 mm): minimum over time and over the four overturning planes (vertical planes
   through adjacent footpad centres) of the signed horizontal distance from the whole lander's
   centre of mass to the plane, positive inside the support polygon;
2. H_min (> 200 mm): minimum clearance between the main-engine nozzle exit (a disc) and the
   terrain below it, rocks included;
3. alpha_Emax (< 30 deg): maximum buffer-rod rotation;
4. D_Smax (< 100 mm): maximum secondary-strut stroke;
5. A_max (< 150 m/s^2): maximum acceleration magnitude of the main body;
6. psi (< 20 deg): at the end, the angle between the body Y_m-Z_m plane and the slope, i.e.
   between the body symmetry axis and the normal of the local slope (the least-squares plane of
   the terrain over the lander's footprint; on a plane, the plane itself).
Failure kinds, the first that applies: overturning (also a body that tipped past
criteria.tipped_deg), nozzle_clearance, buffer_rod, strut_stroke, acceleration, attitude.

Readings the paper leaves open, each a switch of `criteria:` in config/lander.yaml (the first
option is the default; evidence in docs/fidelity.md):
- psi_plane: 'terrain_fit' (the least-squares terrain plane over a 1.7 m footprint),
  'horizontal' (the local vertical: the datum of a level field), 'footpads' (the plane of the
  four final footpad centres);
- h_min_window: None (H_min over the whole run) or T s (over [t_contact, t_contact + T]: the
  impact, before the soil creep of Eq. 2 lowers the nozzle);
- a_max_kind: 'kinematic' (|d^2 r/dt^2| of the main body) or 'accelerometer' (the specific
  force an accelerometer on the body reads, |a - g|, g = (0, 0, -gravity) world);
- nozzle_counts_as_failure: True, or False (Table 6 lists 0.5 % other failures, equal to the
  psi failures of Section 6.2, while 0.6 % of H_min are below 200 mm).
`reading_variants` evaluates every option from one trajectory (the calibration uses it).
"""

from __future__ import annotations

from dataclasses import dataclass, asdict
from typing import Any

import numpy as np

from mars_lander_sim.core import criteria_kernels as CK
from mars_lander_sim.core.config import LanderConfig
from mars_lander_sim.common.frames import FloatArray, R_from_quat
from mars_lander_sim.core.trajectory import Trajectory
from mars_lander_sim.core.protocols import Surface

FAILURE_KINDS = ("none", "overturning", "nozzle_clearance", "buffer_rod", "strut_stroke", "acceleration", "attitude")
ST_TIPPED = 2


@dataclass
class Observations:
    """The six observations (N,) in SI units, the verdict and the failure kind of each sample."""

    l_min: FloatArray        # m
    h_min: FloatArray        # m
    alpha_e_max: FloatArray  # rad
    d_s_max: FloatArray      # m
    a_max: FloatArray        # m/s^2
    psi: FloatArray          # rad
    stable: Any              # (N,) bool
    failure: Any             # (N,) str

    def as_records(self) -> list[dict[str, Any]]:
        d = asdict(self)
        n = len(self.l_min)
        return [{k: (v[i].item() if hasattr(v[i], "item") else v[i]) for k, v in d.items()} for i in range(n)]

    def summary_lines(self, k: int = 0) -> list[str]:
        """Human-readable lines for sample k, in the paper's units."""
        return [
            f"L_min      {self.l_min[k] * 1e3:9.1f} mm     (> 50 mm)",
            f"H_min      {self.h_min[k] * 1e3:9.1f} mm     (> 200 mm)",
            f"alpha_Emax {np.rad2deg(self.alpha_e_max[k]):9.2f} deg    (< 30 deg)",
            f"D_Smax     {self.d_s_max[k] * 1e3:9.2f} mm     (< 100 mm)",
            f"A_max      {self.a_max[k]:9.2f} m/s^2  (< 150 m/s^2)",
            f"psi        {np.rad2deg(self.psi[k]):9.2f} deg    (< 20 deg)",
            f"verdict    {'STABLE' if self.stable[k] else 'UNSTABLE (' + str(self.failure[k]) + ')'}",
        ]


def overturning_distance(traj: Trajectory) -> FloatArray:
    """L(t) (N,T): min over the four overturning planes of the signed CoM distance, m."""
    c = traj.system_com()[..., :2]
    p = traj.pad_pos[..., :2]
    q = np.roll(p, -1, axis=2)
    edge = q - p
    # legs are numbered counter-clockwise, so the inside is on the left of each edge
    rel = c[:, :, None, :] - p
    cross = edge[..., 0] * rel[..., 1] - edge[..., 1] * rel[..., 0]
    dist = cross / np.linalg.norm(edge, axis=-1)
    return np.asarray(dist.min(axis=2), dtype=np.float64)


def l_min(traj: Trajectory) -> FloatArray:
    """L_min (N,), m: min over time of L(t) (`overturning_distance`, the same numbers), without
    the (N,T) history (core/criteria_kernels.py)."""
    return CK.l_min(_f64(traj.pos), _f64(traj.pad_pos), float(traj.m_body), float(traj.m_pad))


def _f64(a: Any) -> FloatArray:
    """a as float64 (a view when it is already)."""
    return np.asarray(a, dtype=np.float64)


def _max_over_time(a: Any) -> FloatArray:
    """max (N,) over time and every component of a (N,T,...) channel (alpha_e, stroke)."""
    a = _f64(a)
    return CK.max_last_axes(a.reshape(a.shape[0], a.shape[1], -1))


def _nozzle_points_of(pos: FloatArray, quat: FloatArray, nozzle_body: FloatArray, radius: float) -> FloatArray:
    """Nozzle-exit disc points (N,K,9,3) in the world frame from the body poses pos (N,K,3) m
    and quat (N,K,4): the exit centre and 8 points on its rim of `radius` m."""
    ang = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    off = np.concatenate([np.zeros((1, 3)), np.stack([radius * np.cos(ang), radius * np.sin(ang), np.zeros(8)], axis=1)])
    pts_b = nozzle_body[None, :] + off                              # (9,3)
    # compiled (criteria_kernels.rigid_points): the same sums in one fixed order whatever the
    # batch shape (np.einsum's order depends on the array layout: up to 1 ulp apart)
    return CK.rigid_points(_f64(pos), R_from_quat(quat), pts_b)  # (N,K,9,3)


def _nozzle_points(traj: Trajectory, idx: Any) -> FloatArray:
    """Nozzle-exit disc points (N,len(idx),9,3) in the world frame at output instants idx."""
    return _nozzle_points_of(traj.pos[:, idx], traj.quat[:, idx], traj.nozzle_body, traj.nozzle_radius)


def _clearance_of(pts: FloatArray, surface: Surface) -> FloatArray:
    """min over the disc points (N,K) of the height of pts (N,K,9,3) above the terrain, m."""
    h = np.asarray(surface.height(pts[..., 0], pts[..., 1]), dtype=float)
    return np.asarray((pts[..., 2] - h).min(axis=-1), dtype=np.float64)


def nozzle_clearance(traj: Trajectory, surface: Surface, idx: Any) -> FloatArray:
    """H at output instants idx (N,len(idx)): nozzle-disc height above the terrain, m."""
    return _clearance_of(_nozzle_points(traj, idx), surface)


def h_min(traj: Trajectory, surface: Surface, coarse: int = 10, window: float | None = None) -> FloatArray:
    """H_min (N,), m: coarse pass every `coarse` outputs, refined at full rate around each
    minimum (the `coarse` outputs either side of it). window: None = the whole run, else only
    outputs with t_contact <= t <= t_contact + window s (before contact the nozzle only
    descends; all outputs if it never touched down).

    Every sample's refinement is evaluated in one terrain query (the points and heights are
    elementwise, so the numbers are those of one query per sample)."""
    T = traj.t.size
    idx = np.arange(0, T, coarse)
    Hc = nozzle_clearance(traj, surface, idx)
    tc = np.asarray(traj.t_contact, dtype=float)
    if window is not None:
        inside = traj.t[idx][None, :] <= tc[:, None] + window  # before contact the nozzle descends; inf: never touched
        Hc = np.where(inside, Hc, np.inf)
    k = idx[np.argmin(Hc, axis=1)]                                   # (N,) the coarse minimum
    fine = k[:, None] + np.arange(-coarse, coarse + 1)[None, :]      # (N, 2 coarse + 1)
    valid = (fine >= 0) & (fine < T)
    fine = np.clip(fine, 0, T - 1)
    if window is not None:
        valid &= ~np.isfinite(tc)[:, None] | (traj.t[fine] <= tc[:, None] + window)
    rows = np.arange(traj.n)[:, None]
    pts = _nozzle_points_of(traj.pos[rows, fine], traj.quat[rows, fine], traj.nozzle_body, traj.nozzle_radius)
    Hf = np.where(valid, _clearance_of(pts, surface), np.inf)
    return np.asarray(np.minimum(Hc.min(axis=1), Hf.min(axis=1)), dtype=np.float64)


#: radius of the footprint over which the local slope is fitted for psi, m (pads at 1.577 m + disc)
FOOTPRINT_RADIUS = 1.7


def local_slope_normal(surface: Surface, xy: FloatArray, radius: float = FOOTPRINT_RADIUS) -> FloatArray:
    """Outward normal (N,3) of the local slope: the least-squares plane of the terrain over the
    lander's footprint (a disc of `radius` m around each point xy (N,2)).

    For a plane this is the plane's own normal; on rough terrain it is the slope the lander
    stands on, without the rock or crater rim under a single footpad.
    """
    g = np.linspace(-radius, radius, 25)
    gx, gy = np.meshgrid(g, g)
    inside = gx**2 + gy**2 <= radius**2
    ox, oy = gx[inside], gy[inside]
    h = np.asarray(surface.height(xy[:, :1] + ox, xy[:, 1:] + oy), dtype=float)  # (N, k)
    A = np.column_stack([ox, oy, np.ones(ox.size)])
    # per-sample product with the pseudo-inverse (einsum, not a multi-right-hand-side lstsq,
    # whose LAPACK path depends on N): identical numbers whatever the batch
    coef = np.einsum("ij,nj->ni", np.linalg.pinv(A), h)                           # (N, 3)
    v = np.column_stack([-coef[:, 0], -coef[:, 1], np.ones(xy.shape[0])])
    return np.asarray(v / np.linalg.norm(v, axis=1, keepdims=True), dtype=np.float64)


def footpad_plane_normal(pad_pos: FloatArray) -> FloatArray:
    """Upward unit normal (N,3) of the least-squares plane through the four footpad centres
    pad_pos (N,4,3), m: z = a x + b y + c fitted per sample."""
    xy = pad_pos[..., :2] - pad_pos[..., :2].mean(axis=1, keepdims=True)
    z = pad_pos[..., 2] - pad_pos[..., 2].mean(axis=1, keepdims=True)
    sxx = np.einsum("ni,ni->n", xy[..., 0], xy[..., 0])
    syy = np.einsum("ni,ni->n", xy[..., 1], xy[..., 1])
    sxy = np.einsum("ni,ni->n", xy[..., 0], xy[..., 1])
    sxz = np.einsum("ni,ni->n", xy[..., 0], z)
    syz = np.einsum("ni,ni->n", xy[..., 1], z)
    det = sxx * syy - sxy * sxy
    a = (sxz * syy - syz * sxy) / det
    b = (syz * sxx - sxz * sxy) / det
    v = np.column_stack([-a, -b, np.ones_like(a)])
    return np.asarray(v / np.linalg.norm(v, axis=1, keepdims=True), dtype=np.float64)


def psi_angle(traj: Trajectory, surface: Surface, plane: str) -> FloatArray:
    """psi (N,), rad: at the end, angle between the body symmetry axis (normal of Y_m-Z_m) and
    the normal of the reference plane `plane` (see the module docstring)."""
    z_body = R_from_quat(traj.quat[:, -1])[:, :, 2]
    if plane == "terrain_fit":
        n_ref = local_slope_normal(surface, traj.system_com_at(-1)[:, :2])
    elif plane == "horizontal":
        n_ref = np.tile(np.array([0.0, 0.0, 1.0]), (traj.n, 1))
    elif plane == "footpads":
        n_ref = footpad_plane_normal(traj.pad_pos[:, -1])
    else:
        raise ValueError(f"unknown psi plane {plane!r}")
    return np.asarray(np.arccos(np.clip(np.sum(z_body * n_ref, axis=1), -1.0, 1.0)), dtype=np.float64)


def peak_acceleration(traj: Trajectory, gravity: float, kind: str) -> FloatArray:
    """A_max (N,), m/s^2: max over time of |a| ('kinematic') or of the specific force |a - g|
    an accelerometer reads ('accelerometer'; g = (0, 0, -gravity) in the world frame)."""
    if kind not in ("kinematic", "accelerometer"):
        raise ValueError(f"unknown A_max kind {kind!r}")
    return CK.norm3_max(_f64(traj.accel), float(gravity) if kind == "accelerometer" else 0.0)


def h_m(traj: Trajectory, surface: Any, com_offset: Any) -> FloatArray:
    """m, per sample: the minimum distance of the body frame's origin O_m to a plane surface
    (Table 4's H_M; `surface` has height(x, y) and alpha_s, rad). O_m is the main-body CoM
    unless mass.com_offset (m, body frame) moves the CoM away from it."""
    off = -np.asarray(com_offset, dtype=float)
    r = traj.pos + np.einsum("ntij,j->nti", R_from_quat(traj.quat), off)
    gap = (r[..., 2] - surface.height(r[..., 0], r[..., 1])) * np.cos(surface.alpha_s)
    return _f64(np.min(gap, axis=1))


def verdict(l_min: FloatArray, h_min_v: FloatArray, a_e: FloatArray, d_s: FloatArray,
            a_max: FloatArray, psi: FloatArray, tipped: Any, cr: Any) -> Any:
    """Failure kind (N,) str of Section 6.1 from the six observations (SI) and the thresholds
    and readings of `cr` (LanderConfig.criteria); 'none' is stable."""
    fail = np.full(np.shape(l_min), "none", dtype=object)
    checks = [
        ("attitude", psi >= np.deg2rad(cr.psi_deg)),
        ("acceleration", a_max >= cr.a_max),
        ("strut_stroke", d_s >= cr.d_s_max),
        ("buffer_rod", a_e >= np.deg2rad(cr.alpha_e_max_deg)),
        ("nozzle_clearance", (h_min_v <= cr.h_min) & bool(cr.nozzle_counts_as_failure)),
        ("overturning", (l_min <= cr.l_min) | tipped),
    ]
    for name, bad in checks:  # later entries take precedence: overturning first
        fail[bad] = name
    return fail.astype(str)


#: The options of each reading that `reading_variants` evaluates.
PSI_PLANES = ("terrain_fit", "horizontal", "footpads")
A_MAX_KINDS = ("kinematic", "accelerometer")


def reading_variants(traj: Trajectory, surface: Surface, cfg: LanderConfig,
                     h_windows: tuple[float | None, ...] = (None, 1.0)) -> dict[str, FloatArray]:
    """Every reading of the observations from one trajectory (SI): l_min, alpha_e_max,
    d_s_max, tipped, psi_<plane>, a_max_<kind>, h_min_run / h_min_<T>s for each window."""
    out: dict[str, FloatArray] = {
        "l_min": l_min(traj),
        "alpha_e_max": _max_over_time(traj.alpha_e),
        "d_s_max": _max_over_time(traj.stroke),
        "tipped": (np.asarray(traj.status) == ST_TIPPED).astype(float),
    }
    for plane in PSI_PLANES:
        out[f"psi_{plane}"] = psi_angle(traj, surface, plane)
    for kind in A_MAX_KINDS:
        out[f"a_max_{kind}"] = peak_acceleration(traj, cfg.planet.gravity, kind)
    for w in h_windows:
        out[h_min_key(w)] = h_min(traj, surface, window=w)
    return out


def h_min_key(window: float | None) -> str:
    """Column name of H_min over `window` s after contact (None: the whole run)."""
    return "h_min_run" if window is None else f"h_min_{window:g}s"


def observations(traj: Trajectory, surface: Surface, cfg: LanderConfig) -> Observations:
    """The six observations of Section 6.1, the verdict and the failure kind, per sample,
    under the readings of cfg.criteria."""
    cr = cfg.criteria
    l_min_v = l_min(traj)
    hm = h_min(traj, surface, window=cr.h_min_window)
    a_e = _max_over_time(traj.alpha_e)
    d_s = _max_over_time(traj.stroke)
    a_max = peak_acceleration(traj, cfg.planet.gravity, cr.a_max_kind)
    psi = psi_angle(traj, surface, cr.psi_plane)
    tipped = np.asarray(traj.status) == ST_TIPPED
    fail = verdict(l_min_v, hm, a_e, d_s, a_max, psi, tipped, cr)
    return Observations(l_min=l_min_v, h_min=hm, alpha_e_max=a_e, d_s_max=d_s, a_max=a_max, psi=psi,
                        stable=fail == "none", failure=fail)
