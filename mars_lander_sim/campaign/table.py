"""The results table: Parquet part files written as batches finish, and their consolidation.

Layout of a run directory:
    manifest.json          config hash + resolved config (refuses a resume with another config)
    parts/<arm>-<first>-<n>-<digest>.parquet    one per finished batch, written to a temporary
                           name and renamed atomically, so a killed run leaves only whole parts
    results.parquet        every sample of the campaign, sorted (thrusters on first, then by
                           sample), written once all parts exist (also atomically)

Columns (SI unless the name says otherwise): see `SCHEMA`.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from mars_lander_sim.common.errors import CampaignError

OUTPUT_FIELDS: tuple[str, ...] = (
    "l_min_m", "h_min_m", "alpha_e_max_rad", "d_s_max_m", "a_max_mps2", "psi_rad")

CONDITION_FIELDS: tuple[str, ...] = (
    "alpha_s_deg", "beta_s_deg", "v_h", "beta_v_deg", "v_x", "theta_z_deg", "theta_x_deg",
    "theta_y_deg", "omega_x_dps", "omega_y_dps", "omega_z_dps")

SCHEMA = pa.schema(
    [pa.field("sample", pa.int64()),
     pa.field("thrusters_on", pa.bool_()),
     pa.field("seed_entropy", pa.int64()),
     pa.field("spawn_key", pa.int64()),
     pa.field("site_x_m", pa.float64()),
     pa.field("site_y_m", pa.float64())]
    + [pa.field(f, pa.float64()) for f in CONDITION_FIELDS]
    + [pa.field(f, pa.float64()) for f in OUTPUT_FIELDS]
    + [pa.field("stable", pa.bool_()),
       pa.field("failure", pa.string())],
    metadata={"units": "v_h, v_x m/s (v_x > 0 downwards); *_deg deg; *_dps deg/s; *_m m; "
                       "*_rad rad; a_max m/s^2; site in world ENU m",
              "seed": "sample k draws from SeedSequence(seed_entropy, spawn_key=(k,))"})

MANIFEST = "manifest.json"
RESULTS = "results.parquet"
PARTS = "parts"


def arm_name(thrusters_on: bool) -> str:
    """'on' or 'off': the name of a thrusters arm in part-file names."""
    return "on" if thrusters_on else "off"


def to_table(columns: dict[str, Any]) -> pa.Table:
    """Build a table with exactly `SCHEMA` from a dict of equal-length arrays."""
    try:
        return pa.table({f.name: pa.array(np.asarray(columns[f.name]), type=f.type)
                         for f in SCHEMA}, schema=SCHEMA)
    except KeyError as err:
        raise CampaignError(f"batch result lacks column {err.args[0]!r}") from err


def _atomic_write(table: pa.Table, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    pq.write_table(table, tmp, compression="zstd")
    with open(tmp, "rb") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def write_part(out: Path, table: pa.Table) -> Path:
    """Write one finished batch as parts/<arm>-<first>-<n>-<digest>.parquet (atomic rename)."""
    samples = table.column("sample").to_numpy()
    arms = set(table.column("thrusters_on").to_pylist())
    if len(arms) != 1:
        raise CampaignError("a part file holds one thrusters arm")
    digest = hashlib.sha1(samples.tobytes()).hexdigest()[:8]
    name = f"{arm_name(arms.pop())}-{int(samples.min()):06d}-{samples.size:05d}-{digest}.parquet"
    parts = out / PARTS
    parts.mkdir(parents=True, exist_ok=True)
    path = parts / name
    _atomic_write(table, path)
    return path


def clean_temporaries(out: Path) -> int:
    """Remove half-written temporary files left by a killed run; returns how many."""
    n = 0
    for p in list((out / PARTS).glob(".*.tmp")) + list(out.glob(".*.tmp")):
        p.unlink(missing_ok=True)
        n += 1
    return n


def part_files(out: Path) -> list[Path]:
    """The finished part files of a run directory, sorted by name."""
    return sorted((out / PARTS).glob("*.parquet"))


def done_samples(out: Path) -> dict[bool, set[int]]:
    """Sample indices already finished, per thrusters arm (read from the part files)."""
    done: dict[bool, set[int]] = {True: set(), False: set()}
    for p in part_files(out):
        try:
            t = pq.read_table(p, columns=["sample", "thrusters_on"])
        except Exception as err:  # noqa: BLE001 - pyarrow raises several types
            raise CampaignError(f"unreadable part file {p}: {err}; delete it and re-run") from err
        for k, on in zip(t.column("sample").to_pylist(), t.column("thrusters_on").to_pylist()):
            if k in done[on]:
                raise CampaignError(f"sample {k} appears twice in {out / PARTS}")
            done[on].add(k)
    return done


def consolidate(out: Path, samples: int, arms: tuple[bool, ...]) -> pa.Table:
    """Gather the parts into results.parquet: samples 0..samples-1 of each arm, thrusters on
    first, each arm sorted by sample. Raises CampaignError if any sample is missing."""
    tables = [pq.read_table(p, schema=SCHEMA) for p in part_files(out)]
    if not tables:
        raise CampaignError(f"no finished samples in {out}")
    full = pa.concat_tables(tables)
    keep = np.isin(full.column("thrusters_on").to_numpy(zero_copy_only=False), arms) & (
        full.column("sample").to_numpy() < samples)
    full = full.filter(pa.array(keep))
    full = full.sort_by([("thrusters_on", "descending"), ("sample", "ascending")])
    expected = samples * len(arms)
    if full.num_rows != expected:
        raise CampaignError(f"{out}: {full.num_rows} of {expected} samples finished")
    _atomic_write(full, out / RESULTS)
    return full


def read_results(out: str | os.PathLike[str]) -> pa.Table:
    """Read DIR/results.parquet (the consolidated table)."""
    p = Path(out) / RESULTS
    if not p.is_file():
        raise CampaignError(f"{p} does not exist: run `mars-lander campaign --out {out}` first")
    return pq.read_table(p)


def write_manifest(out: Path, cfg_hash: str, resolved: dict[str, Any]) -> None:
    """Create DIR/manifest.json, or check that an existing one has the same config hash."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / MANIFEST
    if path.is_file():
        try:
            old = json.loads(path.read_text())
        except json.JSONDecodeError as err:
            raise CampaignError(f"{path} is corrupt; use a new --out directory") from err
        if old.get("config_hash") != cfg_hash:
            raise CampaignError(
                f"{out} was made with a different config or physics code (hash "
                f"{old.get('config_hash')}, this run {cfg_hash}); use a new --out directory "
                f"or delete {out}")
        return
    if part_files(out):
        raise CampaignError(f"{out} has part files but no manifest; use a new --out directory")
    tmp = out / f".{MANIFEST}.tmp"
    tmp.write_text(json.dumps({"config_hash": cfg_hash, "created_utc": time.strftime(
        "%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "config": resolved}, indent=2, default=str))
    os.replace(tmp, path)


def read_manifest(out: str | os.PathLike[str]) -> dict[str, Any]:
    """The manifest of a run directory (config hash and resolved config)."""
    p = Path(out) / MANIFEST
    if not p.is_file():
        raise CampaignError(f"{out} is not a campaign directory (no {MANIFEST})")
    return dict(json.loads(p.read_text()))
