"""The execution layer of simulate, sweep and tune: independent jobs, results by job index.

A job is a picklable value and ``fn`` a module-level function of it. An :class:`Executor` runs
them in this process (``workers=1``), on ``workers`` forked worker processes, or on Dask
(:mod:`.execution_dask`: ``scheduler="tcp://HOST:PORT"`` or a local cluster of
``dask_workers`` processes), and hands each result to ``done(index, result)`` as it arrives, in
any order. Callers key their results by job index, so what they compute does not depend on the
backend, the number of workers, the order of completion or how the work was cut into jobs (every
realisation draws from its own counter-based streams).

An executor keeps its workers between calls of :meth:`Executor.run` (a tuning run calls it once
per generation): open one with :func:`open_executor` and close it (it is a context manager), or
call :func:`run_jobs`, which opens one for a single batch of jobs.

A local worker process that dies (killed, out of memory, a crash in native code) costs only the
job it was running: that job runs again on a fresh worker, the other workers' jobs go on
undisturbed, and the results already handed to ``done`` are kept (:mod:`.execution_pool`); a
job whose worker died :data:`MAX_ATTEMPTS` times is reported (ParameterError ``limit
max_job_attempts ...``), not retried forever. On Dask the scheduler runs a dead worker's jobs
again (:mod:`.execution_dask`).

Workers build what a job needs once: :func:`worker_memo` keeps a few built values (diagrams) per
process and thread, keyed by content, so a job carries a small description (the diagram spec)
and not a built diagram, and the next job with the same description reuses it.
"""

from __future__ import annotations

import hashlib
import pickle
import re
import threading
from collections import OrderedDict
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from ..errors import ParameterError, limit_exceeded
from .execution_pool import MAX_ATTEMPTS, WorkerPool

J = TypeVar("J")
R = TypeVar("R")
T = TypeVar("T")

MAX_WORKERS = 256  # worker processes of one executor (local or a local Dask cluster)
MEMO_SIZE = 8  # built values kept per worker process and thread

_ADDRESS = re.compile(r"(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):([0-9]{1,5})")

__all__ = ["MAX_ATTEMPTS", "MAX_WORKERS", "Executor", "LocalExecutor", "check_backend",
           "content_digest", "open_executor", "run_jobs", "worker_memo"]


def check_backend(workers: int = 1, scheduler: str | None = None,
                  dask_workers: int | None = None, executor: object = None) -> None:
    """The backend options checked before any work (ParameterError named as the options):
    one backend (an open ``executor`` is one too), a well-formed address, counts within
    :data:`MAX_WORKERS`, Dask installed."""
    given = [o for o, v in (("executor", executor is not None), ("--workers", workers != 1),
                            ("--dask-workers", dask_workers is not None),
                            ("--scheduler", scheduler is not None)) if v]
    if len(given) > 1:
        raise ParameterError(f"{' and '.join(given)} exclude each other; give one")
    for name, n in (("--workers", workers), ("--dask-workers", dask_workers)):
        if n is None:
            continue
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ParameterError(f"{name} must be a whole number >= 1, got {n!r}")
        if n > MAX_WORKERS:
            raise ParameterError(f"{name}: " + limit_exceeded("max_workers", MAX_WORKERS,
                                                              f"{n} workers"))
    if scheduler is not None:
        m = _ADDRESS.fullmatch(scheduler) if isinstance(scheduler, str) else None
        if m is None or not 1 <= int(m.group(3)) <= 65535:
            raise ParameterError(f"--scheduler {scheduler!r}: expected tcp://HOST:PORT, e.g. "
                                 "tcp://127.0.0.1:8786")
    if scheduler is not None or dask_workers is not None:
        from .execution_dask import available, connect_timeout

        if not available():
            raise ParameterError(f"{given[0]}: Dask is not installed (pip install "
                                 "'ncs_fsm[dask]')")
        if scheduler is not None:
            connect_timeout()  # a bad $NCS_FSM_CONNECT_TIMEOUT before any work


class Executor:
    """Runs batches of jobs on a fixed set of workers (see the module text)."""

    workers = 1  # jobs run at the same time

    def run(self, fn: Callable[[J], R], jobs: Sequence[J], done: Callable[[int, R], Any]
            ) -> None:
        """Run ``fn(job)`` for every job, calling ``done(i, result)`` once per job (in this
        process). An exception of a job is raised here, the pending jobs cancelled."""
        raise NotImplementedError

    def runs_here(self, jobs: int) -> bool:
        """Whether a batch of ``jobs`` jobs would run in this process (then a caller may as
        well run them itself, with its own progress and objects)."""
        return False

    def close(self) -> None:
        """Stop the workers (an executor may be closed more than once)."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class LocalExecutor(Executor):
    """This process (``workers=1``) or a :class:`~.execution_pool.WorkerPool` of forked worker
    processes, started at the first batch of more than one job and kept until :meth:`close`
    (a worker that died is replaced, the others kept)."""

    def __init__(self, workers: int = 1):
        check_backend(workers)
        self.workers = workers
        self._pool: WorkerPool | None = None

    def runs_here(self, jobs: int) -> bool:
        return self.workers == 1 or jobs <= 1

    def run(self, fn: Callable[[J], R], jobs: Sequence[J], done: Callable[[int, R], Any]
            ) -> None:
        if self.runs_here(len(jobs)):
            for i, job in enumerate(jobs):
                done(i, fn(job))
            return
        if self._pool is None:
            self._pool = WorkerPool(self.workers)
        self._pool.run(fn, jobs, done)

    def close(self) -> None:
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.close()


def open_executor(workers: int = 1, scheduler: str | None = None,
                  dask_workers: int | None = None) -> Executor:
    """An executor of the backend named (checked by :func:`check_backend`); close it after."""
    check_backend(workers, scheduler, dask_workers)
    if scheduler is not None or dask_workers is not None:
        from .execution_dask import DaskExecutor

        return DaskExecutor(scheduler=scheduler, workers=dask_workers)
    return LocalExecutor(workers)


def run_jobs(fn: Callable[[J], R], jobs: Sequence[J], done: Callable[[int, R], Any], *,
             workers: int = 1, scheduler: str | None = None,
             dask_workers: int | None = None, executor: Executor | None = None) -> None:
    """Run one batch of jobs on ``executor``, or on an executor opened (and closed) for it."""
    check_backend(workers, scheduler, dask_workers, executor)
    if executor is not None:
        executor.run(fn, jobs, done)
        return
    if not jobs:
        return
    with open_executor(workers, scheduler, dask_workers) as ex:
        ex.run(fn, jobs, done)


# ------------------------------------------------------------------------ per-worker memo

_MEMO = threading.local()


def content_digest(*parts: Any) -> str:
    """A key for :func:`worker_memo`: the digest of the pickled ``parts``."""
    return hashlib.sha256(pickle.dumps(parts, protocol=4)).hexdigest()


def worker_memo(key: str, make: Callable[[], T]) -> T:
    """``make()``, or the value it returned for ``key`` in this process and thread (the last
    :data:`MEMO_SIZE` keys are kept). A value kept here must not keep state between jobs."""
    memo: OrderedDict[str, Any] | None = getattr(_MEMO, "values", None)
    if memo is None:
        memo = _MEMO.values = OrderedDict()
    if key in memo:
        memo.move_to_end(key)
        return memo[key]
    value = make()
    memo[key] = value
    while len(memo) > MEMO_SIZE:
        memo.popitem(last=False)
    return value
