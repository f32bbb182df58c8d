"""Forged datagrams during a real run: two node processes on loopback, and a forger that
spoofs the source address of one node (a raw IP socket, so the datagram carries exactly the
address and port the other node trusts).

Keyless, the forged DATA and SYNC carry the number 2**64 - 1 that used to move the replay
window to its maximum (every genuine datagram after it was then "too old" and both nodes
declared their peer lost).  Now the nodes bound every number by their own step: the forged
datagrams are counted as ``seq_ahead`` and the run equals the offline simulation sample for
sample.  With a key (what ``testbed run`` uses by default) the same datagrams are not even
read: they are counted as ``unauthenticated``.
"""

from __future__ import annotations

import json
import os
import socket
import struct
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ncs_fsm.cli.testbed import _rejected_line
from ncs_fsm.simulate import load, simulate
from ncs_fsm.testbed.logfile import read_log
from ncs_fsm.testbed.node import MASTER_ID, SLAVE_ID, NodeScenario
from ncs_fsm.testbed.run import KEY_ENV, TestbedConfig, free_ports, merge, node_argv
from ncs_fsm.testbed.split import split
from ncs_fsm.testbed.wire import DataMsg, SyncMsg, encode

ROOT = Path(__file__).resolve().parent.parent
LO = "127.0.0.1"
HORIZON = 2.0  # s of wall clock: the forgery goes out after 0.3 s, long before the end
FORGED = 2**64 - 1


def _raw_possible() -> str | None:
    try:
        socket.socket(socket.AF_INET, socket.SOCK_RAW, socket.IPPROTO_RAW).close()
    except OSError as exc:
        return f"spoofing a source address needs a raw socket (CAP_NET_RAW): {exc}"
    return None


def spoof(src: tuple[str, int], dst: tuple[str, int], payload: bytes) -> None:
    """Send one UDP datagram to ``dst`` that claims to come from ``src`` (IPv4, loopback)."""
    udp = struct.pack("!HHHH", src[1], dst[1], 8 + len(payload), 0) + payload  # no checksum
    ip = struct.pack("!BBHHHBBH4s4s", 0x45, 0, 20 + len(udp), 0, 0, 64, socket.IPPROTO_UDP,
                     0, socket.inet_aton(src[0]), socket.inet_aton(dst[0]))
    with socket.socket(socket.AF_INET, socket.SOCK_RAW, socket.IPPROTO_RAW) as s:
        s.sendto(ip + udp, (dst[0], 0))


def test_a_spoofed_datagram_reaches_the_socket_it_names() -> None:
    # The forger itself: what it sends arrives with the claimed source address and port.
    reason = _raw_possible()
    if reason:
        pytest.skip(reason)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as rx:
        rx.bind((LO, 0))
        rx.settimeout(5.0)
        spoof((LO, 4242), rx.getsockname(), b"forged")
        data, src = rx.recvfrom(100)
    assert data == b"forged" and src == (LO, 4242)


def _wait_rows(path: Path, n: int, procs: dict[str, subprocess.Popen[bytes]]) -> None:
    import time

    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline:
        if path.exists() and len(read_log(str(path)).get("k", ())) >= n:
            return
        if any(p.poll() is not None for p in procs.values()):
            raise AssertionError(f"a node ended before {path.name} had {n} rows")
        time.sleep(0.01)
    raise AssertionError(f"{path.name}: fewer than {n} rows after 60 s")


def _run_with_forgery(tmp_path: Path, key: bytes | None) -> tuple[dict[str, int], Any]:
    sc = NodeScenario.make(seed=4, horizon=HORIZON)
    # Timeouts far above any stall of a loaded machine: a late reply would change the run.
    cfg = TestbedConfig(sc, str(tmp_path), clock="wall", reply_timeout_s=10.0,
                        peer_timeout_s=20.0, start_timeout_s=90.0, auth=key is not None,
                        key=key)
    plan = split(load(None), {}, horizon=HORIZON)
    to_plant = next(cl.link_id for cl in plan.links if cl.dst_node == "plant")
    pd, ps, cd, cs = free_ports(4)
    addrs = {"plant": {"data": f"{LO}:{pd}", "sync": f"{LO}:{ps}", "peer-data": f"{LO}:{cd}",
                       "peer-sync": f"{LO}:{cs}"},
             "controller": {"data": f"{LO}:{cd}", "sync": f"{LO}:{cs}",
                            "peer-data": f"{LO}:{pd}", "peer-sync": f"{LO}:{ps}"}}
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop(KEY_ENV, None)
    if key is not None:
        env[KEY_ENV] = key.hex()
    procs: dict[str, subprocess.Popen[bytes]] = {}
    try:
        for node in ("controller", "plant"):
            procs[node] = subprocess.Popen(node_argv(node, cfg, str(tmp_path), addrs[node]),
                                           env=env, stdout=subprocess.DEVNULL,
                                           stderr=subprocess.DEVNULL)
        _wait_rows(tmp_path / "plant.csv", 30, procs)
        # DATA to the plant "from" the controller's data socket; SYNC to the controller "from"
        # the plant's sync socket: the two streams the forged number used to poison.
        spoof((LO, cd), (LO, pd), encode(DataMsg(SLAVE_ID, to_plant, FORGED, 0, 1e6, step=30)))
        spoof((LO, ps), (LO, cs), encode(SyncMsg(MASTER_ID, FORGED, count=0)))
        codes = {n: p.wait(90) for n, p in procs.items()}
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
            p.wait()
    return codes, merge(str(tmp_path), plan, cfg)


@pytest.mark.parametrize("keyed", [False, True], ids=["keyless", "with-key"])
def test_forged_datagrams_during_a_run(tmp_path: Path, keyed: bool) -> None:
    reason = _raw_possible()
    if reason:
        pytest.skip(reason)
    codes, res = _run_with_forgery(tmp_path, os.urandom(32) if keyed else None)
    assert codes == {"controller": 0, "plant": 0}, res.messages
    assert res.master["counters"]["late_replies"] == 0  # else the run may differ, legitimately
    off = simulate(seed=4, runs=1, horizon=HORIZON)
    # Every genuine datagram was accepted and used in its step: the offline run, exactly.
    assert res.J[0] == off.J[0]
    for name in ("y", "u", "y_rx", "u_rx"):
        assert np.array_equal(res.signals[name][0], off.signals[name][0]), name
    assert all(u["lost"] == 0 and u["late"] == 0 for u in res.udp.values()), res.udp
    assert res.master["counters"]["late_replies"] == 0
    why = "unauthenticated" if keyed else "seq_ahead"
    assert _rejected_line(res.as_dict()) == (f"datagrams rejected: plant 1 (1 {why}), "
                                             f"controller 1 (1 {why})")  # the text output
    for node in ("plant", "controller"):
        st = json.loads((tmp_path / f"{node}.status.json").read_text())
        assert st["status"] == "ok" and st["auth"] == ("hmac-sha256" if keyed else "none")
        assert st["rejected"][why] == 1 and st["rejected"]["total"] == 1, st["rejected"]
