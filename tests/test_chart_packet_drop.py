"""charts/packet_drop.yaml (paper Fig. 3): drop rate, decision ticks, determinism."""

from __future__ import annotations

from typing import Any

import pytest
import splitmix_reference as ref
from conftest import NO_PACKET, instance, packet, same_packet
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from ncs_fsm.engine.instance import ChartInstance
from ncs_fsm.packets import Packet


def _run(inst: ChartInstance, packets: list[Packet]) -> list[dict[str, Any]]:
    return [inst.step({"inp": p}) for p in packets]


def _fresh_stream(n: int) -> list[Packet]:
    """A new valid packet at every chart tick (the chart samples it at its decision ticks)."""
    return [packet(k, stamp=k * 0.01) for k in range(n)]


def test_defaults() -> None:
    inst = instance("packet_drop")
    assert inst.params == {"p": 0.1, "ratio": 10}
    assert inst.compiled.model.sample_time == 0.01


@pytest.mark.parametrize("p", [0.0, 0.1, 0.5, 1.0])
def test_drop_rate_in_binomial_interval(p: float) -> None:
    n_packets = 10_000
    inst = instance("packet_drop", seed=2024, p=p)
    inst.set_inputs({"inp": packet(0)})
    passed = 0
    for k in range(10 * n_packets):
        inst.set_inputs({"inp": packet(k, stamp=k * 0.01)})
        inst.tick()
        passed += inst.get("out").valid
    o = inst.outputs()
    assert o["sent"] == n_packets
    assert o["dropped"] + passed == n_packets
    lo, hi = stats.binom.interval(0.999, n_packets, p)
    assert lo <= o["dropped"] <= hi, (p, o["dropped"], lo, hi)


def test_decisions_only_every_tenth_tick() -> None:
    inst = instance("packet_drop", seed=1, p=0.3)
    stream = _fresh_stream(2000)
    outs = _run(inst, stream)
    valid_ticks = [k for k, o in enumerate(outs) if o["out"].valid]
    assert valid_ticks and all(k % 10 == 0 for k in valid_ticks)
    for k, o in enumerate(outs):
        assert o["sent"] == k // 10 + 1  # one packet offered at each decision tick
        if o["out"].valid:
            assert same_packet(o["out"], stream[k])  # the packet sampled at that tick
    assert outs[-1]["dropped"] == 200 - len(valid_ticks)
    assert 0 < len(valid_ticks) < 200


def test_ratio_parameter() -> None:
    inst = instance("packet_drop", seed=1, p=0.0, ratio=4)
    outs = _run(inst, _fresh_stream(100))
    assert [k for k, o in enumerate(outs) if o["out"].valid] == list(range(0, 100, 4))


def test_held_packet_is_sampled_once_per_decision() -> None:
    inst = instance("packet_drop", seed=1, p=0.0)
    held = packet(7)
    outs = _run(inst, [held] * 35)
    assert outs[-1]["sent"] == 4  # ticks 0, 10, 20, 30
    assert [k for k, o in enumerate(outs) if o["out"].valid] == [0, 10, 20, 30]


def test_no_packet_no_decision() -> None:
    inst = instance("packet_drop", seed=1, p=0.5)
    outs = _run(inst, [NO_PACKET] * 50)
    assert all(not o["out"].valid for o in outs)
    assert (outs[-1]["sent"], outs[-1]["dropped"]) == (0, 0)


def _decisions(seed: int, p: float = 0.5, n: int = 3000) -> list[bool]:
    outs = _run(instance("packet_drop", seed=seed, p=p), _fresh_stream(n))
    return [o["out"].valid for k, o in enumerate(outs) if k % 10 == 0]


def test_decisions_are_the_independent_streams_draws() -> None:
    """Packet n (chart tick 10 n) passes when its draw from the stream keyed by (seed,
    "packet_drop"), site 0, computed with the independent SplitMix64 of
    tests/splitmix_reference.py, is at least p."""
    p = 0.4
    outs = _run(instance("packet_drop", seed=99, p=p), _fresh_stream(1000))
    key = ref.key_of(99, "packet_drop")
    want = [ref.draw(key, 10 * n, 0, 0) >= p for n in range(100)]
    assert [outs[10 * n]["out"].valid for n in range(100)] == want
    assert 30 < sum(want) < 90


def test_same_seed_same_decisions() -> None:
    a = _decisions(5)
    assert a == _decisions(5)
    assert a != _decisions(6)
    inst = instance("packet_drop", seed=5, p=0.5)
    _run(inst, _fresh_stream(500))
    inst.reset()
    outs = _run(inst, _fresh_stream(3000))
    assert [o["out"].valid for k, o in enumerate(outs) if k % 10 == 0] == a


def test_last_dropped_flag() -> None:
    inst = instance("packet_drop", seed=3, p=0.5)
    dropped_before = 0
    for k, o in enumerate(_run(inst, _fresh_stream(1000))):
        if k % 10 == 0:
            assert o["last_dropped"] == (o["dropped"] > dropped_before)
            assert o["last_dropped"] == (not o["out"].valid)
        dropped_before = o["dropped"]


packets = st.builds(Packet, st.floats(-1e6, 1e6), st.floats(0, 1e6),
                    st.integers(0, 2**31), st.booleans())


@settings(max_examples=50, deadline=None)
@given(st.lists(packets, min_size=1, max_size=120), st.floats(0.0, 1.0),
       st.integers(1, 12), st.integers(0, 2**32))
def test_property_arbitrary_streams(stream: list[Packet], p: float, ratio: int,
                                    seed: int) -> None:
    inst = instance("packet_drop", seed=seed, p=p, ratio=ratio)
    sent = passed = 0
    for k, (inp, o) in enumerate(zip(stream, _run(inst, stream), strict=True)):
        decision = k % ratio == 0
        if o["out"].valid:
            assert decision and same_packet(o["out"], inp)
            passed += 1
        if decision and inp.valid:
            sent += 1
        assert o["sent"] == sent
        assert o["sent"] == o["dropped"] + passed
    if p == 0.0:
        assert passed == sent
    if p == 1.0:
        assert passed == 0
