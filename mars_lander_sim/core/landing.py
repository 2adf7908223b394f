"""One landing, as a user asks for it: conditions, terrain and model from names or values.

The CLI (`mars-lander land`), the graph launcher and the campaign's re-run command all build
their single landing here, so that a case name means the same thing everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mars_lander_sim.core.conditions import LandingConditions, case, load_cases
from mars_lander_sim.core.config import LanderConfig, load_lander_config
from mars_lander_sim.core.criteria import Observations, observations
from mars_lander_sim.common.errors import ConditionsError
from mars_lander_sim.core.simulate import simulate
from mars_lander_sim.core.trajectory import Trajectory


@dataclass
class LandingSetup:
    """Everything one landing needs (SI inside; the site in world metres)."""

    cfg: LanderConfig
    conditions: LandingConditions
    surface: Any
    site: np.ndarray           # (2,) m
    thrusters_on: bool
    name: str = "custom"
    terrain_file: str | None = None
    extensions: list[Any] = field(default_factory=list)  # (term class, params): diagnose/extfile.py


def make_surface(conditions: LandingConditions, terrain: str = "plane") -> tuple[Any, str | None]:
    """The surface: 'plane' (the conditions' slope alpha_s, beta_s) or a saved terrain file."""
    from mars_lander_terrain.surface import PlaneSurface

    if terrain in ("plane", "flat", "slope"):
        if terrain == "flat" and conditions.alpha_s_deg != 0.0:
            raise ConditionsError("--terrain flat contradicts alpha_s_deg != 0; use --terrain slope")
        return PlaneSurface(np.deg2rad(conditions.alpha_s_deg), np.deg2rad(conditions.beta_s_deg)), None
    from mars_lander_terrain.io import load_terrain

    return load_terrain(Path(terrain)), str(terrain)


def setup_landing(case_name: str | None = None, overrides: dict[str, Any] | None = None,
                  conditions: dict[str, float] | None = None, terrain: str = "plane",
                  site: tuple[float, float] | None = None, thrusters: bool | None = None,
                  config_path: str | None = None, extensions_path: str | None = None) -> LandingSetup:
    """Resolve a named case and/or explicit values into a LandingSetup.

    Explicit `conditions` values override the case's; `overrides` are dotted lander-config keys;
    `extensions_path` a model_extensions.yaml of terms added to the model (diagnose --out).
    """
    base: dict[str, float] = {}
    ov: dict[str, Any] = {}
    thr = True
    name = "custom"
    if case_name:
        cond, ov = case(case_name)
        base = {k: getattr(cond, k) for k in cond.__dataclass_fields__}
        thr = bool(load_cases()[case_name].get("thrusters", True))
        name = case_name
    base.update(conditions or {})
    cond = LandingConditions.from_mapping(base, source=f"case {name}")
    cfg = load_lander_config(config_path)
    merged = {**ov, **(overrides or {})}
    if merged:
        cfg = cfg.with_updates(**merged)
    surface, tfile = make_surface(cond, terrain)
    xy = np.zeros(2) if site is None else np.asarray(site, dtype=float)
    if not np.all(np.isfinite(xy)):
        raise ConditionsError(f"landing site {site} is not finite")
    exts: list[Any] = []
    if extensions_path is not None:
        from mars_lander_sim.core.extensions.extfile import read_extensions
        exts = read_extensions(extensions_path)
    return LandingSetup(cfg=cfg, conditions=cond, surface=surface, site=xy,
                        thrusters_on=thr if thrusters is None else thrusters, name=name, terrain_file=tfile,
                        extensions=exts)


def run_landing(setup: LandingSetup, t_end: float | None = None) -> tuple[Trajectory, Observations]:
    """Simulate the landing in-process with the paper's GNC law; the trajectory and observations."""
    exts: list[Any] = []
    if setup.extensions:
        from mars_lander_sim.core.extensions.extfile import build_extensions
        exts = build_extensions(setup.extensions, setup.cfg, 1)
    traj = simulate(setup.cfg, setup.conditions, setup.surface, setup.site[None, :],
                    thrusters_on=setup.thrusters_on, t_end=t_end, extensions=exts)
    return traj, observations(traj, setup.surface, setup.cfg)
