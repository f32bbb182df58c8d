"""simulate and tune on Dask (issue #16): a real local cluster of two worker processes, reached
as an executor and by its scheduler's address, gives the same bits as one process; an address
where no scheduler listens is one clear error at once, one where nothing answers within the
connect timeout. One cluster serves the
whole module. Skipped when Dask (``distributed``) is not installed (the extra ``ncs_fsm[dask]``).
"""

from __future__ import annotations

import contextlib
import os
import re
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
    with the one line of docs/studies.md and exit code 2, not a traceback (at once: the client
    cancels the jobs out when its connection drops; connect_timeout, 2 s here, bounds its
    reconnecting). ``sweep`` runs its jobs through the same DaskExecutor.run: the same one
    line."""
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


class _Peer:
    """A loopback TCP server that is no Dask scheduler, in a thread of this process: it takes
    every connection and then, by ``kind``, says nothing and keeps it open (``silent``),
    answers as an HTTP server would and closes it (``http``), or closes it at once
    (``close``). ``ended()``: every connection it kept has been closed by the other side."""

    def __init__(self, kind: str) -> None:
        import threading

        self.kind, self.kept = kind, []  # type: list[socket.socket]
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        threading.Thread(target=self._serve, daemon=True, name="peer").start()

    def _serve(self) -> None:
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:  # closed
                return
            if self.kind == "silent":
                self.kept.append(conn)
                continue
            if self.kind == "http":
                with contextlib.suppress(OSError):
                    conn.sendall(b"HTTP/1.0 200 OK\r\nContent-Length: 0\r\n\r\n")
            conn.close()

    def ended(self, within: float) -> bool:
        deadline = time.monotonic() + within
        for conn in self.kept:
            while True:  # what the client wrote (its handshake), then the end
                conn.settimeout(max(0.01, deadline - time.monotonic()))
                try:
                    if not conn.recv(1 << 16):
                        break
                except ConnectionResetError:
                    break
                except OSError:  # no end within the time
                    return False
        return True

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.sock.shutdown(socket.SHUT_RDWR)  # wakes the accept (close alone does not)
        self.sock.close()
        for conn in self.kept:
            conn.close()


_PEERS = ["silent", "http", "close"]


@pytest.mark.parametrize("kind", _PEERS)
def test_a_peer_that_is_no_dask_scheduler_is_one_line_within_the_timeout(kind) -> None:
    """The address takes the connection but no Dask scheduler speaks there: a server that
    says nothing (Dask's client waited for its handshake for ever, far past the connect
    timeout), one of another protocol (HTTP: Dask read its reply as a frame length and failed
    allocating exabytes, a traceback), or one that closes at once. ``ncs-fsm simulate`` (its
    own process, its whole stderr read) ends within connect_timeout (1 s here) and the grace
    of docs/studies.md with one line naming the address and the limit, exit code 2."""
    import subprocess
    import sys

    peer = _Peer(kind)
    try:
        env = dict(os.environ, NCS_FSM_CONNECT_TIMEOUT="1")
        t0 = time.monotonic()
        cli = subprocess.run([sys.executable, "-m", "ncs_fsm.cli", "simulate", "--horizon", "1",
                              "--runs", "4", "--scheduler", peer.address], env=env,
                             capture_output=True, text=True, timeout=30)
        took = time.monotonic() - t0
    finally:
        peer.close()
    err = cli.stderr.strip().splitlines()
    assert cli.returncode == 2 and len(err) == 1, cli.stderr
    assert err[0].startswith(f"error: --scheduler {peer.address}: no Dask scheduler answered "
                             "within 1 s (limit connect_timeout): "), err
    assert took < 15, took


def test_a_silent_peer_leaves_no_connection_or_thread_behind(monkeypatch) -> None:
    """In this process (as simulate(scheduler=...) is called): the ParameterError comes within
    connect_timeout and the grace, the connection to the silent peer is closed (the peer
    reads the end of it) and no thread that the attempt started is left running."""
    import threading

    from ncs_fsm.analysis.execution_dask import START_GRACE, DaskExecutor

    monkeypatch.setenv("NCS_FSM_CONNECT_TIMEOUT", "1")
    before = set(threading.enumerate())
    peer = _Peer("silent")
    raised: list[BaseException] = []

    def attempt() -> None:  # in a thread: a hang fails this test, it does not hang the suite
        try:
            DaskExecutor(scheduler=peer.address).close()
        except BaseException as exc:
            raised.append(exc)

    try:
        t0 = time.monotonic()
        runner = threading.Thread(target=attempt, daemon=True)
        runner.start()
        runner.join(timeout=1 + START_GRACE + 5)
        took = time.monotonic() - t0
        assert not runner.is_alive(), "DaskExecutor(scheduler=<silent peer>) hangs"
        assert len(raised) == 1 and isinstance(raised[0], ParameterError), raised
        assert re.match(rf"--scheduler {peer.address}: no Dask scheduler answered within 1 s "
                        r"\(limit connect_timeout\): ", str(raised[0])), raised
        assert took < 1 + START_GRACE, took
        assert len(peer.kept) >= 1 and peer.ended(within=1.0)
    finally:
        peer.close()
    left = [t for t in threading.enumerate() if t not in before and t.is_alive()]
    assert [t for t in left if not t.daemon or t.name.startswith("ncs-fsm")] == [], left


def test_a_peer_of_another_protocol_is_one_line_at_once(monkeypatch) -> None:
    """A server of another protocol (HTTP) is the one line at once (docs/studies.md), not
    after the connect timeout (10 s, the default, kept here); Dask's client read its reply as
    a frame length, a MemoryError. (A peer that closes at once is not timed here: Dask's
    client retries a connection closed before its handshake, with growing random pauses, up
    to the connect timeout; measured, 16 of 25 attempts retried, one for 9.5 s.)"""
    from ncs_fsm.analysis.execution_dask import DaskExecutor

    monkeypatch.delenv("NCS_FSM_CONNECT_TIMEOUT", raising=False)
    peer = _Peer("http")
    try:
        t0 = time.monotonic()
        with pytest.raises(ParameterError, match=f"^--scheduler {peer.address}: no Dask "
                                                 "scheduler answered within 10 s .*does not "
                                                 "speak Dask's protocol"):
            DaskExecutor(scheduler=peer.address)
        took = time.monotonic() - t0
    finally:
        peer.close()
    assert took < 4, took


def test_a_client_start_that_holds_its_loop_ends_within_the_grace(monkeypatch) -> None:
    """Dask's client start blocks its loop thread (a stand-in: it sleeps there), so that no
    asyncio timeout can fire: the ParameterError still comes within connect_timeout +
    START_GRACE (0.5 + 0.5 s here, the grace made short), the loop thread being left to end
    as the daemon it is (it was waited for CLOSE_TIMEOUT, 1 s, more)."""
    import threading

    import distributed

    from ncs_fsm.analysis import execution_dask

    grace = 0.5
    monkeypatch.setattr(execution_dask, "START_GRACE", grace)

    def holds_the_loop(*args: object, **kw: object) -> None:
        time.sleep(2.0)
        raise OSError("never started")

    monkeypatch.setenv("NCS_FSM_CONNECT_TIMEOUT", "0.5")
    monkeypatch.setattr(distributed, "Client", holds_the_loop)
    peer = _Peer("close")  # the probe's connect is taken
    try:
        t0 = time.monotonic()
        with pytest.raises(ParameterError, match="no Dask scheduler's reply came"):
            execution_dask.DaskExecutor(scheduler=peer.address)
        took = time.monotonic() - t0
    finally:
        peer.close()
    assert 0.5 + grace - 0.2 < took < 0.5 + grace + 0.5, took
    loops = [t for t in threading.enumerate() if t.name.startswith("ncs-fsm")]
    assert all(t.daemon for t in loops), loops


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


def test_workers_of_another_version_are_one_line_counting_them(cluster, monkeypatch) -> None:
    """Every worker reports its ncs_fsm version on connecting; workers whose version differs
    from this process's (here: this process claims another) are one ParameterError saying how
    many of the workers differ and naming them (it named the first alone)."""
    import ncs_fsm
    from ncs_fsm.analysis.execution_dask import DaskExecutor

    theirs = ncs_fsm.__version__
    workers = sorted(cluster.on_every_worker(lambda: None))
    monkeypatch.setattr(ncs_fsm, "__version__", "0.0.0-other")
    with pytest.raises(ParameterError) as err:
        DaskExecutor(scheduler=cluster.address)
    assert str(err.value) == (f"--scheduler {cluster.address}: 2 of 2 Dask workers run "
                              f"ncs_fsm {theirs}, this process 0.0.0-other: "
                              f"{', '.join(workers)}; install the same version on every "
                              "worker"), str(err.value)


def test_worker_checks_count_the_workers_and_name_three() -> None:
    """Of many workers that differ, one line says how many and names the first three (by
    address) and what they run (each other version or digest once); workers that cannot import
    ncs_fsm come first, then another version, then other sources."""
    import ncs_fsm
    from ncs_fsm.analysis.execution_dask import _check_workers, _either
    from ncs_fsm.sweep import cache

    v, mine = ncs_fsm.__version__, cache.code_digest()
    good = (v, mine)
    got: dict[str, object] = {f"tcp://w{i}": good for i in range(7)}
    got |= {"tcp://w1": ("0.0.1", mine), "tcp://w3": ("0.0.2", mine), "tcp://w4": ("0.0.1", mine),
            "tcp://w6": ("0.0.1", mine), "tcp://w5": (v, "d" * 64)}
    with pytest.raises(ParameterError) as err:
        _check_workers("w", got)
    assert str(err.value) == (f"w: 4 of 7 Dask workers run ncs_fsm 0.0.1 or 0.0.2, this process "
                              f"{v}: tcp://w1, tcp://w3, tcp://w4 and 1 more; install the same "
                              "version on every worker")  # w3 runs 0.0.2 (it said 0.0.1 alone)
    got["tcp://w2"] = ModuleNotFoundError("No module named 'ncs_fsm'\nmore")
    with pytest.raises(ParameterError) as err:
        _check_workers("w", got)
    assert str(err.value) == ("w: 1 of 7 Dask workers cannot run ncs_fsm jobs "
                              "(ModuleNotFoundError: No module named 'ncs_fsm'): tcp://w2")
    edited = {f"tcp://w{i}": (v, "d" * 64) for i in range(4)} | {"tcp://w2": (v, "c" * 64)}
    with pytest.raises(ParameterError) as err:
        _check_workers("w", edited | {"tcp://w9": good})
    assert str(err.value) == (f"w: 4 of 5 Dask workers run other ncs_fsm code than this "
                              f"process (same version {v}, source digest dddddddddddd or "
                              f"cccccccccccc against {mine[:12]}): tcp://w0, tcp://w1, tcp://w2 "
                              "and 1 more; install the same ncs_fsm (the same sources) on every "
                              "worker")
    assert [_either(list("abcde")[:n]) for n in (1, 2, 3, 5)] == [
        "a", "a or b", "a, b or c", "a, b, c or 2 more"]
    assert _either(["x", "y", "x"]) == "x or y"  # each value once, first seen first
    _check_workers("w", {"tcp://a": good, "tcp://b": good})  # all alike: no error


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


def test_a_worker_with_other_code_than_at_the_start_runs_no_job(monkeypatch) -> None:
    """Workers are checked at the start; one that joins later (here: the in-process worker,
    whose sources now give another digest) was not, and would give other bits: each job checks
    its worker, and the run stops with one line naming it, not with its results."""
    import logging

    from distributed import LocalCluster

    import ncs_fsm
    from ncs_fsm.analysis.execution_dask import DaskExecutor
    from ncs_fsm.sweep import cache

    with LocalCluster(n_workers=1, processes=False, protocol="tcp", host="127.0.0.1",
                      scheduler_port=0, dashboard_address=None,
                      silence_logs=logging.CRITICAL) as lc:
        addr = lc.scheduler_address
        worker = next(iter(lc.scheduler_info["workers"]))
        ex = DaskExecutor(scheduler=addr)
        try:
            got: dict[int, int] = {}
            ex.run(abs, [-1, 2], got.__setitem__)
            assert got == {0: 1, 1: 2}  # the same code: jobs run
            mine = cache.code_digest()
            monkeypatch.setattr(cache, "code_digest", lambda: "e" * 64)  # the worker's, now
            with pytest.raises(ParameterError) as err:
                ex.run(abs, [-3, 4], got.__setitem__)
        finally:
            ex.close()
    assert str(err.value) == (
        f"--scheduler {addr}: Dask worker {worker} joined after the start with other ncs_fsm "
        f"code ({ncs_fsm.__version__}, source digest eeeeeeeeeeee) than this process "
        f"({ncs_fsm.__version__}, {mine[:12]}); install the same ncs_fsm on every worker")
    assert got == {0: 1, 1: 2}  # no job of the second run gave a result
