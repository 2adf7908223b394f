"""Loading GNC YAML config into frozen pydantic models, with one-line errors."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from mars_lander_gnc.errors import GncConfigError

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


def validation_message(err: ValidationError) -> str:
    """One line naming the first offending field and the rule it broke."""
    first = err.errors()[0]
    field = ".".join(str(p) for p in first.get("loc", ())) or "<root>"
    got = first.get("input")
    extra = f" (got {got!r})" if not isinstance(got, dict) else ""
    n = err.error_count()
    more = f"; and {n - 1} more" if n > 1 else ""
    return f"field '{field}': {first.get('msg', 'invalid')}{extra}{more}"


def build_model(model: type[M], data: object, source: str) -> M:
    """Validate `data` into `model`, turning a ValidationError into one GncConfigError line."""
    try:
        return model.model_validate(data)
    except ValidationError as err:
        raise GncConfigError(f"{source}: {validation_message(err)}") from err


def load_yaml_model(model: type[M], path: str | Path | None, default_name: str) -> M:
    """Read a YAML mapping from `path` (default config/<default_name>) into a frozen `model`."""
    p = Path(path) if path is not None else default_config_path(default_name)
    try:
        data = yaml.safe_load(p.read_text())
    except FileNotFoundError as err:
        raise GncConfigError(f"{p}: file not found") from err
    except yaml.YAMLError as err:
        raise GncConfigError(f"{p}: not valid YAML ({str(err).splitlines()[0]})") from err
    if not isinstance(data, dict):
        raise GncConfigError(f"{p}: expected a mapping of field: value, got {type(data).__name__}")
    return build_model(model, data, str(p))
