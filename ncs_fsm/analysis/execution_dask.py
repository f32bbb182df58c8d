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
has no worker within that time once reached. So is an address where something else takes the
connection and says nothing, or something that is not Dask's (the client's whole start is
bounded, handshake included, :class:`_ClientLoop`; within connect_timeout + :data:`START_GRACE`).
A refused ``tcp://`` address, or a host that
does not resolve, is reported at once: one plain TCP connect is tried before Dask's client,
which would retry until the connect timeout. On start, every worker imports the simulation
modules once (the cost counts as the cluster's start-up, not as a job's) and reports its ncs_fsm
version and the digest of its sources (:func:`ncs_fsm.sweep.cache.code_digest`): workers that
cannot import ncs_fsm, run another version or other sources (the version stays the same over
edits) are one ParameterError saying how many and naming up to three; a worker that joins later
is checked by every job it runs (:func:`_checked_job`), if it can load the job at all (an older
ncs_fsm cannot: it dies on the job and the run waits, a known gap). A scheduler lost during a
run is one ParameterError too (``Dask scheduler ...: connection lost during the run (...)``):
at once when the connection drops while jobs are out (the client cancels them), else once the
client has given up reconnecting (after the connect timeout); Dask's own log line of it is left
out.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import os
import socket
import time
import uuid
from collections.abc import Callable, Iterable, Sequence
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
    """One ParameterError (one line) if a worker cannot run this process's jobs bit for bit:
    workers that could not import ncs_fsm, else workers that run another version of it, else
    workers whose ncs_fsm sources differ from this process's (same version, edited code). It
    says how many of the workers and names up to :data:`NAMED_WORKERS` of them."""
    import ncs_fsm
    from ncs_fsm.sweep import cache

    failed = {a: v for a, v in sorted(got.items()) if isinstance(v, BaseException)}
    if failed:
        first = next(iter(failed.values()))
        raise ParameterError(f"{where}: {_of(failed, got)} cannot run ncs_fsm jobs "
                             f"({type(first).__name__}: {_first_line(first)}): "
                             f"{_named(failed)}")
    reports = {a: (v, "?") if isinstance(v, str) else v  # str: older code, no digest
               for a, v in sorted(got.items())}
    other = {a: v for a, (v, _) in reports.items() if v != ncs_fsm.__version__}
    if other:
        raise ParameterError(f"{where}: {_of(other, got)} run ncs_fsm "
                             f"{_either(other.values())}, this process "
                             f"{ncs_fsm.__version__}: {_named(other)}; install the same "
                             "version on every worker")
    mine = cache.code_digest()
    edited = {a: d for a, (_, d) in reports.items() if d != mine}
    if edited:
        raise ParameterError(
            f"{where}: {_of(edited, got)} run other ncs_fsm code than this process (same "
            f"version {ncs_fsm.__version__}, source digest "
            f"{_either(d[:12] for d in edited.values())} against {mine[:12]}): "
            f"{_named(edited)}; install the same ncs_fsm (the same sources) on every worker")


NAMED_WORKERS = 3  # workers named in one line of _check_workers (then "and N more")


class _OtherCode(Exception):
    """A job's worker runs other ncs_fsm code than was checked at the start: its address, its
    version and its source digest."""


def _checked_job(expected: tuple[str, str], fn: Callable[[J], R], job: J) -> R:
    """``fn(job)`` on a worker, if the worker runs the ncs_fsm ``expected`` (version, source
    digest: this process's, as every worker at the start was checked to run). A worker that
    joined the cluster later was never checked; it could give other bits, so it runs no job:
    :class:`_OtherCode` instead. The check costs a cached digest per job."""
    got = _preload()
    if got != expected:
        from distributed import get_worker

        raise _OtherCode(get_worker().address, *got)
    return fn(job)


def _of(some: dict[str, Any], every: dict[str, Any]) -> str:
    return f"{len(some)} of {len(every)} Dask workers"


def _either(values: Iterable[str]) -> str:
    """The distinct ``values`` (the workers' versions or digests), first seen first, up to
    :data:`NAMED_WORKERS` of them: ``a``, ``a or b``, ``a, b or c``, ``a, b, c or 2 more``."""
    distinct = list(dict.fromkeys(values))
    shown, more = distinct[:NAMED_WORKERS], len(distinct) - NAMED_WORKERS
    if more > 0:
        return f"{', '.join(shown)} or {more} more"
    return " or ".join([", ".join(shown[:-1]), shown[-1]] if len(shown) > 1 else shown)


def _named(workers: dict[str, Any]) -> str:
    names = ", ".join(list(workers)[:NAMED_WORKERS])
    more = len(workers) - NAMED_WORKERS
    return names + (f" and {more} more" if more > 0 else "")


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
        self._where = f"--scheduler {scheduler}" if scheduler is not None else \
            "local Dask cluster"
        self._code = _preload()  # what every worker must run (checked at start and per job)
        timeout = connect_timeout()
        self._loop: _ClientLoop | None = None
        if scheduler is not None:
            start = time.monotonic()
            _probe(scheduler, timeout)
            self._loop = _ClientLoop()
            try:
                with dask.config.set({"distributed.comm.timeouts.connect": f"{timeout}s"}):
                    self._client: Any = self._loop.start_client(
                        scheduler, max(timeout - (time.monotonic() - start), PROBE_TIMEOUT / 2))
            except BaseException as exc:
                # waited for within what is left of the grace: connect_timeout + START_GRACE
                # in all (a loop that did not answer within it is left to its daemon thread)
                left = start + timeout + START_GRACE - time.monotonic()
                self._loop.stop(min(CLOSE_TIMEOUT, max(0.0, left)))
                if isinstance(exc, KeyboardInterrupt | SystemExit):
                    raise
                raise ParameterError(f"--scheduler {scheduler}: no Dask scheduler answered "
                                     f"within {timeout:g} s (limit connect_timeout): "
                                     f"{_why_not_started(exc)}") from None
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
            _check_workers(self._where, self._client.run(_preload, on_error="return"))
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
        futures = [self._client.submit(_checked_job, self._code, fn, job,
                                       key=f"ncs-job-{tag}-{i}", pure=False)
                   for i, job in enumerate(jobs)]
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for f in as_completed(futures, loop=self._client.loop):
                try:
                    result = f.result()
                except _OtherCode as exc:
                    addr, version, digest = exc.args
                    raise ParameterError(
                        f"{self._where}: Dask worker {addr} joined after the start with other "
                        f"ncs_fsm code ({version}, source digest {digest[:12]}) than this "
                        f"process ({self._code[0]}, {self._code[1][:12]}); install the same "
                        "ncs_fsm on every worker") from None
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
        loop, self._loop = getattr(self, "_loop", None), None
        try:
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()
        finally:
            if loop is not None:
                loop.stop()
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


START_GRACE = 2.0  # s past connect_timeout for giving up a client's start, its thread's end too
CLOSE_TIMEOUT = 1.0  # s for closing a client whose start failed


class _ClientLoop:
    """An asyncio event loop in a daemon thread of its own, for one client of a
    ``--scheduler``: the client is started asynchronously on it, bounded as a whole, and then
    used from other threads, where Dask's client calls block as a synchronous client's do
    (its ``asynchronous`` holds only on its loop's thread).

    Why: ``Client(address, timeout=...)`` bounds the TCP connect only, not the handshake that
    follows (distributed 2026.11 ``comm.core.connect`` awaits the peer's reply with no
    timeout): a peer that takes the connection and says nothing (any server of another kind)
    kept it waiting for ever. ``asyncio.wait_for`` around the whole start cancels that wait
    (the connection is closed), and the thread ends with :meth:`stop`: nothing is left
    running (but a loop held past the grace by a blocking call, left to end in its daemon
    thread). The start of a local cluster's client is not affected (no such peer)."""

    def __init__(self) -> None:
        import threading

        ready = threading.Event()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._done: asyncio.Event | None = None

        async def main() -> None:
            self._loop, self._done = asyncio.get_running_loop(), asyncio.Event()
            ready.set()
            await self._done.wait()

        self._thread = threading.Thread(target=asyncio.run, args=(main(),), daemon=True,
                                        name="ncs-fsm dask client loop")
        self._thread.start()
        ready.wait()

    def start_client(self, scheduler: str, timeout: float) -> Any:
        """A started client of ``scheduler`` within ``timeout`` s (+ :data:`START_GRACE`), or
        the error that stopped it (TimeoutError when it took longer), the client closed."""
        from concurrent.futures import TimeoutError as Late

        from distributed import Client

        async def start() -> Any:
            client = Client(scheduler, asynchronous=True, timeout=timeout,
                            set_as_default=False)
            try:
                return await asyncio.wait_for(client, timeout)
            except BaseException:
                with contextlib.suppress(Exception, asyncio.CancelledError):
                    await asyncio.wait_for(client.close(), CLOSE_TIMEOUT)
                raise

        assert self._loop is not None
        started = asyncio.run_coroutine_threadsafe(start(), self._loop)
        try:
            return started.result(timeout + START_GRACE)
        except Late:
            started.cancel()
            raise TimeoutError from None

    def stop(self, wait: float = CLOSE_TIMEOUT) -> None:
        """Ends the loop (its tasks cancelled) and its thread, waiting at most ``wait`` s for it
        (the thread is a daemon: it cannot keep the process alive)."""
        if self._loop is not None and self._done is not None and not self._loop.is_closed():
            with contextlib.suppress(RuntimeError):  # closed meanwhile
                self._loop.call_soon_threadsafe(self._done.set)
        self._thread.join(wait)


def _why_not_started(exc: BaseException) -> str:
    """Why a client's start failed, for the connect_timeout line."""
    if isinstance(exc, TimeoutError) and not str(exc):  # start_client's own deadline
        return ("the address took the connection but no Dask scheduler's reply came (is "
                "another kind of server listening there?)")
    if isinstance(exc, OSError):  # Dask's own: refused, reset, timed out connecting
        return _first_line(exc)
    return (f"what answered does not speak Dask's protocol ({type(exc).__name__}: "
            f"{_first_line(exc)[:120]})")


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
