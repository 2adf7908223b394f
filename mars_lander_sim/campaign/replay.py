"""Re-run one campaign sample alone: its inputs, and the commands that reproduce it.

A run directory holds `terrain.npz` (the campaign field, saved by the runner; exact float64
round trip) and `results.parquet` (every sample's site and conditions at full precision).
`sample_landing(DIR, k, thrusters_on)` returns what `mars-lander land` and `graph` need to
re-simulate sample k; `commands(...)` gives the command lines, both the `--campaign DIR --sample
K` form and the explicit one (every condition, the site and the terrain file spelled out).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pyarrow.compute as pc

from mars_lander_sim.campaign.config import CampaignConfig
from mars_lander_sim.campaign.table import CONDITION_FIELDS, read_manifest, read_results
from mars_lander_sim.core.conditions import CLI_FLAGS
from mars_lander_sim.common.errors import CampaignError, ConditionsError

TERRAIN_FILE = "terrain.npz"



def save_run_terrain(surface: Any, out: Path) -> Path:
    """Write the campaign terrain to DIR/terrain.npz once (mars_lander_terrain.io)."""
    path = out / TERRAIN_FILE
    if not path.is_file():
        from mars_lander_terrain.io import save_terrain

        tmp = out / ".terrain.tmp.npz"
        save_terrain(surface, tmp)
        os.replace(tmp, path)
    return path


def sample_landing(out: str | os.PathLike[str], k: int, thrusters_on: bool = True) -> dict[str, Any]:
    """Inputs of sample k of a finished campaign: conditions (user units), site (m), terrain
    file, thrusters, t_end (s), lander config path (None = default), model extensions file (None =
    none) and the recorded outcome."""
    outp = Path(out)
    tbl = read_results(outp)
    mask = pc.and_(pc.equal(tbl.column("sample"), k),
                   pc.equal(tbl.column("thrusters_on"), thrusters_on))
    rows = tbl.filter(mask).to_pylist()
    if not rows:
        raise CampaignError(f"{outp}: no sample {k} with thrusters {'on' if thrusters_on else 'off'}")
    row = rows[0]
    camp = read_manifest(outp)["config"]["campaign"]
    return {"conditions": {f: row[f] for f in CONDITION_FIELDS},
            "site_xy": (row["site_x_m"], row["site_y_m"]), "terrain_file": outp / TERRAIN_FILE,
            "thrusters_on": thrusters_on, "t_end_s": camp["t_end_s"],
            "lander_config": camp["lander_config"], "extensions": camp.get("extensions"), "recorded": row}


def sample_from_options(campaign: str | os.PathLike[str] | None, sample: int | None, case: str | None,
                        thrusters: bool | None) -> dict[str, Any]:
    """`sample_landing` for the `--campaign DIR --sample K` options of `land` and `graph`, given
    when either of the two is (the thrusters-on arm unless `thrusters` is False)."""
    if campaign is None or sample is None or case:
        raise ConditionsError("--campaign DIR and --sample K go together, without --case")
    return sample_landing(campaign, sample, thrusters_on=thrusters is not False)


def commands(out: Path, cfg: CampaignConfig, row: dict[str, Any]) -> dict[str, str]:
    """The command lines that re-run this table row alone (strings, shell-ready)."""
    k, on = row["sample"], row["thrusters_on"]
    arm = "on" if on else "off"
    cond = " ".join(f"{CLI_FLAGS[f]} {row[f]!r}" for f in CONDITION_FIELDS)
    thr = "--thrusters" if on else "--no-thrusters"
    site = f"--site {row['site_x_m']!r} {row['site_y_m']!r}"
    lander = f" --config {cfg.lander_config}" if cfg.lander_config else ""
    ext = f" --extensions {cfg.extensions}" if cfg.extensions else ""
    return {
        "land_campaign": f"mars-lander land --campaign {out} --sample {k}"
                         + ("" if on else " --no-thrusters"),
        "graph_campaign": f"mars-lander graph --campaign {out} --sample {k} {thr} "
                          f"--record {out}/replay-{k}-{arm}",
        "land": f"mars-lander land --terrain {out / TERRAIN_FILE} {site} {cond} "
                f"{thr} --t-end {cfg.t_end_s:g}{lander}{ext}",
        "graph": f"mars-lander graph --terrain {out / TERRAIN_FILE} {site} {cond} {thr} "
                 f"--t-end {cfg.t_end_s:g}{lander} --record {out}/replay-{k}-{arm}",
    }
