"""Worker side of a campaign: build the terrain and lander once per process, run one batch.

This module is the only place where the campaign touches the physics core (`simulate`,
`observations`, `ConditionsBatch`, `load_lander_config`) and the terrain package (Algorithm 1).
A batch's samples share one Surface and are stepped together as arrays; the physics of a batch
does not couple its samples, so batch-of-one equals in-batch (the core guarantees it).
"""

from __future__ import annotations

import json
import os
import resource
import signal
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mars_lander_sim.campaign.config import ArmConfig, CampaignConfig
from mars_lander_sim.campaign.controllers import Arm, make_controller, resolve_arm
from mars_lander_sim.campaign.seeds import draw_samples
from mars_lander_sim.campaign.table import CONDITION_FIELDS, OUTPUT_FIELDS
from mars_lander_gnc.errors import GncError
from mars_lander_sim.common.errors import CampaignError, ConditionsError, LanderError, PhysicsError
from mars_lander_sim.core.obs_schema import SI_NAMES, edge_columns
from mars_lander_sim.core.protocols import Surface

#: Failure kind recorded for a sample whose state diverged (PhysicsError), outputs NaN.
DIVERGED = "diverged"


@dataclass(frozen=True)
class RunSpec:
    """Everything a worker needs, picklable: the validated config, its hash, and the run
    directory (where graph arms keep each landing's logs; None: a temporary directory)."""

    cfg: CampaignConfig
    cfg_hash: str
    out: str | None = None


@dataclass(frozen=True)
class Task:
    """One batch: these sample indices, run by this arm (a resolved `controllers.Arm`; True /
    False are accepted for the paper's law / thrusters off, as before arms existed)."""

    arm: Arm | bool
    samples: tuple[int, ...]

    def __post_init__(self) -> None:
        if isinstance(self.arm, bool):
            name = "paper" if self.arm else "none"
            object.__setattr__(self, "arm", resolve_arm(ArmConfig(controller=name)))

    @property
    def arm_spec(self) -> Arm:
        """The arm (resolved)."""
        assert isinstance(self.arm, Arm)
        return self.arm

    @property
    def thrusters_on(self) -> bool:
        """False only for the `none` arm."""
        return self.arm_spec.thrusters_on

    @property
    def key(self) -> str:
        """A stable name for logs and the Dask task key."""
        return f"{self.arm_spec.name}-{self.samples[0]:06d}-{len(self.samples)}"


_CONTEXT: dict[str, tuple[Any, Any, Any]] = {}
#: the pid of this process once it is a pool worker (worker_init): its batches report its
#: peak memory as the reading '_rss_mb:<pid>' (keys with '_' are readings, not CPU parts)
_WORKER: list[int] = []
#: the campaign fields built in this process, by `terrain_key`
_TERRAIN: dict[str, Any] = {}
#: CPU seconds of this worker process before its first task (interpreter, imports), reported once
_STARTUP: dict[str, float] = {}


def no_huge_pages() -> None:
    """Turn off numpy's transparent-huge-page advice (madvise) for this process's arrays.

    With the kernel's THP defrag set to 'madvise' (this machine), every fault in an advised
    array may stall on memory compaction: a batch of 50 landings spent more time in the
    system (stepper set-up 3.3 s, the observations' temporaries 5.1 s) than in the step
    (docs/performance.md, "numpy huge pages"). Results are unchanged (memory advice only).
    MARS_LANDER_NUMPY_HUGEPAGES=1 keeps numpy's default (to measure the difference)."""
    if os.environ.get("MARS_LANDER_NUMPY_HUGEPAGES") == "1":
        return
    os.environ["NUMPY_MADVISE_HUGEPAGE"] = "0"  # processes started from here
    from numpy._core import multiarray

    switch = getattr(multiarray, "_set_madvise_hugepage", None)
    if switch is not None:  # numpy without the switch: nothing to turn off
        switch(False)


def load_lander(cfg: CampaignConfig) -> Any:
    """The lander config of the campaign (config/lander.yaml unless `lander_config` is set)."""
    from mars_lander_sim.core.config import load_lander_config

    return load_lander_config(cfg.lander_config)


def terrain_params(cfg: CampaignConfig) -> dict[str, Any]:
    """The arguments of Algorithm 1 for the campaign field (`build_terrain`): JSON-able."""
    t = cfg.terrain
    return {"preset": t.preset, "seed": int(cfg.terrain_seed), "size": [t.length_m, t.width_m],
            "sampler": t.sampler, "alpha_s": float(np.radians(t.alpha_s_deg)),
            "beta_s": float(np.radians(t.beta_s_deg))}


def terrain_key(cfg: CampaignConfig) -> str:
    """What the campaign field depends on (`terrain_params`), as one JSON string."""
    return json.dumps(terrain_params(cfg), sort_keys=True)


def build_terrain_from(params: dict[str, Any]) -> Any:
    """The field by Algorithm 1 from `terrain_params` (seeded: bit for bit the same in every
    process)."""
    from mars_lander_terrain.generate import generate_terrain

    p = dict(params)
    p["size"] = tuple(p["size"])
    return generate_terrain(**p)


def build_terrain(cfg: CampaignConfig) -> Any:
    """The campaign field by Algorithm 1 (seeded, bit for bit the same in every process)."""
    return build_terrain_from(terrain_params(cfg))


def _terrain_of(cfg: CampaignConfig) -> Any:
    """`build_terrain`, once per process and field (a worker forked from a warm forkserver finds
    the field the server built, `warm_process`)."""
    key = terrain_key(cfg)
    surface = _TERRAIN.get(key)
    if surface is None:
        surface = _TERRAIN[key] = build_terrain(cfg)
    return surface


#: environment variable: `terrain_key` of a field the forkserver builds while it warms up
WARM_TERRAIN_ENV = "MARS_LANDER_WARM_TERRAIN"


def warm_process() -> None:
    """Make this process ready to run batches before it is asked to: import the physics, load
    every compiled function of a batch from the numba caches (kernel, patch gate, terrain
    index, observations) by a 0.1 s landing of one sample on a small field, and build the
    campaign field named by $MARS_LANDER_WARM_TERRAIN (a `terrain_key`), if set.

    The runner's forkserver runs this once (`mars_lander_sim.campaign.forkwarm`), in parallel
    with the parent's preparation; every worker forked from it starts warm. No result depends
    on it: a cold process loads and builds the same things on its first batch."""
    no_huge_pages()
    _import_physics()
    from mars_lander_sim.core.config import load_lander_config
    from mars_lander_sim.core.conditions import ConditionsBatch
    from mars_lander_sim.core.criteria import observations
    from mars_lander_sim.core.simulate import simulate
    from mars_lander_terrain.features import FeatureTerrain
    from mars_lander_terrain.surface import PlaneSurface

    lander = load_lander_config()
    field = FeatureTerrain(PlaneSurface(0.0, 0.0), np.array([[5.0, 5.0, 2.0]]), np.array([[4.0, 6.0, 0.4]]),
                           (0.0, 10.0, 0.0, 10.0))
    cond = ConditionsBatch(**{f: np.zeros(1) for f in CONDITION_FIELDS})
    traj = simulate(lander, cond, field, np.array([[5.0, 5.0]]), t_end=0.1)
    observations(traj, field, lander)
    key = os.environ.get(WARM_TERRAIN_ENV)
    if key:
        _TERRAIN[key] = build_terrain_from(json.loads(key))


def load_extension_specs(cfg: CampaignConfig) -> list[tuple[type, dict[str, float]]]:
    """(term class, params) of the campaign's model extensions (none unless `extensions` is set)."""
    if cfg.extensions is None:
        return []
    from mars_lander_sim.core.extensions.extfile import read_extensions

    try:
        return read_extensions(cfg.extensions)
    except LanderError as err:
        raise CampaignError(str(err)) from err


def _import_physics() -> None:
    """Import the simulation modules a batch needs (numba, the kernel, the GNC law, scipy),
    so that their start-up cost is counted once as 'imports', not in the first batch."""
    import mars_lander_sim.core.criteria  # noqa: F401
    import mars_lander_sim.core.simulate  # noqa: F401


def _context(spec: RunSpec) -> tuple[Any, Any, Any]:
    ctx = _CONTEXT.get(spec.cfg_hash)
    if ctx is None:
        no_huge_pages()
        _CONTEXT.clear()
        t0 = time.process_time()
        _import_physics()
        ti = time.process_time()
        lander = load_lander(spec.cfg)
        t1 = time.process_time()
        ctx = (lander, _terrain_of(spec.cfg), load_extension_specs(spec.cfg))
        _CONTEXT[spec.cfg_hash] = ctx
        _STARTUP["imports"] = _STARTUP.get("imports", 0.0) + ti - t0
        _STARTUP["config"] = _STARTUP.get("config", 0.0) + t1 - ti
        _STARTUP["terrain"] = _STARTUP.get("terrain", 0.0) + time.process_time() - t1
    return ctx


def worker_init() -> None:
    """Pool initializer: workers ignore Ctrl-C (the parent stops them and keeps what is done)
    and exit by themselves if the parent dies (killed with SIGKILL, its pipes left open)."""
    _STARTUP["startup"] = time.process_time()
    _WORKER.append(os.getpid())
    no_huge_pages()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = os.getppid()

    def _watch() -> None:
        while True:
            time.sleep(1.0)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=_watch, name="parent-watch", daemon=True).start()


def _simulate(lander: Any, surface: Surface, draws: Any, arm: Arm,
              t_end: float, ext_specs: Any = (), timing: dict[str, float] | None = None) -> dict[str, np.ndarray]:
    from mars_lander_sim.core.conditions import ConditionsBatch
    from mars_lander_sim.core.criteria import observations
    from mars_lander_sim.core.simulate import simulate

    batch = ConditionsBatch(**{f: np.asarray(draws.values[f], dtype=float)
                               for f in CONDITION_FIELDS})
    exts: list[Any] = []
    if ext_specs:  # fresh term objects per batch: each carries its own state (rates, slosh)
        from mars_lander_sim.core.extensions.extfile import build_extensions
        exts = build_extensions(list(ext_specs), lander, len(batch))
    traj = simulate(lander, batch, surface, draws.site_xy, controller=make_controller(arm),
                    thrusters_on=arm.thrusters_on, t_end=t_end, extensions=exts, timing=timing)
    t0 = time.process_time()
    obs = observations(traj, surface, lander)
    if timing is not None:
        timing["observations"] = timing.get("observations", 0.0) + time.process_time() - t0
    return {
        **edge_columns({k: getattr(obs, k) for k in SI_NAMES}),
        "stable": np.asarray(obs.stable, dtype=bool),
        "failure": np.asarray(obs.failure, dtype=object).astype(str),
    }


def _simulate_isolating(lander: Any, surface: Surface, draws: Any, arm: Arm,
                        t_end: float, ext_specs: Any = (),
                        timing: dict[str, float] | None = None) -> dict[str, np.ndarray]:
    """Simulate a batch; if it diverges, re-run its samples one by one (identical numbers, the
    physics does not couple samples) and mark only the diverging ones `diverged`."""
    try:
        return _simulate(lander, surface, draws, arm, t_end, ext_specs, timing)
    except PhysicsError:
        if len(draws) == 1:
            n = 1
            out: dict[str, np.ndarray] = {f: np.full(n, np.nan) for f in OUTPUT_FIELDS}
            out["stable"] = np.zeros(n, dtype=bool)
            out["failure"] = np.array([DIVERGED])
            return out
    from mars_lander_sim.campaign.seeds import SampleDraws

    rows = [_simulate_isolating(lander, surface, SampleDraws(
        index=draws.index[j:j + 1], site_xy=draws.site_xy[j:j + 1],
        values={f: v[j:j + 1] for f, v in draws.values.items()}), arm, t_end, ext_specs, timing)
        for j in range(len(draws))]
    return {f: np.concatenate([r[f] for r in rows]) for f in rows[0]}


def _graph_outputs(spec: RunSpec, task: Task, draws: Any) -> dict[str, np.ndarray]:
    """Run each sample of a `ros` arm through the lockstep graph (mars_lander_sim.ros)."""
    import tempfile

    from mars_lander_sim.campaign.replay import TERRAIN_FILE, save_run_terrain
    from mars_lander_sim.ros.graph_campaign import run_graph_landing

    cfg, arm = spec.cfg, task.arm_spec
    if spec.out is not None:
        base = Path(spec.out)
    else:  # e.g. a Dask worker without the run directory
        base = Path(tempfile.mkdtemp(prefix="mars-campaign-graph-"))
    tfile = base / TERRAIN_FILE
    if not tfile.is_file():
        save_run_terrain(_context(spec)[1], base)
    rows = []
    for j, k in enumerate(draws.index):
        res = run_graph_landing(
            gnc=arm.target, conditions={f: float(draws.values[f][j]) for f in CONDITION_FIELDS},
            site_xy=(float(draws.site_xy[j, 0]), float(draws.site_xy[j, 1])),
            terrain_file=str(tfile), t_end=cfg.t_end_s, work_dir=base / "graph" / arm.name / f"{int(k):06d}",
            lander_config=cfg.lander_config, gnc_params=arm.params, gnc_timeout_s=cfg.gnc_timeout_s,
            timeout_policy=cfg.gnc_timeout_policy, wall_timeout_s=cfg.graph_timeout_s,
            extensions=cfg.extensions)
        rows.append(res)
    out: dict[str, np.ndarray] = edge_columns(
        {key: np.array([r[key] for r in rows], dtype=float)
         for key in SI_NAMES})
    out["stable"] = np.array([bool(r["stable"]) for r in rows])
    out["failure"] = np.array([str(r["failure"]) for r in rows])
    for f in ("gnc_missed", "gnc_rejected", "gnc_exit"):
        out[f] = np.array([int(r[f]) for r in rows], dtype=np.int64)
    out["gnc_status"] = np.array([str(r["gnc_status"]) for r in rows])
    return out


def run_task(spec: RunSpec, task: Task) -> dict[str, np.ndarray]:
    """Run one batch; returns the columns of `table.SCHEMA` as arrays of len(task.samples)."""
    return run_task_timed(spec, task)[0]


def run_task_timed(spec: RunSpec, task: Task) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """`run_task` and the CPU seconds of its parts in this process: 'setup', 'kernel',
    'control', 'trajectory' (core.simulate), 'observations', and, once per process, 'startup'
    (interpreter and imports before the first task), 'imports' (the simulation modules),
    'config' and 'terrain' (the context)."""
    timing: dict[str, float] = {}
    lander, surface, ext_specs = _context(spec)
    timing.update(_STARTUP)
    _STARTUP.clear()
    cfg, arm = spec.cfg, task.arm_spec
    draws = draw_samples(cfg, list(task.samples))
    n = len(draws)
    try:
        if arm.kind == "ros":
            outputs = _graph_outputs(spec, task, draws)
        else:
            outputs = _simulate_isolating(lander, surface, draws, arm, cfg.t_end_s, ext_specs, timing)
            outputs.update(gnc_missed=np.zeros(n, dtype=np.int64),
                           gnc_rejected=np.zeros(n, dtype=np.int64),
                           gnc_exit=np.zeros(n, dtype=np.int64), gnc_status=np.full(n, "ok"))
    except ConditionsError as err:
        raise CampaignError(f"batch {task.key}: {err}") from err
    except GncError as err:
        raise CampaignError(f"batch {task.key}: controller {arm.spec}: {err}") from err
    except (LanderError, KeyboardInterrupt):
        raise
    except Exception as err:  # noqa: BLE001 - a user's controller may raise anything
        if arm.kind != "python":
            raise
        raise CampaignError(f"batch {task.key}: controller {arm.spec} raised "
                            f"{type(err).__name__}: {err}") from err
    cols: dict[str, np.ndarray] = {
        "sample": draws.index,
        "arm": np.full(n, arm.name),
        "thrusters_on": np.full(n, arm.thrusters_on),
        "seed_entropy": np.full(n, cfg.seed, dtype=np.int64),
        "spawn_key": draws.index.copy(),
        "site_x_m": draws.site_xy[:, 0],
        "site_y_m": draws.site_xy[:, 1],
    }
    cols.update({f: draws.values[f] for f in CONDITION_FIELDS})
    cols.update(outputs)
    if _WORKER and _WORKER[-1] == os.getpid():
        timing[f"_rss_mb:{os.getpid()}"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return cols, timing


def terrain_heights(surface: Surface, cfg: CampaignConfig,
                    step_m: float = 0.1) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """Height grid (m) of the whole field at `step_m` for the shaded relief, and its extent
    (x0, x1, y0, y1) in m."""
    t = cfg.terrain
    x = np.arange(0.0, t.length_m + 1e-9, step_m)
    y = np.arange(0.0, t.width_m + 1e-9, step_m)
    xx, yy = np.meshgrid(x, y)
    return np.asarray(surface.height(xx, yy)), (0.0, t.length_m, 0.0, t.width_m)


def site_statistics(surface: Surface, xy: np.ndarray,
                    theta_x_deg: np.ndarray) -> dict[str, np.ndarray]:
    """Place of each site (N, 2) m, from the terrain package's site statistics: the equivalent
    slope under the four footpads (deg), the four-pad misfit (m) and the RMS roughness within
    2 m (m). The footpads' azimuths follow the body yaw, theta_X - 45 deg (the control frame
    is +45 deg from the body frame, Fig. 2)."""
    from mars_lander_terrain.sitestats import site_stats

    yaw = np.radians(np.asarray(theta_x_deg, dtype=float) - 45.0)
    st = site_stats(surface, xy, yaw=yaw)
    return {"slope_deg": np.degrees(st.slope), "misfit_m": np.asarray(st.misfit),
            "roughness_m": np.asarray(st.roughness),
            "local_slope_deg": np.degrees(st.local_slope)}
