"""Both cores for one diagnosis: the chunks of a re-simulation batch split over two processes.

Every batch of the diagnosis (simchannels.run_terms) is one touchdown re-simulated for many
parameter rows; its samples are independent (the kernel integrates each alone, the terms are
row-wise), and it is already stepped in chunks. With ``workers() > 1`` the chunks (or, for a
batch without terms, its two halves) are split into two shares of about equal cost (samples
times the intervals each chunk steps); one share is stepped in a worker process while this
process steps the other, and the trajectories are put back in the batch's order. The worker
runs the same code on the same inputs, so the trajectories are those of the serial run to the
last bit (test_diagnose_speed.py); a chunk that starts from the nominal's state (prefix.py)
makes the worker simulate that nominal itself, once per touchdown (cheaper than sending its
50 MB of snapshots).

The pool is for a diagnosis that runs alone on the machine (``mars-lander diagnose``), not for
the benchmark or a corpus run, which already fill the cores: off by default; on with
``MARS_LANDER_DIAGNOSE_WORKERS=2`` or :func:`set_workers`. The worker is started with
``spawn`` (never ``fork``: a process that has loaded rclpy must not fork), once per process,
and warmed (imports and kernel load) at once so that its start overlaps the first stages.
As with any spawned process, a script that diagnoses with the pool on must keep its top level
under ``if __name__ == "__main__":`` (the worker imports the main module; the console script
and ``python -c`` need nothing); a worker that cannot start leaves the process serial.
A chunk the worker cannot take (a term class that does not pickle, a worker that died) is
stepped here instead: same result, serially. CPU time: :func:`worker_cpu_s` is the CPU the
worker processes have used so far (s); add it to this process's ``time.process_time``.
"""
from __future__ import annotations

import atexit
import os
import time
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable

#: environment variable: number of processes for one diagnosis (1: serial, the default)
ENV = "MARS_LANDER_DIAGNOSE_WORKERS"

_SET: list[int] = []  # set_workers' value, overriding the environment
_POOL: list[ProcessPoolExecutor] = []
_WARM: list[Future[Any]] = []
_CPU: dict[int, float] = {}  # worker pid -> its process_time at its last report, s
_BROKEN: list[bool] = []  # a worker died (or could not start): serial for the rest of the process


def workers() -> int:
    """Processes one diagnosis may use: :func:`set_workers`' value, else ``$MARS_LANDER_DIAGNOSE_WORKERS``
    (default 1); at most 2 are used (this process and one worker)."""
    if _SET:
        return _SET[0]
    try:
        return max(1, int(os.environ.get(ENV, "1")))
    except ValueError:
        return 1


def set_workers(n: int | None) -> None:
    """Use ``n`` processes (None: back to the environment's setting)."""
    _SET[:] = [] if n is None else [max(1, int(n))]


def worker_cpu_s() -> float:
    """CPU seconds used by the worker processes so far (as they last reported), s."""
    if _WARM and _WARM[0].done() and _WARM[0].exception() is None:
        _note(_WARM[0].result())
    return float(sum(_CPU.values()))


def ready() -> bool:
    """Start the worker and wait until it is warm (imports and kernel loaded); False when serial."""
    if pool() is None or not _WARM:
        return False
    try:
        _note(_WARM[0].result())
    except BrokenProcessPool:
        _BROKEN.append(True)
        shutdown()
        return False
    return True


def _note(report: tuple[int, float]) -> None:
    pid, cpu = report
    _CPU[pid] = max(_CPU.get(pid, 0.0), cpu)


def _init_worker() -> None:
    """One BLAS thread in the worker, as in Diagnoser.fit (threadpoolctl); no pool of its own."""
    from threadpoolctl import threadpool_limits

    set_workers(1)
    threadpool_limits(limits=1, user_api="blas")


def _warm(fn: Callable[[], Any] | None) -> tuple[int, float]:
    """Run the warm-up ``fn`` (imports, kernel load) in the worker; (pid, CPU s so far)."""
    if fn is not None:
        fn()
    return os.getpid(), time.process_time()


def _task(fn: Callable[..., Any], jobs: list[tuple[Any, ...]]) -> tuple[list[Any], tuple[int, float]]:
    """``fn(*job)`` for every job, in the worker (``fn`` travels by reference: a module-level function)."""
    return [fn(*job) for job in jobs], (os.getpid(), time.process_time())


def pool(warm: Callable[[], Any] | None = None) -> ProcessPoolExecutor | None:
    """The worker pool (one spawned process), started on first use and warmed there by ``warm``
    (a module-level function); None when serial."""
    if workers() < 2 or _BROKEN:
        return None
    if not _POOL:
        import multiprocessing as mp

        ex = ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("spawn"), initializer=_init_worker)
        _POOL.append(ex)
        _WARM[:] = [ex.submit(_warm, warm)]
        atexit.register(shutdown)
    return _POOL[0]


def shutdown() -> None:
    """Stop the worker (it is started again on the next parallel batch)."""
    worker_cpu_s()
    for ex in _POOL:
        ex.shutdown(wait=True, cancel_futures=True)
    _POOL.clear()
    _WARM.clear()


def split(costs: list[float]) -> tuple[list[int], list[int]]:
    """Indices of jobs for (this process, the worker): largest first to the lighter share."""
    mine: list[int] = []
    theirs: list[int] = []
    a = b = 0.0
    for i in sorted(range(len(costs)), key=lambda i: (-costs[i], i)):
        if a <= b:
            mine.append(i)
            a += costs[i]
        else:
            theirs.append(i)
            b += costs[i]
    return sorted(mine), sorted(theirs)


def run_jobs(jobs: list[tuple[Any, ...]], costs: list[float], local: Callable[..., Any]) -> list[Any]:
    """Results of ``local(*job)`` for every job (``local``: a module-level function), a share of
    them computed by the worker (:func:`split`); serially when there is no pool or a single job."""
    ex = pool()
    if ex is None or len(jobs) < 2:
        return [local(*job) for job in jobs]
    mine, theirs = split(costs)
    out: list[Any] = [None] * len(jobs)
    fut: Future[Any] | None
    try:
        fut = ex.submit(_task, local, [jobs[i] for i in theirs])
    except Exception:  # noqa: BLE001  (a broken pool: everything here, serial from now on)
        _BROKEN.append(True)
        shutdown()
        fut = None
    for i in mine:
        out[i] = local(*jobs[i])
    done = False
    if fut is not None:
        try:
            res, report = fut.result()
            _note(report)
            for i, r in zip(theirs, res):
                out[i] = r
            done = True
        except BrokenProcessPool:  # a dead worker: these here, and serial from now on
            _BROKEN.append(True)
            shutdown()
        except Exception:  # noqa: BLE001  (an unpicklable term, an error there: redone here, raised here)
            pass
    if not done:
        for i in theirs:
            out[i] = local(*jobs[i])
    return out
