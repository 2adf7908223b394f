"""The results table: Parquet part files written as batches finish, their digests, consolidation.

Layout of a run directory:
    manifest.json          schema, config hash, the arms (each with its controller fingerprint),
                           the resolved config and the sha256 of every finished part file
    parts/<arm>-<first>-<n>-<digest>.parquet    one per finished batch of one arm, written to a
                           temporary name, its sha256 entered in the manifest, then renamed
                           atomically, so a killed run leaves only whole, listed parts
    results.parquet        every sample of every arm, sorted (arms in their order, each by
                           sample), written once all parts exist (its sha256 in the manifest too)

A part or results file whose sha256 differs from the manifest's is refused by name (tampered
or corrupt), on resume and on report. Columns (SI unless the name says otherwise): `SCHEMA`.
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
from mars_lander_sim.core.obs_schema import LEGACY_COLUMNS, SIX

#: the six observations under the one schema's keys (core/obs_schema.py: units in the names)
OUTPUT_FIELDS: tuple[str, ...] = SIX

CONDITION_FIELDS: tuple[str, ...] = (
    "alpha_s_deg", "beta_s_deg", "v_h", "beta_v_deg", "v_x", "theta_z_deg", "theta_x_deg",
    "theta_y_deg", "omega_x_dps", "omega_y_dps", "omega_z_dps")

#: Per-sample GNC fault columns (a GNC run as a ROS node; 0 / 'ok' in-process): control periods
#: without a command in time, commands refused (NaN, inf or negative thrust), the GNC process's
#: exit code (0 in-process; -1 still running when the landing ended, as a node should be), and a
#: summary ('ok', or ';'-joined: silent, rejected, missed, crashed, aborted, graph_error...).
FAULT_FIELDS: tuple[str, ...] = ("gnc_missed", "gnc_rejected", "gnc_exit", "gnc_status")

#: Version of the table and run-directory layout. 1: arms 'on'/'off' only (thrusters_on), no
#: part digests; 2: named arms (controllers), fault columns, sha256 per part in the manifest.
TABLE_SCHEMA = 2

SCHEMA = pa.schema(
    [pa.field("sample", pa.int64()),
     pa.field("arm", pa.string()),
     pa.field("thrusters_on", pa.bool_()),
     pa.field("seed_entropy", pa.int64()),
     pa.field("spawn_key", pa.int64()),
     pa.field("site_x_m", pa.float64()),
     pa.field("site_y_m", pa.float64())]
    + [pa.field(f, pa.float64()) for f in CONDITION_FIELDS]
    + [pa.field(f, pa.float64()) for f in OUTPUT_FIELDS]
    + [pa.field("stable", pa.bool_()),
       pa.field("failure", pa.string()),
       pa.field("gnc_missed", pa.int64()),
       pa.field("gnc_rejected", pa.int64()),
       pa.field("gnc_exit", pa.int64()),
       pa.field("gnc_status", pa.string())],
    metadata={"units": "v_h, v_x m/s (v_x > 0 downwards); *_deg deg; *_dps deg/s; *_m m; "
                       "a_max_m_s2 m/s^2; site in world ENU m",
              "seed": "sample k draws from SeedSequence(seed_entropy, spawn_key=(k,))",
              "arm": "the controller arm (docs/gnc.md); every arm runs the same samples"})

MANIFEST = "manifest.json"
RESULTS = "results.parquet"
PARTS = "parts"
#: Arm names of schema-1 directories: thrusters on = the paper's law, off = no controller.
LEGACY_ARMS = {True: "paper", False: "none"}


def to_table(columns: dict[str, Any]) -> pa.Table:
    """Build a table with exactly `SCHEMA` from a dict of equal-length arrays."""
    try:
        return pa.table({f.name: pa.array(np.asarray(columns[f.name]), type=f.type)
                         for f in SCHEMA}, schema=SCHEMA)
    except KeyError as err:
        raise CampaignError(f"batch result lacks column {err.args[0]!r}") from err


def normalise(table: pa.Table) -> pa.Table:
    """A table in `SCHEMA`; a schema-1 table (no `arm` column) gets arm paper/none from
    `thrusters_on` and fault columns 0 / 'ok' (it was run in-process)."""
    for old, (key, factor) in LEGACY_COLUMNS.items():  # tables from before the one schema
        if old in table.column_names and key not in table.column_names:
            i = table.column_names.index(old)
            vals = np.asarray(table.column(old).to_numpy(zero_copy_only=False), dtype=float) * factor
            table = table.set_column(i, key, pa.array(vals, pa.float64()))
    if "arm" in table.column_names:
        return table.select(SCHEMA.names).cast(SCHEMA)
    n = table.num_rows
    on = table.column("thrusters_on").to_pylist()
    cols = {name: table.column(name) for name in table.column_names}
    cols["arm"] = pa.array([LEGACY_ARMS[bool(v)] for v in on], pa.string())
    for f in ("gnc_missed", "gnc_rejected", "gnc_exit"):
        cols[f] = pa.array(np.zeros(n, dtype=np.int64))
    cols["gnc_status"] = pa.array(["ok"] * n, pa.string())
    try:
        return pa.table({f.name: cols[f.name] for f in SCHEMA}).cast(SCHEMA)
    except KeyError as err:
        raise CampaignError(f"results table lacks column {err.args[0]!r}") from err


def sha256_file(path: Path) -> str:
    """sha256 (hex) of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _write_tmp(table: pa.Table, path: Path) -> Path:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    pq.write_table(table, tmp, compression="zstd")
    with open(tmp, "rb") as fh:
        os.fsync(fh.fileno())
    return tmp


def write_part(out: Path, table: pa.Table) -> Path:
    """Write one finished batch as parts/<arm>-<first>-<n>-<digest>.parquet: temporary file,
    its sha256 into the manifest, then the atomic rename (a crash in between leaves a listed
    name without a file, which `verified_parts` forgets)."""
    samples = table.column("sample").to_numpy()
    arms = set(table.column("arm").to_pylist())
    if len(arms) != 1:
        raise CampaignError("a part file holds one arm")
    digest = hashlib.sha1(samples.tobytes()).hexdigest()[:8]
    name = f"{arms.pop()}-{int(samples.min()):06d}-{samples.size:05d}-{digest}.parquet"
    parts = out / PARTS
    parts.mkdir(parents=True, exist_ok=True)
    path = parts / name
    tmp = _write_tmp(table, path)
    update_manifest(out, lambda m: m.setdefault("parts", {}).__setitem__(name, sha256_file(tmp)))
    os.replace(tmp, path)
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


def verified_parts(out: Path) -> list[Path]:
    """The part files, each checked against its sha256 in the manifest (CampaignError naming
    the file if one is not listed or differs). Listed names whose file never appeared (a
    crash between the manifest entry and the rename) are dropped from the manifest."""
    man = read_manifest(out)
    listed: dict[str, str] = dict(man.get("parts", {}))
    files = part_files(out)
    for p in files:
        want = listed.get(p.name)
        if want is None:
            raise CampaignError(f"part file {p} is not listed in {out / MANIFEST} (not written by "
                                f"this campaign); delete it and re-run")
        if sha256_file(p) != want:
            raise CampaignError(f"part file {p} does not match its sha256 in {out / MANIFEST} "
                                f"(tampered or corrupt); delete it and re-run to recompute it")
    gone = set(listed) - {p.name for p in files}
    if gone:
        update_manifest(out, lambda m: [m["parts"].pop(g, None) for g in gone])
    return files


def done_samples(out: Path) -> dict[str, set[int]]:
    """Sample indices already finished, per arm name (read from the verified part files)."""
    done: dict[str, set[int]] = {}
    for p in verified_parts(out):
        try:
            t = pq.read_table(p, columns=["sample", "arm"])
        except Exception as err:  # noqa: BLE001 - pyarrow raises several types
            raise CampaignError(f"unreadable part file {p}: {err}; delete it and re-run") from err
        for k, a in zip(t.column("sample").to_pylist(), t.column("arm").to_pylist()):
            got = done.setdefault(a, set())
            if k in got:
                raise CampaignError(f"sample {k} of arm {a} appears twice in {out / PARTS}")
            got.add(k)
    return done


def consolidate(out: Path, samples: int, arms: tuple[str, ...]) -> pa.Table:
    """Gather the verified parts into results.parquet: samples 0..samples-1 of each arm, the
    arms in the given order, each sorted by sample. CampaignError if any sample is missing."""
    tables = [pq.read_table(p, schema=SCHEMA) for p in verified_parts(out)]
    if not tables:
        raise CampaignError(f"no finished samples in {out}")
    full = pa.concat_tables(tables)
    arm_col = np.asarray(full.column("arm").to_pylist(), dtype=object)
    keep = np.isin(arm_col, list(arms)) & (full.column("sample").to_numpy() < samples)
    full = full.filter(pa.array(keep))
    order = {a: i for i, a in enumerate(arms)}
    rank = np.array([order[a] for a in full.column("arm").to_pylist()], dtype=np.int64)
    idx = np.lexsort((full.column("sample").to_numpy(), rank))
    full = full.take(pa.array(idx))
    expected = samples * len(arms)
    if full.num_rows != expected:
        raise CampaignError(f"{out}: {full.num_rows} of {expected} samples finished")
    tmp = _write_tmp(full, out / RESULTS)
    update_manifest(out, lambda m: m.__setitem__("results", {"sha256": sha256_file(tmp),
                                                             "arms": list(arms),
                                                             "samples": samples}))
    os.replace(tmp, out / RESULTS)
    return full


def read_results(out: str | os.PathLike[str]) -> pa.Table:
    """Read DIR/results.parquet, checked against the manifest's sha256 (schema-1 directories
    have none) and normalised to `SCHEMA`. One-line CampaignError if missing or corrupt."""
    outp = Path(out)
    p = outp / RESULTS
    if outp.is_file():
        raise CampaignError(f"{outp} is a file, not a campaign directory")
    if not p.is_file():
        raise CampaignError(f"{p} does not exist: run `mars-lander campaign --out {out}` first")
    man = read_manifest(outp)
    want = (man.get("results") or {}).get("sha256")
    if want is not None and sha256_file(p) != want:
        raise CampaignError(f"{p} does not match its sha256 in {outp / MANIFEST} (tampered or "
                            f"corrupt); delete it and re-run the campaign to rebuild it from the parts")
    try:
        table = pq.read_table(p)
    except Exception as err:  # noqa: BLE001 - pyarrow raises several types
        raise CampaignError(f"{p} is not a readable Parquet file ({type(err).__name__}); delete "
                            f"it and re-run the campaign to rebuild it") from err
    return normalise(table)


def write_manifest(out: Path, cfg_hash: str, resolved: dict[str, Any],
                   arms: dict[str, dict[str, Any]]) -> None:
    """Create DIR/manifest.json, or check an existing one: same config hash, and every arm
    already there with the same fingerprint (new arms are added: they run the same samples)."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / MANIFEST
    if path.is_file():
        old = read_manifest(out)
        if old.get("schema", 1) < TABLE_SCHEMA:
            raise CampaignError(
                f"{out} was made by an older campaign (schema {old.get('schema', 1)}: thrusters "
                f"on/off only, no part digests); it cannot be resumed, only re-reported "
                f"(--report-only); use a new --out directory")
        if old.get("config_hash") != cfg_hash:
            raise CampaignError(
                f"{out} was made with a different config or physics code (hash "
                f"{old.get('config_hash')}, this run {cfg_hash}); use a new --out directory "
                f"or delete {out}")
        for name, fp in arms.items():
            have = old.get("arms", {}).get(name)
            if have is not None and have.get("hash") != fp.get("hash"):
                raise CampaignError(
                    f"arm {name!r} of {out} was run with another controller or controller config "
                    f"(hash {have.get('hash')}, this run {fp.get('hash')}); name the arm "
                    f"differently (--arms NEWNAME={fp.get('controller')}) or use a new --out")
        new = {n: fp for n, fp in arms.items() if n not in old.get("arms", {})}
        if new:
            update_manifest(out, lambda m: m.setdefault("arms", {}).update(new))
        return
    if part_files(out):
        raise CampaignError(f"{out} has part files but no manifest; use a new --out directory")
    _write_json(path, {"schema": TABLE_SCHEMA, "config_hash": cfg_hash,
                       "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                       "arms": arms, "config": resolved, "parts": {}})


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=1, default=str))
    os.replace(tmp, path)


def update_manifest(out: Path, change: Any) -> None:
    """Read the manifest, apply `change(manifest_dict)`, write it back atomically."""
    man = read_manifest(out)
    change(man)
    _write_json(out / MANIFEST, man)


def read_manifest(out: str | os.PathLike[str]) -> dict[str, Any]:
    """The manifest of a run directory; one-line CampaignError if missing or corrupt."""
    p = Path(out) / MANIFEST
    if not p.is_file():
        raise CampaignError(f"{out} is not a campaign directory (no {MANIFEST})")
    try:
        data = json.loads(p.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CampaignError(f"{p} is corrupt ({type(err).__name__}); use a new --out directory") from err
    if not isinstance(data, dict) or "config_hash" not in data:
        raise CampaignError(f"{p} is corrupt (no config_hash); use a new --out directory")
    return data
