"""charts/ooo_removal.yaml (paper Fig. 5): newest packet passed, older ones discarded and counted,
the hold, the bounded buffer."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from conftest import frame, instance, packet, same_packet
from hypothesis import given, settings
from hypothesis import strategies as st

from ncs_fsm.engine.instance import ChartInstance
from ncs_fsm.packets import Packet

WIDTH = int(instance("ooo_removal").params["in_width"])  # frame slots per step (default)


def _step(inst: ChartInstance, arrivals: list[Packet]) -> dict[str, Any]:
    return inst.step({"inp": frame(arrivals, inst.params["in_width"])})


def _stamped(*stamps: float, seq0: int = 0) -> list[Packet]:
    return [packet(seq0 + i, stamp=s) for i, s in enumerate(stamps)]


def test_defaults_and_first_step() -> None:
    inst = instance("ooo_removal")
    assert inst.params == {"in_width": WIDTH, "buffer_size": 1000} and WIDTH >= 4
    assert inst.compiled.model.sample_time == 0.1
    o = _step(inst, [])
    assert not o["out"].valid and not o["fresh"]
    assert (o["received"], o["passed"], o["discarded"], o["stored"]) == (0, 0, 0, 0)


def test_newest_passed_older_discarded_and_held() -> None:
    inst = instance("ooo_removal")
    o = _step(inst, _stamped(1.0, 3.0, 2.0))
    assert o["fresh"] and o["out"].stamp == 3.0 and o["out"].seq == 1
    assert (o["received"], o["passed"], o["discarded"], o["stored"]) == (3, 1, 2, 3)
    o = _step(inst, _stamped(2.5, seq0=10))  # older than the last passed: discarded, held
    assert not o["fresh"] and o["out"].stamp == 3.0 and o["out"].seq == 1
    assert (o["received"], o["passed"], o["discarded"]) == (4, 1, 3)
    o = _step(inst, _stamped(3.0, seq0=20))  # as old as the last passed: not newer
    assert not o["fresh"] and o["out"].seq == 1 and o["discarded"] == 4
    held = o["out"]
    for _ in range(5):  # nothing arrives: the output holds
        o = _step(inst, [])
        assert not o["fresh"] and same_packet(o["out"], held)
    assert (o["received"], o["passed"], o["discarded"]) == (5, 1, 4)
    o = _step(inst, _stamped(4.0, 3.5, seq0=30))
    assert o["fresh"] and o["out"].stamp == 4.0 and o["out"].seq == 30
    assert (o["received"], o["passed"], o["discarded"], o["stored"]) == (7, 2, 5, 7)


def test_output_is_the_whole_packet() -> None:
    inst = instance("ooo_removal")
    p = Packet(-2.5, 7.25, 123, True)
    o = _step(inst, [packet(1, stamp=1.0), p])
    assert same_packet(o["out"], p)


def test_stamps_strictly_increase_and_counts_balance() -> None:
    rng = np.random.default_rng(5)
    inst = instance("ooo_removal")
    seq, last, fresh_stamps = 0, -np.inf, []
    for k in range(400):
        n = int(rng.integers(0, 5))
        stamps = k * 0.1 - rng.uniform(0.0, 0.5, n)  # delayed, out of order
        o = _step(inst, _stamped(*stamps, seq0=seq))
        seq += n
        if n and stamps.max() > last:
            assert o["fresh"] and o["out"].stamp == stamps.max()
            last = stamps.max()
        else:
            assert not o["fresh"]
        if o["fresh"]:
            fresh_stamps.append(o["out"].stamp)
        assert o["received"] == seq == o["passed"] + o["discarded"]
    assert len(fresh_stamps) > 100 and inst.outputs()["discarded"] > 100
    assert all(b > a for a, b in zip(fresh_stamps, fresh_stamps[1:], strict=False))


@pytest.mark.parametrize("size", [1000, 7, 1])
def test_buffer_bound(size: int) -> None:
    inst = instance("ooo_removal", buffer_size=size, in_width=12)
    total = 0
    for k in range(120):  # 12 packets a step, oldest first: 1440 packets in all
        stamps = [k + 0.01 * i for i in range(12)]
        o = _step(inst, _stamped(*stamps, seq0=total))
        total += 12
        assert o["stored"] == min(total, size) <= size
        assert o["fresh"] and o["out"].stamp == stamps[-1]  # the newest is written last
        assert o["received"] == total == o["passed"] + o["discarded"]
    assert inst.get("buf").valid.size == size


def test_small_buffer_gives_the_same_output_when_it_holds_one_step() -> None:
    rng = np.random.default_rng(1)
    big, small = instance("ooo_removal"), instance("ooo_removal", buffer_size=4)
    for k in range(300):
        stamps = k - rng.uniform(0.0, 3.0, int(rng.integers(0, 5)))
        a, b = _step(big, _stamped(*stamps)), _step(small, _stamped(*stamps))
        assert same_packet(a["out"], b["out"]) and a["fresh"] == b["fresh"]
        assert (a["passed"], a["discarded"]) == (b["passed"], b["discarded"])


def test_narrow_input_frames() -> None:
    inst = instance("ooo_removal", in_width=2)
    o = inst.step({"inp": frame(_stamped(5.0, 6.0), 2)})
    assert o["out"].stamp == 6.0 and o["received"] == 2


stamps = st.floats(allow_nan=False, width=64)
step_arrivals = st.lists(st.tuples(stamps, st.floats(-1e3, 1e3)), max_size=WIDTH)


@settings(max_examples=50, deadline=None)
@given(st.lists(step_arrivals, min_size=1, max_size=40),
       st.sampled_from([1000, WIDTH + 3, WIDTH]))
def test_property_arbitrary_frames(steps: list[list[tuple[float, float]]], size: int) -> None:
    inst = instance("ooo_removal", buffer_size=size)
    seq, newest = 0, -np.inf
    prev: Packet | None = None
    passed_stamps: list[float] = []
    sent: dict[int, Packet] = {}
    for arrivals in steps:
        pk = [Packet(v, s, seq + i, True) for i, (s, v) in enumerate(arrivals)]
        sent.update((p.seq, p) for p in pk)
        seq += len(pk)
        o = _step(inst, pk)
        top = max((p.stamp for p in pk), default=-np.inf)
        assert o["fresh"] == (top > newest)
        newest = max(newest, top)
        if o["fresh"]:
            assert o["out"].stamp == top
            assert same_packet(o["out"], sent[o["out"].seq])
            passed_stamps.append(o["out"].stamp)
        else:
            assert prev is None or same_packet(o["out"], prev)  # the hold
        assert o["received"] == seq == o["passed"] + o["discarded"]
        assert o["passed"] == len(passed_stamps)
        assert o["stored"] == min(seq, size)
        prev = o["out"]
    assert all(b > a for a, b in zip(passed_stamps, passed_stamps[1:], strict=False))
