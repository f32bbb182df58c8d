"""The key check of the real-time test-bed: both nodes as real processes over real UDP sockets
reproduce the offline simulation sample for sample (y, u, every logged signal, the packet
traces of both links) and J exactly (``==``, not within a tolerance).

Why exact: each node runs the very blocks of the offline diagram, in an order that respects
the same direct-feedthrough dependencies; the chart instances draw from streams keyed by the
same (run seed, instance name); packets cross the sockets as (seq, integer stamp tick, IEEE
double value) and are rebuilt bit for bit; the cost halves are integrated with the offline
arithmetic and joined as ``w1 * ITAE + w2 * ISCO`` exactly as the offline accumulator does.

The wall-clock run is given a reply timeout of 10 s (default: half a step) so that a loaded
test machine cannot turn a slow reply into a late one: the point here is the lock-step
protocol over the real pacer and sockets; the timing figures are measured by
``bench/realtime.py`` and ``ncs-fsm testbed run``, not asserted (no timed unit tests).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ncs_fsm.cli import main
from ncs_fsm.simulate import simulate
from ncs_fsm.testbed.logfile import read_log
from ncs_fsm.testbed.netns import unavailable_reason
from ncs_fsm.testbed.node import NodeScenario
from ncs_fsm.testbed.run import TestbedConfig, TestbedResult, free_ports, run_testbed

HORIZON = 3.0  # s: the 1 s dead time, then 2 s of response (30 packets per link)
STEPS = round(HORIZON / 0.01)
SIGNALS = ("r", "y", "u", "e", "y_rx", "u_rx")
ROOT = Path(__file__).resolve().parent.parent


def assert_same_as_offline(res: TestbedResult, off: Any) -> None:
    assert res.status == "ok", res.messages
    assert res.t.size == off.t.size == round(HORIZON / 0.01)
    for name in SIGNALS:
        assert np.array_equal(res.signals[name][0], off.signals[name][0]), name
    assert res.J[0] == off.J[0]
    for metric in ("ITAE", "ISCO", "IAE", "ISE"):
        assert res.per_run[metric][0] == off.per_run[metric][0], metric
    assert set(res.traces) == set(off.traces)
    for link, tr in off.traces.items():
        assert np.array_equal(res.traces[link].sent, tr.sent)
        assert np.array_equal(res.traces[link].seen, tr.seen)
        for field in ("sent", "dropped", "discarded", "received"):
            assert np.array_equal(getattr(res.links[link], field),
                                  getattr(off.links[link], field)), (link, field)
    for name, u in res.udp.items():
        assert u["lost"] == 0 and u["late"] == 0 and u["sent"] == u["received"] > 0, name
    assert res.master["counters"]["late_replies"] == 0


def test_key_check_wall_clock(tmp_path: Path) -> None:
    seed = 21
    cfg = TestbedConfig(NodeScenario.make(seed=seed, horizon=HORIZON), str(tmp_path),
                        clock="wall", reply_timeout_s=10.0, peer_timeout_s=20.0, spin_s=0.002)
    res = run_testbed(cfg)
    assert "spin 2 ms before each deadline" in res.master["sched"]
    off = simulate(seed=seed, runs=1, horizon=HORIZON)
    assert_same_as_offline(res, off)
    # The master was paced: one lateness and TET sample per step, all finite.
    plant = read_log(str(tmp_path / "plant.csv"))
    assert plant["k"].tolist() == list(range(STEPS))
    assert np.isfinite(plant["lateness_ms"]).all() and (plant["tet_ms"] > 0).all()
    timing = res.master["timing"]
    assert timing["lateness_p99_ms"] >= timing["lateness_median_ms"] >= 0.0
    assert res.master["steps"] == res.nodes["controller"]["steps"] == STEPS


def test_cli_run_simulated_clock_and_files(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    args = ["testbed", "run", "--seed", "9", "--horizon", str(HORIZON), "--clock",
            "simulated", "--p-drop", "0.25", "--kp", "0.2", "--set", "ca.random_delay.law=constant",
            "--out", str(out), "--json"]
    assert main(args) == 0
    d = json.loads(capsys.readouterr().out)
    off = simulate(seed=9, runs=1, horizon=HORIZON, p_drop=0.25, kp=0.2,
                   sets={"ca.random_delay.law": "constant"})
    assert d["J_mean"] == float(off.J[0])
    for key in ("overruns", "lateness_p99_ms", "tet_p99_ms", "late_replies"):
        assert key in d
    assert set(d["links"]) == {"sc", "ca"}
    for link in ("sc", "ca"):
        for field in ("sent", "dropped", "discarded", "received"):
            assert d["links"][link][field] == float(getattr(off.links[link], field)[0])
    assert d["udp"]["sensor.out"]["sent"] == d["udp"]["sensor.out"]["received"] == STEPS // 10
    for name in ("signals.csv", "packets_sc.csv", "packets_ca.csv", "runs.csv", "ncs_run.mat",
                 "nodes.mat", "step_response.png", "packet_delays.png", "plant.csv",
                 "controller.csv", "plant.status.json", "controller.status.json"):
        assert (out / name).is_file(), name
    sig = read_log(str(out / "signals.csv"))
    assert np.array_equal(sig["y"], off.signals["y"][0])
    assert np.array_equal(sig["u"], off.signals["u"][0])


NETNS = unavailable_reason() is None


@pytest.mark.parametrize("netns", [pytest.param(True, id="netns", marks=pytest.mark.skipif(
    not NETNS, reason=f"network namespaces: {unavailable_reason()}")),
    pytest.param(False, id="loopback", marks=pytest.mark.skipif(
        NETNS, reason="covered by the netns variant"))])
def test_no_network_with_key(tmp_path: Path, netns: bool) -> None:
    # Two hosts on a veth pair where possible (else loopback), HMAC on, links as wires.
    key_file = tmp_path / "key"
    key_file.write_text(os.urandom(32).hex(), encoding="utf-8")
    from ncs_fsm.testbed.run import read_key

    cfg = TestbedConfig(NodeScenario.make(seed=2, horizon=HORIZON, network=False),
                        str(tmp_path / "out"), clock="simulated", key=read_key(str(key_file)),
                        netns=netns)
    res = run_testbed(cfg)
    off = simulate(seed=2, runs=1, horizon=HORIZON, network=False)
    assert_same_as_offline(res, off)
    assert res.traces == {} and all(v["rejected"]["total"] == 0 for v in res.nodes.values())
    assert res.scenario["netns"] is netns


def _node(node: str, args: list[str], out: Path, config: Path) -> subprocess.Popen[bytes]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("NCS_FSM_KEY", None)
    return subprocess.Popen([sys.executable, "-m", "ncs_fsm.cli", "testbed", node, *args,
                             "--out", str(out), "--config", str(config), "--json"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def test_nodes_refuse_a_different_scenario(tmp_path: Path) -> None:
    pd, ps, cd, cs = free_ports(4)
    lo = "127.0.0.1"
    plant_cfg = tmp_path / "plant.yaml"
    plant_cfg.write_text(f"data: {lo}:{pd}\nsync: {lo}:{ps}\npeer_data: {lo}:{cd}\n"
                         f"peer_sync: {lo}:{cs}\nstart_timeout: 20\n", encoding="utf-8")
    ctrl_cfg = tmp_path / "ctrl.json"
    ctrl_cfg.write_text(json.dumps({"data": f"{lo}:{cd}", "sync": f"{lo}:{cs}",
                                    "peer-data": f"{lo}:{pd}", "peer-sync": f"{lo}:{ps}"}),
                        encoding="utf-8")
    c = _node("controller", ["--seed", "1", "--horizon", "1"], tmp_path, ctrl_cfg)
    p = _node("plant", ["--seed", "2", "--horizon", "1"], tmp_path, plant_cfg)
    p_out, _ = p.communicate(timeout=60)
    c_out, _ = c.communicate(timeout=60)
    assert p.returncode == 1 and c.returncode == 1
    pr, cr = json.loads(p_out), json.loads(c_out)
    assert pr["status"] == cr["status"] == "refused"
    assert "different scenario" in pr["message"]
    assert pr["steps"] == cr["steps"] == 0


def test_linktest_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["testbed", "linktest", "--rate", "200", "--duration", "0.5", "--mode",
                 "thread", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    # A loaded machine skips late send slots (the pacer's SKIP policy): at most the 100 slots,
    # and every datagram sent is received.
    assert 0 < d["sent"] <= 100 and d["lost"] == 0 and d["stop_seen"], d
    assert d["received"] == d["sent"], d


@pytest.mark.parametrize("argv", [
    ["testbed", "run", "--p-drop", "2"],
    ["testbed", "plant", "--data", "no-port-here"],
    ["testbed", "run", "--key-file", "/nonexistent/key"],
    ["testbed", "controller", "--clock", "sundial"],
    ["testbed", "run", "--set", "sc.nope=1"],
    ["testbed", "run", "--spin", "-0.001"],
    ["testbed", "plant", "--spin", "soon"],
])
def test_usage_errors(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    if len(err) == 2:  # argparse's errors start with the command's usage line
        assert err[0].startswith(f"usage: ncs-fsm testbed {argv[1]} [options]"), err
    assert len(err) in (1, 2) and err[-1].startswith("error"), err
