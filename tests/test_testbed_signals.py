"""SIGINT and SIGTERM: to ``testbed run`` alone (as a supervisor sends them), and to the plant
node directly.  Real processes, real signals; every wait is bounded.

``testbed run`` passes the signal on to both nodes, which stop after their current step, flush
their logs and write their status; it then merges what they wrote, writes the merged files and
exits with 128 + the signal number.  The handler of a node counts only the first signal and
lets it win over the stop message its peer sends in the same moment.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from ncs_fsm.testbed.logfile import read_log
from ncs_fsm.testbed.node import EXIT_PEER_LOST, NodeScenario
from ncs_fsm.testbed.run import KEY_ENV, TestbedConfig, free_ports, node_argv
from ncs_fsm.testbed.signals import Interrupted, NodeSignals

ROOT = Path(__file__).resolve().parent.parent
LO = "127.0.0.1"
HORIZON = 60.0  # s: never reached, every run here is stopped by a signal
TICKS = 6000


def _env() -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT), NCS_FSM_PROGRESS="0")
    env.pop(KEY_ENV, None)
    return env


def _rows(path: Path) -> int:
    return len(read_log(str(path)).get("k", ())) if path.exists() else 0


def _wait_rows(path: Path, n: int, procs: list[subprocess.Popen[Any]]) -> None:
    deadline = time.monotonic() + 90.0
    while _rows(path) < n:
        if time.monotonic() > deadline:
            raise AssertionError(f"{path.name}: fewer than {n} rows after 90 s")
        if any(p.poll() is not None for p in procs):
            raise AssertionError(f"a process ended before {path.name} had {n} rows")
        time.sleep(0.02)


def _status(out: Path, node: str) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((out / f"{node}.status.json").read_text())
    return data


# -- testbed run --------------------------------------------------------------------------
@pytest.mark.parametrize(("sig", "code", "why"), [(signal.SIGTERM, 143, "terminated (SIGTERM)"),
                                                  (signal.SIGINT, 130, "interrupted (Ctrl-C)")],
                         ids=["SIGTERM", "SIGINT"])
def test_signal_to_testbed_run_alone(tmp_path: Path, sig: int, code: int, why: str) -> None:
    out = tmp_path / "rt"
    argv = [sys.executable, "-m", "ncs_fsm.cli", "testbed", "run", "--seed", "5", "--horizon",
            str(HORIZON), "--reply-timeout", "10", "--peer-timeout", "20", "--out", str(out),
            "--json"]  # timeouts far above any stall of a loaded machine
    proc = subprocess.Popen(argv, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL)
    try:
        _wait_rows(out / "plant.csv", 30, [proc])
        proc.send_signal(sig)  # to testbed run only: the nodes are in a group of their own
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == code, stderr.decode()
    res = json.loads(stdout)
    assert res["status"] == "interrupted" and res["exit_code"] == code
    assert any("received and passed on to both nodes" in m for m in res["messages"])
    steps = {}
    for node in ("plant", "controller"):
        st = _status(out, node)  # well-formed JSON, written by the node itself
        assert st["status"] == "interrupted" and st["exit_code"] == code, st["message"]
        assert why in st["message"]
        assert 30 <= st["steps"] < TICKS
        assert _rows(out / f"{node}.csv") == st["steps"]  # every step taken is in the log
        steps[node] = st["steps"]
    # The merged result holds the steps both nodes logged, with a partial J.
    sig_csv = read_log(str(out / "signals.csv"))
    assert len(sig_csv["y"]) == min(steps.values())
    assert {n: v["steps"] for n, v in res["nodes"].items()} == steps
    runs = [ln for ln in (out / "runs.csv").read_text().splitlines() if not ln.startswith("#")]
    assert len(runs) == 2 and "J" in runs[0].split(",")  # the header and the one run
    assert 0.0 < res["J_mean"] < float("inf")
    for name in ("nodes.mat", "ncs_run.mat", "step_response.png"):
        assert (out / name).stat().st_size > 0, name


# -- the plant node -----------------------------------------------------------------------
def _pair(tmp_path: Path) -> dict[str, subprocess.Popen[bytes]]:
    cfg = TestbedConfig(NodeScenario.make(seed=1, horizon=HORIZON), str(tmp_path),
                        clock="wall", reply_timeout_s=10.0, peer_timeout_s=20.0)
    pd, ps, cd, cs = free_ports(4)
    addrs = {"plant": {"data": f"{LO}:{pd}", "sync": f"{LO}:{ps}", "peer-data": f"{LO}:{cd}",
                       "peer-sync": f"{LO}:{cs}"},
             "controller": {"data": f"{LO}:{cd}", "sync": f"{LO}:{cs}",
                            "peer-data": f"{LO}:{pd}", "peer-sync": f"{LO}:{ps}"}}
    return {node: subprocess.Popen(node_argv(node, cfg, str(tmp_path), addrs[node]),
                                   env=_env(), stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL)
            for node in ("controller", "plant")}


@pytest.mark.parametrize(("sig", "code", "why"), [(signal.SIGTERM, 143, "terminated (SIGTERM)"),
                                                  (signal.SIGINT, 130, "interrupted (Ctrl-C)")],
                         ids=["SIGTERM", "SIGINT"])
def test_signal_to_the_plant_node(tmp_path: Path, sig: int, code: int, why: str) -> None:
    procs = _pair(tmp_path)
    try:
        _wait_rows(tmp_path / "plant.csv", 30, list(procs.values()))
        procs["plant"].send_signal(sig)
        plant = procs["plant"].wait(60)
        ctrl = procs["controller"].wait(60)
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
            p.wait()
    assert plant == code
    st = _status(tmp_path, "plant")
    assert st["status"] == "interrupted" and st["exit_code"] == code and why in st["message"]
    assert _rows(tmp_path / "plant.csv") == st["steps"] >= 30
    # The plant told the controller (stop flag): it stops at once, not after its peer timeout.
    cst = _status(tmp_path, "controller")
    assert ctrl == EXIT_PEER_LOST and "stopped the run" in cst["message"]
    assert _rows(tmp_path / "controller.csv") == cst["steps"]


# -- the handler itself -------------------------------------------------------------------
def test_node_handler_counts_the_first_signal_only() -> None:
    h = NodeSignals()
    with pytest.raises(Interrupted) as info:
        h(signal.SIGTERM, None)
    assert info.value.signum == signal.SIGTERM
    h(signal.SIGINT, None)  # a second signal while the report is written: ignored
    h.begin()
    h.end()  # nothing pending


def test_node_handler_defers_a_signal_to_the_end_of_the_step() -> None:
    h = NodeSignals()
    h.begin()
    h(signal.SIGINT, None)  # in mid-step: kept
    h(signal.SIGTERM, None)  # the first one counts
    assert h.pending == signal.SIGINT
    with pytest.raises(Interrupted) as info:
        h.raise_pending()  # what a node does before reporting its peer as lost
    assert info.value.signum == signal.SIGINT
    h.end()  # already raised: not again
