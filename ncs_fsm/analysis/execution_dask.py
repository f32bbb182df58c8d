"""The Dask backend of the execution layer (optional: ``pip install 'ncs_fsm[dask]'``).

``scheduler="tcp://HOST:PORT"`` sends the jobs to an existing Dask cluster (started with
``dask scheduler`` and ``dask worker tcp://HOST:PORT``); ``workers=N`` starts a local cluster of
N single-threaded worker processes on loopback, kept until the executor is closed. Results are
handed to ``done(index, result)`` by job index, as with local processes, so they are the same
bits. A worker that dies costs only its jobs: the scheduler runs them again elsewhere (Dask's
own rescheduling); a job whose worker died :data:`~.execution.MAX_ATTEMPTS` times is reported
as the limit ``max_job_attempts`` (for a local cluster; an existing scheduler applies its own
``distributed.scheduler.allowed-failures``).

Reaching a scheduler is bounded by :data:`CONNECT_TIMEOUT` seconds (the limit
``connect_timeout``; ``$NCS_FSM_CONNECT_TIMEOUT`` changes it, 0.5 to 600 s): an address where no
scheduler answers is one ParameterError after that time, not a hang, and so is a scheduler that
has no worker within that time once reached. A refused ``tcp://`` address, or a host that
does not resolve, is reported at once: one plain TCP connect is tried before Dask's client,
which would retry until the connect timeout. On start, every worker imports the simulation
modules once (the cost counts as the cluster's start-up, not as a job's) and reports its ncs_fsm
version and the digest of its sources (:func:`ncs_fsm.sweep.cache.code_digest`): a worker that
cannot import ncs_fsm or runs another version is one ParameterError naming it, and so are the
workers whose sources differ from this process's (the version stays the same over edits). A
scheduler lost during a run is one
ParameterError too (``Dask scheduler ...: connection lost during the run (...)``), once the
client has given up reconnecting (after the connect timeout); Dask's own log line of it is
left out.
"""

from __future__ import annotations

import asyncio
import logging
import math
import os
import socket
import uuid
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from ..errors import ParameterError, limit_exceeded
from .execution import _ADDRESS, MAX_ATTEMPTS, Executor, check_backend

J = TypeVar("J")
R = TypeVar("R")

CONNECT_TIMEOUT = 10.0  # s to reach a scheduler (limit connect_timeout)

# The local cluster's Dask settings (docs/studies.md gives the same for `dask worker`).
# - Dask's nannies start workers with MALLOC_TRIM_THRESHOLD_=65536, which also turns off glibc's
#   adaptive mmap threshold: every large numpy array is then mmap'ed and faulted in afresh, and
#   a worker spent 3.5x the system time of a forked one on the same jobs (0.55 against 0.15 s
#   of CPU for 6 sweep points); unset, as in a local process.
# - The defaults sample every worker's stacks every 10 ms and poll memory, the system and the
#   event loop several times a second: an idle 2-worker cluster burnt 0.16 CPU-s per second
#   (0.02 with these), which a 2-core machine pays out of the jobs. Worker deaths are still seen
#   at once (the nanny watches its process).
LOCAL_CLUSTER_CONFIG: dict[str, Any] = {
    "distributed.scheduler.allowed-failures": MAX_ATTEMPTS - 1,
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    "distributed.worker.profile.enabled": False,
    "distributed.admin.system-monitor.gil.enabled": False,
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.tick.interval": "500ms",
}

__all__ = ["CONNECT_TIMEOUT", "LOCAL_CLUSTER_CONFIG", "DaskExecutor", "available",
           "connect_timeout",
           "run_jobs_dask"]


def available() -> bool:
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


def connect_timeout() -> float:
    """:data:`CONNECT_TIMEOUT`, or ``$NCS_FSM_CONNECT_TIMEOUT`` seconds within 0.5 .. 600
    (ParameterError naming the variable for anything else)."""
    text = os.environ.get("NCS_FSM_CONNECT_TIMEOUT")
    if text is None:
        return CONNECT_TIMEOUT
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not 0.5 <= v <= 600.0:  # also NaN
        raise ParameterError(f"NCS_FSM_CONNECT_TIMEOUT={text!r}: expected seconds from 0.5 to "
                             "600 (limit connect_timeout)")
    return v


PROBE_TIMEOUT = 1.0  # s for the plain TCP connect before Dask's (at most connect_timeout)


def _probe(scheduler: str, timeout: float) -> None:
    """One plain TCP connect to a ``tcp://HOST:PORT`` scheduler before Dask's client tries: a
    refused connection or a host that does not resolve is one ParameterError at once, not after
    the whole connect timeout (Dask's client retries a refused connect until then). Anything
    else (no answer within :data:`PROBE_TIMEOUT`, an unreachable network) and other schemes
    (``tls://``) are left to Dask."""
    m = _ADDRESS.fullmatch(scheduler)
    if m is None or m.group(1) != "tcp":
        return
    host, port = m.group(2).strip("[]"), int(m.group(3))
    try:
        with socket.create_connection((host, port), timeout=min(PROBE_TIMEOUT, timeout)):
            return
    except ConnectionRefusedError:
        why = f"connection refused by {m.group(2)}:{port}; is `dask scheduler` running there?"
    except socket.gaierror as exc:
        why = f"host {host!r} not found ({exc.strerror or exc})"
    except OSError:
        return
    raise ParameterError(f"--scheduler {scheduler}: no Dask scheduler answered: {why}")


def _preload() -> tuple[str, str]:
    """Run on every worker at start: the imports a job needs, done once; the worker's version
    of ncs_fsm and the digest of its source code (compared with this one's:
    :func:`_check_workers`)."""
    import ncs_fsm
    import ncs_fsm.simulate  # noqa: F401
    import ncs_fsm.tune.objective  # noqa: F401
    from ncs_fsm.sweep.cache import code_digest

    return str(ncs_fsm.__version__), code_digest()


def _check_workers(where: str, got: dict[str, Any]) -> None:
    """One ParameterError naming the first worker that could not import ncs_fsm or runs
    another version of it than this process, else every worker whose ncs_fsm sources differ
    from this process's (same version, edited code): their jobs could not give the same bits."""
    import ncs_fsm
    from ncs_fsm.sweep import cache

    digests: dict[str, str] = {}
    for addr, v in sorted(got.items()):
        if isinstance(v, BaseException):
            raise ParameterError(f"{where}: Dask worker {addr} cannot run ncs_fsm jobs: "
                                 f"{type(v).__name__}: {_first_line(v)}")
        version, digests[addr] = (v, "?") if isinstance(v, str) else v  # str: older code
        if version != ncs_fsm.__version__:
            raise ParameterError(f"{where}: Dask worker {addr} runs ncs_fsm {version}, this "
                                 f"process {ncs_fsm.__version__}; install the same version on "
                                 "every worker")
    mine = cache.code_digest()
    other = [addr for addr, d in digests.items() if d != mine]
    if other:
        raise ParameterError(
            f"{where}: {len(other)} of {len(got)} Dask workers run other ncs_fsm code than this "
            f"process (same version {ncs_fsm.__version__}, source digest "
            f"{digests[other[0]][:12]} against {mine[:12]}): {', '.join(other)}; install the "
            "same ncs_fsm (the same sources) on every worker")


class DaskExecutor(Executor):
    """Jobs on a Dask cluster: an existing one (``scheduler``) or a local one of ``workers``
    processes started here. The cluster (or the connection) is kept until :meth:`close`."""

    def __init__(self, scheduler: str | None = None, workers: int | None = None):
        if (scheduler is None) == (workers is None):
            raise ParameterError("give a scheduler address or a number of local Dask workers")
        check_backend(1, scheduler, workers)
        import dask
        from distributed import Client, LocalCluster

        self._cluster: Any = None
        self._scheduler = scheduler or "of the local cluster"
        timeout = connect_timeout()
        if scheduler is not None:
            _probe(scheduler, timeout)
            try:
                with dask.config.set({"distributed.comm.timeouts.connect": f"{timeout}s"}):
                    self._client: Any = Client(scheduler, timeout=timeout,
                                               set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise ParameterError(
                    f"--scheduler {scheduler}: no Dask scheduler answered within {timeout:g} s "
                    f"(limit connect_timeout): {_first_line(exc)}") from None
        else:
            assert workers is not None
            with dask.config.set(LOCAL_CLUSTER_CONFIG):
                self._cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                             processes=True, host="127.0.0.1",
                                             dashboard_address=None,
                                             silence_logs=logging.CRITICAL)
            try:
                self._client = Client(self._cluster, set_as_default=False)
            except BaseException:
                self.close()  # the cluster just started is not left running
                raise
        self._quiet = _LostScheduler()  # until close(): the client may log the loss late
        logging.getLogger("distributed.client").addFilter(self._quiet)
        try:
            if scheduler is not None:
                self._wait_for_a_worker(scheduler, timeout)
            _check_workers(f"--scheduler {scheduler}" if scheduler is not None else
                           "local Dask cluster", self._client.run(_preload, on_error="return"))
        except BaseException:
            self.close()
            raise
        info = self._client.scheduler_info()
        self.workers = max(1, sum(int(w.get("nthreads", 1))
                                  for w in info.get("workers", {}).values()))

    def _wait_for_a_worker(self, scheduler: str, timeout: float) -> None:
        """A scheduler with no worker would take jobs and never run them: wait for one at
        most ``timeout`` s (the limit connect_timeout), then one line."""
        try:
            self._client.wait_for_workers(1, timeout=timeout)
        except (OSError, TimeoutError):
            raise ParameterError(
                f"--scheduler {scheduler}: no Dask worker joined the scheduler within "
                f"{timeout:g} s (limit connect_timeout); start some with `dask worker "
                f"{scheduler}`") from None

    def on_every_worker(self, fn: Callable[[], R]) -> dict[str, R]:
        """``fn()`` run once on every worker (by worker address), e.g. to time a warm-up."""
        return dict(self._client.run(fn))

    @property
    def address(self) -> str:
        """The scheduler's address (of the local cluster too), for ``scheduler=``."""
        return str(self._client.scheduler.address)

    def run(self, fn: Callable[[J], R], jobs: Sequence[J], done: Callable[[int, R], Any]
            ) -> None:
        from concurrent.futures import CancelledError

        from distributed import as_completed
        from distributed.comm import CommClosedError
        from distributed.scheduler import KilledWorker

        tag = uuid.uuid4().hex
        futures = [self._client.submit(fn, job, key=f"ncs-job-{tag}-{i}", pure=False)
                   for i, job in enumerate(jobs)]
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for f in as_completed(futures, loop=self._client.loop):
                try:
                    result = f.result()
                except KilledWorker:
                    raise ParameterError(limit_exceeded(
                        "max_job_attempts", MAX_ATTEMPTS, f"job {index[f.key]} was running "
                        "each time a Dask worker died")) from None
                done(index[f.key], result)
                f.release()
        except (CommClosedError, CancelledError) as exc:  # the scheduler went away
            self._client.cancel(futures)
            raise ParameterError(f"Dask scheduler {self._scheduler}: connection lost during "
                                 f"the run ({type(exc).__name__}: {_first_line(exc)})") from None
        except BaseException:
            self._client.cancel(futures)
            raise

    def close(self) -> None:
        client, self._client = getattr(self, "_client", None), None
        cluster, self._cluster = getattr(self, "_cluster", None), None
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
        quiet = getattr(self, "_quiet", None)
        if quiet is not None:
            logging.getLogger("distributed.client").removeFilter(quiet)


class _LostScheduler(logging.Filter):
    """Drops the client's log records of a lost scheduler connection (it could not reconnect,
    or its reconnecting was cancelled by close()): run() reports the loss as one
    ParameterError, and they would print a traceback besides."""

    def filter(self, record: logging.LogRecord) -> bool:
        if str(record.msg).startswith("Failed to reconnect to scheduler"):
            return False
        exc = record.exc_info[1] if record.exc_info else None
        return not isinstance(exc, (OSError, asyncio.CancelledError))  # CommClosedError too


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def run_jobs_dask(fn: Callable[[J], R], jobs: Sequence[J], done: Callable[[int, R], Any], *,
                  scheduler: str | None = None, workers: int | None = None) -> None:
    """One batch of jobs on a Dask executor opened (and closed) for it."""
    if not available():
        raise ParameterError("Dask is not installed: pip install 'ncs_fsm[dask]' (or "
                             "'distributed')")
    with DaskExecutor(scheduler=scheduler, workers=workers) as ex:
        ex.run(fn, jobs, done)
