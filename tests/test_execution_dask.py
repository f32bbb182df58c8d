"""simulate and tune on Dask (issue #16): a real local cluster of two worker processes, reached
as an executor and by its scheduler's address, gives the same bits as one process; an address
where no scheduler listens is one clear error at once, one where nothing answers within the
connect timeout. One cluster serves the
whole module. Skipped when Dask (``distributed``) is not installed (the extra ``ncs_fsm[dask]``).
"""

from __future__ import annotations

import os
import socket
import time

import numpy as np
import pytest

pytest.importorskip("distributed")

from execution_helpers import (  # noqa: E402
    BOUNDS,
    SCENARIO,
    SIM,
    TUNE,
    DiesOnce,
    dask_commands,
    later_part,
    same_simulation,
)

from ncs_fsm.analysis.execution import open_executor  # noqa: E402
from ncs_fsm.cli import main  # noqa: E402
from ncs_fsm.errors import ParameterError  # noqa: E402
from ncs_fsm.simulate import simulate  # noqa: E402
from ncs_fsm.tune.ga import tune  # noqa: E402
from ncs_fsm.tune.objective import LaneEvaluator  # noqa: E402


@pytest.fixture(scope="module")
def cluster():
    with open_executor(dask_workers=2) as ex:
        assert ex.workers == 2
        yield ex


@pytest.fixture(scope="module")
def serial():
    return simulate(**SIM)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def serial_tune():
    return tune(SCENARIO, BOUNDS, **TUNE).as_dict() | {"seconds": 0}  # type: ignore[arg-type]


def test_simulate_on_a_local_dask_cluster_is_the_serial_result(cluster, serial) -> None:
    same_simulation(serial, simulate(**SIM, chunk=4, executor=cluster))  # type: ignore
    # the same cluster through its address, as --scheduler reaches one
    same_simulation(serial, simulate(**SIM, scheduler=cluster.address))  # type: ignore


def test_tune_on_a_local_dask_cluster_is_the_serial_result(cluster, serial_tune) -> None:
    b = tune(SCENARIO, BOUNDS, executor=cluster, **TUNE)  # type: ignore[arg-type]
    assert serial_tune == b.as_dict() | {"seconds": 0}
    gains = np.array([[0.1563, 0.0939], [0.3, 0.1]])
    with LaneEvaluator(SCENARIO, [7, 8, 9], scheduler=cluster.address) as ev:
        np.testing.assert_array_equal(ev.evaluate(gains),
                                      LaneEvaluator(SCENARIO, [7, 8, 9]).evaluate(gains))


def test_a_dask_worker_dying_in_simulate_is_recomputed(cluster, serial, tmp_path,
                                                      monkeypatch) -> None:
    """A worker of the local cluster dies running a part (not the first): the scheduler runs
    the part again and the result is the serial one, bit for bit."""
    import ncs_fsm.simulate_parts as parts

    marker = str(tmp_path / "died")
    monkeypatch.setattr(parts, "run_part", DiesOnce("run_part", marker, later_part))
    res = simulate(**SIM, chunk=4, executor=cluster)  # type: ignore[arg-type]
    assert os.path.exists(marker)  # a worker did die
    same_simulation(serial, res)


def test_a_dask_worker_dying_in_tune_is_recomputed(cluster, serial_tune, tmp_path,
                                                  monkeypatch) -> None:
    """A worker dies running the first lane job of the search: the tuning result (gains,
    every J, the validation) is the serial one."""
    import ncs_fsm.tune.objective as objective

    marker = str(tmp_path / "died")
    monkeypatch.setattr(objective, "run_lanes", DiesOnce("run_lanes", marker))
    res = tune(SCENARIO, BOUNDS, executor=cluster, **TUNE)  # type: ignore[arg-type]
    assert os.path.exists(marker)
    assert res.as_dict() | {"seconds": 0} == serial_tune


_LOSE_SCHEDULER = """
import sys
import execution_helpers as h
import ncs_fsm.simulate_parts as parts
import ncs_fsm.sweep.run as sweep_run
from ncs_fsm.cli import main
parts.run_part = h.KillsProcess("run_part", int(sys.argv[1]))
sweep_run.run_chunk = h.KillsProcess("run_chunk", int(sys.argv[1]))
sys.exit(main([*sys.argv[3:], "--horizon", "1", "--runs", "4", "--engine", "batch",
               "--scheduler", sys.argv[2]]))
"""


@pytest.mark.parametrize("command", [["simulate"],
                                     ["sweep", "--grid", "p_drop=0,0.1", "--no-cache"]])
def test_a_scheduler_lost_mid_run_is_one_line(command) -> None:
    """``dask scheduler`` killed (SIGKILL) by the job its worker runs: ``ncs-fsm simulate
    --scheduler`` (a process of its own, whose whole stderr is read: Dask's log lines too) ends
    with the one line of docs/studies.md and exit code 2, not a traceback; the client gives up
    reconnecting after connect_timeout (2 s here). ``sweep`` runs its jobs through the same
    DaskExecutor.run: the same one line."""
    import subprocess
    import sys

    with dask_commands("--nworkers", "1", "--nthreads", "1", "--no-nanny") as (addr, procs):
        sched, worker = procs
        env = dict(os.environ, NCS_FSM_CONNECT_TIMEOUT="2",
                   PYTHONPATH=os.pathsep.join([os.path.dirname(__file__),
                                               os.environ.get("PYTHONPATH", "")]))
        t0 = time.monotonic()
        cli = subprocess.run([sys.executable, "-c", _LOSE_SCHEDULER, str(sched.pid), addr,
                              *command], env=env, capture_output=True, text=True, timeout=120)
        took = time.monotonic() - t0
        assert sched.poll() is not None  # the job did kill it
        worker.kill()  # its job sleeps on; the worker has no scheduler to go back to
    err = cli.stderr.strip().splitlines()
    assert cli.returncode == 2 and len(err) == 1, cli.stderr
    assert err[0].startswith(f"error: Dask scheduler {addr}: connection lost during the run ("
                             ), err
    assert took < 60


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])  # nothing listens there once the socket is closed


@pytest.mark.parametrize("command", ["simulate", "tune"])
def test_a_refused_scheduler_is_one_line_at_once(command, capsys, monkeypatch) -> None:
    """Nothing listens at the address: one plain TCP connect, refused, is the one line at once,
    not after the connect timeout (10 s by default, kept here) that Dask's client spends
    retrying a refused connect."""
    monkeypatch.delenv("NCS_FSM_CONNECT_TIMEOUT", raising=False)
    port = _closed_port()
    addr = f"tcp://127.0.0.1:{port}"
    t0 = time.monotonic()
    assert main([command, "--horizon", "2", "--scheduler", addr]) == 2
    assert time.monotonic() - t0 < 3
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: --scheduler {addr}: no Dask scheduler answered: connection refused "
                   f"by 127.0.0.1:{port}; is `dask scheduler` running there?"], err
    t0 = time.monotonic()
    with pytest.raises(ParameterError, match=f"^--scheduler {addr}: .*connection refused"):
        simulate(horizon=2.0, runs=2, scheduler=addr)
    assert time.monotonic() - t0 < 3


def test_a_host_that_does_not_resolve_is_one_line_at_once(monkeypatch) -> None:
    """The probe's name lookup fails (a stand-in for it: no lookup leaves this machine): one
    ParameterError naming the address and the host, before Dask's client is started."""
    import distributed

    from ncs_fsm.analysis import execution_dask

    def no_such_host(*args: object, **kw: object) -> None:
        raise socket.gaierror(socket.EAI_NONAME, "Name or service not known")

    def no_client(*args: object, **kw: object) -> None:
        raise AssertionError("Dask's client was started")

    monkeypatch.setattr(execution_dask.socket, "create_connection", no_such_host)
    monkeypatch.setattr(distributed, "Client", no_client)
    addr = "tcp://no-such-host.invalid:8786"
    with pytest.raises(ParameterError) as err:
        execution_dask.DaskExecutor(scheduler=addr)
    assert str(err.value) == (f"--scheduler {addr}: no Dask scheduler answered: host "
                              "'no-such-host.invalid' not found (Name or service not known)")


def test_a_scheduler_not_answering_is_one_line_within_the_timeout(capsys,
                                                                    monkeypatch) -> None:
    """The address takes no connection (a listening socket whose backlog is full: the kernel
    drops further handshakes, as a host that drops packets does): the probe gives up after
    1 s and leaves it to Dask's client, which gives up after the connect timeout (limit
    connect_timeout, docs/studies.md; 1 s here): one line."""
    import contextlib

    monkeypatch.setenv("NCS_FSM_CONNECT_TIMEOUT", "1")
    with contextlib.ExitStack() as stack:
        full = stack.enter_context(socket.socket())
        full.bind(("127.0.0.1", 0))
        full.listen(0)
        addr = f"tcp://127.0.0.1:{full.getsockname()[1]}"
        for _ in range(3):  # fill the backlog; never accepted
            c = stack.enter_context(socket.socket())
            c.setblocking(False)
            c.connect_ex(full.getsockname())
        time.sleep(0.1)
        t0 = time.monotonic()
        assert main(["simulate", "--horizon", "2", "--scheduler", addr]) == 2
        assert time.monotonic() - t0 < 20
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(f"error: --scheduler {addr}: no Dask scheduler answered within 1 s "
                             "(limit connect_timeout)"), err


@pytest.mark.parametrize("value", ["ten", "0.1", "601", "nan"])
def test_bad_connect_timeout_is_one_line_before_any_work(value, capsys, monkeypatch) -> None:
    """An invalid $NCS_FSM_CONNECT_TIMEOUT is an error naming it and its range (it used to
    fall back to 10 s silently); checked with the backend options, before connecting."""
    monkeypatch.setenv("NCS_FSM_CONNECT_TIMEOUT", value)
    assert main(["simulate", "--horizon", "2", "--scheduler", "tcp://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: NCS_FSM_CONNECT_TIMEOUT={value!r}: expected seconds from 0.5 to "
                   "600 (limit connect_timeout)"], err


def test_a_scheduler_without_workers_is_one_line_within_the_timeout(capsys,
                                                                   monkeypatch) -> None:
    """A scheduler that no worker joins took the jobs and waited for ever; now the wait for a
    worker is bounded by connect_timeout (1 s here) and ends in one line naming it."""
    import logging

    from distributed import LocalCluster

    monkeypatch.setenv("NCS_FSM_CONNECT_TIMEOUT", "1")
    with LocalCluster(n_workers=0, processes=False, protocol="tcp", host="127.0.0.1",
                      scheduler_port=0, dashboard_address=None,
                      silence_logs=logging.CRITICAL) as bare:
        addr = bare.scheduler_address
        capsys.readouterr()  # what the bare scheduler's start wrote
        t0 = time.monotonic()
        assert main(["simulate", "--horizon", "1", "--runs", "4", "--engine", "batch",
                     "--scheduler", addr]) == 2
        assert time.monotonic() - t0 < 20
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: --scheduler {addr}: no Dask worker joined the scheduler within 1 s "
                   f"(limit connect_timeout); start some with `dask worker {addr}`"], err


def test_a_worker_of_another_version_is_one_line_naming_it(cluster, monkeypatch) -> None:
    """Every worker reports its ncs_fsm version on connecting; one that differs from this
    process's (here: this process claims another) is one ParameterError naming the worker."""
    import ncs_fsm
    from ncs_fsm.analysis.execution_dask import DaskExecutor

    theirs = ncs_fsm.__version__
    monkeypatch.setattr(ncs_fsm, "__version__", "0.0.0-other")
    with pytest.raises(ParameterError) as err:
        DaskExecutor(scheduler=cluster.address)
    text = str(err.value)
    assert "\n" not in text
    assert text.startswith(f"--scheduler {cluster.address}: Dask worker tcp://127.0.0.1:")
    assert text.endswith(f"runs ncs_fsm {theirs}, this process 0.0.0-other; install the same "
                         "version on every worker"), text


def test_workers_running_other_code_of_the_same_version_are_one_line(cluster,
                                                                      monkeypatch) -> None:
    """The version stays 0.1.0 over edits: every worker reports the digest of its ncs_fsm
    sources too, and workers whose digest differs from this process's (here: this process
    claims another) are one ParameterError naming them all and saying what to do."""
    import ncs_fsm
    from ncs_fsm.analysis.execution_dask import DaskExecutor, _check_workers
    from ncs_fsm.sweep import cache

    theirs = cache.code_digest()
    monkeypatch.setattr(cache, "code_digest", lambda: "e" * 64)
    with pytest.raises(ParameterError) as err:
        DaskExecutor(scheduler=cluster.address)
    text = str(err.value)
    workers = sorted(cluster.on_every_worker(lambda: None))
    assert len(workers) == 2
    assert text == (f"--scheduler {cluster.address}: 2 of 2 Dask workers run other ncs_fsm code "
                    f"than this process (same version {ncs_fsm.__version__}, source digest "
                    f"{theirs[:12]} "
                    f"against eeeeeeeeeeee): {', '.join(workers)}; install the same ncs_fsm "
                    "(the same sources) on every worker"), text
    # a worker of older code reports its version alone: its code differs too, named alone
    with pytest.raises(ParameterError, match=r"^w: 1 of 2 Dask workers .* digest \? against "
                                             r"eeeeeeeeeeee\): tcp://b; install"):
        v = ncs_fsm.__version__
        _check_workers("w", {"tcp://a": (v, "e" * 64), "tcp://b": v})


def test_a_client_failing_on_a_started_local_cluster_closes_it(monkeypatch) -> None:
    """Client() fails after the LocalCluster started: the cluster is closed, not left running
    with its worker processes, and the error is raised (stand-ins for both: nothing starts)."""
    import distributed

    from ncs_fsm.analysis.execution_dask import DaskExecutor

    closed: list[bool] = []

    class Cluster:
        def __init__(self, **kw: object) -> None:
            pass

        def close(self) -> None:
            closed.append(True)

    def client(*args: object, **kw: object) -> None:
        raise OSError("no client today")

    monkeypatch.setattr(distributed, "LocalCluster", Cluster)
    monkeypatch.setattr(distributed, "Client", client)
    with pytest.raises(OSError, match="no client today"):
        DaskExecutor(workers=2)
    assert closed == [True]
