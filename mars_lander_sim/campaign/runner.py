"""The campaign runner (Fig. 13): plan the missing batches of every arm, run them, write parts,
consolidate.

Executors: in-process (workers = 1), local worker processes (concurrent.futures.ProcessPoolExecutor)
forked from a warm forkserver (`start_workers`; the spawn start method where there is no
forkserver, or with MARS_LANDER_START_METHOD=spawn), or a Dask distributed cluster (`scheduler`). Each
finished batch is written at once as a part file (sha256 in the manifest, atomic rename), so a
killed run loses only the batches in flight and the same command resumes where it stopped.
Ctrl-C stops the workers and keeps every finished batch. A worker process that dies (SIGKILL,
out of memory) breaks the pool: the batches it held are run again in a new pool, at most
`MAX_RETRIES` times each, then the run stops with one line (`WorkersLost`), keeping what is
done. Every invocation appends one line to DIR/runs.jsonl, also when interrupted or failed.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from mars_lander_sim.campaign.config import CampaignConfig, code_fingerprint, config_hash
from mars_lander_sim.campaign.controllers import Arm, resolve_arms
from mars_lander_sim.campaign.engine import (WARM_TERRAIN_ENV, RunSpec, Task, build_terrain, load_lander,
                                             run_task, run_task_timed, terrain_key, worker_init)
from mars_lander_sim.campaign.replay import save_run_terrain
from mars_lander_sim.campaign.table import (RESULTS, clean_temporaries, consolidate, done_samples,
                                            to_table, write_manifest, write_part)
from mars_lander_sim.common.errors import CampaignError

RUN_LOG = "runs.jsonl"
#: Seconds to wait for a Dask scheduler before giving up with one line.
DASK_CONNECT_TIMEOUT_S = 20.0
#: How many times a batch is run again after its worker process died, before the run stops.
MAX_RETRIES = 2
#: thread-count variables of the BLAS libraries numpy may use, set to 1 for the workers
BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
#: environment variable: 'spawn' starts the local workers as fresh interpreters (the default
#: is a warm forkserver where the platform has one, `start_workers`)
START_METHOD_ENV = "MARS_LANDER_START_METHOD"


class WorkersLost(CampaignError):
    """A batch lost its worker process more than MAX_RETRIES times (finished batches kept)."""


@dataclass(frozen=True)
class RunSummary:
    """What one invocation did: samples computed now, already done before, wall time (s)."""

    out: Path
    computed: int
    reused: int
    total: int
    wall_s: float
    interrupted: bool
    table: pa.Table | None
    arms: tuple[str, ...] = ()
    restarts: int = 0
    #: CPU seconds by part, summed over the workers' batches (engine.run_task_timed: setup,
    #: kernel, control, trajectory, observations, startup, imports, config, terrain) and this process
    #: (prepare_* before the batches, parquet_parts, parquet_consolidate); docs/performance.md
    times: dict[str, float] = field(default_factory=dict)
    #: CPU seconds of processes that are not children of this one (the forkserver and the
    #: workers forked from it): getrusage(RUSAGE_CHILDREN) misses them; 0 with spawn
    detached_cpu_s: float = 0.0
    #: the forkserver's own CPU seconds in this run (its warm-up: imports, compiled functions,
    #: the field), part of detached_cpu_s
    forkserver_cpu_s: float = 0.0
    #: largest peak resident set of a local worker, MB (the workers' own getrusage)
    worker_max_rss_mb: float = 0.0


@dataclass
class _Stats:
    restarts: int = 0
    lost: list[str] = field(default_factory=list)


def arms_of(cfg: CampaignConfig) -> tuple[str, ...]:
    """Names of the arms to run (CampaignConfig.arm_list, resolved)."""
    return tuple(a.name for a in resolve_arms(cfg))


#: the smallest batch of the shrinking tail (`batch_sizes`), as a fraction of batch_size
TAIL_FRACTION = 0.2


def batch_sizes(n: int, size: int, workers: int) -> list[int]:
    """Sizes of the batches of n samples of one arm: `size` each; with several workers the last
    ones shrink (each at most the arm's remaining samples / workers, down to TAIL_FRACTION of
    `size`; not for a `size` under 10), so that the workers finish together instead of one of
    them running a whole last batch alone (the numbers of a sample do not depend on its batch).
    Every extra batch costs its per-period overhead again (the controller's is ~45 ms per
    batch): halving the remainder adds ~3 batches per arm (docs/performance.md)."""
    out: list[int] = []
    low = max(1, int(size * TAIL_FRACTION))
    shrink = workers > 1 and low >= 2  # batches of a few samples: nothing to gain
    rem = n
    while rem > 0:
        k = max(low, -(-rem // workers)) if shrink else size
        k = min(k, size, rem)
        if 0 < rem - k < low and rem <= size:  # no remnant smaller than the tail's batches
            k = rem
        out.append(k)
        rem -= k
    return out


def plan_tasks(cfg: CampaignConfig, arms: list[Arm], done: dict[str, set[int]],
               workers: int = 1) -> list[Task]:
    """Batches of the samples not yet done, `batch_size` each (one landing per task for a ROS
    arm: a graph lands one at a time, and resumes by the landing) and a shrinking tail with
    several local workers (`batch_sizes`), the arms interleaved so that an interrupted run
    holds every arm of the same samples."""
    per_arm: list[list[Task]] = []
    for arm in arms:
        have = done.get(arm.name, set())
        missing = [k for k in range(cfg.samples) if k not in have]
        sizes = [1] * len(missing) if arm.kind == "ros" else batch_sizes(len(missing), cfg.batch_size, workers)
        bounds = np.concatenate([[0], np.cumsum(sizes, dtype=np.int64)]).tolist()
        per_arm.append([Task(arm, tuple(missing[a:b])) for a, b in zip(bounds[:-1], bounds[1:])])
    tasks: list[Task] = []
    for i in range(max((len(v) for v in per_arm), default=0)):
        tasks.extend(v[i] for v in per_arm if i < len(v))
    return tasks


def check_writable(out: Path) -> None:
    """One-line CampaignError unless `out` is (or can be made) a writable directory."""
    if out.exists() and not out.is_dir():
        raise CampaignError(f"--out {out} is a file, not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write-probe-{os.getpid()}.tmp"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as err:
        raise CampaignError(f"cannot write to --out {out}: {err.strerror or err}") from err


def prepare(cfg: CampaignConfig, out: Path,
            times: dict[str, float] | None = None) -> tuple[RunSpec, list[Arm], dict[str, set[int]]]:
    """Resolve the arms, hash the config with the lander's, write or check the manifest, clean
    temporaries, save the terrain (`times`: CPU seconds of prepare_config, prepare_terrain,
    prepare_files added to it)."""
    tm = times if times is not None else {}
    t0 = time.process_time()
    arms = resolve_arms(cfg)
    lander = load_lander(cfg)
    lander_dump = lander.model_dump(mode="json") if hasattr(lander, "model_dump") else {}
    code = code_fingerprint()
    h = config_hash(cfg, lander_dump, code)
    check_writable(out)
    write_manifest(out, h, {"campaign": cfg.model_dump(mode="json"), "lander": lander_dump,
                            "code": code}, {a.name: a.fingerprint for a in arms})
    clean_temporaries(out)
    t1 = time.process_time()
    surface = build_terrain(cfg)
    t2 = time.process_time()
    save_run_terrain(surface, out)
    done = done_samples(out)
    t3 = time.process_time()
    for key, dt in (("prepare_config", t1 - t0), ("prepare_terrain", t2 - t1), ("prepare_files", t3 - t2)):
        tm[key] = tm.get(key, 0.0) + dt
    return RunSpec(cfg=cfg, cfg_hash=h, out=str(out)), arms, done


def _run_inline(spec: RunSpec, tasks: list[Task]) -> Iterator[tuple[dict[str, Any], dict[str, float]]]:
    for task in tasks:
        yield run_task_timed(spec, task)


def _terminate(pool: ProcessPoolExecutor) -> None:
    for proc in list(getattr(pool, "_processes", {}).values()):
        proc.terminate()
    pool.shutdown(wait=False, cancel_futures=True)


def start_method() -> str:
    """'forkserver' where the platform has it (unless $MARS_LANDER_START_METHOD says 'spawn'),
    else 'spawn'."""
    want = os.environ.get(START_METHOD_ENV, "")
    if want == "spawn" or "forkserver" not in multiprocessing.get_all_start_methods():
        return "spawn"
    return "forkserver"


def _forkserver_pid() -> int | None:
    """pid of this process's multiprocessing forkserver, None if none is running."""
    import multiprocessing.forkserver

    fs = getattr(multiprocessing.forkserver, "_forkserver", None)
    pid = getattr(fs, "_forkserver_pid", None)
    return int(pid) if pid else None


def _proc_cpu(pid: int | None) -> tuple[float, float]:
    """(own, reaped children's) CPU seconds of process pid from /proc (0, 0 if unreadable)."""
    if pid is None:
        return 0.0, 0.0
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return 0.0, 0.0
    tick = float(os.sysconf("SC_CLK_TCK"))
    # after the ')' of the name: state is field 3 of stat(5), so utime (14) is index 11 here
    own = (int(fields[11]) + int(fields[12])) / tick
    return own, (int(fields[13]) + int(fields[14])) / tick


def forkserver_running() -> bool:
    """True when this process's multiprocessing forkserver is up (a campaign started it)."""
    return start_method() == "forkserver" and _forkserver_pid() is not None


def forkserver_cpu() -> float:
    """CPU seconds so far of this process's forkserver and of the processes it forked and
    reaped (0 without one): neither is in this process's getrusage(RUSAGE_CHILDREN)."""
    own, kids = _proc_cpu(_forkserver_pid()) if forkserver_running() else (0.0, 0.0)
    return own + kids


@dataclass
class _Workers:
    """How the local workers are started: the multiprocessing context, and for a forkserver
    its pid and CPU seconds (own, reaped workers') when this run began using it."""

    ctx: Any
    method: str
    fs_pid: int | None = None
    fs_cpu0: tuple[float, float] = (0.0, 0.0)

    def detached_cpu(self) -> tuple[float, float]:
        """CPU seconds since the start of this run of the forkserver itself (its warm-up) and of
        the workers it forked and reaped (neither is a child of this process, so getrusage's
        RUSAGE_CHILDREN does not hold them); (0, 0) with spawn."""
        if self.method != "forkserver":
            return 0.0, 0.0
        own, kids = _proc_cpu(self.fs_pid)
        return max(own - self.fs_cpu0[0], 0.0), max(kids - self.fs_cpu0[1], 0.0)


def start_workers(cfg: CampaignConfig) -> _Workers:
    """Get the local workers' start ready before the run's preparation: one BLAS thread per
    worker (a user's own setting is kept) and, with the forkserver, the server started now so
    that it warms up (mars_lander_sim.campaign.forkwarm: imports, compiled functions, the
    campaign field) while this process prepares the run directory; every worker forked from
    it then starts warm, and exits without interpreter teardown."""
    for var in BLAS_THREAD_VARS:  # read by numpy at import in the server / spawned workers
        os.environ.setdefault(var, "1")
    method = start_method()
    ctx = multiprocessing.get_context(method)
    if method != "forkserver":
        return _Workers(ctx, method)
    from multiprocessing import forkserver

    started = _forkserver_pid() is not None
    if not started:
        ctx.set_forkserver_preload(["mars_lander_sim.campaign.forkwarm"])
        os.environ[WARM_TERRAIN_ENV] = terrain_key(cfg)
        try:
            forkserver.ensure_running()
        finally:
            os.environ.pop(WARM_TERRAIN_ENV, None)
    pid = _forkserver_pid()
    return _Workers(ctx, method, pid, _proc_cpu(pid) if started else (0.0, 0.0))


def _run_pool(spec: RunSpec, tasks: list[Task], workers: int, stats: _Stats,
              start: _Workers) -> Iterator[tuple[dict[str, Any], dict[str, float]]]:
    ctx = start.ctx
    queue = list(reversed(tasks))
    attempts: dict[str, int] = {}
    depth = 2 * workers  # keep every worker busy without pickling the whole plan up front
    while queue:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=worker_init)
        pending: dict[Future[tuple[dict[str, Any], dict[str, float]]], Task] = {}
        lost: list[Task] = []
        try:
            while (queue or pending) and not lost:
                while queue and len(pending) < depth:
                    task = queue.pop()
                    try:
                        pending[pool.submit(run_task_timed, spec, task)] = task
                    except BrokenProcessPool:
                        lost.append(task)
                        break
                if not pending:
                    break
                finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in finished:
                    task = pending.pop(fut)
                    try:
                        result = fut.result()
                    except BrokenProcessPool:
                        lost.append(task)
                        continue
                    yield result
        except BaseException:
            # Stop now: batches in flight are lost (they are recomputed on resume), finished
            # ones are already on disk. terminate(): shutdown() would wait for running batches.
            _terminate(pool)
            raise
        if not lost:
            pool.shutdown(wait=True)
            continue
        # a worker died: every batch the pool held is lost with it; run them again
        lost += list(pending.values())
        _terminate(pool)
        stats.restarts += 1
        for task in lost:
            attempts[task.key] = attempts.get(task.key, 0) + 1
            if attempts[task.key] > MAX_RETRIES:
                raise WorkersLost(f"batch {task.key} lost its worker process {attempts[task.key]} "
                                  f"times (killed, or out of memory?); the finished batches are "
                                  f"kept in {spec.out}: run the same command again to resume")
        stats.lost += [t.key for t in lost]
        print(f"campaign: a worker process died; running {len(lost)} lost batch(es) again "
              f"({', '.join(t.key for t in lost[:4])}{', ...' if len(lost) > 4 else ''})",
              file=sys.stderr)
        queue.extend(reversed(lost))


def dask_client(address: str) -> Any:
    """A distributed.Client on the scheduler at address, or CampaignError in one line."""
    try:
        from distributed import Client
    except ImportError as err:
        raise CampaignError("--scheduler needs dask[distributed] installed") from err
    try:
        return Client(address, timeout=DASK_CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError) as err:
        raise CampaignError(f"cannot reach the Dask scheduler at {address}: {err}") from err


def dask_results(address: str, fn: Any, jobs: list[tuple[str, tuple[Any, ...]]]) -> Iterator[Any]:
    """fn(*args) of every (key, args) job on the Dask scheduler at address, in the order they
    finish; the rest are cancelled when the caller stops early (CampaignError if unreachable)."""
    from distributed import as_completed

    client = dask_client(address)
    futures = [client.submit(fn, *args, key=key, pure=False) for key, args in jobs]
    try:
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        client.cancel(futures)
        client.close()


def _run_dask(spec: RunSpec, tasks: list[Task], address: str) -> Iterator[tuple[dict[str, Any], dict[str, float]]]:
    dspec = RunSpec(cfg=spec.cfg, cfg_hash=spec.cfg_hash, out=None)  # workers: no shared disk
    yield from dask_results(address, run_task_timed,
                            [(f"mars-campaign-{spec.cfg_hash}-{t.key}", (dspec, t)) for t in tasks])


def run_campaign(cfg: CampaignConfig, out: str | os.PathLike[str], scheduler: str | None = None,
                 progress: bool = True,
                 on_part: Callable[[Path], None] | None = None) -> RunSummary:
    """Run (or resume) a campaign into `out`; returns the summary with the consolidated table
    (None if interrupted). Ctrl-C returns an interrupted summary instead of raising."""
    from tqdm import tqdm

    outp = Path(out)
    times: dict[str, float] = {}
    local_pool = not scheduler and cfg.workers > 1
    # start (and warm) the workers' forkserver first: it works while this process prepares
    start = start_workers(cfg) if local_pool and not (outp / RESULTS).is_file() else None
    spec, arms, done = prepare(cfg, outp, times)
    names = tuple(a.name for a in arms)
    total = cfg.samples * len(arms)
    reused = sum(len([k for k in done.get(a, set()) if k < cfg.samples]) for a in names)
    tasks = plan_tasks(cfg, arms, done, cfg.workers if local_pool else 1)
    stats = _Stats()
    if scheduler:
        stream = _run_dask(spec, tasks, scheduler)
    elif cfg.workers == 1:
        stream = _run_inline(spec, tasks)
    else:
        start = start or start_workers(cfg)
        stream = _run_pool(spec, tasks, min(cfg.workers, max(len(tasks), 1)), stats, start)
    t0 = time.perf_counter()
    readings: dict[str, float] = {}
    computed, interrupted, status = 0, False, "failed"
    old_term = None
    if threading.current_thread() is threading.main_thread():
        # SIGTERM (a batch system's stop) stops as cleanly as Ctrl-C.
        old_term = signal.signal(signal.SIGTERM, _raise_interrupt)
    bar = tqdm(total=total, initial=reused, unit="landing", disable=not progress,
               desc="campaign", dynamic_ncols=True, file=sys.stderr, smoothing=0.1)
    try:
        try:
            for cols, task_times in stream:
                for key, dt in task_times.items():
                    if key.startswith("_"):  # a worker's running reading (engine.PROCESS_KEYS)
                        readings[key] = max(readings.get(key, 0.0), dt)
                    else:
                        times[key] = times.get(key, 0.0) + dt
                tp = time.process_time()
                path = write_part(outp, to_table(cols))
                times["parquet_parts"] = times.get("parquet_parts", 0.0) + time.process_time() - tp
                computed += len(cols["sample"])
                bar.update(len(cols["sample"]))
                if on_part is not None:
                    on_part(path)
            status = "complete"
        except KeyboardInterrupt:
            interrupted, status = True, "interrupted"
        except Exception as err:
            status = f"failed: {type(err).__name__}: {err}"
            raise
        finally:
            bar.close()
            close = getattr(stream, "close", None)
            if close is not None:
                close()
            if old_term is not None:
                signal.signal(signal.SIGTERM, old_term)
        wall = time.perf_counter() - t0
        extra = _process_figures(readings, start)
        if interrupted:
            return RunSummary(outp, computed, reused, total, wall, True, None, names, stats.restarts, times,
                              **extra)
        try:
            tp = time.process_time()
            table = consolidate(outp, cfg.samples, names)
            times["parquet_consolidate"] = time.process_time() - tp
        except Exception as err:
            status = f"failed: {type(err).__name__}: {err}"
            raise
        return RunSummary(outp, computed, reused, total, wall, False, table, names, stats.restarts, times,
                          **extra)
    finally:
        _log_run(outp, cfg, scheduler, names, computed, reused, time.perf_counter() - t0,
                 interrupted, status, stats)


def _process_figures(readings: dict[str, float], start: _Workers | None) -> dict[str, float]:
    """RunSummary's detached_cpu_s and worker_max_rss_mb from the workers' readings and the
    forkserver (whose warm-up also enters `times` as 'forkserver')."""
    rss = max((v for k, v in readings.items() if k.startswith("_rss_mb:")), default=0.0)
    if start is None:
        return {"detached_cpu_s": 0.0, "worker_max_rss_mb": rss}
    own, kids = start.detached_cpu()
    return {"detached_cpu_s": own + kids, "worker_max_rss_mb": rss, "forkserver_cpu_s": own}


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def _log_run(out: Path, cfg: CampaignConfig, scheduler: str | None, arms: tuple[str, ...],
             computed: int, reused: int, wall: float, interrupted: bool, status: str,
             stats: _Stats) -> None:
    rec = {"utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "samples": cfg.samples,
           "arms": list(arms), "paired": cfg.paired, "workers": cfg.workers,
           "batch_size": cfg.batch_size, "scheduler": scheduler, "computed": computed,
           "reused": reused, "wall_s": round(wall, 3), "interrupted": interrupted,
           "status": status[:300], "worker_restarts": stats.restarts, "lost_batches": stats.lost}
    try:
        with open(out / RUN_LOG, "a") as fh:
            fh.write(json.dumps(rec) + "\n")
    except OSError:
        pass  # the run directory itself is not writable: the error already says so


def rerun_sample(out: str | os.PathLike[str], k: int, arm_name: str) -> dict[str, Any]:
    """Run sample k of arm `arm_name` of a finished campaign again, alone, as the campaign ran
    it (in-process, or through the graph for a ros arm). Returns {'recorded': row, 'rerun':
    row, 'notes': [...]} (notes: what changed since, e.g. the physics code)."""
    from mars_lander_sim.campaign.config import CampaignConfig
    from mars_lander_sim.campaign.controllers import resolve_arm
    from mars_lander_sim.campaign.config import ArmConfig
    from mars_lander_sim.campaign.replay import sample_landing
    from mars_lander_sim.campaign.table import read_manifest

    outp = Path(out)
    recorded = sample_landing(outp, k, arm=arm_name)["recorded"]
    man = read_manifest(outp)
    cfg = CampaignConfig.model_validate(man["config"]["campaign"])
    fp = (man.get("arms") or {}).get(arm_name)
    if fp is None or "spec" not in fp:
        raise CampaignError(f"{outp}: the manifest does not describe arm {arm_name!r}")
    graph = {"gnc_timeout_s": cfg.gnc_timeout_s, "timeout_policy": cfg.gnc_timeout_policy}
    arm = resolve_arm(ArmConfig(**fp["spec"]), graph)
    notes = []
    if arm.fingerprint["hash"] != fp["hash"]:
        notes.append(f"the controller of arm {arm_name} changed since the campaign ran")
    if code_fingerprint() != man["config"].get("code"):
        notes.append("the physics code changed since the campaign ran")
    spec = RunSpec(cfg=cfg, cfg_hash=man["config_hash"], out=str(outp / "rerun"))
    (outp / "rerun").mkdir(exist_ok=True)
    cols = run_task(spec, Task(arm, (int(k),)))
    row = {c: (v[0].item() if hasattr(v[0], "item") else v[0]) for c, v in cols.items()}
    return {"recorded": recorded, "rerun": row, "notes": notes}
