"""The campaign runner (Fig. 13): plan the missing batches, run them, write parts, consolidate.

Executors: in-process (workers = 1), local worker processes with the spawn start method
(concurrent.futures.ProcessPoolExecutor), or a Dask distributed cluster (`scheduler`). Each
finished batch is written at once as a part file (atomic rename), so a killed run loses only
the batches in flight and the same command resumes where it stopped. Ctrl-C stops the workers
and keeps every finished batch.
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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa

from mars_lander_sim.campaign.config import CampaignConfig, code_fingerprint, config_hash
from mars_lander_sim.campaign.engine import (RunSpec, Task, build_terrain, load_lander, run_task,
                                             worker_init)
from mars_lander_sim.campaign.replay import save_run_terrain
from mars_lander_sim.campaign.table import (clean_temporaries, consolidate, done_samples,
                                            to_table, write_manifest, write_part)
from mars_lander_sim.common.errors import CampaignError

RUN_LOG = "runs.jsonl"
#: Seconds to wait for a Dask scheduler before giving up with one line.
DASK_CONNECT_TIMEOUT_S = 20.0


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


def arms_of(cfg: CampaignConfig) -> tuple[bool, ...]:
    """Thrusters arms to run: (on, off) for the paired twin of Section 6.3, else (on,)."""
    return (True, False) if cfg.paired else (True,)


def plan_tasks(cfg: CampaignConfig, done: dict[bool, set[int]]) -> list[Task]:
    """Batches of the samples not yet done, `batch_size` each, the arms interleaved so that an
    interrupted run holds both arms of the same samples."""
    per_arm: dict[bool, list[Task]] = {}
    for on in arms_of(cfg):
        missing = [k for k in range(cfg.samples) if k not in done[on]]
        per_arm[on] = [Task(on, tuple(missing[i:i + cfg.batch_size]))
                       for i in range(0, len(missing), cfg.batch_size)]
    tasks: list[Task] = []
    for i in range(max(len(v) for v in per_arm.values())):
        tasks.extend(v[i] for v in per_arm.values() if i < len(v))
    return tasks


def prepare(cfg: CampaignConfig, out: Path) -> tuple[RunSpec, dict[bool, set[int]]]:
    """Hash the config with the lander's, write or check the manifest, clean temporaries."""
    lander = load_lander(cfg)
    lander_dump = lander.model_dump(mode="json") if hasattr(lander, "model_dump") else {}
    code = code_fingerprint()
    h = config_hash(cfg, lander_dump, code)
    write_manifest(out, h, {"campaign": cfg.model_dump(mode="json"), "lander": lander_dump,
                            "code": code})
    clean_temporaries(out)
    save_run_terrain(build_terrain(cfg), out)
    return RunSpec(cfg=cfg, cfg_hash=h), done_samples(out)


def _run_inline(spec: RunSpec, tasks: list[Task]) -> Iterator[dict[str, Any]]:
    for task in tasks:
        yield run_task(spec, task)


def _run_pool(spec: RunSpec, tasks: list[Task], workers: int) -> Iterator[dict[str, Any]]:
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=worker_init)
    pending: set[Future[dict[str, Any]]] = set()
    queue = list(reversed(tasks))
    depth = 2 * workers  # keep every worker busy without pickling the whole plan up front
    try:
        while queue or pending:
            while queue and len(pending) < depth:
                pending.add(pool.submit(run_task, spec, queue.pop()))
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                yield fut.result()
    except BaseException:
        # Stop now: batches in flight are lost (they are recomputed on resume), finished ones
        # are already on disk. terminate() because shutdown() would wait for running batches.
        for proc in list(getattr(pool, "_processes", {}).values()):
            proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _run_dask(spec: RunSpec, tasks: list[Task], address: str) -> Iterator[dict[str, Any]]:
    try:
        from distributed import Client, as_completed
    except ImportError as err:
        raise CampaignError("--scheduler needs dask[distributed] installed") from err
    try:
        client = Client(address, timeout=DASK_CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError) as err:
        raise CampaignError(f"cannot reach the Dask scheduler at {address}: {err}") from err
    futures = [client.submit(run_task, spec, t, key=f"mars-campaign-{spec.cfg_hash}-{t.key}",
                             pure=False) for t in tasks]
    try:
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        client.cancel(futures)
        client.close()


def run_campaign(cfg: CampaignConfig, out: str | os.PathLike[str], scheduler: str | None = None,
                 progress: bool = True,
                 on_part: Callable[[Path], None] | None = None) -> RunSummary:
    """Run (or resume) a campaign into `out`; returns the summary with the consolidated table
    (None if interrupted). Ctrl-C returns an interrupted summary instead of raising."""
    from tqdm import tqdm

    outp = Path(out)
    spec, done = prepare(cfg, outp)
    arms = arms_of(cfg)
    total = cfg.samples * len(arms)
    reused = sum(len([k for k in done[on] if k < cfg.samples]) for on in arms)
    tasks = plan_tasks(cfg, done)
    if scheduler:
        stream = _run_dask(spec, tasks, scheduler)
    elif cfg.workers == 1:
        stream = _run_inline(spec, tasks)
    else:
        stream = _run_pool(spec, tasks, min(cfg.workers, max(len(tasks), 1)))
    t0 = time.perf_counter()
    computed, interrupted = 0, False
    old_term = None
    if threading.current_thread() is threading.main_thread():
        # SIGTERM (a batch system's stop) stops as cleanly as Ctrl-C.
        old_term = signal.signal(signal.SIGTERM, _raise_interrupt)
    bar = tqdm(total=total, initial=reused, unit="landing", disable=not progress,
               desc="campaign", dynamic_ncols=True, file=sys.stderr, smoothing=0.1)
    try:
        for cols in stream:
            path = write_part(outp, to_table(cols))
            computed += len(cols["sample"])
            bar.update(len(cols["sample"]))
            if on_part is not None:
                on_part(path)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
        close = getattr(stream, "close", None)
        if close is not None:
            close()
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
    wall = time.perf_counter() - t0
    _log_run(outp, cfg, scheduler, computed, reused, wall, interrupted)
    if interrupted:
        return RunSummary(outp, computed, reused, total, wall, True, None)
    table = consolidate(outp, cfg.samples, arms)
    return RunSummary(outp, computed, reused, total, wall, False, table)


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def _log_run(out: Path, cfg: CampaignConfig, scheduler: str | None, computed: int,
             reused: int, wall: float, interrupted: bool) -> None:
    rec = {"utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "samples": cfg.samples,
           "paired": cfg.paired, "workers": cfg.workers, "batch_size": cfg.batch_size,
           "scheduler": scheduler, "computed": computed, "reused": reused,
           "wall_s": round(wall, 3), "interrupted": interrupted}
    with open(out / RUN_LOG, "a") as fh:
        fh.write(json.dumps(rec) + "\n")
