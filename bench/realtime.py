"""Real-time benchmark of the test-bed timing layer (paper section III-B).

A master process paces steps with :class:`ncs_fsm.testbed.clock.WallClock` and
sends a SYNC pulse every step to a slave *process*, which blocks on its sync
socket (:class:`ncs_fsm.testbed.transport.SyncReceiver`) and acknowledges each
pulse with a DATA packet whose tick is its receive time.  Both processes read
the same CLOCK_MONOTONIC, so receive time minus send time is the one-way UDP
latency on loopback.

Printed: at ``--rate`` (100 Hz) over ``--seconds`` (60): lateness median / p99
/ max, overruns, skipped steps, TET; SYNC one-way latency and ack round trip;
a short DATA link test; then the highest step rate in ``--search`` sustained
with zero overruns and zero skipped steps (``--search-seconds`` each); last, the
real nodes (``ncs-fsm testbed run``: plant and controller processes with the
paper's charts, 100 Hz) for ``--nodes-seconds`` (60) of plant time, pinned to
separate CPUs (the default) and not pinned, side by side, with the hypervisor
steal time of each run, and pinned with every other spin of ``--nodes-spin``.

First, the machine's own floor (``ncs-fsm testbed stallcheck``, run before this process pins
itself or takes a real-time priority): a pure spin loop (no syscalls, no sockets, no sleeping)
at normal priority, pinned to each CPU in turn, then on all CPUs at once, for
``--probe-seconds`` each, counts the gaps in its reading of the clock: time during which the
loop did not run. A step in progress during a gap longer than its period overruns, whatever
the program; the counts say how often such gaps occur here, with the hypervisor steal time.

    python bench/realtime.py --seconds 20
    python bench/realtime.py --seconds 20 --fifo 50 --pin   # SCHED_FIFO, pinned CPUs
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from ncs_fsm.testbed.clock import DEFAULT_SPIN_S, PacerSummary, WallClock  # noqa: E402
from ncs_fsm.testbed.linktest import run_linktest  # noqa: E402
from ncs_fsm.testbed.stallcheck import (  # noqa: E402
    available_cpus,
    run_stallcheck,
    steal_ms,
    steal_since,
)
from ncs_fsm.testbed.transport import (  # noqa: E402
    Received,
    SyncReceiver,
    SyncStatus,
    UdpEndpoint,
)
from ncs_fsm.testbed.wire import DataMsg  # noqa: E402

MASTER, SLAVE = 1, 2
ACK_LINK = 0xACC


@dataclass(frozen=True)
class Session:
    rate_hz: float
    pacer: PacerSummary
    pulses: int
    acks: int
    one_way_ms: np.ndarray
    slave_exit: int | None
    late_over_0_1ms: int
    late_over_1ms: int


def _addr(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    return host, int(port)


def _realtime_setup(fifo: int | None, cpu: int | None) -> str:
    notes = []
    if cpu is not None and hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, {cpu})
            notes.append(f"cpu{cpu}")
        except OSError as exc:
            notes.append(f"affinity failed ({exc.strerror})")
    if fifo is not None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(fifo))
            notes.append(f"SCHED_FIFO {fifo}")
        except (OSError, AttributeError) as exc:
            notes.append(f"SCHED_FIFO failed ({exc})")
    return ", ".join(notes) or "default scheduling"


# -- slave process -----------------------------------------------------------------
def slave_main(a: argparse.Namespace) -> int:
    _realtime_setup(a.fifo, 0 if a.pin else None)
    gc.disable()
    with SyncReceiver(
        SLAVE, accept_from=[_addr(a.sync_from)], peer_node=MASTER, silence_timeout_s=a.silence
    ) as rx:
        rx.set_peer(_addr(a.ack_to), accept=False)
        sys.stdout.write(f"{rx.address[0]}:{rx.address[1]}\n")
        sys.stdout.flush()
        while True:
            w = rx.wait_pulse()
            if w.status is SyncStatus.PEER_GONE:
                return 3
            assert w.pulse is not None and w.k is not None
            rx.send(DataMsg(SLAVE, ACK_LINK, w.k, w.pulse.rx_ns, 0.0))
            if w.status is SyncStatus.STOP:
                return 0


# -- the machine's floor --------------------------------------------------------------
GAP_EDGES_MS = (0.1, 1.0, 5.0, 10.0)


def print_stall_probe(cpus: list[int], seconds: float) -> None:
    print(f"\n## the machine's floor: a pure spin loop pinned to a CPU, {seconds:g} s each "
          "(ncs-fsm testbed stallcheck)")
    print("spinning on      cpu   gaps>" + "  gaps>".join(f"{e:g}ms" for e in GAP_EDGES_MS)
          + "  longest_ms  steal_ms")
    for r in run_stallcheck(cpus, seconds):
        counts = "".join(f"  {r.count_over(e):{len(f'gaps>{e:g}ms')}d}" for e in GAP_EDGES_MS)
        st = f"{r.steal_ms:8.0f}" if r.steal_ms is not None else "     n/a"
        label = f"all {len(cpus)} CPUs" if r.together else "one CPU"
        print(f"{label:15s} {r.cpu:4d} {counts}  {r.longest_ms:10.2f}  {st}")
    print("a step in progress during a gap longer than its period overruns; steal_ms is for the "
          "whole machine over each check (the same on every row of the all-CPU check)")


# -- master side -----------------------------------------------------------------------
def run_session(rate_hz: float, seconds: float, a: argparse.Namespace) -> Session:
    n = max(1, round(rate_hz * seconds))
    with UdpEndpoint(MASTER, kinds=()) as sync_tx, UdpEndpoint(MASTER) as ack_rx:
        argv = [
            sys.executable,
            str(Path(__file__).resolve()),
            "--role",
            "slave",
            "--sync-from",
            f"{sync_tx.address[0]}:{sync_tx.address[1]}",
            "--ack-to",
            f"{ack_rx.address[0]}:{ack_rx.address[1]}",
            "--silence",
            "3.0",
        ]
        if a.fifo is not None:
            argv += ["--fifo", str(a.fifo)]
        if a.pin:
            argv += ["--pin"]
        slave = subprocess.Popen(argv, stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True)
        try:
            assert slave.stdout is not None
            line = slave.stdout.readline().strip()
            if not line:
                raise RuntimeError("slave did not start")
            slave_addr = _addr(line)
            sync_tx.set_peer(slave_addr, accept=False)
            ack_rx.allow_sender(slave_addr)
            send_ns = np.zeros(n + 1, dtype=np.int64)
            one_way: list[int] = []

            def take(acks: list[Received]) -> None:
                for r in acks:
                    m = r.message
                    if isinstance(m, DataMsg) and m.seq <= n and send_ns[m.seq]:
                        one_way.append(m.tick - int(send_ns[m.seq]))

            pacer = WallClock(1.0 / rate_hz, spin_s=a.spin_ms / 1000.0)
            gc_was = gc.isenabled()
            if a.no_gc:
                gc.collect()
                gc.disable()
            pacer.start()
            pulses = 0
            try:
                while True:
                    k = pacer.wait_next()
                    last = k >= n  # the final step sends the stop pulse
                    send_ns[min(k, n)] = time.perf_counter_ns()
                    sync_tx.send_sync(min(k, n), stop=last)
                    pulses += 1
                    take(ack_rx.drain())
                    pacer.mark_end()
                    if last:
                        break
            finally:
                if gc_was:
                    gc.enable()
            deadline = time.monotonic() + 1.0
            while time.monotonic() < deadline:
                rec = ack_rx.recv(deadline - time.monotonic())
                if rec is None:
                    break
                take([rec])
                if rec.message.seq == n:  # type: ignore[union-attr]
                    break
            try:
                code: int | None = slave.wait(5.0)
            except subprocess.TimeoutExpired:
                code = None
        finally:
            if slave.poll() is None:
                slave.kill()
                slave.wait()
            if slave.stdout is not None:
                slave.stdout.close()
    lat = pacer.lateness_ns()
    return Session(
        rate_hz,
        pacer.summary(),
        pulses,
        len(one_way),
        np.asarray(one_way) / 1e6,
        code,
        int((lat > 100_000).sum()),
        int((lat > 1_000_000).sum()),
    )


def nodes_run(seconds: float, pin: bool, spin_s: float | None = None
              ) -> tuple[dict[str, Any], float | None]:
    """``ncs-fsm testbed run`` for ``seconds`` of plant time: its JSON summary and the
    hypervisor steal time (ms) during it."""
    argv = [sys.executable, "-m", "ncs_fsm.cli", "testbed", "run", "--horizon", repr(seconds),
            "--json", "--pin" if pin else "--no-pin"]
    if spin_s is not None:
        argv += ["--spin", repr(spin_s)]
    s0 = steal_ms()
    proc = subprocess.run(argv, capture_output=True, text=True, check=False, cwd=str(ROOT))
    steal = steal_since(s0)
    if proc.returncode != 0:
        raise RuntimeError(f"testbed run failed ({proc.returncode}): {proc.stderr.strip()}")
    return json.loads(proc.stdout.strip().splitlines()[-1]), steal


def _pct(x: np.ndarray) -> str:
    if x.size == 0:
        return "n/a"
    return f"median {np.median(x):.3f}  p99 {np.percentile(x, 99):.3f}  max {x.max():.3f} ms"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--role", choices=("master", "slave"), default="master")
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--rate", type=float, default=100.0)
    p.add_argument("--search", default="100,200,500,1000,2000,5000")
    p.add_argument("--search-seconds", type=float, default=3.0)
    p.add_argument("--spin-ms", type=float, default=DEFAULT_SPIN_S * 1000.0)
    p.add_argument("--fifo", type=int, default=None, help="SCHED_FIFO priority (root)")
    p.add_argument("--pin", action="store_true", help="pin master to cpu1, slave to cpu0")
    p.add_argument("--no-gc", action="store_true", help="disable the GC in the timed loop")
    p.add_argument("--nodes-spin", default="",
                   help="more spins (s, comma-separated) for pinned real-node runs, e.g. 0.002")
    p.add_argument("--nodes-seconds", type=float, default=60.0,
                   help="plant time of the real-node runs (0: skip them)")
    p.add_argument("--probe-seconds", type=float, default=20.0,
                   help="seconds of the spin probe per CPU (0: skip it)")
    p.add_argument("--sync-from", default="")
    p.add_argument("--ack-to", default="")
    p.add_argument("--silence", type=float, default=3.0)
    a = p.parse_args()
    if a.role == "slave":
        return slave_main(a)

    cpus = available_cpus()  # before pinning: the floor is checked on every CPU
    setup = _realtime_setup(a.fifo, 1 if a.pin else None)
    print(
        f"# ncs_fsm real-time bench: {os.cpu_count()} CPUs, Python "
        f"{sys.version.split()[0]}, {setup}, spin {a.spin_ms} ms, "
        f"gc {'off' if a.no_gc else 'on'} in loop"
    )
    if a.probe_seconds > 0:
        print_stall_probe(cpus, a.probe_seconds)
    steal0 = steal_ms()
    s = run_session(a.rate, a.seconds, a)
    steal = steal_since(steal0)
    ps = s.pacer
    print(f"\n## {a.rate:g} Hz for {a.seconds:g} s: master SYNC every step -> slave process ack")
    print(f"steps {ps.steps} (incl. final stop step)  overruns {ps.overruns}  skipped {ps.skipped}")
    print(
        f"lateness  median {ps.lateness_median_ms:.4f}  p99 {ps.lateness_p99_ms:.4f}  "
        f"max {ps.lateness_max_ms:.4f} ms"
    )
    print(f"steps later than 0.1 ms: {s.late_over_0_1ms}, later than 1 ms: {s.late_over_1ms}")
    print(
        f"TET       median {ps.tet_median_ms:.4f}  p99 {ps.tet_p99_ms:.4f}  "
        f"max {ps.tet_max_ms:.4f} ms"
    )
    print(f"SYNC one-way (master send -> slave receive): {_pct(s.one_way_ms)}")
    print(f"pulses {s.pulses}  acks {s.acks}  slave exit {s.slave_exit}")
    if steal is not None:
        print(f"hypervisor steal during the run (all CPUs, /proc/stat): {steal:.0f} ms")

    lt = run_linktest(a.rate, min(a.seconds, 10.0), mode="process")
    print(f"\n## DATA link test, {a.rate:g} Hz for {lt.duration_s:g} s, receiver process")
    print(
        f"sent {lt.sent}  received {lt.received}  lost {lt.lost}  "
        f"reordered {lt.reordered}  duplicates {lt.duplicates}"
    )
    print(
        f"one-way median {lt.latency_median_ms:.3f}  p99 {lt.latency_p99_ms:.3f}  "
        f"max {lt.latency_max_ms:.3f} ms  jitter {lt.jitter_ms:.4f} ms"
    )

    print(f"\n## step-rate search, {a.search_seconds:g} s each")
    print(
        "rate_Hz  overruns  skipped  late_p99_ms  late_max_ms  tet_p99_ms  tet_max_ms  acks/pulses"
    )
    best = None
    for rate in (float(r) for r in a.search.split(",") if r.strip()):
        r = run_session(rate, a.search_seconds, a)
        q = r.pacer
        ok = q.overruns == 0 and q.skipped == 0
        print(
            f"{rate:7g}  {q.overruns:8d}  {q.skipped:7d}  {q.lateness_p99_ms:11.4f}  "
            f"{q.lateness_max_ms:11.4f}  {q.tet_p99_ms:10.4f}  {q.tet_max_ms:10.4f}"
            f"  {r.acks}/{r.pulses}"
            f"{'' if ok else '  <- fails'}"
        )
        if ok:
            best = rate if best is None else max(best, rate)
    print(
        f"highest rate with zero overruns: {best:g} Hz"
        if best
        else "highest rate with zero overruns: none of the tested rates"
    )
    if a.nodes_seconds > 0:
        print(f"\n## the real nodes: ncs-fsm testbed run, 100 Hz, {a.nodes_seconds:g} s of plant "
              "time (paper charts in both nodes)")
        print("pinning        spin_ms  overruns  late_replies  late_median_ms  late_p99_ms  "
              "late_max_ms  tet_median_ms  tet_p99_ms  tet_max_ms  steal_ms  J")
        runs: list[tuple[bool, float]] = [(True, DEFAULT_SPIN_S), (False, DEFAULT_SPIN_S)]
        runs += [(True, float(x)) for x in a.nodes_spin.split(",") if x.strip()]
        for pin, spin in runs:
            d, steal = nodes_run(a.nodes_seconds, pin, spin)
            f = {k: float(d[k]) for k in ("lateness_median_ms", "lateness_p99_ms",
                                          "lateness_max_ms", "tet_median_ms", "tet_p99_ms",
                                          "tet_max_ms", "J_mean")}
            st = f"{steal:8.0f}" if steal is not None else "     n/a"
            print(f"{'separate CPUs' if pin else 'not pinned':13s} {spin * 1e3:8g}  "
                  f"{d['overruns']:8d}  "
                  f"{d['late_replies']:12d}  {f['lateness_median_ms']:14.4f}  "
                  f"{f['lateness_p99_ms']:11.4f}  {f['lateness_max_ms']:11.4f}  "
                  f"{f['tet_median_ms']:13.4f}  {f['tet_p99_ms']:10.4f}  {f['tet_max_ms']:10.4f}  "
                  f"{st}  {f['J_mean']:.10f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
