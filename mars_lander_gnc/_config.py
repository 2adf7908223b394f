"""Loading GNC YAML config into frozen pydantic models, with one-line errors."""

from __future__ import annotations

from pathlib import Path
from typing import TypeVar

from pydantic import BaseModel

from mars_lander_gnc.errors import GncConfigError
from mars_lander_sim.common.errors import ConfigError
from mars_lander_sim.common.paths import config_file
from mars_lander_sim.common.yamlconfig import read_mapping, validate

M = TypeVar("M", bound=BaseModel)


def default_config_path(name: str) -> Path:
    """config/<name> through the one locator (mars_lander_sim.common.paths)."""
    try:
        p = config_file(name)
    except ConfigError as err:
        raise GncConfigError(str(err)) from err
    if not p.is_file():
        raise GncConfigError(f"config file {name} not found in {p.parent}")
    return p


def build_model(model: type[M], data: object, source: str) -> M:
    """Validate `data` into `model`, turning a ValidationError into one GncConfigError line."""
    return validate(model, data, source, GncConfigError)


def load_yaml_model(model: type[M], path: str | Path | None, default_name: str) -> M:
    """Read a YAML mapping from `path` (default config/<default_name>) into a frozen `model`."""
    p = Path(path) if path is not None else default_config_path(default_name)
    return build_model(model, read_mapping(p, GncConfigError, "GNC config"), str(p))
