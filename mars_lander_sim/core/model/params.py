"""The kernel's scalar parameters, declared once: slot, name, unit, where the value comes from.

`PARAMS` is the single table the stepper fills the parameter vector from (`fill`), the
kernel takes its slot constants from (`SLOT`), and docs/model.md prints (`markdown_table`).
A source is either a dotted config path (read from the LanderConfig as is) or `derived:`
followed by the formula computed in `fill` (geometry, curves, the thruster arm).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from mars_lander_sim.common.frames import FloatArray


class Param(NamedTuple):
    """One slot of the parameter vector: name, unit, source (config path or `derived: ...`)."""

    name: str
    unit: str
    source: str


#: the parameter vector, in slot order
PARAMS: tuple[Param, ...] = (
    Param("dt", "s", "sim.dt"),
    Param("g", "m/s^2", "planet.gravity"),
    Param("m_body", "kg", "derived: mass.main_body + 4 (mass.gear_total - mass.footpad_point)"),
    Param("m_pad", "kg", "mass.footpad_point"),
    Param("I_x", "kg m^2", "mass.inertia_diag[0]"),
    Param("I_y", "kg m^2", "mass.inertia_diag[1]"),
    Param("I_z", "kg m^2", "mass.inertia_diag[2]"),
    Param("J_rod", "kg m^2", "mass.buffer_rod_tip_inertia"),
    Param("k_primary", "N/m", "primary_strut.stiffness"),
    Param("c_primary", "N s/m", "derived: 2 primary_strut.damping_ratio sqrt(k_primary m_pad)"),
    Param("K", "N/m^eps", "contact.K"),
    Param("eps", "-", "contact.eps"),
    Param("mu", "-", "contact.mu"),
    Param("C_n", "N s/m", "contact.C_n"),
    Param("c_t", "N s/m^2", "contact.c_t"),
    Param("ramp", "m", "contact.damping_ramp_depth"),
    Param("v0", "m/s", "contact.friction_smoothing_speed"),
    Param("k_strut", "N/m", "derived: secondary_strut force_kN[1] / stroke_mm[1] (initial slope)"),
    Param("c_strut", "N s/m", "derived: 2 secondary_strut.structural_damping_ratio sqrt(k_strut m_pad)"),
    Param("k_rod", "N m/rad", "derived: buffer_rod moment_kNm[1] / angle_deg[1] (initial slope)"),
    Param("M_reverse", "N m", "derived: buffer_rod.reverse_yield_fraction moment_kNm[1]"),
    Param("rod_link2", "m", "geometry.buffer_rod_link2"),
    Param("thrust0", "N", "derived: main_engine.thrust_to_weight m_total g"),
    Param("delay", "s", "main_engine.shutdown_delay"),
    Param("tailoff", "s", "main_engine.tailoff_time"),
    Param("thr_window", "s", "thrusters.window"),
    Param("tip_cos", "-", "derived: cos(criteria.tipped_deg)"),
    Param("rest_speed", "m/s, rad/s", "sim.rest_speed"),
    Param("rest_time", "s", "sim.rest_time"),
    Param("stop_at_rest", "0/1", "sim.stop_at_rest"),
    Param("strut_xmax", "m", "derived: last secondary_strut.stroke_mm"),
    Param("rod_xmax", "rad", "derived: last buffer_rod.angle_deg"),
    Param("engine_ax_x", "-", "derived: main_engine.axis[0] / |axis|"),
    Param("engine_ax_y", "-", "derived: main_engine.axis[1] / |axis|"),
    Param("engine_ax_z", "-", "derived: main_engine.axis[2] / |axis|"),
    Param("thrusters_on", "0/1", "derived: the arm (run option, not config)"),
    Param("strut_rigid", "0/1", "secondary_strut.rigid"),
    Param("rod_rigid", "0/1", "buffer_rod.rigid"),
    Param("c_rod", "N m s/rad", "derived: 2 buffer_rod.damping_ratio sqrt(k_rod J_rod)"),
    Param("dt_impact", "s", "sim.dt_impact"),
    Param("impact_window", "s", "sim.impact_window"),
    Param("pen_max", "m", "derived: stepper.RUNAWAY_PENETRATION"),
    Param("stiff_implicit", "0/1", "derived: sim.integrator == 'stiff_implicit'"),
    Param("power_table", "0/1", "derived: sim.contact_power == 'table'"),
    Param("recontact_hold", "s", "sim.recontact_hold"),
    Param("recontact_speed", "m/s", "sim.recontact_speed"),
    Param("strut_stop_k", "N/m", "secondary_strut.end_stop_stiffness"),
    Param("nozzle_contact", "0/1", "contact.nozzle_contact"),
    Param("nozzle_radius", "m", "geometry.nozzle_radius"),
    Param("recontact_lookahead", "s", "sim.recontact_lookahead"),
    Param("impact_implicit", "0/1", "derived: sim.impact_integrator == 'stiff_implicit'"),
    Param("dt_settled", "s", "derived: sim.dt_settled (0 with extensions: they act per output step)"),
    Param("settled_speed", "m/s, rad/s", "sim.settled_speed"),
    Param("strut_unload", "-", "secondary_strut.unloading_stiffness_factor"),
    Param("rod_unload", "-", "buffer_rod.unloading_stiffness_factor"),
    Param("impact_friction", "0/1", "derived: sim.impact_friction == 'implicit' (absent: 'lagged')"),
    Param("impact_fine_window", "s", "derived: sim.impact_fine_window (null: sim.impact_window)"),
    Param("recontact_dt", "s", "derived: sim.recontact_dt (0: sim.dt_impact)"),
    Param("recontact_implicit", "0/1", "derived: sim.recontact_integrator == 'stiff_implicit'"),
    Param("crush_fine_hold", "s", "derived: sim.crush_fine_hold (absent: 0)"),
    Param("sink_fine", "0/1", "derived: sim.sink_fine (absent: false)"),
    Param("recontact_friction", "0/1", "derived: sim.recontact_friction == 'implicit' (absent: 'lagged')"),
    Param("fine_scheme", "0/1/2/3", "derived: sim.fine_scheme: euler 0, verlet 1, sdirk2 2, sdirk2w 3 (absent: euler)"),
    Param("recontact_tol", "m/s", "derived: sim.recontact_tol (absent: 0, off)"),
    Param("fine_pad_velocity", "0-4", "derived: sim.fine_pad_velocity: extrapolated 0, limited 1, start 2, "
          "limited2 3, vanleer 4 (absent: extrapolated)"),
)

#: slot of each parameter by name
SLOT: dict[str, int] = {p.name: i for i, p in enumerate(PARAMS)}
N_PAR = len(PARAMS)


def _path(cfg: Any, path: str) -> float:
    """The value at a dotted config path, `a.b[i]` indexing a list."""
    obj = cfg
    for part in path.split("."):
        if part.endswith("]"):
            name, idx = part[:-1].split("[")
            obj = getattr(obj, name)[int(idx)]
        else:
            obj = getattr(obj, part)
    return float(obj)


def settled_step(sim: Any) -> float:
    """s, the settled step the kernel takes: the whole number of sim.output_dt that fits in
    sim.dt_settled (never longer, the stability limit of docs/model.md); 0 (none) below two."""
    k = math.floor(float(getattr(sim, "dt_settled", 0.0)) / sim.output_dt + 1e-6)
    return k * sim.output_dt if k >= 2 else 0.0


def fill(cfg: Any, geo: Any, thrusters_on: bool, pen_max: float) -> FloatArray:
    """The parameter vector (N_PAR,) for a LanderConfig and its LanderGeometry, SI units."""
    par = np.full(N_PAR, np.nan)
    derived: dict[str, float] = {
        "m_body": geo.m_body,
        "c_primary": 2 * cfg.primary_strut.damping_ratio * math.sqrt(cfg.primary_strut.stiffness * geo.m_pad),
        "k_strut": geo.strut_k,
        "c_strut": 2 * cfg.secondary_strut.structural_damping_ratio * math.sqrt(geo.strut_k * geo.m_pad),
        "k_rod": geo.rod_k,
        "M_reverse": cfg.buffer_rod.reverse_yield_fraction * cfg.buffer_rod.moment_kNm[1] * 1e3,
        "thrust0": cfg.main_engine.thrust_to_weight * geo.m_total * cfg.planet.gravity,
        "tip_cos": math.cos(math.radians(cfg.criteria.tipped_deg)),
        "strut_xmax": geo.strut.x_max,
        "rod_xmax": geo.rod_moment.x_max,
        "thrusters_on": 1.0 if thrusters_on else 0.0,
        "c_rod": 2 * cfg.buffer_rod.damping_ratio * math.sqrt(geo.rod_k * cfg.mass.buffer_rod_tip_inertia),
        "pen_max": pen_max,
        "dt_settled": settled_step(cfg.sim),
        "stiff_implicit": 1.0 if getattr(cfg.sim, "integrator", "explicit") == "stiff_implicit" else 0.0,
        "impact_implicit": 1.0 if getattr(cfg.sim, "impact_integrator", "explicit") == "stiff_implicit" else 0.0,
        "power_table": 1.0 if getattr(cfg.sim, "contact_power", "pow") == "table" else 0.0,
        "impact_friction": 1.0 if getattr(cfg.sim, "impact_friction", "lagged") == "implicit" else 0.0,
        "impact_fine_window": (cfg.sim.impact_window if getattr(cfg.sim, "impact_fine_window", None) is None
                               else min(cfg.sim.impact_fine_window, cfg.sim.impact_window)),
        "recontact_dt": float(getattr(cfg.sim, "recontact_dt", 0.0)) or cfg.sim.dt_impact,
        "recontact_implicit": 1.0 if getattr(cfg.sim, "recontact_integrator", "explicit") == "stiff_implicit" else 0.0,
        "crush_fine_hold": float(getattr(cfg.sim, "crush_fine_hold", 0.0)),
        "sink_fine": 1.0 if getattr(cfg.sim, "sink_fine", False) else 0.0,
        "recontact_friction": 1.0 if getattr(cfg.sim, "recontact_friction", "lagged") == "implicit" else 0.0,
        "fine_scheme": {"verlet": 1.0, "sdirk2": 2.0, "sdirk2w": 3.0}.get(getattr(cfg.sim, "fine_scheme", "euler"), 0.0),
        "recontact_tol": float(getattr(cfg.sim, "recontact_tol", 0.0)),
        # the footpads' mid-step velocity of sdirk2 / sdirk2w (kick.limit_pads; 0 extrapolated: session 9's kick)
        "fine_pad_velocity": {"limited": 1.0, "start": 2.0, "limited2": 3.0, "vanleer": 4.0}.get(getattr(cfg.sim, "fine_pad_velocity", "extrapolated"),
                                                                0.0),
    }
    ax = np.asarray(cfg.main_engine.axis, dtype=float)
    ax = ax / np.linalg.norm(ax)
    derived.update(engine_ax_x=ax[0], engine_ax_y=ax[1], engine_ax_z=ax[2])
    for i, p in enumerate(PARAMS):
        par[i] = derived[p.name] if p.source.startswith("derived:") else _path(cfg, p.source)
    return par


def markdown_table() -> str:
    """The table as Markdown (docs/model.md)."""
    rows = ["| slot | name | unit | source |", "|---|---|---|---|"]
    rows += [f"| {i} | `{p.name}` | {p.unit} | `{p.source}` |" for i, p in enumerate(PARAMS)]
    return "\n".join(rows)
