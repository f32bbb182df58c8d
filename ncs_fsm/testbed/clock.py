"""Absolute-deadline pacer for the real-time nodes (the xPC kernel's fixed step).

The deadline of step ``k`` is always computed as ``t0 + k * period`` from the
integer ``k`` and an integer period in nanoseconds -- never by accumulating float
increments and never with a fixed relative ``sleep(period)``.  Waiting therefore
cannot drift: a late wake-up delays one step, not all the following ones.
(The period is quantised to whole nanoseconds; 0.01 s is exact.)

The pacer is a thin strategy: :class:`Pacer` holds all bookkeeping (deadlines,
lateness, task execution time, overruns, skipped steps) and two subclasses
differ only in how they wait:

* :class:`SimulatedClock` keeps virtual time and never waits: offline runs and
  tests.  :meth:`SimulatedClock.advance` stands for time spent in the step body.
* :class:`WallClock` reads ``time.perf_counter_ns`` (CLOCK_MONOTONIC on Linux),
  sleeps until ``spin_s`` before the deadline and busy-waits the rest.

Usage::

    pacer = WallClock(0.01)
    pacer.start()
    for _ in range(n):
        k = pacer.wait_next()      # returns at deadline(k); lateness recorded
        ...                        # step body (optionally pacer.mark_start() first)
        pacer.mark_end()           # TET = end - start; overrun if end > deadline(k+1)
    summary = pacer.summary()

Overruns (the xPC "CPU overload"): a step overruns when its body ends after the
deadline of the next step.  What happens next is the :class:`OverrunPolicy`:

* ``SKIP`` (default) behaves like one edge-triggered interrupt line: timer ticks
  that passed while the CPU was busy collapse into one pending tick.  The most
  recent due step runs at once (late), the older missed ones are skipped and
  counted in ``skipped``.  Step indices stay on the master's time grid, so a
  consumer sees a gap in ``k`` instead of a time-shifted schedule.
* ``RUN_LATE`` runs every step, back to back, until the schedule has caught up.
"""

from __future__ import annotations

import time
from array import array
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

import numpy as np

_NS_PER_S = 1_000_000_000
# Spin window: must exceed the timer wake-up latency of a plain sleep, measured
# at 0.2-0.4 ms (median / p99) on the project's 2-vCPU VM; 0.5 ms costs 5 % of
# one CPU at 100 Hz.
DEFAULT_SPIN_S = 0.0005


class OverrunPolicy(str, Enum):
    SKIP = "skip"
    RUN_LATE = "run_late"


@dataclass(frozen=True, slots=True)
class PacerSummary:
    """Timing figures of a run.  Milliseconds; NaN when no step was recorded.

    ``completed`` counts steps whose body was closed (TET samples); it is
    ``steps - 1`` while the last step is still open.
    """

    period_s: float
    steps: int  # steps started (lateness samples)
    skipped: int
    overruns: int
    lateness_median_ms: float
    lateness_p99_ms: float
    lateness_max_ms: float
    tet_median_ms: float
    tet_p99_ms: float
    tet_max_ms: float
    completed: int


def _stats_ms(values: array) -> tuple[float, float, float]:
    if len(values) == 0:
        nan = float("nan")
        return nan, nan, nan
    a = np.frombuffer(values, dtype=np.int64).astype(np.float64) / 1e6
    return float(np.median(a)), float(np.percentile(a, 99)), float(a.max())


def period_to_ns(period_s: float) -> int:
    """Round a period in seconds to whole nanoseconds (must be > 0)."""
    ns = round(period_s * _NS_PER_S)
    if ns <= 0:
        raise ValueError(f"period must be positive, got {period_s!r}")
    return int(ns)


class Pacer:
    """Deadline bookkeeping shared by every clock; subclasses implement waiting."""

    def __init__(
        self,
        period_s: float,
        *,
        time_ns: Callable[[], int],
        policy: OverrunPolicy = OverrunPolicy.SKIP,
    ) -> None:
        self._period_ns = period_to_ns(period_s)
        self._time_ns = time_ns
        self.policy = OverrunPolicy(policy)
        self._t0: int | None = None
        self._k: int | None = None
        self._start: int = 0
        self._open = False
        self._lateness = array("q")
        self._tet = array("q")
        self._overruns = 0
        self._skipped = 0

    # -- time and deadlines -------------------------------------------------
    @property
    def period_ns(self) -> int:
        return self._period_ns

    @property
    def period_s(self) -> float:
        return self._period_ns / _NS_PER_S

    def now_ns(self) -> int:
        return self._time_ns()

    @property
    def t0_ns(self) -> int:
        if self._t0 is None:
            raise RuntimeError("pacer not started")
        return self._t0

    def deadline_ns(self, k: int) -> int:
        """Absolute deadline of step ``k``: ``t0 + k * period`` in integer ns."""
        if isinstance(k, bool) or not isinstance(k, int):
            raise TypeError("step index must be an int")
        return self.t0_ns + k * self._period_ns

    def start(self, t0_ns: int | None = None) -> int:
        """Fix ``t0`` (default: one period from now, so step 0 is paced too)."""
        self._t0 = self.now_ns() + self._period_ns if t0_ns is None else int(t0_ns)
        self._k = None
        self._open = False
        return self._t0

    # -- stepping -------------------------------------------------------------
    @property
    def k(self) -> int | None:
        """Index of the current (last started) step, None before the first one."""
        return self._k

    def wait_next(self) -> int:
        """Close the current step if still open, wait for the next deadline, return k."""
        if self._t0 is None:
            self.start()
        now = self.now_ns()
        if self._open:
            self._finish(now)
        nk = 0 if self._k is None else self._k + 1
        if self.policy is OverrunPolicy.SKIP and now > self.t0_ns:
            due = (now - self.t0_ns) // self._period_ns
            if due > nk:
                self._skipped += due - nk
                nk = due
        deadline = self.deadline_ns(nk)
        wake = self._wait_until(deadline)
        self._k = nk
        self._start = wake
        self._open = True
        self._lateness.append(wake - deadline)
        return nk

    def mark_start(self) -> None:
        """Optional: start the TET measurement later than the wake-up."""
        if not self._open:
            raise RuntimeError("mark_start() outside a step")
        self._start = self.now_ns()

    def mark_end(self) -> None:
        """End of the step body: records TET and checks for an overrun."""
        if not self._open:
            raise RuntimeError("mark_end() outside a step (or called twice)")
        self._finish(self.now_ns())

    def _finish(self, end: int) -> None:
        assert self._k is not None
        self._tet.append(max(0, end - self._start))
        if end > self.deadline_ns(self._k + 1):
            self._overruns += 1
        self._open = False

    # -- results --------------------------------------------------------------
    @property
    def overruns(self) -> int:
        return self._overruns

    @property
    def skipped(self) -> int:
        return self._skipped

    @property
    def steps(self) -> int:
        return len(self._lateness)

    def lateness_ns(self) -> np.ndarray:
        return np.array(self._lateness, dtype=np.int64)

    def tet_ns(self) -> np.ndarray:
        return np.array(self._tet, dtype=np.int64)

    def summary(self) -> PacerSummary:
        lat = _stats_ms(self._lateness)
        tet = _stats_ms(self._tet)
        return PacerSummary(
            period_s=self.period_s,
            steps=self.steps,
            skipped=self._skipped,
            overruns=self._overruns,
            lateness_median_ms=lat[0],
            lateness_p99_ms=lat[1],
            lateness_max_ms=lat[2],
            tet_median_ms=tet[0],
            tet_p99_ms=tet[1],
            tet_max_ms=tet[2],
            completed=len(self._tet),
        )

    # -- strategy -------------------------------------------------------------
    def _wait_until(self, deadline_ns: int) -> int:  # pragma: no cover - abstract
        """Block until ``deadline_ns`` (return at once if passed); return wake time."""
        raise NotImplementedError


class SimulatedClock(Pacer):
    """Virtual time: waiting jumps straight to the deadline.

    ``wake_delay_ns(k_deadline_ns) -> ns`` optionally adds a wake-up latency after
    each deadline (for tests of the statistics); :meth:`advance` models time
    spent in a step body.
    """

    def __init__(
        self,
        period_s: float,
        *,
        start_ns: int = 0,
        policy: OverrunPolicy = OverrunPolicy.SKIP,
        wake_delay_ns: Callable[[int], int] | None = None,
    ) -> None:
        self._now = int(start_ns)
        self._wake_delay = wake_delay_ns
        super().__init__(period_s, time_ns=self._virtual_now, policy=policy)

    def _virtual_now(self) -> int:
        return self._now

    def advance(self, seconds: float = 0.0, *, ns: int = 0) -> None:
        """Let virtual time pass (e.g. the body's execution time)."""
        step = round(seconds * _NS_PER_S) + int(ns)
        if step < 0:
            raise ValueError("time cannot go backwards")
        self._now += step

    def _wait_until(self, deadline_ns: int) -> int:
        if deadline_ns > self._now:
            self._now = deadline_ns
            if self._wake_delay is not None:
                self._now += max(0, int(self._wake_delay(deadline_ns)))
        return self._now


class WallClock(Pacer):
    """Real time on ``time.perf_counter_ns``: sleep, then spin for ``spin_s``."""

    def __init__(
        self,
        period_s: float,
        *,
        spin_s: float = DEFAULT_SPIN_S,
        policy: OverrunPolicy = OverrunPolicy.SKIP,
    ) -> None:
        if spin_s < 0:
            raise ValueError("spin_s must be >= 0")
        self.spin_ns = round(spin_s * _NS_PER_S)
        super().__init__(period_s, time_ns=time.perf_counter_ns, policy=policy)

    def _wait_until(self, deadline_ns: int) -> int:
        now = time.perf_counter_ns
        t = now()
        while t < deadline_ns:
            remaining = deadline_ns - t
            if remaining > self.spin_ns:
                # Recomputed from the absolute deadline every time: no drift.
                time.sleep((remaining - self.spin_ns) / _NS_PER_S)
                t = now()
                continue
            while t < deadline_ns:
                t = now()
        return t
