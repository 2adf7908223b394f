"""CSV -> profile bag: test data usually arrives as CSV.

One CSV file, one header row, a time column ``t`` (s, the recording clock) and one column per
raw value, named ``<channel>.<key>_<component>`` (see :func:`csv_columns`; e.g. ``pose.pos_x``,
``pose.quat_w``, ``strokes.stroke_2_1``, ``accel.f_z``). Channels sampled at different rates
share the file: a row leaves the cells of channels not sampled at that instant empty. A
channel whose columns are all absent is simply not in the bag. The setup (lander, plane,
environment, planned conditions: the fields of docs/icd.md) comes from a YAML file.
"""
from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from mars_lander_sim.diagnose.profiles import RecordingProfile, get_profile
from mars_lander_sim.diagnose.recording import RAW_LAYOUT, ChannelData, Recording, write_bag
from mars_lander_sim.common.errors import DiagnoseError
from mars_lander_sim.common.yamlconfig import read_mapping

_COMP = {3: ("x", "y", "z"), 4: ("x", "y", "z", "w")}


def _components(key: str, width: int) -> tuple[str, ...]:
    if key == "stroke":
        return tuple(f"{leg}_{k}" for leg in range(1, 5) for k in (1, 2))
    if key == "contact":
        return tuple(str(i) for i in range(1, 5))
    return _COMP[width]


def csv_columns(profile: RecordingProfile) -> dict[str, list[str]]:
    """Channel -> its CSV column names, in raw order."""
    out = {}
    for name in profile.channels:
        cols = []
        for key, width in RAW_LAYOUT[name]:
            cols += [f"{name}.{key}_{c}" for c in _components(key, width)]
        out[name] = cols
    return out


def import_csv(csv_path: str | Path, bag_path: str | Path, profile: str, setup: dict[str, Any] | str | Path) -> Path:
    """Write the bag ``bag_path`` (must not exist) from ``csv_path``; returns the bag path."""
    prof = get_profile(profile)
    if not isinstance(setup, dict):
        setup = read_mapping(setup, DiagnoseError, "setup YAML")  # one line for binary, bad YAML, missing
    setup = {**setup, "profile": prof.name}
    try:
        with open(csv_path, newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as err:
        raise DiagnoseError(f"cannot read CSV {csv_path}: {err.strerror}") from err
    except UnicodeDecodeError as err:
        raise DiagnoseError(f"CSV {csv_path}: not a text file (byte 0x{err.object[err.start]:02x} at offset "
                            f"{err.start} is not UTF-8)") from err
    except csv.Error as err:
        raise DiagnoseError(f"CSV {csv_path}: {err}") from err
    if len(rows) < 2:
        raise DiagnoseError(f"CSV {csv_path} has no data rows")
    head = [h.strip() for h in rows[0]]
    if "t" not in head:
        raise DiagnoseError(f"CSV {csv_path} has no time column 't' (columns: {', '.join(head)})")
    col = {h: i for i, h in enumerate(head)}
    known = {c for cols in csv_columns(prof).values() for c in cols} | {"t"}
    unknown = [h for h in head if h not in known]
    if unknown:
        raise DiagnoseError(f"CSV {csv_path}: unknown column(s) {', '.join(unknown)} for profile {prof.name}")
    def num(r: list[str], i: int) -> float:
        v = r[i].strip() if i < len(r) else ""
        return float(v) if v else np.nan
    try:
        data = np.array([[num(r, col[h]) for h in head] for r in rows[1:] if any(c.strip() for c in r)])
    except ValueError as err:
        raise DiagnoseError(f"CSV {csv_path}: a cell is not a number ({err})") from err
    t = data[:, col["t"]]
    rec = Recording(profile=prof, setup=setup, source=str(csv_path))
    for name, cols in csv_columns(prof).items():
        present = [c for c in cols if c in col]
        if not present:
            continue
        if len(present) != len(cols):
            missing = sorted(set(cols) - set(present))
            raise DiagnoseError(f"CSV {csv_path}: channel {name} lacks column(s) {', '.join(missing)}")
        block = data[:, [col[c] for c in cols]]
        keep = np.isfinite(block).all(axis=1) & np.isfinite(t)
        if keep.sum() < 2:
            continue
        raw, j = {}, 0
        for key, width in RAW_LAYOUT[name]:
            raw[key] = block[keep, j: j + width]
            j += width
        rec.channels[name] = ChannelData(t=t[keep], raw=raw)
    if not rec.channels:
        raise DiagnoseError(f"CSV {csv_path} holds no complete channel of profile {prof.name}")
    return write_bag(rec, bag_path)
