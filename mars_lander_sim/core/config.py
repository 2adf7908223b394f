"""The lander configuration: YAML data loaded into frozen, validated pydantic models.

`load_lander_config()` reads `config/lander.yaml` (or a given file), checks every field against
its allowed range, and turns any problem into one `ConfigError` line naming the field.
Curves (strut force Eq. 1 / Fig. 4, buffer-rod moment and shift Fig. 6) are checked for the
monotonicity the physics needs: the crush force and the bending moment must rise with stroke
and angle, or the plastic return mapping would be ill-posed.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from mars_lander_sim.common.errors import ConfigError
from mars_lander_sim.common.paths import config_file
from mars_lander_sim.common.yamlconfig import read_mapping, require_mapping, validate



class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


def _strictly_increasing(name: str, values: list[float]) -> list[float]:
    arr = np.asarray(values, dtype=float)
    if arr.size < 3:
        raise ValueError(f"{name} needs at least 3 points, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} has a non-finite value")
    if np.any(np.diff(arr) <= 0):
        raise ValueError(f"{name} must be strictly increasing")
    return values


class Planet(_Frozen):
    gravity: float = Field(gt=0.0, le=30.0, description="m/s^2")


class Mass(_Frozen):
    main_body: float = Field(gt=0.0, le=1e5, description="kg, Table 3")
    gear_total: float = Field(gt=0.0, le=1e4, description="kg per gear, Table 3")
    footpad_point: float = Field(gt=0.0, le=1e4, description="kg moving with each footpad")
    buffer_rod_tip_inertia: float = Field(gt=0.0, le=100.0, description="kg m^2")
    inertia_diag: tuple[float, float, float] = Field(description="kg m^2, body axes")
    com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @field_validator("inertia_diag")
    @classmethod
    def _inertia_positive(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        if min(v) <= 0 or not all(math.isfinite(x) for x in v):
            raise ValueError("every principal inertia must be finite and > 0 kg m^2")
        a, b, c = v
        if a + b < c or a + c < b or b + c < a:
            raise ValueError("principal inertias violate the triangle inequality")
        return v

    @model_validator(mode="after")
    def _pad_within_gear(self) -> "Mass":
        if self.footpad_point >= self.gear_total:
            raise ValueError("footpad_point must be less than gear_total")
        return self


class Geometry(_Frozen):
    footpad_spacing: float = Field(gt=0.5, le=20.0, description="m, Table 3")
    com_height: float = Field(gt=0.1, le=10.0, description="m, Table 3")
    footpad_area: float = Field(gt=0.0, le=5.0, description="m^2, Table 3")
    leg_azimuth_deg: tuple[float, float, float, float]
    buffer_rod_root: tuple[float, float]
    buffer_rod_link1: float = Field(gt=0.0, le=5.0)
    buffer_rod_link2: float = Field(gt=0.0, le=5.0)
    secondary_attach: tuple[float, float, float]
    nozzle_exit: tuple[float, float, float]
    nozzle_radius: float = Field(ge=0.0, le=5.0)


class SecondaryStrut(_Frozen):
    stroke_mm: list[float]
    force_kN: list[float]
    structural_damping_ratio: float = Field(ge=0.0, le=2.0)
    rigid: bool = False  # hold the cushion rigid (elastic, no crush): for conservation checks
    end_stop_stiffness: float = Field(
        default=0.0, ge=0.0, le=1e10,
        description="N/m, elastic end stop past the last stroke point; 0 = the curve extrapolated (issue 14)")
    unloading_stiffness_factor: float = Field(
        default=1.0, ge=1.0, le=1e4,
        description="-, unloading slope of the crushed cushion (D < D_max) as a multiple of the curve's "
                    "initial slope k_s: 1 = elastic springback along k_s; large = Eq. 1's force 'only "
                    "when compressing' (no springback); the loading curve is unchanged (issue 14); stable up "
                    "to 300 at sim.dt_impact 5e-5 s (docs/fidelity.md)")

    @model_validator(mode="after")
    def _curve(self) -> "SecondaryStrut":
        _strictly_increasing("secondary_strut.stroke_mm", self.stroke_mm)
        _strictly_increasing("secondary_strut.force_kN (crush force must rise with stroke)", self.force_kN)
        if len(self.stroke_mm) != len(self.force_kN):
            raise ValueError("secondary_strut.stroke_mm and force_kN differ in length")
        if self.stroke_mm[0] != 0.0 or self.force_kN[0] != 0.0:
            raise ValueError("secondary_strut curve must start at (0 mm, 0 kN)")
        return self


class BufferRod(_Frozen):
    angle_deg: list[float]
    moment_kNm: list[float]
    shift_mm: list[float]
    reverse_yield_fraction: float = Field(gt=0.0, le=10.0)
    damping_ratio: float = Field(ge=0.0, le=2.0)
    rigid: bool = False  # hold the rod elastic (no yield): for conservation checks
    unloading_stiffness_factor: float = Field(
        default=1.0, ge=1.0, le=1e4,
        description="-, elastic slope of the bent rod below its yield curve (unloading, reverse bend) "
                    "as a multiple of the curve's initial slope k_r: 1 = today's springback; the "
                    "loading curve M_E(alpha_E) of Fig. 6 is unchanged (issue 14); stable up to 300 at "
                    "sim.dt_impact 5e-5 s (docs/fidelity.md)")

    @model_validator(mode="after")
    def _curves(self) -> "BufferRod":
        _strictly_increasing("buffer_rod.angle_deg", self.angle_deg)
        _strictly_increasing("buffer_rod.moment_kNm (moment must rise with angle)", self.moment_kNm)
        if not (len(self.angle_deg) == len(self.moment_kNm) == len(self.shift_mm)):
            raise ValueError("buffer_rod curves differ in length")
        if self.angle_deg[0] != 0.0 or self.moment_kNm[0] != 0.0 or self.shift_mm[0] != 0.0:
            raise ValueError("buffer_rod curves must start at (0 deg, 0 kN m, 0 mm)")
        if not all(math.isfinite(x) for x in self.shift_mm):
            raise ValueError("buffer_rod.shift_mm has a non-finite value")
        return self


class PrimaryStrut(_Frozen):
    stiffness: float = Field(gt=1e4, le=1e10, description="N/m")
    damping_ratio: float = Field(ge=0.0, le=2.0)


class Contact(_Frozen):
    K: float = Field(gt=0.0, description="N m^-eps, Table 1")
    eps: float = Field(ge=1.0, le=5.0, description="Table 1")
    mu: float = Field(ge=0.0, le=2.0, description="Table 1")
    C_n: float = Field(ge=0.0, description="N s/m, Table 1")
    c_t: float = Field(ge=0.0, description="N s/m^2, Table 1")
    damping_ramp_depth: float = Field(gt=0.0, le=0.1, description="m")
    friction_smoothing_speed: float = Field(gt=0.0, le=1.0, description="m/s")
    disc_rings: int = Field(ge=0, le=4)
    nozzle_contact: bool = Field(
        default=False, description="the nozzle-exit disc touches the ground with Eq. 2 (issue 14)")


class MainEngine(_Frozen):
    thrust_to_weight: float = Field(ge=0.0, le=5.0)
    shutdown_delay: float = Field(ge=0.0, le=5.0, description="s")
    tailoff_time: float = Field(ge=0.0, le=5.0, description="s")
    axis: tuple[float, float, float]


class Thrusters(_Frozen):
    upper_height: float = Field(ge=-5.0, le=5.0)
    bottom_height: float = Field(ge=-5.0, le=5.0)
    pair_half_spread: float = Field(ge=0.0, le=5.0)
    window: float = Field(ge=0.0, le=60.0, description="s")
    # Which way the B thrusters push (Section 2 and Eq. 4 leave it open; docs/fidelity.md): each
    # layout gives the Eq. 4 torque about the CoM; they differ in the net force.
    # ground: both of a pair push the lander down on the side that lifts (nozzles up);
    # couple: one pushes down on that side, its partner up on the opposite side (no net force);
    # up: both push up on the side that falls (nozzles pointing down, under the bottom plane).
    b_push: Literal["ground", "couple", "up"] = "ground"


class Criteria(_Frozen):
    l_min: float = Field(description="m")
    h_min: float = Field(description="m")
    alpha_e_max_deg: float = Field(gt=0.0, le=90.0)
    d_s_max: float = Field(gt=0.0, le=1.0)
    a_max: float = Field(gt=0.0)
    psi_deg: float = Field(gt=0.0, le=90.0)
    tipped_deg: float = Field(gt=10.0, le=180.0)
    # Readings of Section 6.1 the paper leaves open (docs/fidelity.md); defaults = the first reading.
    psi_plane: Literal["terrain_fit", "horizontal", "footpads"] = "terrain_fit"
    h_min_window: float | None = Field(default=None, gt=0.0, le=600.0,
                                       description="s after first contact; None = whole run")
    a_max_kind: Literal["kinematic", "accelerometer"] = "kinematic"
    nozzle_counts_as_failure: bool = True


class Sim(_Frozen):
    dt: float = Field(gt=1e-7, le=1e-2, description="s, physics step after the impact")
    dt_impact: float = Field(gt=1e-7, le=1e-2, description="s, physics step during the impact")
    impact_window: float = Field(ge=0.0, le=600.0, description="s after first contact on dt_impact")
    control_period: float = Field(gt=0.0, le=1.0, description="s")
    output_dt: float = Field(gt=0.0, le=1.0, description="s")
    t_end: float = Field(gt=0.0, le=600.0, description="s")
    initial_clearance: float = Field(ge=0.0, le=1.0, description="m")
    rest_speed: float = Field(gt=0.0, le=1.0)
    rest_time: float = Field(gt=0.0, le=10.0)
    stop_at_rest: bool
    integrator: Literal["explicit", "stiff_implicit"] = Field(
        default="explicit", description="gear update after the impact (docs/model.md, Time stepping)")
    contact_power: Literal["pow", "table"] = Field(
        default="pow", description="delta^eps of Eq. 2 by pow() or by a 16385-point table")
    recontact_hold: float = Field(
        default=0.0, ge=0.0, le=600.0, description="s on dt_impact after a footpad fell off the ground")
    recontact_speed: float = Field(
        default=0.05, ge=0.0, le=100.0, description="m/s, falling speed of an off-ground footpad that re-arms dt_impact")
    impact_integrator: Literal["explicit", "stiff_implicit"] = Field(
        default="explicit", description="gear update on dt_impact (docs/model.md, Time stepping)")
    impact_friction: Literal["lagged", "implicit"] = Field(
        default="lagged", description="soil damping and friction on the explicit dt_impact gear: the coefficient "
        "of the step's start (lagged) or at the end-of-step velocity by Newton (implicit; docs/performance.md, "
        "The kernel, session 5)")
    dt_settled: float = Field(
        default=0.0, ge=0.0, le=0.1, description="s, at most one step after the thruster window when slow: the whole number of sim.output_dt that fits (< 2 of them: none, sim.dt)")
    settled_speed: float = Field(
        default=0.05, gt=0.0, le=10.0, description="m/s and rad/s below which the settled step is taken")
    recontact_lookahead: float = Field(
        default=1e300, ge=0.0, description="s, a falling footpad re-arms dt_impact only this close to landing")
    impact_fine_window: float | None = Field(
        default=None, ge=0.0, le=600.0, description="s after first contact on dt_impact itself (null: all of "
        "impact_window); the rest of impact_window on recontact_dt (docs/performance.md, The fine steps, session 7)")
    recontact_dt: float = Field(
        default=0.0, ge=0.0, le=1e-2, description="s, the step of the recontact holds and of impact_window past "
        "impact_fine_window (0: dt_impact)")
    recontact_integrator: Literal["explicit", "stiff_implicit"] = Field(
        default="explicit", description="gear update on recontact_dt when it differs from dt_impact")
    crush_fine_hold: float = Field(
        default=0.0, ge=0.0, le=600.0, description="s on dt_impact itself after a secondary strut crushed faster "
        "than recontact_speed (0: off; the crush goes on the recontact step like a fall)")
    sink_fine: bool = Field(
        default=False, description="a footpad on the ground sinking faster than recontact_speed starts "
        "crush_fine_hold too (a second impact)")
    recontact_friction: Literal["lagged", "implicit"] = Field(
        default="lagged", description="soil damping and friction on the explicit recontact step: as "
        "impact_friction, for that step only")
    fine_scheme: Literal["euler", "verlet", "sdirk2", "sdirk2w"] = Field(
        default="euler", description="the explicit-gear steps (dt_impact, recontact_dt): semi-implicit Euler "
        "(kick, drift) or drift-kick-drift (positions half a step on, forces there, kick, half a step on; "
        "docs/performance.md, The fine step, session 8); sdirk2: drift-kick-drift with the second-order kick "
        "(forces at extrapolated mid-step velocities, the pads' soil damping by a two-stage L-stable SDIRK; "
        "core/model/kick.py, docs/performance.md, The fine kick, session 9); sdirk2w: sdirk2 with the gear's stiff "
        "modes (bar, struts, rod hinge, soil) implicit in its two stages (docs/performance.md, The fine step, session 10)")
    fine_pad_velocity: Literal["extrapolated", "limited", "start", "limited2", "vanleer"] = Field(
        default="extrapolated", description="sdirk2 / sdirk2w: the footpads' velocity for the mid-step forces: "
        "extrapolated from the last two steps (session 9), limited (the increment the minmod of the last two "
        "steps' slopes: a slaved footpad's one-step jump is not carried on), start (the start-of-step one; "
        "core/model/kick.py limit_pads, docs/performance.md, The fine step, session 12), limited2 (minmod of the "
        "last slope and twice the older) or vanleer (their harmonic mean; session 13)")
    recontact_tol: float = Field(
        default=0.0, ge=0.0, le=10.0, description="m/s, bound on the recontact step's local error of the body's "
        "velocity (centre plus the farthest rod pivot x rate; from the second difference of successive steps): a "
        "recontact interval starts on recontact_dt only when the last interval's estimate scaled to it is below "
        "this, a step above it puts the rest of the interval on dt_impact (0: off, always recontact_dt)")

    @model_validator(mode="after")
    def _whole_steps(self) -> "Sim":
        for step in ("dt", "dt_impact", "recontact_dt"):
            if step == "recontact_dt" and self.recontact_dt == 0.0:
                continue
            ratio = self.output_dt / getattr(self, step)
            if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
                raise ValueError(f"sim.output_dt must be a whole number of physics steps sim.{step}={getattr(self, step)}")
        ratio = self.control_period / self.output_dt
        if abs(ratio - round(ratio)) > 1e-6:
            raise ValueError("sim.control_period must be a whole number of output steps")
        return self


class LanderConfig(_Frozen):
    """The whole lander, planet, criteria and numerics (units in config/lander.yaml)."""

    format_version: int = Field(ge=1, le=1)
    planet: Planet
    mass: Mass
    geometry: Geometry
    secondary_strut: SecondaryStrut
    buffer_rod: BufferRod
    primary_strut: PrimaryStrut
    contact: Contact
    main_engine: MainEngine
    thrusters: Thrusters
    criteria: Criteria
    sim: Sim

    def with_updates(self, **dotted: Any) -> "LanderConfig":
        """A validated copy with fields replaced by dotted names, e.g. `{"sim.dt": 5e-5}`."""
        data = self.model_dump()
        for key, value in dotted.items():
            node = data
            parts = key.split(".")
            for p in parts[:-1]:
                if p not in node:
                    raise ConfigError(f"unknown config field {key!r}")
                node = node[p]
            if parts[-1] not in node:
                raise ConfigError(f"unknown config field {key!r}")
            node[parts[-1]] = value
        return build_lander_config(data, source="updated config")


def build_lander_config(data: Any, source: str = "config") -> LanderConfig:
    """Validate a mapping into a LanderConfig; any problem is one ConfigError line."""
    return validate(LanderConfig, require_mapping(data, source, ConfigError), source, ConfigError)


def load_lander_config(path: str | Path | None = None) -> LanderConfig:
    """Load and validate a lander YAML file (default: config/lander.yaml)."""
    p = Path(path) if path is not None else config_file("lander.yaml")
    return build_lander_config(read_mapping(p, ConfigError, "lander config"), source=str(p))


def dump_lander_config(cfg: LanderConfig, path: str | Path) -> Path:
    """Write a config as YAML that `load_lander_config` reads back to an equal config."""
    p = Path(path)
    p.write_text(yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False))
    return p
