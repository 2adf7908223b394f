"""Campaign and dispersion configuration: YAML data -> frozen pydantic models.

`config/campaign.yaml` says what to run (seed, sample count, terrain, batch size, workers);
`config/dispersions.yaml` says how the touchdown conditions are drawn (Section 6.2: beta_v
uniform, the other conditions normal; our copy of the paper lacks Table 5, so the numbers are
ours, each with its reason in docs/assumptions.md).

Units follow the field names: `_deg`, `_dps` (deg/s), `_m`, `_s`; v_h and v_x in m/s.
Every validation failure becomes one `ConfigError` line naming the field.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from mars_lander_sim.common.errors import ConfigError
from mars_lander_sim.common.paths import config_dir
from mars_lander_sim.common.yamlconfig import read_mapping, validate

#: The dispersed touchdown conditions, in the order their random numbers are drawn for a sample.
#: Changing this order changes every sample: it is part of the config hash (SCHEMA_VERSION).
DISPERSED_FIELDS: tuple[str, ...] = (
    "v_h", "beta_v_deg", "v_x",
    "theta_z_deg", "theta_x_deg", "theta_y_deg",
    "omega_x_dps", "omega_y_dps", "omega_z_dps",
)

#: Bump when the way samples are drawn or simulated changes (invalidates old run directories).
#: 2: named controller arms (the table's `arm` column, per-arm fingerprints).
SCHEMA_VERSION = 2


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class Dispersion(_Frozen):
    """One condition's law: `normal(mean, sigma)` or `uniform(low, high)`, optionally clipped.

    Values in the unit of the field it is attached to (deg, deg/s, m/s).
    """

    dist: Literal["normal", "uniform"]
    mean: float | None = None
    sigma: float | None = Field(default=None, ge=0.0)
    low: float | None = None
    high: float | None = None
    clip_min: float | None = None
    clip_max: float | None = None
    reason: str = ""

    @model_validator(mode="after")
    def _check(self) -> Dispersion:
        if self.dist == "normal":
            if self.mean is None or self.sigma is None:
                raise ValueError("a normal law needs 'mean' and 'sigma'")
            if self.low is not None or self.high is not None:
                raise ValueError("a normal law takes 'mean'/'sigma', not 'low'/'high'")
        else:
            if self.low is None or self.high is None:
                raise ValueError("a uniform law needs 'low' and 'high'")
            if not self.high > self.low:
                raise ValueError(f"'high' ({self.high}) must exceed 'low' ({self.low})")
            if self.mean is not None or self.sigma is not None:
                raise ValueError("a uniform law takes 'low'/'high', not 'mean'/'sigma'")
        if (self.clip_min is not None and self.clip_max is not None
                and not self.clip_max > self.clip_min):
            raise ValueError("'clip_max' must exceed 'clip_min'")
        return self


class Dispersions(_Frozen):
    """The laws of the nine dispersed touchdown conditions (Section 3.1 groups 2 and 3)."""

    v_h: Dispersion
    beta_v_deg: Dispersion
    v_x: Dispersion
    theta_z_deg: Dispersion
    theta_x_deg: Dispersion
    theta_y_deg: Dispersion
    omega_x_dps: Dispersion
    omega_y_dps: Dispersion
    omega_z_dps: Dispersion

    @model_validator(mode="after")
    def _beta_v_uniform(self) -> Dispersions:
        if self.beta_v_deg.dist != "uniform":
            raise ValueError("beta_v_deg must be uniform (Section 6.2)")
        return self


class TerrainSpec(_Frozen):
    """The campaign field (Section 6.2: 50 m x 50 m, Algorithm 1)."""

    length_m: float = Field(default=50.0, gt=0.0)
    width_m: float = Field(default=50.0, gt=0.0)
    seed: int | None = Field(default=None, ge=0, lt=2**63)
    preset: str = "paper-lunar"
    sampler: Literal["algorithm1", "exact"] = "algorithm1"
    alpha_s_deg: float = Field(default=0.0, ge=0.0, lt=45.0)
    beta_s_deg: float = 0.0


class ArmConfig(_Frozen):
    """One arm of the campaign: a controller run over every sample (common random numbers).

    `controller`: `paper` (Eq. 3-4), `flight` (the flight-like GNC), `none` (thrusters off), a
    Python class `pkg.mod:Class` or the name of a `mars_lander.controllers` entry point (a
    Controller, docs/gnc.md), or `ros:EXECUTABLE` (a GNC node run through the lockstep graph).
    `name`: the arm's name in the table (default: derived from the controller). `config`: a
    YAML file of the controller's parameters (paper: gnc.yaml fields, flight: flight_gnc.yaml
    fields); `params`: field overrides (paper, flight), constructor keywords (a Python class)
    or node parameters (ros)."""

    controller: str = Field(min_length=1)
    name: str | None = Field(default=None, pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.+]*$", max_length=64)
    config: str | None = None
    params: dict[str, Any] = Field(default_factory=dict)


class CampaignConfig(_Frozen):
    """What a campaign runs. Only `physics_dict()` enters the run directory's config hash:
    the sample count, batch size, workers and report settings may change between resumes."""

    seed: int = Field(ge=0, lt=2**63)
    samples: int = Field(default=1500, ge=1)
    paired: bool = True
    controller: str = Field(default="paper", min_length=1)
    arms: list[ArmConfig] | None = None
    gnc_timeout_s: float = Field(default=2.0, gt=0.0, le=600.0)
    gnc_timeout_policy: Literal["zero", "hold", "abort"] = "zero"
    graph_timeout_s: float = Field(default=900.0, gt=0.0)
    batch_size: int = Field(default=100, ge=1, le=10_000)
    workers: int = Field(default=2, ge=1, le=256)
    site_margin_m: float = Field(default=2.0, ge=0.0)
    t_end_s: float = Field(default=10.0, gt=0.0)
    lander_config: str | None = None
    extensions: str | None = None
    dispersions_file: str = "dispersions.yaml"
    terrain: TerrainSpec = TerrainSpec()
    grid_cell_m: float = Field(default=5.0, gt=0.0)
    worst_samples: int = Field(default=8, ge=0)
    bootstrap: int = Field(default=2000, ge=100)
    dispersions: Dispersions | None = None

    @model_validator(mode="after")
    def _margin(self) -> CampaignConfig:
        t = self.terrain
        if 2.0 * self.site_margin_m >= min(t.length_m, t.width_m):
            raise ValueError("site_margin_m leaves no room for landing sites on the terrain")
        return self

    @model_validator(mode="before")
    @classmethod
    def _arm_strings(cls, data: Any) -> Any:
        """`arms: [paper, flight, none]` or `mine=pkg.mod:Class` strings become ArmConfigs."""
        if isinstance(data, dict) and isinstance(data.get("arms"), (list, tuple)):
            data = dict(data)
            data["arms"] = [parse_arm(a) if isinstance(a, str) else a for a in data["arms"]]
        return data

    def arm_list(self) -> list[ArmConfig]:
        """The arms to run: `arms` if given, else `controller` and, when `paired`, `none` (the
        thrusters-off twin of Section 6.3: today's default is the arms paper, none)."""
        if self.arms:
            return list(self.arms)
        arms = [ArmConfig(controller=self.controller)]
        if self.paired and self.controller != "none":
            arms.append(ArmConfig(controller="none"))
        return arms

    @property
    def terrain_seed(self) -> int:
        """Seed of Algorithm 1: the terrain's own, else the campaign seed."""
        return self.seed if self.terrain.seed is None else self.terrain.seed

    def physics_dict(self) -> dict[str, Any]:
        """The settings that change sample k's numbers (hashed into the run manifest)."""
        assert self.dispersions is not None
        return {
            "schema": SCHEMA_VERSION,
            "seed": self.seed,
            "site_margin_m": self.site_margin_m,
            "t_end_s": self.t_end_s,
            "terrain": self.terrain.model_dump(mode="json"),
            "terrain_seed": self.terrain_seed,
            "dispersions": {k: v.model_dump(mode="json", exclude={"reason"})
                            for k, v in self.dispersions},
        }


def parse_arm(text: str) -> dict[str, Any]:
    """'paper' -> {controller: paper}; 'mine=pkg.mod:Class' -> {name: mine, controller: ...}."""
    name, sep, ctrl = text.partition("=")
    if sep and ":" not in name and "/" not in name:
        return {"name": name.strip(), "controller": ctrl.strip()}
    return {"controller": text.strip()}


def load_dispersions(path: str | os.PathLike[str]) -> Dispersions:
    """Read a dispersions YAML file into `Dispersions`."""
    p = Path(path)
    return validate(Dispersions, read_mapping(p, ConfigError, "dispersions"), str(p), ConfigError)


def load_campaign_config(path: str | os.PathLike[str] | None = None,
                         **overrides: Any) -> CampaignConfig:
    """Read config/campaign.yaml (or `path`) and its dispersions file (relative to it).

    `overrides` replace top-level fields (e.g. samples=200, workers=1) before validation.
    """
    p = Path(path) if path is not None else config_dir() / "campaign.yaml"
    data = read_mapping(p, ConfigError, "campaign config")
    data.update({k: v for k, v in overrides.items() if v is not None})
    cfg = validate(CampaignConfig, data, str(p), ConfigError)
    if cfg.dispersions is None:
        dpath = Path(cfg.dispersions_file)
        if not dpath.is_absolute():
            dpath = p.parent / dpath
        cfg = cfg.model_copy(update={"dispersions": load_dispersions(dpath)})
    for key in ("lander_config", "extensions"):
        val = getattr(cfg, key)
        if val is not None and not Path(val).is_absolute():
            cfg = cfg.model_copy(update={key: str(p.parent / val)})
    if cfg.extensions is not None and not Path(cfg.extensions).is_file():
        raise ConfigError(f"{p}: extensions file {cfg.extensions} does not exist")
    if cfg.arms and any(a.config and not Path(a.config).is_absolute() for a in cfg.arms):
        arms = [a.model_copy(update={"config": str(p.parent / a.config)})
                if a.config and not Path(a.config).is_absolute() else a for a in cfg.arms]
        cfg = cfg.model_copy(update={"arms": arms})
    return cfg


#: What decides sample k's numbers, by package: the common floor, the physics core (model,
#: stepper, criteria, extension API), the terrain and GNC cores, and the campaign modules that
#: draw and run the samples. A resume is refused when any of them changed; the CLI, the ROS layer,
#: the diagnosis and the report side are outside it by construction (they are other packages).
PHYSICS_PACKAGES = ("mars_lander_sim.common", "mars_lander_sim.core", "mars_lander_terrain",
                    "mars_lander_gnc")
PHYSICS_MODULES = ("mars_lander_sim.campaign.config", "mars_lander_sim.campaign.engine",
                   "mars_lander_sim.campaign.seeds", "mars_lander_sim.campaign.controllers")


def code_fingerprint() -> dict[str, str]:
    """sha256 (16 hex) of the source of PHYSICS_PACKAGES and PHYSICS_MODULES, plus the numpy
    and scipy versions (bit-level results depend on them)."""
    import importlib.util

    import numpy
    import scipy

    h = hashlib.sha256()
    files: list[tuple[str, Path]] = []
    for pkg in PHYSICS_PACKAGES:
        spec = importlib.util.find_spec(pkg)
        assert spec is not None and spec.submodule_search_locations, pkg
        base = Path(next(iter(spec.submodule_search_locations)))
        files += [(f"{pkg}/{f.relative_to(base).as_posix()}", f) for f in sorted(base.rglob("*.py"))]
    for mod in PHYSICS_MODULES:
        spec = importlib.util.find_spec(mod)
        assert spec is not None and spec.origin, mod
        files.append((mod, Path(spec.origin)))
    for name, f in files:
        h.update(f"{name}\0".encode())
        h.update(f.read_bytes())
    return {"source": h.hexdigest()[:16], "numpy": numpy.__version__,
            "scipy": scipy.__version__}


def config_hash(cfg: CampaignConfig, lander_dump: dict[str, Any],
                code: dict[str, str] | None = None) -> str:
    """sha256 over the campaign physics settings, the full lander config and the code
    fingerprint (hex, 16 chars)."""
    ext = None
    if cfg.extensions is not None:  # the terms' code lives outside the fingerprinted physics
        from mars_lander_sim.core.extensions.extfile import extensions_fingerprint
        ext = extensions_fingerprint(cfg.extensions)
    blob = json.dumps({"campaign": cfg.physics_dict(), "lander": lander_dump, "code": code, "extensions": ext},
                      sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]
