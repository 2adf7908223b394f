"""Identify the paper's readings from its published numbers (issue 14, docs/fidelity.md).

A design (config/calibration.yaml) lists discrete readings (named option -> overrides of the
lander config, the terrain preset or the dispersions), readings of the criteria that are
evaluated from each trajectory without a re-run (psi plane, H_min window, A_max kind, whether
a nozzle-clearance failure counts), and ranges of continuous Table 5 parameters for a
space-filling (Latin hypercube) design. Each candidate is a point of that design; it runs on
the campaign's own pieces (`engine.build_terrain`, `engine.load_lander`, `seeds.draw_samples`,
the core `simulate`) with the campaign's fixed seed, so sample k keeps its site and its random
numbers in every candidate (common random numbers). Results go to
DIR/<candidate>/parts/<arm>-<first>-<n>.npz as soon as each batch ends, so a killed run resumes
where it stopped; a candidate directory whose physics hash differs is refused.

Statistics and fitting are in `calibfit` (likelihood per reading, emulator, sensitivity).

    mars-lander calibrate --out runs/cal --stage discrete --samples 100
    mars-lander calibrate --out runs/cal --stage continuous --base com_height=soles,...
"""

from __future__ import annotations

import hashlib
import itertools
import json
import multiprocessing
import sys
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field

from mars_lander_sim.campaign.config import (CampaignConfig, code_fingerprint,
                                             load_campaign_config)
from mars_lander_sim.common.errors import CampaignError, ConfigError, PhysicsError
from mars_lander_sim.common.paths import config_dir
from mars_lander_sim.common.yamlconfig import read_mapping, validate
from mars_lander_sim.core.protocols import Surface

#: continuous keys that move several dispersions together (one physical quantity)
TIED = {"tilt.sigma": ("theta_y_deg", "theta_z_deg"),
        "rate.sigma": ("omega_x_dps", "omega_y_dps", "omega_z_dps")}


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class Option(_Frozen):
    """One option of a discrete reading: dotted lander keys, terrain-preset fields, dispersion
    keys ('v_x.mean', 'tilt.sigma'), each with its value."""

    lander: dict[str, Any] = {}
    terrain: dict[str, Any] = {}
    dispersions: dict[str, float] = {}
    #: readings of the thrusters' controller and window (`GncReading` fields)
    gnc: dict[str, Any] = {}
    reason: str = ""


class GncReading(_Frozen):
    """How the thrusters-on arm runs Eq. 3-4 (docs/fidelity.md, readings of Section 3.5).

    reference: what Eq. 3's theta is measured from: 'world' (O-XYZ, the text), 'window_start'
    (the attitude at main-engine cut-off), 'local_slope' (the 1.7 m least-squares terrain plane
    at the site, no yaw). engine_profile: (delay, tail-off) s of the main engine, applied by an
    engine hook while the lander config has delay and tail-off 0, so that the 2 s thruster
    window opens at touchdown instead of at the end of the tail-off (the engine unchanged).
    """

    reference: str = Field(default="world", pattern="^(world|window_start|local_slope)$")
    engine_profile: tuple[float, float] | None = None


class EngineProfile:
    """EngineThrustHook: the main engine's thrust (N) with its own shutdown delay and linear
    tail-off (s) after each sample's first contact, whatever the lander config's are; the
    pre-contact thrust is latched from the stepper's nominal value at the first call."""

    def __init__(self, delay: float, tail: float) -> None:
        self.delay, self.tail = float(delay), float(tail)
        self._t0: np.ndarray | None = None

    def engine_thrust(self, t: float, s: Any, nominal: np.ndarray) -> np.ndarray:
        if self._t0 is None:
            self._t0 = np.asarray(nominal, dtype=float).copy()
        tc = np.asarray(s["t_contact"], dtype=float)
        rel = t - tc - self.delay
        frac = np.where(rel < 0.0, 1.0, np.clip(1.0 - rel / self.tail, 0.0, 1.0) if self.tail > 0 else 0.0)
        return np.asarray(self._t0 * frac, dtype=float)


class PostReadings(_Frozen):
    """Readings of Section 6.1 evaluated from every trajectory (criteria.reading_variants)."""

    psi_plane: tuple[str, ...] = ("terrain_fit", "horizontal", "footpads")
    h_min_window: tuple[float | None, ...] = (None, 1.0)
    a_max_kind: tuple[str, ...] = ("kinematic", "accelerometer")
    nozzle_counts_as_failure: tuple[bool, ...] = (True, False)


class Design(_Frozen):
    """config/calibration.yaml."""

    terrain_seed: int = Field(ge=0)
    samples: int = Field(default=100, ge=1)
    batch_size: int = Field(default=25, ge=1)
    spread_seeds: tuple[int, ...] = Field(min_length=1)
    readings: dict[str, dict[str, Option]]
    post_readings: PostReadings = PostReadings()
    continuous: dict[str, tuple[float, float]] = {}
    #: readings that act only through the thrusters: their off arm is that of the first option
    on_arm_only: tuple[str, ...] = ()
    lhs_points: int = Field(default=16, ge=2)
    lhs_seed: int = 14


def load_design(path: str | Path | None = None) -> Design:
    """Read the calibration design (default config/calibration.yaml)."""
    p = Path(path) if path is not None else config_dir() / "calibration.yaml"
    return validate(Design, read_mapping(p, ConfigError, "calibration design"), str(p), ConfigError)


@dataclass(frozen=True)
class Candidate:
    """A design point: the option chosen for each discrete reading and continuous values."""

    choice: tuple[tuple[str, str], ...]
    values: tuple[tuple[str, float], ...] = ()
    terrain_seed: int | None = None

    @property
    def tag(self) -> str:
        parts = [f"{k}={v}" for k, v in self.choice] + [f"{k}={v:.4g}" for k, v in self.values]
        if self.terrain_seed is not None:
            parts.append(f"terrain={self.terrain_seed}")
        return ",".join(parts).replace("/", "_") or "base"


def discrete_candidates(design: Design, fixed: dict[str, str] | None = None) -> list[Candidate]:
    """Full factorial over the discrete readings (those in `fixed` held at one option)."""
    fixed = fixed or {}
    names = list(design.readings)
    axes = [[fixed[n]] if n in fixed else list(design.readings[n]) for n in names]
    return [Candidate(tuple(zip(names, combo))) for combo in itertools.product(*axes)]


def lhs(n: int, ranges: dict[str, tuple[float, float]], seed: int) -> list[dict[str, float]]:
    """A Latin hypercube of n points over `ranges` (scipy.stats.qmc, seeded)."""
    from scipy.stats import qmc

    keys = list(ranges)
    u = qmc.LatinHypercube(d=len(keys), seed=seed).random(n)
    lo = np.array([ranges[k][0] for k in keys])
    hi = np.array([ranges[k][1] for k in keys])
    x = lo + u * (hi - lo)
    return [dict(zip(keys, map(float, row))) for row in x]


def _set_dispersion(disp: Any, key: str, value: float) -> Any:
    """Dispersions with law parameter `key` ('v_x.mean', or a TIED key) set to value."""
    field, _, attr = key.partition(".")
    for f in TIED.get(key, (field,)):
        if not hasattr(disp, f) or attr not in ("mean", "sigma", "low", "high"):
            raise CampaignError(f"calibrate: unknown grid key {key!r} (use e.g. v_x.mean, tilt.sigma, terrain.seed)")
        law = getattr(disp, f).model_copy(update={attr: float(value)})
        disp = disp.model_copy(update={f: law})
    return disp


def candidate_gnc(design: Design, cand: Candidate) -> GncReading:
    """The controller and window reading of a candidate (merged over its options)."""
    upd: dict[str, Any] = {}
    for name, opt in cand.choice:
        upd.update(design.readings[name][opt].gnc)
    return validate(GncReading, upd, f"candidate {cand.tag}", ConfigError)


def candidate_configs(design: Design, cand: Candidate, base: CampaignConfig,
                      cdir: Path) -> tuple[CampaignConfig, dict[str, Any]]:
    """The campaign config of a candidate (lander and preset files written into cdir) and the
    lander overrides it applies."""
    from mars_lander_sim.core.config import dump_lander_config, load_lander_config
    from mars_lander_terrain.presets import load_preset

    lander_upd: dict[str, Any] = {}
    terrain_upd: dict[str, Any] = {}
    disp = base.dispersions
    for name, opt in cand.choice:
        o = design.readings[name][opt]
        lander_upd.update(o.lander)
        terrain_upd.update(o.terrain)
        for k, v in o.dispersions.items():
            disp = _set_dispersion(disp, k, v)
    for k, v in cand.values:
        disp = _set_dispersion(disp, k, v)
    cdir.mkdir(parents=True, exist_ok=True)
    lander = load_lander_config(base.lander_config)
    if lander_upd:
        lander = lander.with_updates(**lander_upd)
    lpath = dump_lander_config(lander, cdir / "lander.yaml")
    tspec = base.terrain.model_copy(update={"seed": design.terrain_seed if cand.terrain_seed is None
                                            else cand.terrain_seed})
    if terrain_upd:
        preset = load_preset(base.terrain.preset).model_copy(update=terrain_upd)
        ppath = cdir / "preset.yaml"
        ppath.write_text(yaml.safe_dump(preset.model_dump(mode="json"), sort_keys=False))
        tspec = tspec.model_copy(update={"preset": str(ppath)})
    cfg = base.model_copy(update={"dispersions": disp, "terrain": tspec, "lander_config": str(lpath),
                                  "extensions": None})
    return cfg, lander_upd


def physics_hash(cfg: CampaignConfig, code: dict[str, str], gnc: GncReading | None = None) -> str:
    """sha256 (16 hex) over what changes a candidate's numbers: campaign physics, lander,
    preset, code, and the controller reading when it is not the default."""
    from mars_lander_sim.campaign.engine import load_lander

    preset = Path(cfg.terrain.preset)
    content: dict[str, Any] = {"campaign": cfg.physics_dict(), "lander": load_lander(cfg).model_dump(mode="json"),
                               "preset": preset.read_text() if preset.is_file() else cfg.terrain.preset,
                               "code": code}
    if gnc is not None and gnc != GncReading():
        content["gnc"] = gnc.model_dump(mode="json")
    blob = json.dumps(content, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class BatchSpec:
    """A batch for a worker (picklable)."""

    cfg: CampaignConfig
    thrusters_on: bool
    samples: tuple[int, ...]
    h_windows: tuple[float | None, ...]
    part: str
    gnc: GncReading = GncReading()


_CTX: dict[str, Any] = {}


def run_batch(spec: BatchSpec) -> tuple[str, dict[str, np.ndarray]]:
    """Simulate one batch and evaluate every reading of the criteria; a batch that diverges
    is re-run sample by sample and the diverging samples get NaN."""
    from mars_lander_sim.campaign.engine import build_terrain, load_lander
    from mars_lander_sim.campaign.seeds import draw_samples

    key = json.dumps(spec.cfg.model_dump(mode="json"), sort_keys=True, default=str)
    if _CTX.get("key") != key:
        _CTX.clear()
        _CTX.update(key=key, lander=load_lander(spec.cfg), surface=build_terrain(spec.cfg))
    draws = draw_samples(spec.cfg, list(spec.samples))
    cols = _simulate_variants(_CTX["lander"], _CTX["surface"], draws, spec)
    cols["sample"] = draws.index
    cols["site_x"], cols["site_y"] = draws.site_xy[:, 0], draws.site_xy[:, 1]
    for f in ("v_x", "v_h", "theta_y_deg", "theta_z_deg"):
        cols[f] = draws.values[f]
    return spec.part, cols


def _simulate_variants(lander: Any, surface: Surface, draws: Any, spec: BatchSpec) -> dict[str, np.ndarray]:
    from mars_lander_sim.campaign.table import CONDITION_FIELDS
    from mars_lander_sim.core.conditions import ConditionsBatch
    from mars_lander_sim.core.criteria import reading_variants
    from mars_lander_sim.core.simulate import simulate

    batch = ConditionsBatch(**{f: np.asarray(draws.values[f], dtype=float) for f in CONDITION_FIELDS})
    ctrl, exts = _gnc_reading(spec.gnc, surface, draws.site_xy, spec.thrusters_on)
    try:
        traj = simulate(lander, batch, surface, draws.site_xy, controller=ctrl,
                        thrusters_on=spec.thrusters_on, t_end=spec.cfg.t_end_s, extensions=exts)
    except PhysicsError:
        if len(draws) == 1:
            return {"diverged": np.ones(1)}
        from mars_lander_sim.campaign.seeds import SampleDraws

        rows = [_simulate_variants(lander, surface, SampleDraws(
            index=draws.index[j:j + 1], site_xy=draws.site_xy[j:j + 1],
            values={f: v[j:j + 1] for f, v in draws.values.items()}), spec) for j in range(len(draws))]
        keys = set().union(*rows)
        return {k: np.concatenate([r.get(k, np.full(1, np.nan if k != "diverged" else 0.0))
                                   for r in rows]) for k in keys}
    out = reading_variants(traj, surface, lander, h_windows=spec.h_windows)
    out.update(l_min_variants(traj))
    out["diverged"] = np.zeros(traj.n)
    out["t_contact"] = np.asarray(traj.t_contact, dtype=float)
    # what the missing physics would touch (docs/fidelity.md): time with no footpad force
    # after first contact (hops), s; the deepest strut stroke is d_s_max, H_min < 0 = the nozzle
    # inside the ground
    free = (np.linalg.norm(traj.pad_force, axis=-1).sum(axis=-1) == 0.0) & (traj.t[None, :] > out["t_contact"][:, None])
    out["airborne_s"] = free.sum(axis=1) * float(traj.t[1] - traj.t[0])
    return out


def _gnc_reading(g: GncReading, surface: Surface, sites: np.ndarray,
                 thrusters_on: bool) -> tuple[Any, tuple[Any, ...]]:
    """(controller or None for the default, extensions) of a controller reading."""
    from mars_lander_gnc.law import PaperAttitudeLaw, slope_reference
    from mars_lander_sim.core.criteria import local_slope_normal

    exts: tuple[Any, ...] = () if g.engine_profile is None else (EngineProfile(*g.engine_profile),)
    if not thrusters_on or g.reference == "world":
        return None, exts
    ref: Any = g.reference
    if ref == "local_slope":
        ref = slope_reference(local_slope_normal(surface, np.asarray(sites, dtype=float)))
    return PaperAttitudeLaw(reference=ref), exts


def l_min_variants(traj: Any) -> dict[str, np.ndarray]:
    """Readings of L_min (Section 6.1, m): 'l_min_body' with the main body's CoM in place of the
    whole lander's, 'l_min_after' over the outputs after first contact only (the lander on its
    pads), 'l_min_end' at the last output (the landed margin, no dynamics)."""
    from mars_lander_sim.core.criteria import overturning_distance

    L = overturning_distance(traj)
    c = traj.pos[..., :2]
    p = traj.pad_pos[..., :2]
    edge = np.roll(p, -1, axis=2) - p
    rel = c[:, :, None, :] - p
    Lb = ((edge[..., 0] * rel[..., 1] - edge[..., 1] * rel[..., 0]) / np.linalg.norm(edge, axis=-1)).min(axis=2)
    after = traj.t[None, :] >= np.asarray(traj.t_contact, dtype=float)[:, None]
    La = np.where(after, L, np.inf).min(axis=1)
    return {"l_min_body": Lb.min(axis=1), "l_min_after": np.where(np.isfinite(La), La, L.min(axis=1)),
            "l_min_end": L[:, -1]}


def prepare_candidate(design: Design, cand: Candidate, base: CampaignConfig, out: Path,
                      code: dict[str, str]) -> tuple[CampaignConfig, Path]:
    """Write or check DIR/<tag>/manifest.json; returns the config and the candidate dir."""
    cdir = out / cand.tag
    cfg, lander_upd = candidate_configs(design, cand, base, cdir)
    h = physics_hash(cfg, code, candidate_gnc(design, cand))
    man = cdir / "manifest.json"
    if man.is_file():
        old = json.loads(man.read_text())
        if old.get("hash") != h:
            raise CampaignError(f"{cdir}: made with other physics (hash {old.get('hash')} != {h}); "
                                f"use another --out")
    else:
        man.write_text(json.dumps({"hash": h, "tag": cand.tag, "choice": dict(cand.choice),
                                   "values": dict(cand.values), "terrain_seed": cfg.terrain_seed,
                                   "lander_overrides": lander_upd,
                                   "gnc": candidate_gnc(design, cand).model_dump(mode="json"),
                                   "code": code}, indent=2))
    (cdir / "parts").mkdir(exist_ok=True)
    return cfg, cdir


def plan(design: Design, cands: list[Candidate], base: CampaignConfig, out: Path, samples: int,
         arms: tuple[bool, ...], batch_size: int) -> tuple[list[BatchSpec], int]:
    """Batches not yet on disk (arms and candidates interleaved) and the count already done."""
    code = code_fingerprint()
    todo: list[BatchSpec] = []
    done = 0
    hw = design.post_readings.h_min_window
    for cand in cands:
        cfg, cdir = prepare_candidate(design, cand, base, out, code)
        gnc = candidate_gnc(design, cand)
        for on in arms:
            for first in range(0, samples, batch_size):
                n = min(batch_size, samples - first)
                part = cdir / "parts" / f"{'on' if on else 'off'}-{first:06d}-{n}.npz"
                if part.is_file():
                    done += n
                    continue
                todo.append(BatchSpec(cfg, on, tuple(range(first, first + n)), hw, str(part), gnc))
    todo.sort(key=lambda b: b.samples[0])  # every candidate's first samples first (CRN early)
    return todo, done


def _stream_dask(specs: list[BatchSpec], address: str) -> Iterator[tuple[str, dict[str, np.ndarray]]]:
    """The batches on a Dask cluster; the parent writes every part (workers need no shared disk)."""
    from mars_lander_sim.campaign.runner import dask_results

    yield from dask_results(address, run_batch, [
        (f"mars-calibrate-{Path(s.part).parent.parent.name}-{Path(s.part).name}", (s,)) for s in specs])


def _stream(specs: list[BatchSpec], workers: int, scheduler: str | None = None) -> Iterator[tuple[str, dict[str, np.ndarray]]]:
    if scheduler:
        yield from _stream_dask(specs, scheduler)
        return
    if workers <= 1:
        for s in specs:
            yield run_batch(s)
        return
    from mars_lander_sim.campaign.engine import worker_init

    pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=worker_init)
    queue, pending = list(reversed(specs)), set()  # type: ignore[var-annotated]
    try:
        while queue or pending:
            while queue and len(pending) < 2 * workers:
                fut: Future[Any] = pool.submit(run_batch, queue.pop())
                pending.add(fut)
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in finished:
                yield f.result()
    except BaseException:
        for proc in list(getattr(pool, "_processes", {}).values()):
            proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def run_design(design: Design, cands: list[Candidate], out: str | Path, samples: int,
               arms: tuple[bool, ...] = (True,), workers: int = 1, batch_size: int | None = None,
               progress: bool = True, config: str | None = None, scheduler: str | None = None) -> int:
    """Run (or resume) every candidate; returns the number of landings computed now.
    scheduler: a Dask scheduler address (tcp://host:port) to run the batches on instead of
    local workers. KeyboardInterrupt propagates after the finished batches are on disk."""
    from tqdm import tqdm

    outp = Path(out)
    outp.mkdir(parents=True, exist_ok=True)
    base = load_campaign_config(config, samples=samples, workers=workers, paired=False)
    bs = batch_size or design.batch_size
    specs, done = plan(design, cands, base, outp, samples, arms, bs)
    total = done + sum(len(s.samples) for s in specs)
    bar = tqdm(total=total, initial=done, unit="landing", desc="calibrate", disable=not progress,
               file=sys.stderr, dynamic_ncols=True)
    computed = 0
    try:
        for part, cols in _stream(specs, workers, scheduler):
            tmp = Path(part + ".tmp.npz")
            np.savez(tmp, **cols)  # type: ignore[arg-type]  # numpy's stub types **kwds as bool
            tmp.rename(part)
            computed += len(cols["sample"])
            bar.update(len(cols["sample"]))
    finally:
        bar.close()
    return computed


def load_candidate(cdir: Path, arm_on: bool = True) -> dict[str, np.ndarray] | None:
    """The consolidated columns of one arm of a candidate (sorted by sample), or None."""
    parts = sorted((cdir / "parts").glob(f"{'on' if arm_on else 'off'}-*.npz"))
    parts = [p for p in parts if not p.name.endswith(".tmp.npz")]
    if not parts:
        return None
    data = [dict(np.load(p)) for p in parts]
    keys = set(data[0])
    cols = {k: np.concatenate([d[k] for d in data]) for k in keys}
    order = np.argsort(cols["sample"], kind="stable")
    return {k: v[order] for k, v in cols.items()}


def parse_choice(text: str | None) -> dict[str, str]:
    """'com_height=soles,contact=table1' -> dict."""
    if not text:
        return {}
    return dict(item.split("=", 1) for item in text.split(",") if item)


# --- the earlier grid calibration's helpers (kept: scripts and tests use them) ---------------

MEDIANS = (("L_min", "l_min_m"), ("alpha_Emax", "alpha_e_max_deg"), ("D_Smax", "d_s_max_m"),
           ("A_max", "a_max_m_s2"), ("psi", "psi_deg"))
RATE_SCALE = 0.02


def with_law(cfg: CampaignConfig, updates: dict[str, Any]) -> CampaignConfig:
    """A copy of cfg with dispersion parameters ({'v_x.mean': 2.0, ...}) or terrain settings
    ({'terrain.seed': 7, 'terrain.sampler': 'exact'}) replaced."""
    assert cfg.dispersions is not None
    disp, terrain = cfg.dispersions, cfg.terrain
    for key, value in updates.items():
        field, _, attr = key.partition(".")
        if field == "terrain" and attr in type(terrain).model_fields:
            terrain = terrain.model_copy(update={attr: int(value) if attr == "seed" else value})
            continue
        disp = _set_dispersion(disp, key, value)
    return cfg.model_copy(update={"dispersions": disp, "terrain": terrain})


def score(tbl: Any) -> dict[str, float]:
    """Rates and medians of a campaign table's thrusters-on arm and the grid objective J:
    sum of (ours/paper - 1)^2 over the five medians + ((ours - paper)/2 pt)^2 over three rates."""
    from mars_lander_sim.campaign.analysis import PAPER, arm, display

    on = arm(tbl, True)
    stable = np.asarray(on.column("stable").to_pylist(), dtype=bool)
    over = np.asarray(on.column("failure").to_pylist()) == "overturning"
    res: dict[str, float] = {"stable": stable.mean(), "overturning": over.mean(),
                             "other": float(np.mean(~stable & ~over)), "n": on.num_rows}
    for name, col in MEDIANS:
        res[name] = float(np.nanmedian(display(on, col)))
    p = PAPER["on"]
    j = sum((res[name] / p[name] - 1.0) ** 2 for name, _ in MEDIANS)
    j += sum(((res[r] - p[r]) / RATE_SCALE) ** 2 for r in ("stable", "overturning", "other"))
    res["J"] = float(j)
    return res
