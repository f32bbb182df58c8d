"""Bad datagrams and lost peers, with real node processes and real sockets on loopback.

* A controller process is driven by a fake master in the test (raw sockets at the addresses
  the controller trusts) that interleaves garbage of every kind -- and, with the shared key,
  unauthenticated and wrongly tagged frames -- with its valid pulses: every bad datagram is
  counted by reason, none triggers a step, the run completes.
* A real pair runs while a stray socket sprays both of the plant's ports: the datagrams are
  counted as from an unexpected sender and the run still equals the offline simulation.
* Peer loss: the controller killed (SIGKILL) or stopped by Ctrl-C, the plant node frozen
  (SIGSTOP).  The survivor says so, holds its safe output, flushes its log and exits 3.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ncs_fsm.simulate import simulate
from ncs_fsm.testbed import wire
from ncs_fsm.testbed.logfile import read_log
from ncs_fsm.testbed.node import (
    EXIT_INTERRUPTED,
    EXIT_PEER_LOST,
    HELLO_LINK,
    MASTER_ID,
    SLAVE_ID,
    NodeScenario,
)
from ncs_fsm.testbed.run import KEY_ENV, TestbedConfig, free_ports, merge, node_argv
from ncs_fsm.testbed.split import split
from ncs_fsm.testbed.wire import DataMsg, SyncMsg, decode, encode

ROOT = Path(__file__).resolve().parent.parent
LO = "127.0.0.1"
KEY = bytes(range(32))
OTHER_KEY = b"x" * 32


def _env(key: bytes | None = None) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop(KEY_ENV, None)
    if key is not None:
        env[KEY_ENV] = key.hex()
    return env


def _status(out: Path, node: str) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((out / f"{node}.status.json").read_text())
    return data


def _sock() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((LO, 0))
    s.settimeout(20.0)
    return s


def _recv(s: socket.socket, key: bytes | None, want: type) -> Any:
    while True:
        raw, _ = s.recvfrom(4096)
        msg = decode(raw, key).message
        if isinstance(msg, want):
            return msg


def test_garbage_and_unauthenticated_datagrams_at_the_controller(tmp_path: Path) -> None:
    data, sync, stray = _sock(), _sock(), _sock()
    cd, cs = free_ports(2)
    ctrl_data, ctrl_sync = (LO, cd), (LO, cs)
    ticks = 10
    argv = [sys.executable, "-m", "ncs_fsm.cli", "testbed", "controller", "--horizon",
            str(ticks * 0.01), "--clock", "simulated", "--peer-timeout", "10",
            "--data", f"{LO}:{cd}", "--sync", f"{LO}:{cs}",
            "--peer-data", f"{LO}:{data.getsockname()[1]}",
            "--peer-sync", f"{LO}:{sync.getsockname()[1]}", "--out", str(tmp_path)]
    proc = subprocess.Popen(argv, env=_env(KEY), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    try:
        hello = _recv(data, KEY, DataMsg)
        assert hello.link == HELLO_LINK and hello.sender == SLAVE_ID
        good = encode(SyncMsg(MASTER_ID, 0), KEY)
        wrong_version = bytearray(good)
        wrong_version[4] = wire.VERSION + 1
        unknown_kind = bytearray(good)
        unknown_kind[5] = 9
        acks = []
        for k in range(ticks):
            garbage_sync = [
                b"GET / HTTP/1.0\r\n\r\n",  # bad magic
                good[:12],  # truncated
                bytes(wrong_version),
                bytes(unknown_kind),  # malformed
                encode(SyncMsg(7, 100 + k), KEY),  # a node id that is not the master
                encode(DataMsg(MASTER_ID, 1, k, k, 1.0, step=k), KEY),  # DATA on the sync port
                encode(SyncMsg(MASTER_ID, k + 1, count=0)),  # no tag: unauthenticated
                encode(SyncMsg(MASTER_ID, k + 1, count=0), OTHER_KEY),  # wrong key
            ]
            if k > 0:
                garbage_sync.append(encode(SyncMsg(MASTER_ID, k - 1, count=0), KEY))  # replay
            for g in garbage_sync:
                sync.sendto(g, ctrl_sync)
            data.sendto(encode(DataMsg(MASTER_ID, 2, k, k, 1.0, step=k), KEY)[:-3], ctrl_data)
            stray.sendto(encode(SyncMsg(MASTER_ID, k, count=0), KEY), ctrl_sync)  # wrong host
            sync.sendto(encode(SyncMsg(MASTER_ID, k, count=0), KEY), ctrl_sync)
            ack = _recv(sync, KEY, SyncMsg)
            acks.append(ack.k)
            assert ack.sender == SLAVE_ID and ack.count is not None
        for i in range(3):
            sync.sendto(encode(SyncMsg(MASTER_ID, ticks + i, stop=True), KEY), ctrl_sync)
        assert proc.wait(30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        assert proc.stderr is not None
        proc.stderr.close()
        for s in (data, sync, stray):
            s.close()
    st = _status(tmp_path, "controller")
    assert acks == list(range(ticks))  # one step per valid pulse, in order
    assert st["status"] == "ok" and st["steps"] == ticks
    assert st["counters"]["missed_pulses"] == 0 and st["counters"]["stale_pulses"] == 0
    rej = st["rejected"]
    assert rej["bad_magic"] == rej["wrong_version"] == ticks
    assert rej["malformed"] == ticks
    assert rej["truncated"] == 2 * ticks  # the short SYNC and the short DATA
    assert rej["unexpected_sender"] == 2 * ticks  # node id 7, and the stray host
    assert rej["unexpected_kind"] == ticks
    assert rej["unauthenticated"] == ticks and rej["bad_tag"] == ticks
    assert rej["replay"] == ticks - 1
    assert rej["total"] == sum(v for k, v in rej.items() if k != "total")
    assert len(read_log(str(tmp_path / "controller.csv"))["k"]) == ticks


def _pair(tmp_path: Path, cfg: TestbedConfig, extra: dict[str, list[str]] | None = None
          ) -> tuple[dict[str, subprocess.Popen[bytes]], tuple[int, int, int, int]]:
    pd, ps, cd, cs = ports = tuple(free_ports(4))
    addrs = {"plant": {"data": f"{LO}:{pd}", "sync": f"{LO}:{ps}", "peer-data": f"{LO}:{cd}",
                       "peer-sync": f"{LO}:{cs}"},
             "controller": {"data": f"{LO}:{cd}", "sync": f"{LO}:{cs}",
                            "peer-data": f"{LO}:{pd}", "peer-sync": f"{LO}:{ps}"}}
    procs = {}
    for node in ("controller", "plant"):
        argv = node_argv(node, cfg, str(tmp_path), addrs[node]) + (extra or {}).get(node, [])
        procs[node] = subprocess.Popen(argv, env=_env(cfg.key), stdout=subprocess.DEVNULL,
                                       stderr=subprocess.DEVNULL)
    return procs, ports  # type: ignore[return-value]


def _cleanup(procs: dict[str, subprocess.Popen[bytes]]) -> None:
    for p in procs.values():
        if p.poll() is None:
            p.kill()
        p.wait()


def _wait_rows(path: Path, n: int, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and len(read_log(str(path)).get("k", ())) >= n:
            return
        time.sleep(0.02)
    raise AssertionError(f"{path.name}: fewer than {n} rows after {timeout} s")


def test_stray_datagrams_at_the_plant_during_a_run(tmp_path: Path) -> None:
    # Unpaced (the run equals the offline one whatever the load) and 1 s of simulated time:
    # the strays arrive from the nodes' start to their end. A generous start timeout: on a
    # loaded 2-core machine two node processes may take many seconds to import and warm up.
    sc = NodeScenario.make(seed=6, horizon=1.0)
    cfg = TestbedConfig(sc, str(tmp_path), clock="simulated", start_timeout_s=90.0,
                        peer_timeout_s=30.0)
    procs, (pd, ps, _, _) = _pair(tmp_path, cfg)
    stop = threading.Event()
    sent = [0]

    def spray() -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            msgs = [b"\x00" * 40, encode(SyncMsg(SLAVE_ID, 0, count=0)),
                    encode(DataMsg(SLAVE_ID, 1, 0, 0, 9.0, step=0))]
            while not stop.is_set():
                for m in msgs:
                    s.sendto(m, (LO, pd))
                    s.sendto(m, (LO, ps))
                    sent[0] += 2
                time.sleep(0.005)

    t = threading.Thread(target=spray, daemon=True)
    t.start()
    try:
        codes = {n: p.wait(180) for n, p in procs.items()}
    finally:
        stop.set()
        t.join(5)
        _cleanup(procs)
    assert codes == {"plant": 0, "controller": 0}, {
        n: _status(tmp_path, n).get("message") for n in procs
        if (tmp_path / f"{n}.status.json").exists()}
    res = merge(str(tmp_path), split_plan(sc), cfg)
    off = simulate(seed=6, runs=1, horizon=1.0)
    assert res.J[0] == off.J[0] and np.array_equal(res.signals["y"][0], off.signals["y"][0])
    rej = res.nodes["plant"]["rejected"]
    assert rej["unexpected_sender"] > 0 and rej["total"] == rej["unexpected_sender"]
    assert rej["total"] <= sent[0]


def split_plan(sc: NodeScenario) -> Any:
    from ncs_fsm.simulate import load

    return split(load(sc.diagram), dict(sc.overrides), network=sc.network, horizon=sc.horizon)


@pytest.mark.parametrize("how", ["sigkill", "sigint"])
def test_controller_lost_plant_holds_safe_output(tmp_path: Path, how: str) -> None:
    # Timeouts long enough that a loaded machine does not lose the controller before the test
    # stops it, short enough that the plant gives up soon after.
    cfg = TestbedConfig(NodeScenario.make(seed=1, horizon=60.0), str(tmp_path), clock="wall",
                        peer_timeout_s=1.5, reply_timeout_s=0.5)
    procs, _ = _pair(tmp_path, cfg)
    try:
        _wait_rows(tmp_path / "plant.csv", 150, 90.0)  # past the 1 s dead time: u_rx moves
        _wait_rows(tmp_path / "controller.csv", 150, 90.0)  # it may lag one step behind
        procs["controller"].send_signal(signal.SIGKILL if how == "sigkill" else signal.SIGINT)
        code = procs["plant"].wait(30)
        ctrl = procs["controller"].wait(30)
    finally:
        _cleanup(procs)
    assert code == EXIT_PEER_LOST
    st = _status(tmp_path, "plant")
    assert st["status"] == "peer_lost" and "controller lost" in st["message"]
    assert ("stopped" if how == "sigint" else "no reply") in st["message"]
    log = read_log(str(tmp_path / "plant.csv"))
    assert len(log["k"]) == st["steps"] >= 150  # every step taken is in the log
    assert st["safe_output"] == {"plant.in": log["u_rx"][-1]}  # the last actuator value held
    assert log["u_rx"][-1] != 0.0
    if how == "sigint":
        cst = _status(tmp_path, "controller")
        assert ctrl == EXIT_INTERRUPTED and cst["status"] == "interrupted"
        assert len(read_log(str(tmp_path / "controller.csv"))["k"]) == cst["steps"]
    else:
        assert ctrl == -signal.SIGKILL
        assert len(read_log(str(tmp_path / "controller.csv"))["k"]) >= 150


def test_silent_master_stops_the_controller(tmp_path: Path) -> None:
    cfg = TestbedConfig(NodeScenario.make(seed=1, horizon=60.0), str(tmp_path), clock="wall",
                        peer_timeout_s=0.3)
    procs, _ = _pair(tmp_path, cfg, {"plant": ["--safe-u", "0.25"]})
    try:
        _wait_rows(tmp_path / "controller.csv", 50)
        procs["plant"].send_signal(signal.SIGSTOP)  # frozen, not dead: silence only
        code = procs["controller"].wait(30)
        procs["plant"].send_signal(signal.SIGCONT)
        plant_code = procs["plant"].wait(30)
    finally:
        _cleanup(procs)
    assert code == EXIT_PEER_LOST
    st = _status(tmp_path, "controller")
    assert st["status"] == "peer_lost" and "silent" in st["message"]
    assert len(read_log(str(tmp_path / "controller.csv"))["k"]) == st["steps"] >= 50
    # Resumed, the plant finds its controller gone and holds the configured safe input.
    pst = _status(tmp_path, "plant")
    assert plant_code == EXIT_PEER_LOST and pst["safe_output"] == {"plant.in": 0.25}


def test_nodes_are_pinned_to_separate_cpus_unless_told_not_to(tmp_path: Path) -> None:
    cpus = sorted(os.sched_getaffinity(0))
    addrs = {"data": "127.0.0.1:1", "sync": "127.0.0.1:2", "peer-data": "127.0.0.1:3",
             "peer-sync": "127.0.0.1:4"}
    sc = NodeScenario.make(seed=1, horizon=1.0)

    def cpu_of(node: str, pin: bool) -> str | None:
        argv = node_argv(node, TestbedConfig(sc, str(tmp_path), pin=pin), str(tmp_path), addrs)
        return argv[argv.index("--cpu") + 1] if "--cpu" in argv else None

    if len(cpus) >= 2:
        assert cpu_of("plant", True) == str(cpus[-1])
        assert cpu_of("controller", True) == str(cpus[0])
    else:
        assert cpu_of("plant", True) is None  # one CPU: nothing to separate
    assert cpu_of("plant", False) is None and cpu_of("controller", False) is None
