"""How long this machine holds a busy program off its CPU: the floor under any real-time step.

A spin loop pinned to one CPU reads the monotonic clock as fast as it can, with no system calls,
no sockets and no sleeping. A gap between two successive readings is time in which the loop did
not run: an interrupt, another task on that CPU, or the hypervisor giving the virtual CPU to
another guest. No program can finish a step inside a gap longer than its step period, so on a
machine where such gaps occur, "0 overruns" is out of reach for any test-bed, however it is
written. The paper tests its Ethernet link before trusting it (``testbed linktest``); this tests
the CPUs the same way.

Each CPU is checked in a process of its own (``multiprocessing`` with ``spawn``), one CPU at a
time and then, optionally, all of them at once (a machine with a CPU quota below its CPU count
stalls only when several CPUs are busy together).
"""

from __future__ import annotations

import gc
import multiprocessing
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["StallReport", "available_cpus", "run_stallcheck", "spin", "steal_ms"]

GAP_MIN_MS = 0.1  # shorter gaps (timer interrupts, a few microseconds) are not recorded


@dataclass(frozen=True)
class StallReport:
    """The gaps one spin loop saw on one CPU (every gap longer than ``GAP_MIN_MS``, in ms)."""

    cpu: int
    seconds: float
    together: bool  # spun while every checked CPU spun too
    gaps_ms: tuple[float, ...]
    steal_ms: float | None  # hypervisor steal over the whole machine during the check

    @property
    def longest_ms(self) -> float:
        return max(self.gaps_ms, default=0.0)

    def count_over(self, ms: float) -> int:
        return sum(1 for g in self.gaps_ms if g > ms)

    def summary(self, period_ms: float) -> dict[str, float | int | bool | None]:
        """Counts for a step period of ``period_ms`` (gaps over 1 ms, over a period)."""
        return {"cpu": self.cpu, "seconds": self.seconds, "together": self.together,
                "gaps_over_1ms": self.count_over(1.0), "gaps_over_period": self.count_over(
                    period_ms), "period_ms": period_ms, "longest_ms": self.longest_ms,
                "steal_ms": self.steal_ms}


def available_cpus() -> list[int]:
    return sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else [0]


def steal_ms() -> float | None:
    """CPU time the hypervisor gave to other guests (all CPUs, /proc/stat "steal"), in ms;
    None where the kernel does not report it."""
    try:
        with open("/proc/stat", encoding="ascii") as f:
            fields = f.readline().split()
        return int(fields[8]) * 1000.0 / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def spin(cpu: int, seconds: float) -> list[float]:
    """Spin on ``cpu`` for ``seconds``; the gaps (ms) longer than ``GAP_MIN_MS``. Pins the
    calling process (run it in a process of its own)."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {cpu})
    gc.disable()
    clock = time.perf_counter
    limit = GAP_MIN_MS / 1e3
    gaps: list[float] = []
    last = clock()
    end = last + seconds
    while last < end:
        now = clock()
        if now - last > limit:
            gaps.append((now - last) * 1e3)
        last = now
    return gaps


def _group(cpus: Sequence[int], seconds: float, together: bool) -> list[StallReport]:
    ctx = multiprocessing.get_context("spawn")
    s0 = steal_ms()
    with ctx.Pool(len(cpus)) as pool:
        gaps = pool.starmap(spin, [(c, seconds) for c in cpus])
    s1 = steal_ms()
    steal = s1 - s0 if s0 is not None and s1 is not None else None
    return [StallReport(c, seconds, together, tuple(g), steal)
            for c, g in zip(cpus, gaps, strict=True)]


def run_stallcheck(cpus: Sequence[int], seconds: float, together: bool = True
                   ) -> list[StallReport]:
    """Each CPU of ``cpus`` alone for ``seconds``, then (``together``, and more than one CPU)
    all at once."""
    allowed = set(available_cpus())
    bad = [c for c in cpus if c not in allowed]
    if bad:
        raise ValueError(f"CPU {bad[0]} is not available here (allowed: "
                         f"{', '.join(map(str, sorted(allowed)))})")
    if seconds <= 0:
        raise ValueError("seconds must be positive")
    reports = [r for c in cpus for r in _group([c], seconds, False)]
    if together and len(cpus) > 1:
        reports += _group(list(cpus), seconds, True)
    return reports
