"""charts/random_delay.yaml (paper Fig. 4): exact quantised delays, bounds, reordering, no loss,
the mean of each delay law."""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
import splitmix_reference as ref
from conftest import NO_PACKET, instance, packet, same_packet
from hypothesis import given, settings
from hypothesis import strategies as st

from ncs_fsm.engine.instance import ChartInstance
from ncs_fsm.packets import Packet

H = 0.01  # the chart's sample time (s)


@dataclass
class Trace:
    sent: dict[int, Packet] = field(default_factory=dict)  # seq -> packet
    queued: dict[int, tuple[int, float]] = field(default_factory=dict)  # seq -> (tick, delay)
    left: list[tuple[int, Packet]] = field(default_factory=list)  # (tick, packet), output order
    last: dict[str, Any] = field(default_factory=dict)

    def order(self) -> list[int]:
        return [p.seq for _, p in self.left]


def _simulate(inst: ChartInstance, arrivals: list[Packet | None], flush: int = 40) -> Trace:
    """Step once per entry of ``arrivals`` (None: no packet), then ``flush`` empty ticks."""
    tr = Trace()
    for k, p in enumerate([*arrivals, *([None] * flush)]):
        o = inst.step({"inp": p if p is not None else NO_PACKET})
        if p is not None and p.valid:
            tr.sent[p.seq] = p
            tr.queued[p.seq] = (k, o["delay"])
        tr.left.extend((k, q) for q in o["out"].packets())
        tr.last = o
    return tr


def _periodic(n: int, period: int = 10) -> list[Packet | None]:
    """A packet every ``period`` chart steps (the paper's 0.1 s packet period)."""
    out: list[Packet | None] = []
    for i in range(n):
        out.append(packet(i, stamp=i * period * H, value=float(i) ** 2))
        out.extend([None] * (period - 1))
    return out


def _steps(delay: float) -> int:
    s = round(delay / H)
    assert abs(delay / H - s) < 1e-9, f"delay {delay} is not a whole number of chart steps"
    return s


def _check_exact_delays(tr: Trace) -> None:
    for k, p in tr.left:
        k0, delay = tr.queued[p.seq]
        assert k == k0 + _steps(delay), (p.seq, k0, delay, k)
        assert same_packet(p, tr.sent[p.seq])


def test_defaults() -> None:
    inst = instance("random_delay")
    assert inst.params == {"delay_max": 0.2, "delay_mean": 0.1, "law": "uniform",
                           "queue_size": 16, "out_width": 8}


@pytest.mark.parametrize("law", ["uniform", "exponential", "constant"])
def test_each_packet_leaves_after_its_quantised_delay(law: str) -> None:
    tr = _simulate(instance("random_delay", seed=4, law=law), _periodic(300))
    assert len(tr.left) == 300
    _check_exact_delays(tr)
    delays = [d for _, d in tr.queued.values()]
    assert all(0.0 <= d <= 0.2 for d in delays)
    if law == "constant":
        assert set(delays) == {20 * H}


@pytest.mark.parametrize(("bound", "steps"), [(0.2, 20), (0.057, 5), (0.05, 5), (0.009, 0),
                                              (0.0, 0)])
def test_quantisation_rounds_down(bound: float, steps: int) -> None:
    tr = _simulate(instance("random_delay", law="constant", delay_max=bound), _periodic(5))
    assert [k - tr.queued[p.seq][0] for k, p in tr.left] == [steps] * 5
    assert [d for _, d in tr.queued.values()] == pytest.approx([steps * H] * 5, abs=1e-12)


@pytest.mark.parametrize("law", ["uniform", "exponential"])
@pytest.mark.parametrize("bound", [0.2, 0.05, 0.013])
def test_delays_within_bound(law: str, bound: float) -> None:
    tr = _simulate(instance("random_delay", seed=9, law=law, delay_max=bound,
                            delay_mean=0.03), _periodic(400))
    delays = np.array([d for _, d in tr.queued.values()])
    assert delays.min() >= 0.0 and delays.max() <= bound + 1e-12
    assert np.unique(delays).size >= min(3, math.floor(bound / H) + 1)
    _check_exact_delays(tr)


def _inversions(order: list[int]) -> int:
    return sum(1 for a, b in zip(order, order[1:], strict=False) if b < a)


def test_reordering_when_bound_exceeds_packet_period() -> None:
    for law in ("uniform", "exponential"):
        tr = _simulate(instance("random_delay", seed=1, law=law, delay_max=0.2),
                       _periodic(300))
        assert _inversions(tr.order()) > 10, law
        assert sorted(tr.order()) == list(range(300))


@pytest.mark.parametrize(("law", "bound"), [("uniform", 0.05), ("exponential", 0.09),
                                            ("constant", 0.2), ("uniform", 0.099)])
def test_no_reordering_below_packet_period(law: str, bound: float) -> None:
    tr = _simulate(instance("random_delay", seed=1, law=law, delay_max=bound), _periodic(300))
    assert tr.order() == list(range(300))


def test_no_loss_no_duplicates() -> None:
    arrivals: list[Packet | None] = [packet(i) if i % 3 else None for i in range(3000)]
    inst = instance("random_delay", seed=12, out_width=32)
    tr = _simulate(inst, arrivals)
    assert Counter(tr.order()) == Counter(p.seq for p in arrivals if p is not None)
    assert (tr.last["n_in"], tr.last["n_out"], tr.last["overflow"]) == (2000, 2000, 0)
    _check_exact_delays(tr)
    assert _inversions(tr.order()) > 0


def test_overflow_is_counted() -> None:
    every_tick: list[Packet | None] = [packet(i) for i in range(300)]
    small_queue = _simulate(instance("random_delay", seed=2, law="constant", queue_size=3),
                            every_tick)
    narrow = _simulate(instance("random_delay", seed=2, out_width=1), every_tick)
    for tr in (small_queue, narrow):
        o = tr.last
        assert o["overflow"] > 0 and o["n_in"] == 300
        assert o["n_in"] == o["n_out"] + o["overflow"]
        assert len(tr.left) == o["n_out"] and len(set(tr.order())) == o["n_out"]
    _check_exact_delays(small_queue)


def _quantised_moments(law: str, bound: float, mean: float) -> tuple[float, float]:
    """Mean and standard deviation (s) of floor(D / H) * H for the law of D on [0, bound]."""
    n = math.floor(bound / H + 1e-9)
    if law == "constant":
        return n * H, 0.0
    if law == "uniform":
        tail = [1.0 - k * H / bound for k in range(1, n + 1)]  # P(D >= kH)
    else:
        z = 1.0 - math.exp(-bound / mean)
        tail = [1.0 - (1.0 - math.exp(-k * H / mean)) / z for k in range(1, n + 1)]
    m1 = sum(tail)  # E[S] = sum P(S >= k)
    m2 = sum((2 * k - 1) * t for k, t in enumerate(tail, start=1))  # E[S^2]
    return m1 * H, math.sqrt(max(m2 - m1 * m1, 0.0)) * H


@pytest.mark.parametrize(("law", "bound", "mean"), [
    ("uniform", 0.2, 0.1), ("exponential", 0.2, 0.1), ("exponential", 0.2, 0.03),
    ("constant", 0.2, 0.1), ("uniform", 0.05, 0.1), ("constant", 0.057, 0.1),
])
def test_mean_delay_of_each_law(law: str, bound: float, mean: float) -> None:
    n = 5000
    inst = instance("random_delay", seed=77, law=law, delay_max=bound, delay_mean=mean,
                    out_width=64, queue_size=64)
    delays = np.empty(n)
    for k in range(n):  # one packet per tick (up to 21 in flight): many samples quickly
        delays[k] = inst.step({"inp": packet(k)})["delay"]
    assert inst.outputs()["overflow"] == 0
    mu, sd = _quantised_moments(law, bound, mean)
    assert abs(delays.mean() - mu) <= 5 * sd / math.sqrt(n) + 1e-12, (delays.mean(), mu)
    assert abs(delays.std() - sd) <= 0.1 * sd + 1e-12


def test_uniform_mean_is_that_of_the_floor() -> None:
    """Rounding to the nearest step would give 0.1 s; the floor gives 0.095 s."""
    mu, _ = _quantised_moments("uniform", 0.2, 0.1)
    assert mu == pytest.approx(0.095)
    assert _quantised_moments("exponential", 0.2, 0.1)[0] < 0.1


@pytest.mark.parametrize("law", ["uniform", "exponential"])
def test_delays_are_the_independent_streams_draws(law: str) -> None:
    """Each packet's delay is its draw from the stream keyed by (seed, "random_delay"), computed
    here with the independent SplitMix64 of tests/splitmix_reference.py: uniform(0, delay_max) at
    site 0, or the truncated exponential by inversion of rand() at site 1, at the tick the
    packet comes in, then floor(d / 0.01 + 1e-9) steps."""
    dmax, mean = 0.35, 0.1
    tr = _simulate(instance("random_delay", seed=12, law=law, delay_max=dmax, delay_mean=mean),
                   _periodic(60))
    key = ref.key_of(12, "random_delay")
    for seq, (k, delay) in tr.queued.items():
        if law == "uniform":
            d = 0.0 + (dmax - 0.0) * ref.draw(key, k, 0, 0)
        else:
            d = -mean * math.log(1.0 - ref.draw(key, k, 1, 0) * (1.0 - math.exp(-dmax / mean)))
        assert _steps(delay) == math.floor(d / H + 1e-9), (seq, k, delay, d)
    assert len({d for _, d in tr.queued.values()}) > 15


def test_same_seed_same_delays() -> None:
    a = _simulate(instance("random_delay", seed=3), _periodic(100))
    b = _simulate(instance("random_delay", seed=3), _periodic(100))
    c = _simulate(instance("random_delay", seed=4), _periodic(100))
    assert a.queued == b.queued and a.order() == b.order()
    assert a.queued != c.queued


arrival = st.one_of(st.none(), st.builds(lambda v, s: (v, s), st.floats(-1e3, 1e3),
                                         st.floats(0, 1e3)))


@settings(max_examples=50, deadline=None)
@given(st.lists(arrival, min_size=1, max_size=150),
       st.sampled_from(["uniform", "exponential", "constant"]),
       st.floats(0.0, 0.3), st.floats(0.005, 0.3), st.integers(0, 2**32))
def test_property_arbitrary_streams(slots: list[tuple[float, float] | None], law: str,
                                    bound: float, mean: float, seed: int) -> None:
    arrivals: list[Packet | None] = [
        None if s is None else Packet(s[0], s[1], k, True) for k, s in enumerate(slots)]
    inst = instance("random_delay", seed=seed, law=law, delay_max=bound, delay_mean=mean,
                    out_width=64)
    tr = _simulate(inst, arrivals, flush=32)
    sent = [p.seq for p in arrivals if p is not None]
    assert Counter(tr.order()) == Counter(sent)  # none lost, none duplicated
    o = tr.last
    assert (o["n_in"], o["n_out"], o["overflow"]) == (len(sent), len(sent), 0)
    _check_exact_delays(tr)
    for _, delay in tr.queued.values():
        assert 0.0 <= delay <= bound + 1e-12
    if law == "constant" and sent:
        assert len({d for _, d in tr.queued.values()}) == 1
        assert tr.order() == sent  # equal delays keep the order
