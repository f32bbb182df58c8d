"""When a packet is seen by the receiver (the paper loop's links).

Rule. Each link is packet_drop -> random_delay -> (collector) -> ooo_removal -> unpack. The drop
and delay charts step every 0.01 s, ooo_removal every 0.1 s (the packet period); within a tick
the blocks run in data-flow order, so a chart sees what its upstream blocks produced in that same
tick. A packet sent at tick k (a sampling instant, k a multiple of 10) and delayed d ticks (the
random delay floored to whole 0.01 s steps) leaves random_delay at tick k + d. The collector
hands ooo_removal every packet that left random_delay since its previous step, including its own
tick, so the packet is seen (ooo output, then the held value y_rx / u_rx) at the first
ooo_removal step at or after k + d:

    seen = 10 * ceil((k + d) / 10) ticks

Delay 0: seen in the same tick it was sent. A delay in (0, 0.1] s: at the next packet instant;
a delay of exactly 0.1 s is seen exactly at the next instant (not one later). A delay in
(0.1, 0.2] s: at the instant after that. A packet that arrives at a sampling instant is used at
that instant. Other base steps: the same in seconds (ticks of the chart's 0.01 s steps).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ncs_fsm.simulate import SimulationResult, simulate

ROOT = Path(__file__).resolve().parent.parent
PAPER = str(ROOT / "charts" / "paper_loop.yaml")
HORIZON = 5.0


def seen_tick(k: int, d: int, period: int = 10) -> int:
    return period * math.ceil((k + d) / period)


def held_from(sent: np.ndarray, seen: np.ndarray, n: int) -> np.ndarray:
    """Expected held value index per tick: the sent tick of the newest packet seen so far."""
    src = np.full(n, -1, dtype=np.int64)
    for k, m in zip(sent, seen, strict=True):
        if m < n:
            src[m:] = k
    return src


def expected_hold(values: np.ndarray, src: np.ndarray, initial: float = 0.0) -> np.ndarray:
    return np.where(src >= 0, values[np.maximum(src, 0)], initial)


def constant_delay(delay: float, base_step: float | None = None) -> SimulationResult:
    return simulate(PAPER, p_drop=0.0, delay_law="constant", delay_max=delay, horizon=HORIZON,
                    base_step=base_step)


@pytest.mark.parametrize("delay,d", [(0.0, 0), (0.05, 5), (0.1, 10), (0.11, 11), (0.2, 20)])
def test_constant_delay_seen_at_first_ooo_step_at_or_after_arrival(delay: float, d: int) -> None:
    res = constant_delay(delay)
    n = res.t.size
    sent = np.arange(0, n, 10)
    for link in ("sc", "ca"):
        tr = res.traces[link]
        np.testing.assert_array_equal(tr.sent[0, :sent.size], sent)
        np.testing.assert_array_equal(tr.seen[0, 0, :sent.size], sent)  # nothing dropped
        arrived = sent + d
        s1 = tr.seen[1, 0, :sent.size]
        np.testing.assert_array_equal(s1[arrived < n], arrived[arrived < n])  # random_delay
        want = np.array([seen_tick(int(k), d) for k in sent])
        s2 = tr.seen[2, 0, :sent.size]
        np.testing.assert_array_equal(s2[want < n], want[want < n])  # ooo_removal
        assert (s2[want >= n] == -1).all()
        assert res.links[link].delay_counts.nonzero()[0].tolist() == [d]
    # the received values: y_rx holds y(k) from the tick the packet is seen, u_rx holds u(k)
    want_seen = np.array([seen_tick(int(k), d) for k in sent])
    src = held_from(sent, want_seen, n)
    np.testing.assert_array_equal(res.signals["y_rx"][0], expected_hold(res.signals["y"][0], src))
    np.testing.assert_array_equal(res.signals["u_rx"][0], expected_hold(res.signals["u"][0], src))
    # the check is sharp: one packet period later (or earlier) does not fit u_rx
    late = held_from(sent, want_seen + 10, n)
    assert not np.array_equal(res.signals["u_rx"][0], expected_hold(res.signals["u"][0], late))
    if d > 0:
        early = held_from(sent, want_seen - 10, n)
        assert not np.array_equal(res.signals["u_rx"][0],
                                  expected_hold(res.signals["u"][0], early))


def test_named_cases_of_the_rule() -> None:
    assert seen_tick(30, 0) == 30  # delay 0: the same tick
    assert seen_tick(30, 10) == 40  # exactly 0.1 s: the next packet instant
    assert seen_tick(30, 11) == 50  # 0.11 s: the one after
    assert seen_tick(30, 1) == 40
    res0, res10, res11 = constant_delay(0.0), constant_delay(0.1), constant_delay(0.11)
    for res, first in ((res0, 0), (res10, 10), (res11, 20)):
        u_rx = res.signals["u_rx"][0]
        assert (u_rx[:first] == 0.0).all()
        assert u_rx[first] == res.signals["u"][0, 0] != 0.0  # u(0) = Kp * 1 arrives here


def test_zero_delay_no_drop_equals_the_network_free_loop() -> None:
    net = constant_delay(0.0)
    wire = simulate(PAPER, horizon=HORIZON, network=False)
    for name in ("y", "u", "y_rx", "u_rx", "e"):
        np.testing.assert_array_equal(net.signals[name], wire.signals[name], err_msg=name)
    assert net.J[0] == wire.J[0]


@pytest.mark.parametrize("delay", [0.1, 0.11])
def test_rule_in_seconds_at_a_finer_base_step(delay: float) -> None:
    res = constant_delay(delay, base_step=0.005)
    assert res.scenario["base_step"] == 0.005
    tr = res.traces["sc"]
    h = 0.005
    sent_s = tr.sent[0, :10] * h
    seen_s = tr.seen[2, 0, :10] * h
    want = np.array([0.1 * math.ceil(round((s + delay) / 0.1, 9)) for s in sent_s])
    np.testing.assert_allclose(seen_s, want, rtol=0, atol=1e-12)
    coarse = constant_delay(delay)
    np.testing.assert_allclose(seen_s, coarse.traces["sc"].seen[2, 0, :10] * 0.01, atol=1e-12)


def test_random_delays_every_value_seen_is_the_packets_sample() -> None:
    res = simulate(PAPER, p_drop=0.2, horizon=HORIZON, seed=3)
    n = res.t.size
    for link, sig, src_sig in (("sc", "y_rx", "y"), ("ca", "u_rx", "u")):
        tr = res.traces[link]
        sent, s1, s2 = tr.sent[0], tr.seen[1, 0], tr.seen[2, 0]
        ok = s2 >= 0
        assert ok.sum() > 10
        # a packet passed on is passed at the first ooo step at or after its arrival
        assert (s2[ok] == np.array([seen_tick(int(a), 0) for a in s1[ok]])).all()
        assert (np.diff(s2[ok]) > 0).all()  # in increasing seq, never two at one step
        assert (ok <= (s1 >= 0)).all()
        # the held value switches to the packet's sample exactly at the tick it is seen
        src = held_from(sent[ok], s2[ok], n)
        np.testing.assert_array_equal(res.signals[sig][0],
                                      expected_hold(res.signals[src_sig][0], src))
