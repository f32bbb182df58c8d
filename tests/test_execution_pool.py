"""The local worker pool (ncs_fsm/analysis/execution_pool.py, issue #16): a worker that dies
costs only the job it was running; the other workers' jobs run once, undisturbed; a job that
kills its worker every time is the named limit; workers are kept between batches; a job's
exception is raised with its message; Ctrl-C leaves no worker behind, ending a busy one at once;
a lost job runs again before the queued ones; a worker gets its next job before ``done`` of its
last result runs; workers ignore SIGINT (the command's process handles Ctrl-C).

The jobs are pure Python (no simulation): each notes the process that ran it in a file of its
own, one line a run (and its number in ``order``, one line a run of any job), so a test counts
the runs of every job, sees which process ran it and in which order the jobs ran.
"""

from __future__ import annotations

import os
import pickle
import signal
import time
from pathlib import Path

import pytest

from ncs_fsm.analysis.execution import LocalExecutor
from ncs_fsm.analysis.execution_pool import (
    MAX_ATTEMPTS,
    STOP_TIMEOUT,
    RemoteTraceback,
    WorkerPool,
)
from ncs_fsm.errors import ParameterError

WAIT = 60.0  # s a job waits for another's sign before it fails the test (never, when it works)


def _value(i: int) -> int:
    return 1000 + i * i


def _runs(d: str, i: int) -> list[int]:
    """The process ids that ran job ``i`` so far, in order."""
    p = Path(d) / f"{i}.runs"
    return [int(x) for x in p.read_text().split()] if p.exists() else []


def _wait_for(path: Path, wait: float = WAIT) -> None:
    deadline = time.monotonic() + wait
    while not path.exists():
        if time.monotonic() > deadline:
            raise AssertionError(f"{path.name} never appeared")
        time.sleep(0.005)


def _job(job: tuple[str, int, str]) -> int:
    """Job ``(dir, i, kind)``: notes its run, then by ``kind``: ``block`` waits until
    ``released`` exists; ``die-once`` waits until job 0 runs, then kills its worker on its first
    attempt and, on the next, creates ``released``; ``die-N`` kills its worker on its first N
    attempts; anything else returns at once."""
    d, i, kind = job
    before = len(_runs(d, i))
    with open(Path(d) / f"{i}.runs", "a") as f:
        f.write(f"{os.getpid()}\n")
    with open(Path(d) / "order", "a") as f:  # every run of every job, in order
        f.write(f"{i}\n")
    if kind == "block":
        _wait_for(Path(d) / "released")
    elif kind == "die-once":
        if before == 0:
            _wait_for(Path(d) / "0.runs")  # job 0 is running on the other worker
            os._exit(1)
        (Path(d) / "released").touch()
    elif kind.startswith("die-") and before < int(kind[4:]):
        os.kill(os.getpid(), signal.SIGKILL)
    return _value(i)


def _run(pool: WorkerPool | LocalExecutor, d: Path, kinds: list[str]) -> dict[int, int]:
    got: dict[int, int] = {}

    def done(i: int, r: int) -> None:
        assert i not in got  # each result once
        got[i] = r

    pool.run(_job, [(str(d), i, k) for i, k in enumerate(kinds)], done)
    return got


def test_a_dying_worker_costs_only_its_own_job(tmp_path) -> None:
    """Job 0 is provably running on the other worker when job 1's worker dies (it waits for a
    file that only job 1's second run makes): job 1 runs twice, every other job once, and job
    0 finished on the worker that started it. The results are those of the jobs run here."""
    kinds = ["block", "die-once", "", "", "", ""]
    with WorkerPool(2) as pool:
        got = _run(pool, tmp_path, kinds)
        survivors = pool.processes()
    assert got == {i: _value(i) for i in range(len(kinds))}
    runs = {i: _runs(str(tmp_path), i) for i in range(len(kinds))}
    assert len(runs[1]) == 2 and runs[1][0] != runs[1][1], runs
    assert all(len(runs[i]) == 1 for i in runs if i != 1), runs
    assert runs[0][0] in survivors and runs[1][0] not in survivors  # job 0's worker lived on
    assert len(survivors) == 2  # the dead worker was replaced


@pytest.mark.parametrize("deaths", [MAX_ATTEMPTS - 1, MAX_ATTEMPTS])
def test_a_job_that_keeps_killing_its_worker_is_the_named_limit(tmp_path, deaths) -> None:
    """MAX_ATTEMPTS - 1 deaths are retried; at the MAX_ATTEMPTS-th the run stops with the named
    one-line error naming that job (not its neighbours, which ran once)."""
    kinds = ["", f"die-{deaths}", ""]
    with LocalExecutor(2) as ex:
        if deaths < MAX_ATTEMPTS:
            assert _run(ex, tmp_path, kinds) == {i: _value(i) for i in range(3)}
        else:
            with pytest.raises(ParameterError) as err:
                _run(ex, tmp_path, kinds)
            assert str(err.value) == (f"limit max_job_attempts ({MAX_ATTEMPTS}) exceeded: job 1 "
                                      "was running each time a worker process died")
    assert len(_runs(str(tmp_path), 1)) == min(deaths + 1, MAX_ATTEMPTS)
    assert [len(_runs(str(tmp_path), i)) for i in (0, 2)] == [1, 1]


def test_workers_are_kept_between_batches_and_replaced_when_killed_idle(tmp_path) -> None:
    """Two batches on the same processes; a worker killed between batches is replaced at the
    next one without counting against its jobs (nor against the job first handed to it)."""
    for sub in "abcd":
        (tmp_path / sub).mkdir()
    with WorkerPool(2) as pool:
        assert _run(pool, tmp_path / "a", ["", "", ""]) == {i: _value(i) for i in range(3)}
        first = pool.processes()
        assert _run(pool, tmp_path / "b", ["", "", ""]) == {i: _value(i) for i in range(3)}
        assert pool.processes() == first
        os.kill(first[0], signal.SIGKILL)
        time.sleep(0.05)
        assert _run(pool, tmp_path / "c", ["", "", ""]) == {i: _value(i) for i in range(3)}
        assert first[1] in pool.processes() and first[0] not in pool.processes()
        # again, and job 0, handed to the dead worker first, kills its next MAX_ATTEMPTS - 1
        # workers: the idle death must not count, or this is the limit max_job_attempts
        os.kill(pool.processes()[0], signal.SIGKILL)
        time.sleep(0.05)
        kinds = [f"die-{MAX_ATTEMPTS - 1}", "", ""]
        assert _run(pool, tmp_path / "d", kinds) == {i: _value(i) for i in range(3)}
        assert len(_runs(str(tmp_path / "d"), 0)) == MAX_ATTEMPTS


def _unpicklable_result(job: int) -> object:
    return lambda: job


def test_a_job_exception_is_raised_with_its_message() -> None:
    """As in one process: the exception of the job, its message unchanged, with the worker's
    traceback as its cause; a job or a result that cannot be pickled is an error too; the pool
    serves the next batch."""
    with WorkerPool(2) as pool:
        with pytest.raises(ValueError, match=r"^invalid literal for int\(\) with base 10: 'x'$"
                           ) as err:
            pool.run(int, ["1", "x", "3"], lambda i, r: None)
        assert isinstance(err.value.__cause__, RemoteTraceback)
        assert "int" in err.value.__cause__.text
        with pytest.raises((AttributeError, TypeError, pickle.PicklingError)):  # the job
            pool.run(id, [1, lambda: 2], lambda i, r: None)
        with pytest.raises((AttributeError, TypeError, pickle.PicklingError)):  # the result
            pool.run(_unpicklable_result, [1, 2], lambda i, r: None)
        got: dict[int, int] = {}
        pool.run(int, ["4", "5", "6"], got.__setitem__)
        assert got == {0: 4, 1: 5, 2: 6}
        assert len(pool.processes()) == 2
        kept = pool.processes()  # a job that cannot be pickled leaves its worker idle, alive
        with pytest.raises((AttributeError, TypeError, pickle.PicklingError)):
            pool.run(id, [lambda: 2], lambda i, r: None)
        assert pool.processes() == kept


def test_a_lost_job_runs_again_before_the_queued_ones(tmp_path) -> None:
    """The job of a worker that died goes back to the front of the queue: on one worker, job 0
    (its first run killed) runs again before jobs 1 and 2."""
    with WorkerPool(1) as pool:
        assert _run(pool, tmp_path, ["die-1", "", ""]) == {i: _value(i) for i in range(3)}
    order = [int(x) for x in (tmp_path / "order").read_text().split()]
    assert order == [0, 0, 1, 2]


def test_the_next_job_is_handed_out_before_done_runs(tmp_path) -> None:
    """A worker gets its next job before ``done`` of its last result runs (a slow ``done``,
    e.g. a cache write, does not leave the worker idle): ``done(0)`` sees job 1 started."""
    seen: list[int] = []

    def done(i: int, r: int) -> None:
        if i == 0:
            _wait_for(tmp_path / "1.runs", 10.0)
        seen.append(i)

    with WorkerPool(1) as pool:
        pool.run(_job, [(str(tmp_path), i, "") for i in range(2)], done)
    assert seen == [0, 1]


def test_a_worker_ignores_sigint(tmp_path) -> None:
    """Ctrl-C on a terminal reaches the whole process group; a worker ignores it (the command's
    process alone handles it): a SIGINT sent to a worker running a job leaves the job to finish,
    once."""
    import threading

    def interrupt() -> None:
        _wait_for(tmp_path / "0.runs")
        os.kill(_runs(str(tmp_path), 0)[0], signal.SIGINT)
        time.sleep(0.2)
        (tmp_path / "released").touch()

    t = threading.Thread(target=interrupt)
    t.start()
    try:
        with WorkerPool(1) as pool:
            assert _run(pool, tmp_path, ["block"]) == {0: _value(0)}
    except KeyboardInterrupt:  # not to stop the test session
        pytest.fail("the worker's SIGINT came back as a KeyboardInterrupt")
    finally:
        t.join()
    assert len(_runs(str(tmp_path), 0)) == 1


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def test_ctrl_c_leaves_no_worker_behind(tmp_path) -> None:
    """A KeyboardInterrupt (here raised by ``done`` of the first result) ends every worker,
    the one still running a (blocked) job too, and none is left as a process."""
    def interrupted(i: int, _: object) -> None:
        raise KeyboardInterrupt

    pool = WorkerPool(2)
    jobs = [(str(tmp_path), 0, "block"), (str(tmp_path), 1, "")]
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        pool.run(_job, jobs, interrupted)
    took = time.monotonic() - t0
    pids = [*_runs(str(tmp_path), 0), *_runs(str(tmp_path), 1)]
    assert len(pids) == 2 and all(_gone(p) for p in pids) and pool.processes() == []
    assert took < STOP_TIMEOUT / 2  # the busy worker was ended (SIGTERM), not waited for
    pool.close()


_ORPHANS = """
import sys, time
from ncs_fsm.analysis.execution_pool import WorkerPool
pools = [WorkerPool(2), WorkerPool(2)]
for p in pools:
    p.run(abs, [-1, -2, -3], lambda i, r: None)
print(" ".join(str(pid) for p in pools for pid in p.processes()), flush=True)
time.sleep(120)
"""


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_workers_exit_when_their_parent_is_killed() -> None:
    """A parent killed with SIGKILL (no cleanup runs) leaves no worker: each worker holds only
    its own pipe (it closed the other workers' ends it inherited, of every pool), sees it close
    and exits."""
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-c", _ORPHANS], stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout is not None
        pids = [int(x) for x in p.stdout.readline().split()]
    finally:
        p.kill()
        p.wait()
    assert len(pids) == 4
    deadline = time.monotonic() + 10
    while any(_running(x) for x in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = [x for x in pids if _running(x)]
    for x in left:
        os.kill(x, signal.SIGKILL)
    assert not left
