"""The one schema of the six observations (Section 6.1) outside the code: JSON, CLI, tables.

Inside the code the six are SI arrays of `criteria.Observations` (rad for angles). At every
edge a user or a program reads (``land --json``, ``evaluate --json``, ``graph --json``, the
campaign's Parquet columns), they are written under these keys, with the unit in the name::

    l_min_m          L_min, overturning margin, m
    h_min_m          H_min, nozzle clearance, m
    alpha_e_max_deg  alpha_Emax, largest buffer-rod rotation, deg
    d_s_max_m        D_Smax, largest secondary-strut buffering stroke, m
    a_max_m_s2       A_max, largest main-body acceleration, m/s^2
    psi_deg          psi, angle between the body Y_m-Z_m plane and the slope after landing, deg
    stable           the verdict, true/false
    failure          the failure kind: none, overturning, nozzle_clearance, buffer_rod,
                     strut_stroke, acceleration, attitude

The ROS message ``mars_lander_msgs/StabilityObservations`` carries the same six in SI (rad), as
REP-103 asks of messages (its field comments name the units); ``graphmsgs.observations_dict``
reads it back into these SI names.

A value that is not finite (a run that never touched down has no L_min) is written as JSON
``null``, never as a bare ``NaN``, which strict JSON parsers refuse.

Use: ``record = observation_record(obs, k)`` (a JSON-ready dict of sample k); back to SI:
``si_values(record)`` gives the `criteria.Observations` field names (l_min, ..., psi in rad).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class ObsField:
    """One observation: its key at the edge, the `criteria.Observations` attribute, the unit."""

    key: str
    attr: str
    unit: str
    scale: float  # edge value = SI value * scale

    def to_edge(self, si: float) -> float | None:
        """SI value -> value under ``key`` (None if not finite)."""
        v = float(si) * self.scale
        return v if math.isfinite(v) else None

    def to_si(self, edge: float | None) -> float:
        """Value under ``key`` -> SI value (None -> NaN)."""
        return math.nan if edge is None else float(edge) / self.scale


_DEG = 180.0 / math.pi
#: the six, in the paper's order (Section 6.1)
FIELDS: tuple[ObsField, ...] = (
    ObsField("l_min_m", "l_min", "m", 1.0),
    ObsField("h_min_m", "h_min", "m", 1.0),
    ObsField("alpha_e_max_deg", "alpha_e_max", "deg", _DEG),
    ObsField("d_s_max_m", "d_s_max", "m", 1.0),
    ObsField("a_max_m_s2", "a_max", "m/s^2", 1.0),
    ObsField("psi_deg", "psi", "deg", _DEG),
)
SIX: tuple[str, ...] = tuple(f.key for f in FIELDS)
KEYS: tuple[str, ...] = SIX + ("stable", "failure")
#: the six under their `criteria.Observations` names (SI), in the same order
SI_NAMES: tuple[str, ...] = tuple(f.attr for f in FIELDS)
UNITS: dict[str, str] = {f.key: f.unit for f in FIELDS}


def observation_record(obs: Any, k: int = 0) -> dict[str, Any]:
    """Sample ``k`` of a `criteria.Observations` as a JSON-ready dict under `KEYS`."""
    rec: dict[str, Any] = {f.key: f.to_edge(np.asarray(getattr(obs, f.attr))[k]) for f in FIELDS}
    rec["stable"] = bool(np.asarray(obs.stable)[k])
    rec["failure"] = str(np.asarray(obs.failure)[k])
    return rec


def observation_records(obs: Any) -> list[dict[str, Any]]:
    """Every sample of a `criteria.Observations`, as `observation_record` dicts."""
    return [observation_record(obs, k) for k in range(len(np.asarray(obs.l_min)))]


def si_values(record: dict[str, Any]) -> dict[str, Any]:
    """A record under `KEYS` back to the SI names of `criteria.Observations` (rad, NaN for null)."""
    missing = [k for k in KEYS if k not in record]
    if missing:
        raise KeyError(f"observation record without {missing}")
    out: dict[str, Any] = {f.attr: f.to_si(record[f.key]) for f in FIELDS}
    out["stable"] = bool(record["stable"])
    out["failure"] = str(record["failure"])
    return out


def json_safe(value: Any) -> Any:
    """``value`` with every non-finite float (also inside lists and dicts) replaced by None."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def edge_columns(si: Mapping[str, Any]) -> dict[str, NDArray[np.float64]]:
    """Arrays of the six under their `criteria.Observations` names (SI) -> arrays under `SIX`
    (a table's columns; NaN stays NaN there)."""
    return {f.key: np.asarray(si[f.attr], dtype=float) * f.scale for f in FIELDS}


#: columns of tables written before the one schema: old name -> (key, factor to its unit)
LEGACY_COLUMNS: dict[str, tuple[str, float]] = {"alpha_e_max_rad": ("alpha_e_max_deg", _DEG),
                                                "psi_rad": ("psi_deg", _DEG),
                                                "a_max_mps2": ("a_max_m_s2", 1.0)}
