"""Re-run one campaign sample alone: its inputs, and the commands that reproduce it.

A run directory holds `terrain.npz` (the campaign field, saved by the runner; exact float64
round trip) and `results.parquet` (every sample's site and conditions at full precision, one
row per sample and arm). `sample_landing(DIR, k, thrusters_on, arm)` returns what `mars-lander
land` and `graph` need to re-simulate sample k; `commands(...)` gives the command lines of one
row: `mars-lander campaign --out DIR --rerun K --arm NAME` (any arm, in-process or through the
graph as the campaign ran it), `land --campaign DIR --sample K` (the paper's law and no
thrusters: the controllers `land` runs), `graph --campaign DIR --sample K --gnc EXE` and the
explicit forms (every condition, the site and the terrain file spelled out).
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
from mars_lander_terrain.features import FeatureTerrain

TERRAIN_FILE = "terrain.npz"
#: The GNC executable of each in-process controller that has a ROS node twin.
NODE_OF = {"paper": "gnc_node", "flight": "flight_gnc_node"}


def save_run_terrain(surface: FeatureTerrain, out: Path) -> Path:
    """Write the campaign terrain to DIR/terrain.npz once (mars_lander_terrain.io)."""
    path = out / TERRAIN_FILE
    if not path.is_file():
        from mars_lander_terrain.io import save_terrain

        tmp = out / f".terrain.{os.getpid()}.tmp.npz"
        save_terrain(surface, tmp)
        os.replace(tmp, path)
    return path


def _pick_arm(names: list[str], kinds: dict[str, str], thrusters_on: bool, arm: str | None,
              out: Path) -> str:
    if arm is not None:
        if arm not in names:
            raise CampaignError(f"{out}: no arm {arm!r} (arms: {', '.join(names)})")
        return arm
    want = "paper" if thrusters_on else "none"
    if want in names:
        return want
    same = [n for n in names if (kinds.get(n, n) != "none") == thrusters_on]
    if not same:
        raise CampaignError(f"{out}: no arm with thrusters {'on' if thrusters_on else 'off'} "
                            f"(arms: {', '.join(names)})")
    return same[0]


def sample_landing(out: str | os.PathLike[str], k: int, thrusters_on: bool = True,
                   arm: str | None = None) -> dict[str, Any]:
    """Inputs of sample k of a finished campaign: conditions (user units), site (m), terrain
    file, thrusters, t_end (s), lander config path (None = default), model extensions file (None =
    none), the arm and the recorded outcome of that arm (default: `paper` with thrusters on,
    `none` off; else the first arm with thrusters on / off: the conditions are every arm's)."""
    outp = Path(out)
    tbl = read_results(outp)
    man = read_manifest(outp)
    names = list(dict.fromkeys(tbl.column("arm").to_pylist()))
    kinds = {n: fp.get("kind", n) for n, fp in (man.get("arms") or {}).items()}
    name = _pick_arm(names, kinds, thrusters_on, arm, outp)
    mask = pc.and_(pc.equal(tbl.column("sample"), k), pc.equal(tbl.column("arm"), name))
    rows = tbl.filter(mask).to_pylist()
    if not rows:
        raise CampaignError(f"{outp}: no sample {k} in arm {name}")
    row = rows[0]
    camp = man["config"]["campaign"]
    return {"conditions": {f: row[f] for f in CONDITION_FIELDS},
            "site_xy": (row["site_x_m"], row["site_y_m"]), "terrain_file": outp / TERRAIN_FILE,
            "thrusters_on": bool(row["thrusters_on"]), "t_end_s": camp["t_end_s"], "arm": name,
            "lander_config": camp["lander_config"], "extensions": camp.get("extensions"),
            "recorded": row}


def sample_from_options(campaign: str | os.PathLike[str] | None, sample: int | None, case: str | None,
                        thrusters: bool | None) -> dict[str, Any]:
    """`sample_landing` for the `--campaign DIR --sample K` options of `land` and `graph`, given
    when either of the two is (the paper's arm unless `thrusters` is False: then `none`)."""
    if campaign is None or sample is None or case:
        raise ConditionsError("--campaign DIR and --sample K go together, without --case")
    return sample_landing(campaign, sample, thrusters_on=thrusters is not False)


def commands(out: Path, cfg: CampaignConfig, row: dict[str, Any],
             arms: dict[str, dict[str, Any]] | None = None) -> dict[str, str]:
    """The command lines that re-run this table row alone (strings, shell-ready). `arms`: the
    manifest's arm fingerprints (kind, target); without them the arm name is taken as its kind."""
    k, name = row["sample"], row.get("arm") or ("paper" if row["thrusters_on"] else "none")
    fp = (arms or {}).get(name, {})
    kind = fp.get("kind", name)
    on = kind != "none"
    cond = " ".join(f"{CLI_FLAGS[f]} {row[f]!r}" for f in CONDITION_FIELDS)
    thr = "--thrusters" if on else "--no-thrusters"
    site = f"--site {row['site_x_m']!r} {row['site_y_m']!r}"
    lander = f" --config {cfg.lander_config}" if cfg.lander_config else ""
    ext = f" --extensions {cfg.extensions}" if cfg.extensions else ""
    rec = f"--record {out}/replay-{k}-{name}"
    cmds = {"campaign_rerun": f"mars-lander campaign --out {out} --rerun {k} --arm {name}"}
    if kind in ("paper", "none") and not fp.get("spec", {}).get("params") \
            and not fp.get("spec", {}).get("config"):
        cmds["land_campaign"] = (f"mars-lander land --campaign {out} --sample {k}"
                                 + ("" if on else " --no-thrusters"))
        cmds["land"] = (f"mars-lander land --terrain {out / TERRAIN_FILE} {site} {cond} "
                        f"{thr} --t-end {cfg.t_end_s:g}{lander}{ext}")
    gnc = {"none": "none", "ros": fp.get("target", "")}.get(kind, NODE_OF.get(kind))
    if gnc and not cfg.extensions:
        cmds["graph_campaign"] = f"mars-lander graph --campaign {out} --sample {k} {thr} --gnc {gnc} {rec}"
        cmds["graph"] = (f"mars-lander graph --terrain {out / TERRAIN_FILE} {site} {cond} {thr} "
                         f"--gnc {gnc} --t-end {cfg.t_end_s:g}{lander} {rec}")
    return cmds
