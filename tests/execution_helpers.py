"""What the tests of the execution layer share (tests/test_execution*.py, test_sweep*.py): a cheap
simulation and tuning, the bit-for-bit comparison of two simulation results, and job functions
that kill their worker process (:class:`DiesOnce`) or the Dask scheduler (:class:`KillsProcess`)
in the middle of a run, a Dask cluster started as commands (:func:`dask_commands`), and an
executor whose jobs find no chart files (:class:`Elsewhere`)."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

import ncs_fsm.simulate_parts as parts
import ncs_fsm.sweep.run as sweep_run
import ncs_fsm.tune.objective as objective
from ncs_fsm.analysis.execution import Executor
from ncs_fsm.simulate import SimulationResult, load
from ncs_fsm.tune.objective import scenario_from

# 2 s of the paper loop on the batch engine: cheap, past the 1 s dead time; 3 kept runs
SIM = dict(runs=21, seed=4, horizon=2.0, engine="batch", keep=3)
SCENARIO = scenario_from(load(), {}, engine="batch", horizon=2.0)
TUNE = dict(optimizer="ga", pop_size=4, generations=2, runs=2, validation_runs=5, seed=5)
BOUNDS = ((0.0, 0.5), (0.0, 0.3))


def same_simulation(a: SimulationResult, b: SimulationResult) -> None:
    """Every array of two results equal, bit for bit (the envelopes too)."""
    assert a.seeds == b.seeds
    for k in a.per_run:
        np.testing.assert_array_equal(a.per_run[k], b.per_run[k], err_msg=k)
    np.testing.assert_array_equal(a.diverged, b.diverged)
    for k in a.signals:
        np.testing.assert_array_equal(a.signals[k], b.signals[k], err_msg=k)
    for name, env in a.envelopes.items():
        for f in ("mean", "std", "lo", "hi"):
            np.testing.assert_array_equal(getattr(env, f), getattr(b.envelopes[name], f),
                                          err_msg=f"{name}.{f}")
        assert env.runs == b.envelopes[name].runs
    for link, st in a.links.items():
        for f in ("sent", "dropped", "discarded", "received", "in_flight", "delay_counts"):
            np.testing.assert_array_equal(getattr(st, f), getattr(b.links[link], f))
    for link, tr in a.traces.items():
        np.testing.assert_array_equal(tr.seen, b.traces[link].seen)
    assert a.overflow == b.overflow
    assert a.stats().as_dict() | {"seconds": 0} == b.stats().as_dict() | {"seconds": 0}


# The job functions of the execution layer, as imported before any test patches them: a
# patched module attribute names a DiesOnce, which runs the real one from here.
REAL: dict[str, Callable[[Any], Any]] = {"run_part": parts.run_part,
                                         "run_chunk": sweep_run.run_chunk,
                                         "run_lanes": objective.run_lanes}


def any_job(job: Any) -> bool:
    return True


def later_part(job: Any) -> bool:
    """A part of simulate's runs other than the first."""
    return bool(job.first > 0)


@dataclass(frozen=True)
class AtPoint:
    """A sweep job of point ``n``."""

    n: int

    def __call__(self, job: Any) -> bool:
        return bool(job.point == self.n)


@dataclass(frozen=True)
class DiesOnce:
    """``REAL[name](job)``, except that the first job ``pick`` chooses while ``marker`` does
    not exist makes it and kills its own worker process (``os._exit``). Patched in for the job
    function (``monkeypatch.setattr(parts, "run_part", DiesOnce(...))``); it pickles by
    reference and carries the marker's path, so it works on forked workers and on fresh Dask
    worker processes alike (the marker is on the shared disk)."""

    name: str
    marker: str
    pick: Callable[[Any], bool] = any_job

    def __call__(self, job: Any) -> Any:
        if self.pick(job) and not os.path.exists(self.marker):
            with open(self.marker, "w"):
                pass
            os._exit(1)
        return REAL[self.name](job)


@dataclass(frozen=True)
class KillsProcess:
    """A job function that kills process ``pid`` (SIGKILL: e.g. the Dask scheduler), then
    waits ``seconds`` (so that no result comes back before the loss is seen) and runs
    ``REAL[name](job)``."""

    name: str
    pid: int
    seconds: float = 60.0

    def __call__(self, job: Any) -> Any:
        with contextlib.suppress(ProcessLookupError):  # another job did it
            os.kill(self.pid, signal.SIGKILL)
        time.sleep(self.seconds)
        return REAL[self.name](job)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextlib.contextmanager
def dask_commands(*worker_args: str) -> Iterator[tuple[str, list[subprocess.Popen[bytes]]]]:
    """``dask scheduler`` and ``dask worker ADDRESS *worker_args`` started as commands on
    loopback (the workers can import this folder's modules); the scheduler's address and the
    two processes. Both are ended after (SIGTERM, then SIGKILL after 20 s)."""
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    here = os.path.dirname(os.path.abspath(__file__))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [here, *filter(None, [os.environ.get("PYTHONPATH")])]))
    quiet: dict[str, Any] = dict(env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    sched = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host",
                              "127.0.0.1", "--port", str(port), "--no-dashboard"], **quiet)
    worker = None
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:  # the scheduler listens
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.2)
        worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", addr,
                                   "--no-dashboard", "--host", "127.0.0.1", *worker_args],
                                  **quiet)
        yield addr, [sched, worker]
    finally:
        for p in (worker, sched):
            if p is not None:
                p.terminate()
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()


def paper_copy(tmp_path: Any) -> str:
    """A copy of the shipped charts under ``tmp_path``; its paper loop diagram's path."""
    import shutil

    shutil.copytree(os.path.join(os.path.dirname(__file__), "..", "charts"),
                    tmp_path / "charts")
    return str(tmp_path / "charts" / "paper_loop.yaml")


def drop_everything(diagram: str) -> None:
    """Edit the copy's packet-drop chart to drop every packet (a text no process built)."""
    path = os.path.join(os.path.dirname(diagram), "packet_drop.yaml")
    with open(path, encoding="utf-8") as f:
        text = f.read()
    assert "accept = rand() >= p" in text
    with open(path, "w", encoding="utf-8") as f:
        f.write(text.replace("accept = rand() >= p", "accept = rand() >= 1.0"))


class Elsewhere(Executor):
    """Runs each job, pickled and unpickled, after the folder ``gone`` is deleted (a worker
    with no copy of the chart files)."""

    workers = 2

    def __init__(self, gone: str):
        self.gone = gone

    def run(self, fn: Any, jobs: Any, done: Any) -> None:
        import pickle
        import shutil

        shutil.rmtree(self.gone, ignore_errors=True)
        for i, job in enumerate(jobs):
            done(i, fn(pickle.loads(pickle.dumps(job))))
