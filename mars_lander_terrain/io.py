"""Save and load a FeatureTerrain: a .npz file with the feature arrays and JSON metadata.

Layout (format_version 1): arrays `craters` (n, 3) and `rocks` (m, 3) of (x0, y0, D) in m,
float64, little-endian; `plane` (5,) = (alpha_s rad, beta_s rad, z0 m, x_ref m, y_ref m);
`bounds` (4,) = (x_min, x_max, y_min, y_max) m; `cell` () m; `meta` a JSON string (preset,
seed, sampler, ...); `format` the string 'mars_lander_terrain' and `format_version` an int.
float64 arrays round-trip exactly, so a loaded terrain answers bit-identical heights.
"""
from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from mars_lander_terrain.errors import TerrainFileError
from mars_lander_terrain.features import FeatureTerrain
from mars_lander_terrain.surface import PlaneSurface

FORMAT = "mars_lander_terrain"
FORMAT_VERSION = 1


def save_terrain(terrain: FeatureTerrain, path: str | Path) -> Path:
    """Write `terrain` to `path` (.npz appended if missing); returns the path written."""
    p = Path(path)
    if p.suffix != ".npz":
        p = p.with_name(p.name + ".npz")
    pl = terrain.plane
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        with p.open("wb") as fh:
            np.savez_compressed(
                fh, craters=terrain.craters.astype("<f8"), rocks=terrain.rocks.astype("<f8"),
                plane=np.array([pl.alpha_s, pl.beta_s, pl.z0, pl.x_ref, pl.y_ref], "<f8"),
                bounds=np.array(terrain.bounds, "<f8"), cell=np.array(terrain.cell, "<f8"),
                meta=np.array(json.dumps(terrain.metadata, sort_keys=True)),
                format=np.array(FORMAT), format_version=np.array(FORMAT_VERSION))
    except OSError as err:
        raise TerrainFileError(f"{p}: cannot write terrain ({err.strerror or err})") from err
    return p


def load_terrain(path: str | Path) -> FeatureTerrain:
    """Read a terrain written by save_terrain; TerrainFileError if missing, corrupt or too new."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            magic = fh.read(4)
    except FileNotFoundError as err:
        raise TerrainFileError(f"{p}: file not found") from err
    except IsADirectoryError as err:
        raise TerrainFileError(f"{p}: is a directory, not a terrain file") from err
    except OSError as err:
        raise TerrainFileError(f"{p}: cannot read ({err.strerror or err})") from err
    if magic != b"PK\x03\x04":  # every .npz is a zip archive
        raise TerrainFileError(f"{p}: not a terrain file (not an .npz archive)")
    try:
        with np.load(p, allow_pickle=False) as data:
            if str(data["format"]) != FORMAT:
                raise TerrainFileError(f"{p}: not a {FORMAT} file (format {data['format']!s})")
            version = int(data["format_version"])
            if version != FORMAT_VERSION:
                raise TerrainFileError(f"{p}: format version {version} not supported (this code reads {FORMAT_VERSION})")
            craters, rocks = np.array(data["craters"]), np.array(data["rocks"])
            a, b, z0, xr, yr = (float(v) for v in data["plane"])
            bounds = tuple(float(v) for v in data["bounds"])
            cell = float(data["cell"])
            meta = json.loads(str(data["meta"]))
    except FileNotFoundError as err:
        raise TerrainFileError(f"{p}: file not found") from err
    except (KeyError, ValueError, OSError, zipfile.BadZipFile, json.JSONDecodeError) as err:
        raise TerrainFileError(f"{p}: not a readable terrain file ({type(err).__name__}: {err})") from err
    return FeatureTerrain(PlaneSurface(a, b, z0, xr, yr), craters, rocks, bounds, cell, meta)  # type: ignore[arg-type]
