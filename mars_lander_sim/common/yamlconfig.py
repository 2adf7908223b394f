"""YAML files into pydantic models with one-line errors: the one home of config loading.

Every package (lander config, campaign, GNC, terrain presets) reads its YAML through
:func:`read_mapping` and validates through :func:`validate`, passing its own error class, so a
bad file reads the same everywhere::

    <file>: cannot read <what> <file>: file not found
    <file>: not valid YAML (<first line of the parser's message>)
    <file>: expected a mapping of field: value at the top level, got list
    <file>: field 'mass.main_body': Input should be greater than 0 (got -5.0); and 1 more
    <file>: not a text file (byte 0x89 at offset 0 is not UTF-8)
    <file>: field 'planet.gravity': a number is needed, got the boolean True

Two checks are made here for every model, before pydantic sees the data: a boolean where the
model wants a number (YAML ``gravity: true`` would otherwise run at 1.0 m/s^2), and a NaN or
infinite number anywhere (``.nan`` / ``.inf`` pass pydantic's float unless a bound refuses it).
"""
from __future__ import annotations

import math
import types
import typing
from pathlib import Path
from typing import Any, TypeVar, Union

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
    except IsADirectoryError as err:
        raise error(f"cannot read {what} {p}: it is a directory") from err
    except UnicodeDecodeError as err:
        raise error(f"{p}: not a text file (byte 0x{err.object[err.start]:02x} at offset {err.start} "
                    "is not UTF-8)") from err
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


def _unwrap(annotation: Any) -> list[Any]:
    """The concrete types an annotation allows (Annotated, Optional and unions opened)."""
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _unwrap(typing.get_args(annotation)[0])
    if origin in (Union, types.UnionType):
        return [t for a in typing.get_args(annotation) for t in _unwrap(a)]
    return [annotation]


def _is_number_type(t: Any) -> bool:
    return t in (float, int)


def number_problems(model: type[BaseModel], data: Any, loc: str = "") -> str | None:
    """The first boolean-as-number or non-finite number in ``data`` for ``model``, or None.

    Walks the mapping along the model's fields (nested models, lists, tuples and dicts of
    them); returns ``"field 'a.b': ..."`` for the first offence. Fields the model does not
    know are left to pydantic (extra='forbid' names them).
    """
    if isinstance(data, float) and not math.isfinite(data):
        return f"field '{loc or '<root>'}': must be a finite number, got {data}"
    if not isinstance(data, dict) or not (isinstance(model, type) and issubclass(model, BaseModel)):
        return None
    for name, info in model.model_fields.items():
        key = info.alias if info.alias and info.alias in data else name
        if key not in data:
            continue
        found = _check_value(info.annotation, data[key], f"{loc}.{name}" if loc else name)
        if found:
            return found
    return None


def _check_value(annotation: Any, value: Any, loc: str) -> str | None:
    allowed = _unwrap(annotation)
    if isinstance(value, bool):
        if bool in allowed or Any in allowed or not any(_is_number_type(t) for t in allowed):
            return None
        return f"field '{loc}': a number is needed, got the boolean {value}"
    if isinstance(value, float) and not math.isfinite(value):
        return f"field '{loc}': must be a finite number, got {value}"
    for t in allowed:
        origin = typing.get_origin(t)
        args = typing.get_args(t)
        if isinstance(t, type) and issubclass(t, BaseModel) and isinstance(value, dict):
            found = number_problems(t, value, loc)
            if found:
                return found
        elif origin in (list, tuple, set, frozenset) and isinstance(value, (list, tuple)):
            items = [a for a in args if a is not Ellipsis]
            for i, v in enumerate(value):
                sub = items[min(i, len(items) - 1)] if items else Any
                found = _check_value(sub, v, f"{loc}.{i}")
                if found:
                    return found
        elif origin is dict and isinstance(value, dict) and len(args) == 2:
            for k, v in value.items():
                found = _check_value(args[1], v, f"{loc}.{k}")
                if found:
                    return found
    return None


def validate(model: type[M], data: Any, source: str, error: type[Exception]) -> M:
    """``model.model_validate(data)``; a ValidationError becomes one ``error`` line.

    A boolean given for a number field, or a NaN/inf number, is refused first (one line naming
    the field), whatever the model's own validators say.
    """
    found = number_problems(model, data)
    if found:
        raise error(f"{source}: {found}")
    try:
        return model.model_validate(data)
    except ValidationError as err:
        raise error(f"{source}: {validation_message(err)}") from err
