"""The local worker processes of :class:`~.execution.LocalExecutor`: a worker that dies costs
only the job it was running.

A :class:`WorkerPool` has one process per worker, each with a pipe of its own. The parent gives
one job at a time to each idle worker and waits (:func:`multiprocessing.connection.wait`) on
the pipes and on the processes' sentinels. When a worker dies (killed, out of memory, a crash in
native code), the job it was running goes back to the front of the queue with one more attempt
counted, a fresh worker takes the dead one's place, and the other workers go on with their jobs
undisturbed: nothing else runs twice and nothing is lost. A job whose worker died
:data:`MAX_ATTEMPTS` times is reported (ParameterError ``limit max_job_attempts ...``), not
retried forever; so is a pool whose workers die as they start (the job handed to them counts).

The workers are forked, as the pool before this one was: a forked worker starts with this
process's imports and the engine code it has loaded (numba's compiled kernels among them), so
it starts in milliseconds and no job pays an import or a compile again; a job's function is
found by name in it (a function patched in this process before the fork is the patched one).
They are kept between batches (a tuning run pays for its workers once) until :meth:`close`.
Workers ignore SIGINT: on Ctrl-C this process gets the KeyboardInterrupt and ends them (SIGTERM,
then SIGKILL after :data:`STOP_TIMEOUT` s), so none is left behind. A job that raises is
raised here with its message (and the worker's traceback as its cause); the jobs still running
on the other workers are then stopped, their workers ended, not left to run into the next
batch. A worker whose parent went away sees its pipe close and exits.
"""

from __future__ import annotations

import atexit
import multiprocessing as mp
import signal
import time
import traceback
import weakref
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any, TypeVar

from ..errors import ParameterError, limit_exceeded

J = TypeVar("J")
R = TypeVar("R")

MAX_ATTEMPTS = 3  # times a job's worker may die while running it (limit max_job_attempts)
STOP_TIMEOUT = 5.0  # s the workers get to exit on SIGTERM before SIGKILL

__all__ = ["MAX_ATTEMPTS", "STOP_TIMEOUT", "WorkerPool"]

# The parent's ends of every live worker's pipe (of every pool): a forked worker closes the ones
# it inherits, so that each worker holds its own pipe only and sees it close when the parent
# goes away.
_PARENT_ENDS: dict[int, Connection] = {}


class RemoteTraceback(Exception):
    """The cause of an exception raised in a worker: the worker's traceback, as text."""

    def __init__(self, text: str):
        super().__init__(text)
        self.text = text

    def __str__(self) -> str:
        return f'\n"""\n{self.text}"""'


def _serve(conn: Connection) -> None:
    """A worker: receive ``(fn, job)``, send back ``(True, fn(job), "")`` or ``(False,
    exception, traceback)``, until ``None`` or the pipe closes."""
    for end in list(_PARENT_ENDS.values()):
        end.close()
    _PARENT_ENDS.clear()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        except BaseException as exc:  # the job could not be unpickled here
            reply: tuple[bool, Any, str] = (False, exc, traceback.format_exc())
        else:
            if msg is None:
                return
            try:
                reply = (True, msg[0](msg[1]), "")
            except BaseException as exc:
                reply = (False, exc, traceback.format_exc())
        try:
            try:
                conn.send(reply)
            except (EOFError, OSError):
                return
            except BaseException as exc:  # the result or exception cannot be pickled
                conn.send((False, exc, traceback.format_exc()))
        except (EOFError, OSError):
            return


@dataclass(eq=False)
class _Worker:
    proc: Any  # multiprocessing.Process
    conn: Connection  # the parent's end of its pipe
    job: int = -1  # the index of the job it runs; -1: idle


class WorkerPool:
    """Up to ``size`` forked worker processes, started as jobs need them (see the module
    text)."""

    def __init__(self, size: int):
        self.size = size
        self._ctx = mp.get_context("fork")
        self._workers: list[_Worker] = []
        _LIVE.add(self)

    def processes(self) -> list[int]:
        """The process ids of the live workers (for tests and diagnostics)."""
        return [int(w.proc.pid) for w in self._workers]

    def run(self, fn: Callable[[J], R], jobs: Sequence[J], done: Callable[[int, R], Any]
            ) -> None:
        """``done(i, fn(jobs[i]))`` for every job, in this process, as results arrive."""
        queue = deque(range(len(jobs)))  # job indices still to run, next first
        attempts = [0] * len(jobs)
        try:
            while queue or any(w.job >= 0 for w in self._workers):
                self._feed(fn, jobs, queue, attempts)
                busy = [w for w in self._workers if w.job >= 0]
                ready = set(wait([x for w in busy for x in (w.conn, w.proc.sentinel)]))
                arrived = [r for w in busy if w.conn in ready or w.proc.sentinel in ready
                           for r in self._collect(w, queue, attempts)]
                self._feed(fn, jobs, queue, attempts)  # busy again before done() runs
                for i, result in arrived:
                    done(i, result)
        except KeyboardInterrupt:  # Ctrl-C: end every worker now
            self._stop(self._workers)
            raise
        except BaseException:  # jobs still running are not left behind for the next batch
            self._stop([w for w in self._workers if w.job >= 0])
            raise

    def _feed(self, fn: Callable[[J], R], jobs: Sequence[J], queue: deque[int],
              attempts: list[int]) -> None:
        """One queued job to each idle worker (starting workers up to ``size``)."""
        while queue:
            w = next((w for w in self._workers if w.job < 0), None)
            if w is not None and not w.proc.is_alive():  # died while idle: not the job's doing
                self._stop([w])
                continue
            if w is None:
                if len(self._workers) >= self.size:
                    return
                w = self._start()
            i = queue.popleft()
            w.job = i
            try:
                w.conn.send((fn, jobs[i]))
            except (EOFError, OSError):  # it died since: as if while running the job
                self._lost(w, queue, attempts)
            except BaseException:  # the job cannot be pickled (nothing was sent)
                w.job = -1
                raise

    def _collect(self, w: _Worker, queue: deque[int], attempts: list[int]
                 ) -> list[tuple[int, Any]]:
        """The job's result from a worker whose pipe or sentinel is ready: ``[(i, result)]``,
        or ``[]`` when the worker died with it (the job queued again); a job's exception is
        raised."""
        i = w.job
        try:
            if not w.conn.poll():  # its sentinel only: it died without a word
                raise EOFError
            ok, value, text = w.conn.recv()
        except (EOFError, OSError):
            self._lost(w, queue, attempts)
            return []
        except BaseException:  # sent, but cannot be unpickled here
            w.job = -1
            raise
        w.job = -1
        if not ok:
            value.__cause__ = RemoteTraceback(text)
            raise value
        return [(i, value)]

    def _lost(self, w: _Worker, queue: deque[int], attempts: list[int]) -> None:
        """``w`` died running its job: the worker is removed, the job queued first again."""
        i = w.job
        self._stop([w])
        attempts[i] += 1
        if attempts[i] >= MAX_ATTEMPTS:
            raise ParameterError(limit_exceeded(
                "max_job_attempts", MAX_ATTEMPTS, f"job {i} was running each time a worker "
                "process died"))
        queue.appendleft(i)

    def _start(self) -> _Worker:
        here, there = self._ctx.Pipe()
        proc = self._ctx.Process(target=_serve, args=(there,), name="ncs-fsm-worker")
        _PARENT_ENDS[id(here)] = here  # the new worker closes it with the others
        try:
            proc.start()
        except BaseException:
            del _PARENT_ENDS[id(here)]
            here.close()
            raise
        finally:
            there.close()
        w = _Worker(proc, here)
        self._workers.append(w)
        return w

    def _stop(self, workers: list[_Worker]) -> None:
        """End ``workers`` (their running jobs are lost): SIGTERM, then SIGKILL after
        :data:`STOP_TIMEOUT` s; idle workers exit on their closed pipe."""
        workers = [w for w in workers if w in self._workers]
        for w in workers:
            self._workers.remove(w)
            _PARENT_ENDS.pop(id(w.conn), None)
            w.conn.close()
            if w.job >= 0:
                w.proc.terminate()
        deadline = time.monotonic() + STOP_TIMEOUT
        for w in workers:
            w.proc.join(max(0.0, deadline - time.monotonic()))
        for w in workers:
            if w.proc.is_alive():
                w.proc.kill()
                w.proc.join(STOP_TIMEOUT)

    def close(self) -> None:
        """Stop every worker (idle ones exit at once; a pool may be closed more than once)."""
        self._stop(self._workers)

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_LIVE: weakref.WeakSet[WorkerPool] = weakref.WeakSet()


@atexit.register
def _close_all() -> None:
    """Pools left open at exit are closed (before multiprocessing waits for its children)."""
    for pool in list(_LIVE):
        pool.close()
