"""`LandingSpec`: one landing, fully resolved, frozen; the one landing type of the project.

A spec says everything a single touchdown needs, with nothing left to look up: the 11
conditions (user units, paper Section 3.1), the landing site (world m), the terrain
(``plane``, ``flat``, a saved terrain file, or ``service`` = heights from terrain_node), the
lander config (YAML path + dotted overrides, a named case's overrides already merged in), the
model extensions file, the thrusters switch and the end time (s). ``LandingSpec.resolve`` is
the one place a case name, a default or an "auto" is turned into values; every other way in
(node parameters, a bag's custom_data, a campaign row) carries the resolved values, so the CLI,
the dynamics node and ``evaluate`` build the same model from the same numbers.

Conversions (all plain data, no ROS here): ``to_params``/``from_params`` (dynamics_node
parameters; also the bag's custom_data through ``to_custom_data``/``from_custom_data``),
``from_campaign_row``/``to_campaign_row`` (campaign.replay's sample dicts). CLI options:
mars_lander_sim/cli/options.py. Derived objects (``cfg``, ``surface``, ``extension_terms``)
are built on first use and cached.
"""
from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from mars_lander_sim.common.errors import ConditionsError, ConfigError
from mars_lander_sim.core.conditions import FIELDS, LandingConditions, case as case_entry, load_cases
from mars_lander_sim.core.config import LanderConfig, load_lander_config

#: Longest simulated time a spec accepts, s (a landing is over in seconds; the node's range).
T_END_MAX_S = 600.0
#: Terrain keywords besides a file path.
TERRAIN_WORDS = ("plane", "flat", "slope", "service")
CUSTOM_KEY = "mars_lander.spec"


def _freeze(overrides: Mapping[str, Any] | None) -> tuple[tuple[str, Any], ...]:
    return tuple(sorted((str(k).strip(), v) for k, v in (overrides or {}).items()))


@dataclass(frozen=True)
class LandingSpec:
    """One landing, resolved (see the module docstring). Build it with ``resolve``."""

    conditions: LandingConditions
    site: tuple[float, float] = (0.0, 0.0)                 # m, world x, y
    terrain: str = "plane"                                 # plane | flat | slope | service | FILE
    config: str = ""                                       # lander YAML ('' = config/lander.yaml)
    overrides: tuple[tuple[str, Any], ...] = ()            # dotted config keys, sorted
    extensions: str = ""                                   # model_extensions.yaml ('' = none)
    thrusters_on: bool = True
    t_end: float = 0.0                                     # s (> 0)
    case: str = ""                                         # the named case it came from ('' none)
    name: str = "custom"                                   # a label for reports
    _cache: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.t_end) and 0.0 < self.t_end <= T_END_MAX_S):
            raise ConditionsError(f"t_end must be in (0, {T_END_MAX_S:g}] s, got {self.t_end:g}")
        if not all(math.isfinite(v) for v in self.site) or len(self.site) != 2:
            raise ConditionsError(f"landing site {self.site} is not two finite numbers (m)")
        if not self.terrain:
            raise ConditionsError("terrain must be plane, flat, slope, service or a terrain file")
        if self.terrain == "flat" and self.conditions.alpha_s_deg != 0.0:
            raise ConditionsError("--terrain flat contradicts alpha_s_deg != 0; use --terrain slope")

    # ---------------------------------------------------------------- the one resolver
    @classmethod
    def resolve(cls, case: str | None = None, conditions: Mapping[str, float] | None = None, *,
                overrides: Mapping[str, Any] | None = None, terrain: str = "plane",
                site: tuple[float, float] | None = None, thrusters: bool | str | None = None,
                config: str | None = None, extensions: str | None = None,
                t_end: float | None = None, name: str | None = None) -> LandingSpec:
        """Turn a request into a spec: the case's conditions updated by ``conditions``, the
        case's overrides updated by ``overrides``, thrusters None/"auto" = the case's setting
        (else on), ``t_end`` None or 0 = the config's ``sim.t_end``. Validates the config."""
        base: dict[str, float] = {}
        ov: dict[str, Any] = {}
        thr: bool = True
        if case:
            cond0, ov = case_entry(case)
            base = {k: getattr(cond0, k) for k in FIELDS}
            thr = bool(load_cases()[case].get("thrusters", True))
        base.update(conditions or {})
        label = name or case or "custom"
        cond = LandingConditions.from_mapping(base, source=f"case {label}")
        table = {None: thr, "auto": thr, "on": True, "off": False, True: True, False: False}
        if thrusters not in table:
            raise ConditionsError(f"thrusters must be auto, on or off, not {thrusters!r}")
        merged = {**ov, **dict(overrides or {})}
        cfg = _config(config or "", merged)
        end = float(t_end) if t_end else float(cfg.sim.t_end)
        xy = (0.0, 0.0) if site is None else (float(site[0]), float(site[1]))
        spec = cls(conditions=cond, site=xy, terrain=str(terrain or "plane"), config=str(config or ""),
                   overrides=_freeze(merged), extensions=str(extensions or ""),
                   thrusters_on=table[thrusters], t_end=end, case=case or "", name=label)
        spec._cache["cfg"] = cfg
        return spec

    def but(self, **changes: Any) -> LandingSpec:
        """A copy with some fields changed (validated again; caches dropped)."""
        if "overrides" in changes and isinstance(changes["overrides"], Mapping):
            changes["overrides"] = _freeze(changes["overrides"])
        return replace(self, _cache={}, **changes)

    # ---------------------------------------------------------------- what the model needs
    @property
    def overrides_dict(self) -> dict[str, Any]:
        """Dotted lander-config overrides as a dict."""
        return dict(self.overrides)

    @property
    def cfg(self) -> LanderConfig:
        """The LanderConfig (config file + overrides), built once."""
        if "cfg" not in self._cache:
            self._cache["cfg"] = _config(self.config, self.overrides_dict)
        cfg: LanderConfig = self._cache["cfg"]
        return cfg

    @property
    def surface(self) -> Any:
        """The surface: the conditions' plane (alpha_s, beta_s) or the terrain file's terrain."""
        if "surface" not in self._cache:
            surface = make_surface(self.conditions, self.terrain)
            if self.terrain not in TERRAIN_WORDS:  # a bounded terrain field: the pads must be on it
                from mars_lander_terrain.surface import check_sites

                check_sites(surface, self.site_xy, footprint_reach(self.cfg))
            self._cache["surface"] = surface
        return self._cache["surface"]

    def plane(self) -> Any:
        """The surface (the name older callers use)."""
        return self.surface

    def custom_data(self) -> dict[str, str]:
        """``to_custom_data()`` (the name older callers use)."""
        return self.to_custom_data()

    @property
    def site_xy(self) -> np.ndarray:
        """(2,) landing site, m."""
        return np.asarray(self.site, dtype=float)

    @property
    def terrain_file(self) -> str | None:
        """The terrain file's path, or None for a keyword terrain."""
        return None if self.terrain in TERRAIN_WORDS else self.terrain

    @cached_property
    def extension_terms(self) -> list[tuple[type, dict[str, float]]]:
        """(term class, params) of the model extensions file (empty without one)."""
        if not self.extensions:
            return []
        from mars_lander_sim.core.extensions.extfile import read_extensions

        return read_extensions(self.extensions)

    def build_extensions(self, n_samples: int = 1) -> list[Any]:
        """Fresh extension objects for a run of ``n_samples`` (each keeps its own state)."""
        if not self.extension_terms:
            return []
        from mars_lander_sim.core.extensions.extfile import build_extensions

        return build_extensions(self.extension_terms, self.cfg, n_samples)

    # ---------------------------------------------------------------- conversions
    def to_params(self) -> dict[str, Any]:
        """Flat parameters (str, float, bool): the dynamics node's, and the bag's record."""
        out: dict[str, Any] = {"case": self.case, "name": self.name, "config": self.config,
                               "overrides": json.dumps(self.overrides_dict, sort_keys=True),
                               "extensions": self.extensions, "terrain": self.terrain,
                               "thrusters": "on" if self.thrusters_on else "off",
                               "t_end": float(self.t_end), "site_x": float(self.site[0]),
                               "site_y": float(self.site[1])}
        out.update({f: float(getattr(self.conditions, f)) for f in FIELDS})
        return out

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> LandingSpec:
        """The spec of ``to_params`` values (a condition NaN or absent = the case's value, else
        0; thrusters auto; t_end 0 = the config's), through ``resolve``: a node started by hand
        with only ``case`` gets the same landing as ``mars-lander land --case``."""
        try:
            overrides = json.loads(str(params.get("overrides") or "{}"))
        except json.JSONDecodeError as err:
            raise ConfigError(f"overrides is not JSON: {err}") from err
        if not isinstance(overrides, dict):
            raise ConfigError(f"overrides must be a JSON object, got {overrides!r}")
        cond = {f: float(params[f]) for f in FIELDS
                if params.get(f) is not None and not math.isnan(float(params[f]))}
        return cls.resolve(str(params.get("case") or "") or None, cond, overrides=overrides,
                           terrain=str(params.get("terrain") or "plane"),
                           site=(float(params.get("site_x", 0.0)), float(params.get("site_y", 0.0))),
                           thrusters=str(params.get("thrusters", "auto")),
                           config=str(params.get("config") or ""),
                           extensions=str(params.get("extensions") or ""),
                           t_end=float(params.get("t_end") or 0.0),
                           name=str(params.get("name") or "") or None)

    def to_custom_data(self) -> dict[str, str]:
        """Bag metadata custom_data: the spec (JSON of ``to_params``) and the older keys."""
        return {CUSTOM_KEY: json.dumps(self.to_params(), sort_keys=True),
                "mars_lander.config": self.config,
                "mars_lander.overrides": json.dumps(self.overrides_dict, sort_keys=True),
                "mars_lander.case": self.case, "mars_lander.thrusters_on": str(self.thrusters_on)}

    @classmethod
    def from_custom_data(cls, custom: Mapping[str, str]) -> LandingSpec | None:
        """The spec a bag recorded (None for a bag without one)."""
        text = custom.get(CUSTOM_KEY)
        if not text:
            return None
        try:
            params = json.loads(text)
        except json.JSONDecodeError as err:
            raise ConfigError(f"bad {CUSTOM_KEY} in the bag's custom_data: {err}") from err
        return cls.from_params(params)

    @classmethod
    def from_campaign_row(cls, row: Mapping[str, Any], *, conditions: Mapping[str, float] | None = None,
                          overrides: Mapping[str, Any] | None = None, site: tuple[float, float] | None = None,
                          config: str | None = None, extensions: str | None = None,
                          t_end: float | None = None, terrain: str | None = None,
                          name: str = "campaign sample") -> LandingSpec:
        """A campaign sample (campaign.replay.sample_landing's dict: conditions, site_xy,
        terrain_file, thrusters_on, t_end_s, lander_config, extensions); explicit values win."""
        return cls.resolve(None, {**row["conditions"], **dict(conditions or {})}, overrides=overrides,
                           terrain=terrain or str(row["terrain_file"]),
                           site=site if site is not None else tuple(row["site_xy"]),
                           thrusters=bool(row["thrusters_on"]),
                           config=config or str(row.get("lander_config") or ""),
                           extensions=extensions or str(row.get("extensions") or ""),
                           t_end=t_end or float(row["t_end_s"]), name=name)

    def to_campaign_row(self) -> dict[str, Any]:
        """The campaign-row form (the inverse of ``from_campaign_row``, without a record)."""
        return {"conditions": {f: float(getattr(self.conditions, f)) for f in FIELDS},
                "site_xy": tuple(self.site), "terrain_file": self.terrain,
                "thrusters_on": self.thrusters_on, "t_end_s": self.t_end,
                "lander_config": self.config or None, "extensions": self.extensions or None}

    def summary(self) -> str:
        """One line: label, thrusters, site, terrain, t_end."""
        return (f"{self.name}: thrusters {'on' if self.thrusters_on else 'off'}, site "
                f"{list(self.site)} m, terrain {self.terrain}, t_end {self.t_end:g} s")


SPEC_FIELDS = tuple(f.name for f in fields(LandingSpec) if not f.name.startswith("_"))


def _config(path: str, overrides: Mapping[str, Any]) -> LanderConfig:
    cfg = load_lander_config(path or None)
    return cfg.with_updates(**dict(overrides)) if overrides else cfg


def footprint_reach(cfg: LanderConfig) -> float:
    """Horizontal distance from the landing site (the CoM's ground point) to the outer edge of
    a footpad, m: d / sqrt(2) for the four pads on a square of side d (Table 3) plus the pad
    radius sqrt(A_f / pi)."""
    g = cfg.geometry
    return float(g.footpad_spacing / math.sqrt(2.0) + math.sqrt(g.footpad_area / math.pi))


def make_surface(conditions: LandingConditions, terrain: str = "plane") -> Any:
    """The surface: 'plane'/'slope'/'flat' (the conditions' slope alpha_s, beta_s) or a saved
    terrain file; 'service' has no local surface (the dynamics node asks terrain_node)."""
    from mars_lander_terrain.surface import PlaneSurface

    if terrain in ("plane", "flat", "slope"):
        return PlaneSurface(np.deg2rad(conditions.alpha_s_deg), np.deg2rad(conditions.beta_s_deg))
    if terrain == "service":
        raise ConditionsError("terrain 'service' is served by terrain_node; no local surface")
    from mars_lander_terrain.io import load_terrain

    return load_terrain(Path(terrain))
