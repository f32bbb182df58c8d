"""The execution layer under simulate and tune (issue #16): on two local worker processes they
give the same bits as in one process, whatever the chunking; a worker that dies costs only its
job (the pool itself: tests/test_execution_pool.py); the backend options are checked before any
work. (Dask: tests/test_execution_dask.py.)"""

from __future__ import annotations

import os

import numpy as np
import pytest
from execution_helpers import (
    BOUNDS,
    SCENARIO,
    SIM,
    TUNE,
    DiesOnce,
    Elsewhere,
    drop_everything,
    later_part,
    paper_copy,
    same_simulation,
)

from ncs_fsm.analysis.execution import LocalExecutor, check_backend, open_executor
from ncs_fsm.cli import main
from ncs_fsm.errors import ParameterError
from ncs_fsm.simulate import SimulationResult, load, simulate
from ncs_fsm.simulate_parts import envelope_block
from ncs_fsm.sweep.grid import Axis
from ncs_fsm.sweep.run import sweep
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


def test_simulate_survives_a_dead_worker(serial, tmp_path, monkeypatch) -> None:
    import ncs_fsm.simulate_parts as parts

    marker = str(tmp_path / "died")
    monkeypatch.setattr(parts, "run_part", DiesOnce("run_part", marker, later_part))
    res = simulate(**SIM, workers=2, chunk=3)  # type: ignore[arg-type]
    assert os.path.exists(marker)  # a worker did die
    same_simulation(serial, res)


@pytest.fixture(scope="module")
def serial_tune():
    return tune(SCENARIO, BOUNDS, **TUNE)  # type: ignore[arg-type]


def test_tune_survives_a_dead_worker(serial_tune, pool, tmp_path, monkeypatch) -> None:
    """A worker of the kept pool dies running the first lane job: that job runs again and the
    tuning result is the serial one (the pool serves the next test with a fresh worker)."""
    import ncs_fsm.tune.objective as objective

    marker = str(tmp_path / "died")
    monkeypatch.setattr(objective, "run_lanes", DiesOnce("run_lanes", marker))
    res = tune(SCENARIO, BOUNDS, executor=pool, **TUNE)  # type: ignore[arg-type]
    assert os.path.exists(marker)
    assert res.as_dict() | {"seconds": 0} == serial_tune.as_dict() | {"seconds": 0}


def test_tune_on_two_workers_is_the_serial_result(serial_tune, pool) -> None:
    a = serial_tune
    b = tune(SCENARIO, BOUNDS, executor=pool, **TUNE)  # type: ignore[arg-type]
    c = tune(lambda s: LaneEvaluator(SCENARIO, s), BOUNDS, **TUNE)  # type: ignore[arg-type]
    assert a.as_dict() | {"seconds": 0} == b.as_dict() | {"seconds": 0}
    # a tune given a factory of evaluators does not choose their engine, so it reports none
    chosen = {"engine", "engine_reason"}
    assert chosen <= set(a.as_dict()) and not chosen & set(c.as_dict())
    assert ({k: v for k, v in a.as_dict().items() if k not in chosen} | {"seconds": 0}
            == c.as_dict() | {"seconds": 0})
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


def test_a_chart_edit_reaches_the_workers_of_a_kept_pool(tmp_path, pool) -> None:
    """A pool reused over several calls builds from the charts' texts of each call: a worker
    that kept the diagram of the old text would give the old J."""
    diagram = paper_copy(tmp_path)
    args = dict(runs=4, seed=3, horizon=2.0, engine="batch")
    before = simulate(diagram, executor=pool, **args)  # type: ignore[arg-type]
    drop_everything(diagram)
    after = simulate(diagram, executor=pool, **args)  # type: ignore[arg-type]
    here = simulate(diagram, **args)  # type: ignore[arg-type]
    assert not np.array_equal(before.per_run["J"], after.per_run["J"])
    np.testing.assert_array_equal(after.per_run["J"], here.per_run["J"])
    tuned = scenario_from(load(diagram), {}, engine="batch", horizon=2.0)
    gains = np.array([[0.2, 0.1], [0.3, 0.05]])
    with LaneEvaluator(tuned, [1, 2], executor=pool) as ev:
        on_pool = ev.evaluate(gains)
    np.testing.assert_array_equal(on_pool, LaneEvaluator(tuned, [1, 2]).evaluate(gains))


def test_workers_need_no_chart_files(tmp_path) -> None:
    diagram = paper_copy(tmp_path)
    drop_everything(diagram)  # a text no process built before
    args = dict(runs=4, seed=3, horizon=2.0, engine="batch")
    here = simulate(diagram, **args)  # type: ignore[arg-type]
    shipped = simulate(diagram, executor=Elsewhere(str(tmp_path / "charts")),
                       **args)  # type: ignore[arg-type]
    np.testing.assert_array_equal(shipped.per_run["J"], here.per_run["J"])
    diagram = paper_copy(tmp_path / "sweep")
    kw = dict(runs=2, seed=3, horizon=1.0, engine="batch")
    axes = (Axis("p_drop", (0.0, 0.5)),)
    ref = sweep(diagram, axes, **kw)  # type: ignore[arg-type]
    far = sweep(diagram, axes, executor=Elsewhere(os.path.dirname(diagram)),
                **kw)  # type: ignore[arg-type]
    assert [r["J_mean"] for r in far.rows] == [r["J_mean"] for r in ref.rows]


@pytest.mark.parametrize("bad", [["--set", "no_such_param=1"], ["--set", "p_drop=2"]])
def test_simulate_checks_its_input_before_starting_a_backend(bad, capsys, monkeypatch) -> None:
    """A bad override with --dask-workers 2 is its error lines, and no cluster was started for it
    (simulate started the backend first, then built the diagram)."""
    import ncs_fsm.analysis.execution as execution

    def started(*a: object, **k: object) -> None:
        raise AssertionError("a backend was started before the input was checked")

    monkeypatch.setattr(execution, "open_executor", started)
    assert main(["simulate", "--horizon", "1", "--engine", "batch", "--dask-workers", "2",
                 *bad]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err and all("Traceback" not in line for line in err), err


def test_an_executor_and_another_backend_keyword_is_an_error(pool) -> None:
    """docs/api.md: one backend keyword at most; executor= with workers=2 was silently run on
    the executor."""
    sweep_axes = (Axis("p_drop", (0.0,)),)
    calls = [lambda: simulate(runs=2, horizon=1.0, engine="batch", workers=2, executor=pool),
             lambda: sweep(None, sweep_axes, runs=2, horizon=1.0, engine="batch",
                           dask_workers=2, executor=pool),
             lambda: tune(SCENARIO, BOUNDS, **TUNE, workers=2, executor=pool),
             lambda: LaneEvaluator(SCENARIO, [1], scheduler="tcp://127.0.0.1:1", executor=pool)]
    for call in calls:
        with pytest.raises(ParameterError, match="^executor and --(workers|dask-workers|"
                           "scheduler) exclude each other; give one$"):
            call()


def test_ctrl_c_in_the_local_pool_stops_the_running_jobs() -> None:
    """A KeyboardInterrupt while jobs run (here raised by ``done`` of the first one) ends the
    workers at once; the pool used to wait for the running jobs (20 s sleeps here)."""
    import time

    def interrupted(i: int, _: object) -> None:
        raise KeyboardInterrupt

    ex = LocalExecutor(2)
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        ex.run(time.sleep, [0.0, 20.0, 20.0], interrupted)
    assert time.monotonic() - t0 < 10
    ex.close()
