"""Pacer: deadline math, lateness / TET bookkeeping, overrun policies."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ncs_fsm.testbed.clock import (
    OverrunPolicy,
    PacerSummary,
    SimulatedClock,
    WallClock,
    period_to_ns,
)


def test_period_quantised_to_integer_ns() -> None:
    assert period_to_ns(0.01) == 10_000_000
    assert period_to_ns(1 / 3) == 333_333_333
    with pytest.raises(ValueError):
        period_to_ns(0.0)


def test_deadline_from_integer_k_has_no_float_drift() -> None:
    clk = SimulatedClock(0.01, start_ns=123)
    clk.start(t0_ns=1_000)
    k = 10**9  # ~116 days of 0.01 s steps
    assert clk.deadline_ns(k) == 1_000 + k * 10_000_000
    # Summing 0.01 s as floats drifts; the integer formula does not.
    assert sum([0.01] * 1000) != 10.0
    assert clk.deadline_ns(1000) - clk.deadline_ns(0) == 10 * 10**9
    with pytest.raises(TypeError):
        clk.deadline_ns(1.0)  # type: ignore[arg-type]


def test_deadline_before_start_raises() -> None:
    with pytest.raises(RuntimeError):
        SimulatedClock(0.01).deadline_ns(0)


def test_default_t0_is_one_period_ahead() -> None:
    clk = SimulatedClock(0.01, start_ns=5_000)
    assert clk.start() == 5_000 + 10_000_000


def test_simulated_steps_wake_exactly_at_deadlines() -> None:
    clk = SimulatedClock(0.01)
    clk.start(t0_ns=0)
    for expected_k in range(100):
        k = clk.wait_next()
        assert k == expected_k
        assert clk.now_ns() == clk.deadline_ns(k)
        clk.advance(0.002)  # body takes 2 ms
        clk.mark_end()
    s = clk.summary()
    assert s.steps == 100 and s.completed == 100
    assert s.overruns == 0 and s.skipped == 0
    assert s.lateness_max_ms == 0.0
    assert s.tet_median_ms == pytest.approx(2.0)
    assert s.tet_max_ms == pytest.approx(2.0)


def test_mark_start_moves_tet_origin() -> None:
    clk = SimulatedClock(0.01)
    clk.start(t0_ns=0)
    clk.wait_next()
    clk.advance(0.001)
    clk.mark_start()
    clk.advance(0.003)
    clk.mark_end()
    assert clk.tet_ns().tolist() == [3_000_000]


def test_mark_end_twice_or_outside_step_raises() -> None:
    clk = SimulatedClock(0.01)
    with pytest.raises(RuntimeError):
        clk.mark_end()
    clk.wait_next()
    clk.mark_end()
    with pytest.raises(RuntimeError):
        clk.mark_end()


def test_lateness_statistics_from_injected_wake_delay() -> None:
    rng = np.random.default_rng(7)
    delays = rng.integers(0, 300_000, size=200)  # up to 0.3 ms
    it = iter(delays.tolist())
    clk = SimulatedClock(0.01, wake_delay_ns=lambda _d: next(it))
    clk.start()  # t0 one period ahead: every step, step 0 included, is waited for
    for _ in range(200):
        clk.wait_next()
        clk.mark_end()
    s = clk.summary()
    ms = delays / 1e6
    assert s.lateness_median_ms == pytest.approx(float(np.median(ms)))
    assert s.lateness_p99_ms == pytest.approx(float(np.percentile(ms, 99)))
    assert s.lateness_max_ms == pytest.approx(float(ms.max()))
    assert np.array_equal(clk.lateness_ns(), delays)
    assert s.overruns == 0


def test_overrun_skip_policy_keeps_time_grid() -> None:
    clk = SimulatedClock(0.01, policy=OverrunPolicy.SKIP)
    clk.start(t0_ns=0)
    assert clk.wait_next() == 0
    clk.advance(0.035)  # 3.5 periods: deadlines 1, 2, 3 passed
    clk.mark_end()
    k = clk.wait_next()
    assert k == 3  # the latest due step runs now; 1 and 2 are skipped
    assert clk.lateness_ns()[-1] == 5_000_000
    clk.mark_end()
    assert clk.wait_next() == 4
    assert clk.now_ns() == clk.deadline_ns(4)
    clk.mark_end()
    s = clk.summary()
    assert (s.overruns, s.skipped, s.steps) == (1, 2, 3)


def test_overrun_run_late_policy_runs_every_step() -> None:
    clk = SimulatedClock(0.01, policy=OverrunPolicy.RUN_LATE)
    clk.start(t0_ns=0)
    clk.wait_next()
    clk.advance(0.035)
    clk.mark_end()
    ks = []
    for _ in range(4):
        ks.append(clk.wait_next())
        clk.mark_end()
    assert ks == [1, 2, 3, 4]
    lat = clk.lateness_ns().tolist()
    assert lat[1:4] == [25_000_000, 15_000_000, 5_000_000]  # catching up back to back
    assert lat[4] == 0
    s = clk.summary()
    # Steps 1 and 2 end (at once) after their next deadline too.
    assert s.overruns == 3 and s.skipped == 0


def test_body_ending_exactly_at_next_deadline_is_not_an_overrun() -> None:
    clk = SimulatedClock(0.01)
    clk.start(t0_ns=0)
    clk.wait_next()
    clk.advance(0.01)
    clk.mark_end()
    clk.wait_next()
    clk.advance(0.01, ns=1)
    clk.mark_end()
    assert clk.overruns == 1


def test_unclosed_step_is_closed_by_wait_next() -> None:
    clk = SimulatedClock(0.01)
    clk.start(t0_ns=0)
    clk.wait_next()
    clk.advance(0.004)
    clk.wait_next()  # closes step 0 implicitly
    assert clk.tet_ns().tolist() == [4_000_000]
    s = clk.summary()
    assert s.steps == 2 and s.completed == 1


def test_empty_summary_is_nan() -> None:
    s = SimulatedClock(0.01).summary()
    assert isinstance(s, PacerSummary)
    assert s.steps == 0 and math.isnan(s.lateness_p99_ms) and math.isnan(s.tet_max_ms)


def test_wallclock_short_run_summary_is_consistent() -> None:
    """50 steps at 100 Hz on the real clock; only load-independent facts are asserted."""
    clk = WallClock(0.01, spin_s=0.0002)
    t0 = clk.start()
    seen: list[int] = []
    while len(seen) < 50:
        k = clk.wait_next()
        seen.append(k)
        assert clk.now_ns() >= clk.deadline_ns(k)  # never wakes early
        clk.mark_end()
    s = clk.summary()
    assert s.steps == 50 and s.completed == 50
    assert seen == sorted(set(seen))  # strictly increasing step indices
    assert seen[-1] == 49 + s.skipped
    assert s.lateness_median_ms >= 0 and s.lateness_max_ms >= s.lateness_p99_ms
    assert s.tet_median_ms >= 0 and s.tet_max_ms >= s.tet_p99_ms >= 0
    assert (clk.lateness_ns() >= 0).all()
    assert clk.now_ns() >= t0 + 49 * 10_000_000


def test_wallclock_rejects_negative_spin() -> None:
    with pytest.raises(ValueError):
        WallClock(0.01, spin_s=-1)
