"""YAML files into pydantic models with one-line errors: the one home of config loading.

Every package (lander config, campaign, GNC, terrain presets) reads its YAML through
:func:`read_mapping` and validates through :func:`validate`, passing its own error class, so a
bad file reads the same everywhere::

    <file>: cannot read <what> <file>: file not found
    <file>: not valid YAML (<first line of the parser's message>)
    <file>: expected a mapping of field: value at the top level, got list
    <file>: field 'mass.main_body': Input should be greater than 0 (got -5.0); and 1 more
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

M = TypeVar("M", bound=BaseModel)


def validation_message(err: ValidationError) -> str:
    """One line naming the first offending field, the rule it broke and the value it got."""
    first = err.errors()[0]
    field = ".".join(str(p) for p in first.get("loc", ())) or "<root>"
    msg = str(first.get("msg", "invalid")).removeprefix("Value error, ")
    got = first.get("input")
    extra = f" (got {got!r})" if not isinstance(got, (dict, list)) and first.get("type") != "missing" else ""
    n = err.error_count()
    more = f"; and {n - 1} more" if n > 1 else ""
    return f"field '{field}': {msg}{extra}{more}"


def read_mapping(path: str | Path, error: type[Exception], what: str = "config") -> dict[str, Any]:
    """The top-level mapping of a YAML file; ``error`` (one line naming the file) otherwise."""
    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError as err:
        raise error(f"cannot read {what} {p}: file not found") from err
    except OSError as err:
        raise error(f"cannot read {what} {p}: {err.strerror}") from err
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise error(f"{p}: not valid YAML ({str(err).splitlines()[0]})") from err
    return require_mapping(data, str(p), error)


def require_mapping(data: Any, source: str, error: type[Exception]) -> dict[str, Any]:
    """``data`` if it is a mapping, else ``error``."""
    if not isinstance(data, dict):
        raise error(f"{source}: expected a mapping of field: value at the top level, got {type(data).__name__}")
    return data


def validate(model: type[M], data: Any, source: str, error: type[Exception]) -> M:
    """``model.model_validate(data)``; a ValidationError becomes one ``error`` line."""
    try:
        return model.model_validate(data)
    except ValidationError as err:
        raise error(f"{source}: {validation_message(err)}") from err
