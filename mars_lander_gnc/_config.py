"""Loading GNC YAML config into frozen pydantic models, with one-line errors."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TypeVar

from pydantic import BaseModel

from mars_lander_gnc.errors import GncConfigError
from mars_lander_sim.yamlconfig import read_mapping, validate

M = TypeVar("M", bound=BaseModel)


def default_config_path(name: str) -> Path:
    """Locate config/<name>: the source tree first, then an install's share/mars_lander/config."""
    here = Path(__file__).resolve()
    candidates = [here.parents[1] / "config" / name]
    candidates += [p / "share" / "mars_lander" / "config" / name for p in here.parents]
    candidates.append(Path(sys.prefix) / "share" / "mars_lander" / "config" / name)
    for c in candidates:
        if c.is_file():
            return c
    raise GncConfigError(f"config file {name} not found (looked in {candidates[0].parent} and share/mars_lander/config)")


def build_model(model: type[M], data: object, source: str) -> M:
    """Validate `data` into `model`, turning a ValidationError into one GncConfigError line."""
    return validate(model, data, source, GncConfigError)


def load_yaml_model(model: type[M], path: str | Path | None, default_name: str) -> M:
    """Read a YAML mapping from `path` (default config/<default_name>) into a frozen `model`."""
    p = Path(path) if path is not None else default_config_path(default_name)
    return build_model(model, read_mapping(p, GncConfigError, "GNC config"), str(p))
