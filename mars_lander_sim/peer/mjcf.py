"""The MJCF model of the MuJoCo peer lander: settings, the body's inertial split and the XML.

Split from `mujoco_lander` (which compiles and runs it); docs/peer_mujoco.md describes the model.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from mars_lander_sim.common.frames import FloatArray
from mars_lander_sim.core.config import LanderConfig
from mars_lander_sim.core.model.geometry import LanderGeometry, Table, build_geometry
from mars_lander_sim.peer import PeerError


#: moving gear parts taken out of the main body (kg): buffer-rod link 2, outer and inner
#: cylinder of each secondary strut (of the 10.5 kg gear, Table 3; the 4 kg footpad point as ours)
M_ROD, M_OUTER, M_INNER = 1.0, 0.6, 0.4
PAD_THICKNESS = 0.02  # m, footpad cylinder (sole at the footpad point)


@dataclass(frozen=True)
class PeerSettings:
    """Numerics and the MuJoCo-side model choices (SI units).

    dt: s, the physics step (the paper's 1 ms); chunk_steps: steps per rollout call, where the
    plastic friction and the thrusters are updated (10 = the 10 ms control period);
    hardening: False holds every crush force at F_S(plateau_mm) and the rod at M_E(plateau_deg)
    (a single open-loop rollout then needs no update); solref/solimp: footpad-soil soft contact
    (MuJoCo's time constant s and damping ratio; impedance); friction_solref: s, time constant of
    the plastic dry-friction constraints.
    """

    dt: float = 1e-3
    chunk_steps: int = 10
    hardening: bool = True
    plateau_mm: float = 15.0
    plateau_deg: float = 4.0
    solref: tuple[float, float] = (0.02, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.9, 0.95, 0.001, 0.5, 2.0)
    friction_solref: float = 0.002
    friction_solimp: tuple[float, float, float] = (0.99, 0.999, 0.001)
    equality_solref: tuple[float, float] = (0.002, 1.0)
    cone: str = "elliptic"
    plastic: str = "spring"
    integrator: str = "discrete"
    soil_damping: bool = True
    impratio: float = 10.0
    noslip_iterations: int = 0



# ---------------------------------------------------------------- model building
def _fmt(v: Any) -> str:
    return " ".join(f"{float(x):.9g}" for x in np.atleast_1d(v))


def _rod_inertia(cfg: LanderConfig, e_r: FloatArray, k: FloatArray) -> FloatArray:
    """Rod link 2 inertia (3,3) about its CoM, body axes: J about the hinge axis at the pivot."""
    l2 = cfg.geometry.buffer_rod_link2
    i_perp = max(cfg.mass.buffer_rod_tip_inertia - M_ROD * (0.5 * l2) ** 2, 1e-3)
    ez = np.array([0.0, 0.0, 1.0])
    return 1e-3 * np.outer(e_r, e_r) + i_perp * (np.outer(k, k) + np.outer(ez, ez))


def _rod_frame(e_r: FloatArray) -> FloatArray:
    return np.cross(e_r, [0.0, 0.0, 1.0])  # hinge axis: positive alpha_E lifts the rod tip


def _cyl_inertia(m: float, length: float, d: FloatArray) -> FloatArray:
    """Inertia (3,3) of a slender cylinder of mass m, length m along unit d, about its CoM."""
    i_p = m * length * length / 12.0
    return i_p * (np.eye(3) - np.outer(d, d)) + 1e-5 * np.outer(d, d)


def _shift_poly(cfg: LanderConfig) -> FloatArray:
    """Coefficients (5,) of S_E(alpha) ~ c2 a^2 + c3 a^3 + c4 a^4 (m, alpha rad), least squares."""
    b = cfg.buffer_rod
    a = np.deg2rad(np.asarray(b.angle_deg))
    s = np.asarray(b.shift_mm) * 1e-3
    A = np.column_stack([a**2, a**3, a**4])
    c = np.linalg.lstsq(A, s, rcond=None)[0]
    return np.array([0.0, 0.0, *c])


def main_body_inertial(cfg: LanderConfig, geo: LanderGeometry) -> tuple[float, FloatArray, FloatArray]:
    """(mass kg, CoM (3,) m, inertia (3,3) kg m^2 about it) of the main body without the moving parts.

    The moving parts (rod links, strut cylinders) at their standing positions plus this body
    give back the body of `build_geometry` (mass m_body, CoM at the origin, inertia_diag).
    """
    parts: list[tuple[float, FloatArray, FloatArray]] = []
    for i in range(4):
        e_r = geo.e_r[i]
        parts.append((M_ROD, geo.rod_pivot[i] + 0.5 * geo.rod_link2 * e_r, _rod_inertia(cfg, e_r, _rod_frame(e_r))))
        for j in range(2):
            a = geo.sec_attach[i, j]
            L0 = float(geo.sec_len0[i, j])
            d = (geo.pad0[i] - a) / L0
            parts.append((M_OUTER, a + 0.25 * L0 * d, _cyl_inertia(M_OUTER, 0.5 * L0, d)))
            parts.append((M_INNER, a + 0.75 * L0 * d, _cyl_inertia(M_INNER, 0.5 * L0, d)))
    I_total = np.diag(geo.inertia)
    m_rest, first = geo.m_body, np.zeros(3)
    I_rest = I_total.copy()
    for m, c, inertia in parts:
        m_rest -= m
        first += m * c
        I_rest -= inertia + m * (c @ c * np.eye(3) - np.outer(c, c))
    com = -first / m_rest
    I_main = I_rest - m_rest * (com @ com * np.eye(3) - np.outer(com, com))
    if np.any(np.linalg.eigvalsh(I_main) <= 0.0):
        raise PeerError("the main body's inertia is not positive after removing the gear parts")
    return m_rest, com, I_main


def _pad_axes(geo: LanderGeometry, i: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(u_p, a, b): primary-strut direction rod tip -> pad (down) and two pad-plane axes (body)."""
    tip = geo.rod_pivot[i] + geo.rod_link2 * geo.e_r[i]
    u = geo.pad0[i] - tip
    u /= np.linalg.norm(u)
    a = geo.e_r[i] - (geo.e_r[i] @ u) * u
    a /= np.linalg.norm(a)
    return u, a, np.cross(u, a)


def build_mjcf(cfg: LanderConfig, settings: PeerSettings = PeerSettings()) -> str:
    """The MJCF text of the lander (body frame origin = the project's body CoM; level ground)."""
    geo = build_geometry(cfg)
    g = cfg.planet.gravity
    m_main, c_main, I_main = main_body_inertial(cfg, geo)
    fi = f"{I_main[0, 0]:.9g} {I_main[1, 1]:.9g} {I_main[2, 2]:.9g} {I_main[0, 1]:.9g} {I_main[0, 2]:.9g} {I_main[1, 2]:.9g}"
    mu = cfg.contact.mu
    sr, si = _fmt(settings.solref), _fmt(settings.solimp)
    fr = f"{settings.friction_solref:.9g} 1"
    fi_imp = _fmt(settings.friction_solimp)
    crush_max = float(cfg.secondary_strut.stroke_mm[-1]) * 1e-3
    rod_max = math.radians(cfg.buffer_rod.angle_deg[-1])
    fs0 = strut_force(geo, settings.plateau_mm * 1e-3)
    me0 = rod_moment(geo, math.radians(settings.plateau_deg))
    if settings.plastic == "friction":  # rigid-plastic: dry friction at the yield force
        strut_law = f'frictionloss="{fs0:.9g}" solreffriction="{fr}" solimpfriction="{fi_imp}"'
        rod_law = f'frictionloss="{me0:.9g}" solreffriction="{fr}" solimpfriction="{fi_imp}"'
    elif settings.plastic == "spring":  # elastic-perfectly-plastic spring (MuJoCo >= 4 springyield)
        k_s, k_r = geo.strut_k, geo.rod_k
        c_s = 2 * cfg.secondary_strut.structural_damping_ratio * math.sqrt(k_s * geo.m_pad)
        c_r = 2 * cfg.buffer_rod.damping_ratio * math.sqrt(k_r * cfg.mass.buffer_rod_tip_inertia)
        strut_law = f'stiffness="{k_s:.9g}" springyield="{fs0 / k_s:.9g}" damping="{c_s:.9g}"'
        rod_law = f'stiffness="{k_r:.9g}" springyield="{me0 / k_r:.9g}" damping="{c_r:.9g}"'
    else:
        raise PeerError(f"PeerSettings.plastic must be 'friction' or 'spring', not {settings.plastic!r}")
    x = ['<mujoco model="mars_lander_peer">',
         '<compiler angle="radian" autolimits="true"/>',
         f'<option timestep="{settings.dt:.9g}" gravity="0 0 {-g:.9g}" integrator="{settings.integrator}" cone="{settings.cone}" impratio="{settings.impratio:.9g}" noslip_iterations="{settings.noslip_iterations}">'
         '<flag energy="enable"/></option>',
         '<worldbody>', '<site name="soil" pos="0 0 0"/>',
         f'<geom name="ground" type="plane" size="0 0 1" contype="1" conaffinity="2" condim="3" '
         f'friction="{mu:.9g} 0.005 0.0001" solref="{sr}" solimp="{si}"/>',
         '<body name="main" pos="0 0 1">', '<freejoint name="root"/>',
         f'<inertial pos="{_fmt(c_main)}" mass="{m_main:.9g}" fullinertia="{fi}"/>',
         '<site name="com" pos="0 0 0"/>']
    for k in range(10):
        x.append(f'<site name="thr{k}" pos="{_fmt(geo.thruster_pos[k])}"/>')
    for i in range(4):
        e_r = geo.e_r[i]
        k_ax = _rod_frame(e_r)
        e_t = np.cross([0.0, 0.0, 1.0], e_r)
        I_rod = _rod_inertia(cfg, e_r, k_ax)
        u, _, _ = _pad_axes(geo, i)
        tip = geo.rod_pivot[i] + geo.rod_link2 * e_r
        pad_rel = geo.pad0[i] - tip
        a2 = np.cross(u, e_t)
        a2 /= np.linalg.norm(a2)
        x += [f'<body name="rod{i}" pos="{_fmt(geo.rod_pivot[i])}">',
              f'<joint name="alpha{i}" type="hinge" axis="{_fmt(k_ax)}" range="-0.35 {rod_max:.9g}" '
              f'{rod_law} solreflimit="{fr}"/>',
              f'<inertial pos="{_fmt(0.5 * geo.rod_link2 * e_r)}" mass="{M_ROD}" fullinertia="'
              f'{I_rod[0, 0]:.9g} {I_rod[1, 1]:.9g} {I_rod[2, 2]:.9g} {I_rod[0, 1]:.9g} {I_rod[0, 2]:.9g} {I_rod[1, 2]:.9g}"/>',
              f'<body name="prim{i}" pos="{_fmt(geo.rod_link2 * e_r)}">',
              f'<joint name="shift{i}" type="slide" axis="{_fmt(e_r)}"/>',
              f'<joint name="ua{i}" type="hinge" axis="{_fmt(e_t)}"/>',
              f'<joint name="ub{i}" type="hinge" axis="{_fmt(a2)}"/>',
              f'<inertial pos="{_fmt(pad_rel)}" mass="{geo.m_pad:.9g}" diaginertia="0.01 0.01 0.02"/>',
              f'<geom name="pad{i}" type="cylinder" size="{geo.pad_radius:.9g} {0.5 * PAD_THICKNESS:.9g}" '
              f'pos="{_fmt(pad_rel - 0.5 * PAD_THICKNESS * u)}" zaxis="{_fmt(u)}" contype="2" conaffinity="1" '
              f'condim="3" friction="{mu:.9g} 0.005 0.0001" solref="{sr}" solimp="{si}" mass="0"/>',
              f'<site name="pad{i}" pos="{_fmt(pad_rel)}"/>',
              '</body></body>']
        for j in range(2):
            a = geo.sec_attach[i, j]
            L0 = float(geo.sec_len0[i, j])
            d = (geo.pad0[i] - a) / L0
            ip = M_OUTER * (0.5 * L0) ** 2 / 12.0
            ii = M_INNER * (0.5 * L0) ** 2 / 12.0
            x += [f'<body name="so{i}{j}" pos="{_fmt(a)}" zaxis="{_fmt(d)}">',
                  f'<joint name="su{i}{j}" type="hinge" axis="1 0 0"/>',
                  f'<joint name="sv{i}{j}" type="hinge" axis="0 1 0"/>',
                  f'<inertial pos="0 0 {0.25 * L0:.9g}" mass="{M_OUTER}" diaginertia="{ip:.9g} {ip:.9g} 1e-5"/>',
                  f'<body name="si{i}{j}">',
                  f'<joint name="crush{i}{j}" type="slide" axis="0 0 1" range="{-crush_max:.9g} 0" '
                  f'{strut_law} solreflimit="{fr}"/>',
                  f'<inertial pos="0 0 {0.75 * L0:.9g}" mass="{M_INNER}" diaginertia="{ii:.9g} {ii:.9g} 1e-5"/>',
                  f'<site name="se{i}{j}" pos="0 0 {L0:.9g}"/>',
                  '</body></body>']
    x += ['</body>', '</worldbody>', '<equality>']
    poly = _shift_poly(cfg)
    eq, eqi = _fmt(settings.equality_solref), "0.95 0.99 0.001 0.5 2"
    for i in range(4):
        for j in range(2):
            x.append(f'<connect site1="se{i}{j}" site2="pad{i}" solref="{eq}" solimp="{eqi}"/>')
        x.append(f'<joint joint1="shift{i}" joint2="alpha{i}" polycoef="{_fmt(poly)}" solref="{eq}" solimp="{eqi}"/>')
    ax = np.asarray(cfg.main_engine.axis, dtype=float)
    ax /= np.linalg.norm(ax)
    x += ['</equality>', '<actuator>', f'<motor name="engine" site="com" gear="{_fmt(ax)} 0 0 0"/>']
    for k in range(10):
        x.append(f'<motor name="thr{k}" site="thr{k}" gear="{_fmt(geo.thruster_dir[k])} 0 0 0"/>')
    for i in range(4):  # trapped-pad tangential damping (Eq. 2's c_t delta v_t), gain set per period
        for a, gear in (("x", "1 0 0 0 0 0"), ("y", "0 1 0 0 0 0")):
            x.append(f'<general name="soil{i}{a}" site="pad{i}" refsite="soil" gear="{gear}" '
                     'gaintype="fixed" gainprm="0" biastype="affine" biasprm="0 0 0"/>')
    x += ['</actuator>', '<sensor>',
          '<framepos objtype="site" objname="com"/>', '<framequat objtype="site" objname="com"/>',
          '<framelinvel objtype="site" objname="com"/>', '<gyro site="com"/>', '<accelerometer site="com"/>']
    x += [f'<jointpos joint="crush{i}{j}"/>' for i in range(4) for j in range(2)]
    x += [f'<jointpos joint="alpha{i}"/>' for i in range(4)]
    x += [f'<jointpos joint="shift{i}"/>' for i in range(4)]
    x += [f'<framepos objtype="site" objname="pad{i}"/>' for i in range(4)]
    x += [f'<contact geom1="ground" geom2="pad{i}" data="found force" reduce="netforce"/>' for i in range(4)]
    x += [f'<contact geom1="ground" geom2="pad{i}" data="dist" reduce="mindist"/>' for i in range(4)]
    x += ['<e_potential/>', '<e_kinetic/>', '</sensor>', '</mujoco>']
    return "\n".join(x)


#: sensordata layout: name -> (start, width)
_SENSORS = [("pos", 3), ("quat", 4), ("vel", 3), ("gyro", 3), ("acc", 3), ("crush", 8), ("alpha", 4),
            ("shift", 4), ("pad", 12), ("contact", 16), ("dist", 4), ("epot", 1), ("ekin", 1)]
SENSOR_SLICES: dict[str, slice] = {}
_o = 0
for _n, _w in _SENSORS:
    SENSOR_SLICES[_n] = slice(_o, _o + _w)
    _o += _w
N_SENSORS = _o


def _lookup(tab: Table, x: float) -> float:
    """The curve of a geometry Table at x (linear between its samples, end value beyond)."""
    grid = np.linspace(0.0, tab.x_max, tab.y.size)
    return float(np.interp(x, grid, tab.y))


def strut_force(geo: LanderGeometry, d: float) -> float:
    """Crush force F_S(D) (N) of Eq. 1 at stroke d (m), the project's spline (Fig. 4)."""
    return _lookup(geo.strut, d)


def rod_moment(geo: LanderGeometry, alpha: float) -> float:
    """Yield moment M_E(alpha) (N m) of the buffer rod at alpha (rad), Fig. 6."""
    return _lookup(geo.rod_moment, alpha)
