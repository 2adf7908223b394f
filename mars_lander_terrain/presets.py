"""Terrain presets: YAML files config/terrain_<name>.yaml loaded into frozen pydantic models.

A preset names a crater law and a rock law (mars_lander_terrain.laws), the smallest kept
diameter d_min and the upper end d_max of each law's range (used by the exact sampler;
Algorithm 1 starts from the D with N(D) S = 1), plus default field size and sampler.
`load_preset("paper-lunar")` reads config/terrain_paper-lunar.yaml; a path to any YAML file of
the same form also works. Validation errors become one TerrainConfigError line naming the field.
"""
from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field

from mars_lander_terrain.errors import TerrainConfigError
from mars_lander_sim.common.errors import ConfigError
from mars_lander_sim.common.paths import config_dir as _config_dir
from mars_lander_sim.common.yamlconfig import read_mapping, require_mapping, validate
from mars_lander_terrain.laws import GolombekRocks, HartmannCraters, PowerLawPieces, _LawBase

DEFAULT_PRESET = "paper-lunar"
_FROZEN = ConfigDict(frozen=True, extra="forbid")


class PowerPiece(BaseModel):
    """One piece N = 10^log10_coef * D^-exponent per m^2 on [d_lo, d_hi] m (Eq. 8, 9)."""

    model_config = _FROZEN
    log10_coef: float
    exponent: float = Field(gt=0.0)
    d_lo: float = Field(gt=0.0)
    d_hi: float = Field(gt=0.0)


class PowerLawSpec(BaseModel):
    """Piecewise power-law cumulative law (the paper's lunar statistics)."""

    model_config = _FROZEN
    model: Literal["power_law"]
    pieces: tuple[PowerPiece, ...] = Field(min_length=1)


class GolombekSpec(BaseModel):
    """Golombek rock model, cumulative fractional area k exp(-q(k) D)."""

    model_config = _FROZEN
    model: Literal["golombek"]
    k: float = Field(gt=0.0, lt=1.0, description="rock abundance (fractional area covered)")


class HartmannSpec(BaseModel):
    """Hartmann & Daubar (2016) Mars crater production at a model age, optional saturation."""

    model_config = _FROZEN
    model: Literal["hartmann_daubar_2016"]
    age_ga: float = Field(gt=0.0, le=4.5)
    saturation: bool = True


LawSpec = Annotated[Union[PowerLawSpec, GolombekSpec, HartmannSpec], Field(discriminator="model")]


class FeatureSpec(BaseModel):
    """A feature population: its law and kept diameter range d_min .. d_max (m)."""

    model_config = _FROZEN
    law: LawSpec
    d_min: float = Field(gt=0.0, description="smallest kept diameter, m")
    d_max: float = Field(gt=0.0, description="upper end of the law's range, m (exact sampler)")

    def build(self) -> _LawBase:
        """The law object of mars_lander_terrain.laws."""
        spec = self.law
        if isinstance(spec, PowerLawSpec):
            return PowerLawPieces(tuple((10.0 ** p.log10_coef, p.exponent, p.d_lo, p.d_hi)
                                        for p in spec.pieces))
        if isinstance(spec, GolombekSpec):
            return GolombekRocks(spec.k, d_lo=self.d_min, d_hi=self.d_max)
        return HartmannCraters(spec.age_ga, spec.saturation, d_lo=self.d_min, d_hi=self.d_max)


class TerrainPreset(BaseModel):
    """A named terrain statistics preset (frozen)."""

    model_config = _FROZEN
    name: str
    description: str
    sources: tuple[str, ...] = ()
    craters: FeatureSpec
    rocks: FeatureSpec
    size_x: float = Field(default=50.0, gt=0.0, le=1000.0, description="l1, m")
    size_y: float = Field(default=50.0, gt=0.0, le=1000.0, description="l2, m")
    sampler: Literal["algorithm1", "exact"] = "algorithm1"
    crater_extent: float = Field(default=1.0, ge=0.5, le=1.0,
                                 description="Eq. 10 applies for r < crater_extent D (1: as printed)")
    max_features: int | None = Field(
        default=None, gt=0, description="refuse a field expected to hold more features than this "
        "(default $MARS_LANDER_MAX_FEATURES or 1,000,000; generation.DEFAULT_MAX_FEATURES)")


def config_dir() -> Path:
    """The shipped config/ (the one locator, mars_lander_sim.common.paths)."""
    try:
        return _config_dir()
    except ConfigError as err:
        raise TerrainConfigError(str(err)) from err


def preset_names() -> list[str]:
    """Names of the presets in config/ (files terrain_<name>.yaml), sorted."""
    return sorted(p.stem[len("terrain_"):] for p in config_dir().glob("terrain_*.yaml"))


def parse_preset(data: object, source: str) -> TerrainPreset:
    """Validate a mapping into a TerrainPreset, or raise one TerrainConfigError line."""
    preset = validate(TerrainPreset, require_mapping(data, source, TerrainConfigError), source, TerrainConfigError)
    for label, fs in (("craters", preset.craters), ("rocks", preset.rocks)):
        if not fs.d_max > fs.d_min:
            raise TerrainConfigError(f"{source}: field '{label}.d_max' must exceed d_min ({fs.d_max} <= {fs.d_min})")
        try:
            fs.build()
        except TerrainConfigError as err:
            raise TerrainConfigError(f"{source}: field '{label}.law': {err}") from err
    return preset


def load_preset(name_or_path: str | Path = DEFAULT_PRESET) -> TerrainPreset:
    """A preset by name (config/terrain_<name>.yaml) or by path to a YAML file."""
    p = Path(name_or_path)
    if p.suffix not in (".yaml", ".yml"):  # a name; a path to a missing file says "file not found"
        p = config_dir() / f"terrain_{name_or_path}.yaml"
        if not p.is_file():
            raise TerrainConfigError(f"unknown terrain preset '{name_or_path}' (choose one of {preset_names()})")
    return parse_preset(read_mapping(p, TerrainConfigError, "terrain preset"), str(p))
