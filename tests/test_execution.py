"""The execution layer under simulate and tune (issue #16): on two local worker processes they
give the same bits as in one process, whatever the chunking; a worker that dies costs the jobs
in hand; the backend options are checked before any work. (Dask: tests/test_execution_dask.py.)"""

from __future__ import annotations

import os

import numpy as np
import pytest
from execution_helpers import BOUNDS, SCENARIO, SIM, TUNE, same_simulation

from ncs_fsm.analysis.execution import LocalExecutor, check_backend, open_executor
from ncs_fsm.cli import main
from ncs_fsm.errors import ParameterError
from ncs_fsm.simulate import SimulationResult, simulate
from ncs_fsm.simulate_parts import envelope_block
from ncs_fsm.simulate_parts import run_part as REAL_RUN_PART
from ncs_fsm.tune.ga import tune
from ncs_fsm.tune.objective import LaneEvaluator, scenario_from


@pytest.fixture(scope="module")
def serial() -> SimulationResult:
    return simulate(**SIM)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def pool():
    with LocalExecutor(2) as ex:
        yield ex


def test_envelope_blocks_do_not_depend_on_the_chunk() -> None:
    assert envelope_block(21, 200, 4) == 2  # a sixteenth of the runs, rounded up
    assert envelope_block(100_000, 3000, 4) == 208  # an unfinished block holds <= 2.5M values
    assert envelope_block(5, 1_000_000, 4) == 1


@pytest.mark.parametrize("chunk", [1000, 4, 1])
def test_simulate_on_two_workers_is_the_serial_result(serial, pool, chunk) -> None:
    same_simulation(serial, simulate(**SIM, chunk=chunk, executor=pool))  # type: ignore


def test_simulate_workers_keyword_opens_its_own_pool(serial) -> None:
    same_simulation(serial, simulate(**SIM, workers=2, chunk=5))  # type: ignore[arg-type]


def _part_dying_once(job):
    marker = os.environ["NCS_FSM_TEST_DIE_MARKER"]
    if job.first > 0 and not os.path.exists(marker):
        with open(marker, "w"):
            pass
        os._exit(1)
    return REAL_RUN_PART(job)


def test_simulate_survives_a_dead_worker(serial, tmp_path, monkeypatch) -> None:
    import ncs_fsm.simulate_parts as parts

    marker = str(tmp_path / "died")
    monkeypatch.setenv("NCS_FSM_TEST_DIE_MARKER", marker)
    monkeypatch.setattr(parts, "run_part", _part_dying_once)
    res = simulate(**SIM, workers=2, chunk=3)  # type: ignore[arg-type]
    assert os.path.exists(marker)  # a worker did die
    same_simulation(serial, res)


def test_tune_on_two_workers_is_the_serial_result(pool) -> None:
    a = tune(SCENARIO, BOUNDS, **TUNE)  # type: ignore[arg-type]
    b = tune(SCENARIO, BOUNDS, executor=pool, **TUNE)  # type: ignore[arg-type]
    c = tune(lambda s: LaneEvaluator(SCENARIO, s), BOUNDS, **TUNE)  # type: ignore[arg-type]
    assert a.as_dict() | {"seconds": 0} == b.as_dict() | {"seconds": 0}
    assert a.as_dict() | {"seconds": 0} == c.as_dict() | {"seconds": 0}
    gains = np.array([[0.1563, 0.0939], [0.3, 0.1], [0.2, 0.05]])
    seeds = [1, 2, 3, 4, 5]
    one = LaneEvaluator(SCENARIO, seeds).evaluate(gains)
    with LaneEvaluator(SCENARIO, seeds, workers=2) as ev:  # 15 lanes cut in two jobs
        np.testing.assert_array_equal(one, ev.evaluate(gains))
    small = scenario_from(SCENARIO.spec, {}, engine="batch", horizon=2.0, chunk=4)
    with LaneEvaluator(small, seeds, executor=pool) as ev:  # 4 lanes side by side at most
        np.testing.assert_array_equal(one, ev.evaluate(gains))


def test_backend_options_are_checked_before_any_work() -> None:
    for kw, msg in ((dict(workers=2, dask_workers=2), "--workers and --dask-workers exclude"),
                    (dict(scheduler="localhost:8786"), "--scheduler 'localhost:8786': expected "
                     "tcp://HOST:PORT"),
                    (dict(scheduler="tcp://h:99999"), "expected tcp://HOST:PORT"),
                    (dict(workers=0), "--workers must be a whole number >= 1"),
                    (dict(workers=300), "limit max_workers (256) exceeded")):
        pattern = msg.replace("(", r"\(").replace(")", r"\)")
        with pytest.raises(ParameterError, match=pattern):
            check_backend(**kw)  # type: ignore[arg-type]
        with pytest.raises(ParameterError, match=pattern):  # before the horizon's limit
            simulate(horizon=1e9, **kw)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="need a Scenario"):
        tune(lambda s: LaneEvaluator(SCENARIO, s), BOUNDS, workers=2, **TUNE)  # type: ignore
    with open_executor() as ex:
        assert ex.workers == 1


@pytest.mark.parametrize("command", ["simulate", "tune"])
def test_cli_bad_scheduler_is_one_line_before_any_work(command, capsys, monkeypatch) -> None:
    import ncs_fsm.simulate_parts as parts
    import ncs_fsm.tune.ga as ga

    def no_work(*args, **kwargs):  # type: ignore[no-untyped-def]
        raise AssertionError("work started")

    monkeypatch.setattr(parts, "run_parts", no_work)
    monkeypatch.setattr(ga, "tune", no_work)
    for argv, msg in ((["--scheduler", "127.0.0.1:8786"], "expected tcp://HOST:PORT"),
                      (["--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"],
                       "--workers and --scheduler exclude each other")):
        assert main([command, *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ") and msg in err[0], err


class _InlinePool:
    """A stand-in for ProcessPoolExecutor that runs jobs at submit; the first pool breaks at
    its second submit (as a pool does when a worker dies between wait() and submit())."""

    made: list[_InlinePool] = []

    def __init__(self, workers, mp_context=None, initializer=None, initargs=()):  # type: ignore[no-untyped-def]
        initializer(*initargs)  # the one worker is this process
        self.submits = 0
        _InlinePool.made.append(self)

    def submit(self, fn, *job):  # type: ignore[no-untyped-def]
        from concurrent.futures import Future
        from concurrent.futures.process import BrokenProcessPool

        self.submits += 1
        if len(_InlinePool.made) == 1 and self.submits == 2:
            raise BrokenProcessPool("a worker died")
        f: Future[object] = Future()
        f.set_result(fn(*job))
        return f

    def shutdown(self, **kw: object) -> None:
        pass


def test_a_pool_broken_at_submit_retries_the_jobs(monkeypatch) -> None:
    """BrokenProcessPool raised by submit() (not only by a result) restarts the pool and runs
    the jobs in hand and the one being submitted again; every job's result arrives once."""
    import ncs_fsm.analysis.execution as ex

    _InlinePool.made = []
    monkeypatch.setattr(ex, "ProcessPoolExecutor", _InlinePool)
    got: dict[int, int] = {}
    with ex.LocalExecutor(2) as pool:
        pool.run(abs, [-1, -2, -3, -4, -5], lambda i, r: got.__setitem__(i, r))
    assert got == {0: 1, 1: 2, 2: 3, 3: 4, 4: 5} and len(_InlinePool.made) == 2
