"""Lander geometry and parameters derived from the config, in the body frame (m, kg, N).

The paper's multibody model (Section 3.6: 29 rigid parts, 40 joint groups) maps onto ours as
written in docs/model.md: per gear, the buffer rod is a pseudo-rigid body (root fixed to the
body, revolute joint with moment M_E(alpha_E), prismatic shift S_E(alpha_E), Section 3.3), the
primary strut is a stiff bar from the rod tip (universal joint) to the footpad, and the two
secondary struts are one-way plastic elements (Eq. 1) from body universal joints to the
footpad ball joint. The footpad with the primary strut is a point mass.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

from mars_lander_sim.core.config import LanderConfig
from mars_lander_sim.common.frames import R_BODY_FROM_CONTROL, FloatArray

#: points in the curve lookup tables used by the kernel (uniform in the abscissa)
TABLE_POINTS = 4001


@dataclass(frozen=True)
class Table:
    """A uniformly sampled curve y(x) on [0, x_max] with linear extrapolation beyond."""

    x_max: float
    y: FloatArray

    @classmethod
    def from_points(cls, x: list[float] | FloatArray, y: list[float] | FloatArray) -> "Table":
        """Sample the monotone cubic Hermite spline (Eq. 1's piecewise cubic f_i) through (x, y)."""
        xs = np.asarray(x, dtype=float)
        spline = PchipInterpolator(xs, np.asarray(y, dtype=float))
        grid = np.linspace(0.0, xs[-1], TABLE_POINTS)
        return cls(float(xs[-1]), spline(grid))


@dataclass(frozen=True)
class LanderGeometry:
    """Everything the kernel needs, as arrays (body frame unless said otherwise)."""

    m_body: float                 # kg, main body + rigid gear parts
    m_pad: float                  # kg, each footpad point mass
    inertia: FloatArray           # (3,) kg m^2
    com_offset: FloatArray        # (3,) m, main-body CoM shift (moves every hardpoint by -offset)
    e_r: FloatArray               # (4,3) radial unit vector of each leg
    rod_pivot: FloatArray         # (4,3) revolute joint of the pseudo-rigid buffer rod
    rod_link2: float              # m, pivot to rod tip (universal joint)
    sec_attach: FloatArray        # (4,2,3) secondary strut universal joints on the body
    pad0: FloatArray              # (4,3) footpad sole centres, standing, uncrushed
    primary_len0: FloatArray      # (4,) m
    sec_len0: FloatArray          # (4,2) m
    nozzle: FloatArray            # (3,) nozzle exit centre
    nozzle_radius: float
    pad_radius: float
    disc_offsets: FloatArray      # (P,2) disc sample points in the pad plane, m
    disc_weights: FloatArray      # (P,) sum 1
    thruster_pos: FloatArray      # (10,3)
    thruster_dir: FloatArray      # (10,3) unit force direction on the lander
    strut: Table                  # secondary crush force F_S(D_S), N vs m
    strut_k: float                # N/m, elastic unloading slope (initial slope of the curve)
    rod_moment: Table             # M_E(alpha_E), N m vs rad
    rod_shift: Table              # S_E(alpha_E), m vs rad
    rod_k: float                  # N m/rad, elastic slope of the rod
    m_total: float


def _disc(radius: float, rings: int) -> tuple[FloatArray, FloatArray]:
    """Sample points and area weights over a disc: a centre and `rings` rings of 6j points."""
    if rings == 0:
        return np.zeros((1, 2)), np.ones(1)
    h = radius / rings
    pts = [np.zeros(2)]
    w = [np.pi * (h / 2) ** 2]
    for j in range(1, rings + 1):
        n = 6 * j
        r_in, r_out = (j - 0.5) * h, min((j + 0.5) * h, radius)
        area = np.pi * (r_out**2 - r_in**2)
        phase = 0.0 if j % 2 else np.pi / n
        for k in range(n):
            ang = phase + 2 * np.pi * k / n
            pts.append(j * h * np.array([np.cos(ang), np.sin(ang)]))
            w.append(area / n)
    weights = np.asarray(w)
    return np.asarray(pts), weights / weights.sum()


def build_geometry(cfg: LanderConfig) -> LanderGeometry:
    g = cfg.geometry
    m = cfg.mass
    m_pad = m.footpad_point
    m_body = m.main_body + 4 * (m.gear_total - m_pad)
    m_total = m_body + 4 * m_pad
    # The whole lander's CoM is com_height above the soles: solve for the sole height in B.
    z_pad = -g.com_height * m_total / m_body
    r_pad = g.footpad_spacing / np.sqrt(2.0)
    az = np.deg2rad(np.asarray(g.leg_azimuth_deg))
    e_r = np.stack([np.cos(az), np.sin(az), np.zeros(4)], axis=1)
    e_t = np.stack([-np.sin(az), np.cos(az), np.zeros(4)], axis=1)
    ez = np.array([0.0, 0.0, 1.0])
    off = np.asarray(m.com_offset, dtype=float)
    root_r, root_z = g.buffer_rod_root
    rod_pivot = (root_r + g.buffer_rod_link1) * e_r + root_z * ez - off
    rod_tip = rod_pivot + g.buffer_rod_link2 * e_r
    pad0 = r_pad * e_r + z_pad * ez - off
    sr, sz, st = g.secondary_attach
    sec = np.stack([sr * e_r + sz * ez + s * st * e_t for s in (-1.0, 1.0)], axis=1) - off
    primary_len0 = np.linalg.norm(pad0 - rod_tip, axis=1)
    sec_len0 = np.linalg.norm(pad0[:, None, :] - sec, axis=2)
    nx, ny, nh = g.nozzle_exit
    nozzle = np.array([nx, ny, z_pad + nh]) - off
    pad_radius = float(np.sqrt(g.footpad_area / np.pi))
    disc_offsets, disc_weights = _disc(pad_radius, cfg.contact.disc_rings)

    s = cfg.secondary_strut
    strut = Table.from_points(np.asarray(s.stroke_mm) * 1e-3, np.asarray(s.force_kN) * 1e3)
    strut_k = (s.force_kN[1] * 1e3) / (s.stroke_mm[1] * 1e-3)
    b = cfg.buffer_rod
    ang = np.deg2rad(b.angle_deg)
    rod_moment = Table.from_points(ang, np.asarray(b.moment_kNm) * 1e3)
    rod_shift = Table.from_points(ang, np.asarray(b.shift_mm) * 1e-3)
    rod_k = (b.moment_kNm[1] * 1e3) / ang[1]

    th = cfg.thrusters
    L1, L2, d = 1.21, 1.15, th.pair_half_spread  # Table 2 force arms
    zu, zb = th.upper_height, th.bottom_height
    down = [0.0, 0.0, -1.0]
    # Positions and force directions in the control frame C (x_C = paper Y_c, y_C = Z_c,
    # z_C = X_c); each gives the applied torque of mars_lander_gnc.law.torque_directions().
    # The B thrusters push the lander towards the ground (nozzles pointing up, docs/assumptions.md):
    # for a restoring torque about the CoM they then press the side that is lifting, which is
    # also a restoring moment about the overturning line of the opposite footpads.
    pos_c = np.array([
        [L1, 0.0, zu], [L1, 0.0, zu],                   # A1, A2: tangential at arm L1
        [d, L2, zb], [-d, L2, zb],                      # B1, B2: -Y_c torque
        [L2, d, zb], [L2, -d, zb],                      # B3, B4: +Z_c torque
        [d, -L2, zb], [-d, -L2, zb],                    # B5, B6: +Y_c torque
        [-L2, d, zb], [-L2, -d, zb],                    # B7, B8: -Z_c torque
    ])
    dir_c = np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]] + [down] * 8)
    # thrusters.b_push: a B thruster mirrored through the axis (x, y -> -x, -y) that pushes up
    # gives the same torque about the CoM, r x F (the couple flips the second of each pair)
    flip = {"ground": [], "couple": [3, 5, 7, 9], "up": list(range(2, 10))}[th.b_push]
    pos_c[flip, :2] *= -1.0
    dir_c[flip] *= -1.0
    thruster_pos = pos_c @ R_BODY_FROM_CONTROL.T - off
    thruster_dir = dir_c @ R_BODY_FROM_CONTROL.T
    return LanderGeometry(
        m_body=m_body, m_pad=m_pad, inertia=np.asarray(m.inertia_diag, dtype=float), com_offset=off,
        e_r=e_r, rod_pivot=rod_pivot, rod_link2=g.buffer_rod_link2, sec_attach=sec, pad0=pad0,
        primary_len0=primary_len0, sec_len0=sec_len0, nozzle=nozzle, nozzle_radius=g.nozzle_radius,
        pad_radius=pad_radius, disc_offsets=disc_offsets, disc_weights=disc_weights,
        thruster_pos=thruster_pos, thruster_dir=thruster_dir, strut=strut, strut_k=strut_k,
        rod_moment=rod_moment, rod_shift=rod_shift, rod_k=rod_k, m_total=m_total,
    )
