"""Landing conditions of Section 3.1: slope, velocities, attitude and rates.

User units: deg, deg/s, m/s (v_x positive downwards, the paper's vertical velocity).
A `ConditionsBatch` holds one array (N,) per field; any non-finite value raises a
`ConditionsError` naming the field and the sample.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from mars_lander_sim.common.errors import ConditionsError
from mars_lander_sim.common.paths import config_file
from mars_lander_sim.common.frames import FloatArray
from mars_lander_sim.common.yamlconfig import read_mapping

FIELDS: tuple[str, ...] = (
    "alpha_s_deg", "beta_s_deg", "v_h", "beta_v_deg", "v_x",
    "theta_z_deg", "theta_x_deg", "theta_y_deg",
    "omega_x_dps", "omega_y_dps", "omega_z_dps",
)
UNITS: dict[str, str] = {
    "alpha_s_deg": "deg", "beta_s_deg": "deg", "v_h": "m/s", "beta_v_deg": "deg", "v_x": "m/s",
    "theta_z_deg": "deg", "theta_x_deg": "deg", "theta_y_deg": "deg",
    "omega_x_dps": "deg/s", "omega_y_dps": "deg/s", "omega_z_dps": "deg/s",
}
#: Command-line option of each condition in `mars-lander land` and `graph` (the field minus
#: _deg / _dps, dashes: --alpha-s, --v-x, --theta-z, --omega-x, ...).
CLI_FLAGS: dict[str, str] = {f: "--" + f.removesuffix("_deg").removesuffix("_dps").replace("_", "-") for f in FIELDS}
_LIMITS: dict[str, float] = {"alpha_s_deg": 60.0, "v_h": 50.0, "v_x": 50.0,
                             "theta_z_deg": 80.0, "theta_y_deg": 80.0}


@dataclass(frozen=True)
class LandingConditions:
    """One touchdown: slope {alpha_s, beta_s}, velocities {v_h, beta_v, v_x}, attitude, rates."""

    alpha_s_deg: float = 0.0
    beta_s_deg: float = 0.0
    v_h: float = 0.0
    beta_v_deg: float = 0.0
    v_x: float = 0.0
    theta_z_deg: float = 0.0
    theta_x_deg: float = 0.0
    theta_y_deg: float = 0.0
    omega_x_dps: float = 0.0
    omega_y_dps: float = 0.0
    omega_z_dps: float = 0.0

    def __post_init__(self) -> None:
        ConditionsBatch.from_conditions([self])  # validates

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], source: str = "conditions") -> "LandingConditions":
        unknown = set(data) - set(FIELDS)
        if unknown:
            raise ConditionsError(f"{source}: unknown condition field(s) {sorted(unknown)}; known: {list(FIELDS)}")
        bools = sorted(k for k, v in data.items() if isinstance(v, bool))
        if bools:
            raise ConditionsError(f"{source}: condition {bools[0]} must be a number, got the boolean {data[bools[0]]}")
        try:
            values = {k: float(v) for k, v in data.items()}
        except (TypeError, ValueError) as err:
            raise ConditionsError(f"{source}: every condition must be a number ({err})") from err
        return cls(**values)


@dataclass(frozen=True)
class ConditionsBatch:
    """Landing conditions of N samples, one float array (N,) per field (user units)."""

    alpha_s_deg: FloatArray
    beta_s_deg: FloatArray
    v_h: FloatArray
    beta_v_deg: FloatArray
    v_x: FloatArray
    theta_z_deg: FloatArray
    theta_x_deg: FloatArray
    theta_y_deg: FloatArray
    omega_x_dps: FloatArray
    omega_y_dps: FloatArray
    omega_z_dps: FloatArray

    def __post_init__(self) -> None:
        n = None
        for f in fields(self):
            arr = np.atleast_1d(np.asarray(getattr(self, f.name), dtype=float))
            object.__setattr__(self, f.name, arr)
            if arr.ndim != 1:
                raise ConditionsError(f"condition {f.name} must be one value per sample")
            if n is None:
                n = arr.size
            elif arr.size != n:
                raise ConditionsError(f"condition {f.name} has {arr.size} samples, expected {n}")
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                raise ConditionsError(f"condition {f.name} is not finite ({arr[bad[0]]}) in sample {bad[0]}")
            lim = _LIMITS.get(f.name)
            if lim is not None and np.any(np.abs(arr) > lim):
                k = int(np.flatnonzero(np.abs(arr) > lim)[0])
                raise ConditionsError(
                    f"condition {f.name}={arr[k]} {UNITS[f.name]} in sample {k} is outside +-{lim}")
        if not n:
            raise ConditionsError("a conditions batch needs at least one sample")

    def __len__(self) -> int:
        return int(self.v_x.size)

    @classmethod
    def from_conditions(cls, items: list[LandingConditions]) -> "ConditionsBatch":
        return cls(**{f: np.array([getattr(c, f) for c in items], dtype=float) for f in FIELDS})

    @classmethod
    def from_arrays(cls, **arrays: Any) -> "ConditionsBatch":
        missing = [f for f in FIELDS if f not in arrays]
        if missing:
            raise ConditionsError(f"missing condition field(s) {missing}")
        return cls(**{f: np.asarray(arrays[f], dtype=float) for f in FIELDS})

    def sample(self, k: int) -> LandingConditions:
        return LandingConditions(**{f: float(getattr(self, f)[k]) for f in FIELDS})

    def subset(self, idx: Any) -> "ConditionsBatch":
        return ConditionsBatch(**{f: np.atleast_1d(getattr(self, f)[idx]) for f in FIELDS})

    def as_dict(self) -> dict[str, FloatArray]:
        return {f: getattr(self, f) for f in FIELDS}


def load_cases(path: str | Path | None = None) -> dict[str, dict[str, Any]]:
    """Named cases (conditions plus overrides such as gravity or engine), config/cases.yaml."""
    p = Path(path) if path else config_file("cases.yaml")
    data = read_mapping(p, ConditionsError, "cases file")
    if not isinstance(data.get("cases"), dict):
        raise ConditionsError(f"{p}: expected a mapping 'cases:'")
    for name, entry in data["cases"].items():
        if not isinstance(entry, dict):
            raise ConditionsError(f"{p}: case {name!r} must be a mapping (conditions, overrides, thrusters)")
        for key in ("conditions", "overrides"):
            if entry.get(key) is not None and not isinstance(entry[key], dict):
                raise ConditionsError(f"{p}: case {name!r}: '{key}' must be a mapping")
    cases: dict[str, dict[str, Any]] = data["cases"]
    return cases


def case(name: str, path: str | Path | None = None) -> tuple[LandingConditions, dict[str, Any]]:
    """The conditions of a named case and its model overrides (dotted config keys)."""
    cases = load_cases(path)
    if name not in cases:
        raise ConditionsError(f"unknown case {name!r}; known: {sorted(cases)}")
    entry = cases[name]
    cond = LandingConditions.from_mapping(entry.get("conditions", {}), source=f"case {name}")
    return cond, dict(entry.get("overrides", {}) or {})
