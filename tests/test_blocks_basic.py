"""Small blocks driven by hand through the block protocol (start / output / update with a signal
list), and the link probe through a run of the paper loop."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ncs_fsm.blocks.base import Block, Port, ProtocolError, RunContext, SampleTime, check_protocol
from ncs_fsm.blocks.basic import Collect, Packetize, Step, Sum, Unpack, Wire
from ncs_fsm.diagram.build import build
from ncs_fsm.diagram.file import load_diagram_spec
from ncs_fsm.diagram.schedule import Runner
from ncs_fsm.packets import PacketFrame

ROOT = Path(__file__).resolve().parent.parent
PAPER = str(ROOT / "charts" / "paper_loop.yaml")
H = 0.01


def ctx(lanes: int = 1) -> RunContext:
    return RunContext(H, lanes, tuple(range(lanes)), 100)


def wire_up(block: Block, n_in: int, n_out: int) -> list[Any]:
    block.in_ids = tuple(range(n_in))
    block.out_ids = tuple(range(n_in, n_in + n_out))
    return [None] * (n_in + n_out)


def packet(lanes: int, value: float | list[float], stamp: float, seq: int,
           valid: bool | list[bool] = True) -> PacketFrame:
    return PacketFrame(np.broadcast_to(np.asarray(value, dtype=float), (lanes,)).copy(),
                       np.full(lanes, stamp), np.full(lanes, seq, dtype=np.int64),
                       np.broadcast_to(np.asarray(valid, dtype=bool), (lanes,)).copy())


def test_step() -> None:
    b = Step("r", tick=3, initial=-1.0, final=2.0)
    check_protocol(b)
    sig = wire_up(b, 0, 1)
    b.start(ctx(2), sig)
    out = []
    for k in range(6):
        if b.sample.hit(k):
            b.output(k, sig)
        out.append(sig[0].copy())
    np.testing.assert_array_equal(np.array(out)[:, 0], [-1, -1, -1, 2, 2, 2])
    np.testing.assert_array_equal(out[-1], [2.0, 2.0])


@pytest.mark.parametrize("signs,inputs,want", [
    ("+-", [[3.0, 1.0], [1.0, 5.0]], [2.0, -4.0]),
    ("++-", [[1.0, 2.0], [10.0, 20.0], [0.5, 0.25]], [10.5, 21.75]),
    ("-", [[4.0, -1.0]], [-4.0, 1.0]),
])
def test_sum(signs: str, inputs: list[list[float]], want: list[float]) -> None:
    b = Sum("s", signs)
    check_protocol(b)
    assert [p.name for p in b.inputs] == [f"in{i + 1}" for i in range(len(signs))]
    assert b.feedthrough == {p.name for p in b.inputs}
    sig = wire_up(b, len(signs), 1)
    for i, v in enumerate(inputs):
        sig[i] = np.array(v)
    b.start(ctx(2), sig)
    b.output(0, sig)
    np.testing.assert_array_equal(sig[-1], want)


def test_packetize_stamp_and_seq() -> None:
    b = Packetize("p", period=10, offset=0)
    check_protocol(b)
    sig = wire_up(b, 1, 1)
    b.start(ctx(2), sig)
    assert not sig[1].valid.any()  # nothing sent before the first hit
    seen = []
    for k in range(35):
        sig[0] = np.array([k * 1.0, -k * 1.0])
        if b.sample.hit(k):
            b.output(k, sig)
        p = sig[1]
        seen.append((float(p.value[1]), float(p.stamp[0]), int(p.seq[0]), bool(p.valid[0])))
    assert seen[0] == (0.0, 0.0, 0, True)
    assert seen[9] == (0.0, 0.0, 0, True)  # held between hits
    assert seen[10] == (-10.0, 10 * H, 1, True)
    assert seen[34] == (-30.0, 30 * H, 3, True)
    assert [s[2] for s in seen] == [k // 10 for k in range(35)]


def test_unpack_holds_last_valid() -> None:
    b = Unpack("u", initial=7.0)
    check_protocol(b)
    sig = wire_up(b, 1, 1)
    b.start(ctx(2), sig)
    np.testing.assert_array_equal(sig[1], [7.0, 7.0])
    steps = [([1.0, 2.0], [True, False]), ([3.0, 4.0], [False, False]),
             ([5.0, 6.0], [False, True]), ([8.0, 9.0], [True, True])]
    got = []
    for k, (v, ok) in enumerate(steps):
        sig[0] = packet(2, v, 0.0, k, ok)
        b.output(k, sig)
        got.append(sig[1].copy())
    np.testing.assert_array_equal(got, [[1.0, 7.0], [1.0, 7.0], [1.0, 6.0], [8.0, 9.0]])


def test_wire_copies_and_is_independent() -> None:
    b = Wire("w")
    check_protocol(b)
    sig = wire_up(b, 1, 1)
    b.start(ctx(2), sig)
    src = packet(2, [1.5, 2.5], 0.3, 4, [True, False])
    sig[0] = src
    b.output(0, sig)
    out = sig[1]
    for a, c in zip(src, out, strict=True):
        np.testing.assert_array_equal(a, c)
    src.value[0] = 99.0  # the output is a copy, not an alias
    assert out.value[0] == 1.5


def make_collect(width: int = 3, in_kind: str = "packet", in_width: int = 1) -> tuple[
        Collect, list[Any]]:
    c = Collect("c", in_kind, in_width, width, None, 0, every=5, phase=0)
    check_protocol(c)
    sig = wire_up(c, 1, 1)
    c.start(ctx(2), sig)
    return c, sig


def frame_values(f: PacketFrame, lane: int) -> list[float]:
    return [float(v) for v, ok in zip(f.value[lane], f.valid[lane], strict=True) if ok]


def test_collect_gathers_between_slow_steps_then_clears() -> None:
    c, sig = make_collect()
    per_tick: list[tuple[list[float], list[float]]] = []
    for k in range(11):
        # lane 0 sends at every tick, lane 1 only at odd ticks
        sig[0] = packet(2, float(k), k * H, k, [True, k % 2 == 1])
        c.output(k, sig)
        per_tick.append((frame_values(sig[1], 0), frame_values(sig[1], 1)))
        c.update(k, sig)  # the slow block (every 5 ticks, phase 0) has read the frame
    # tick 0: a slow step, frame read then cleared; ticks 1..5 accumulate (width 3: 2 overflow)
    assert per_tick[0] == ([0.0], [])
    assert per_tick[1] == ([1.0], [1.0])
    assert per_tick[3] == ([1.0, 2.0, 3.0], [1.0, 3.0])
    assert per_tick[5] == ([1.0, 2.0, 3.0], [1.0, 3.0, 5.0])
    assert per_tick[6] == ([6.0], [])  # a new frame after the step at tick 5
    assert per_tick[10] == ([6.0, 7.0, 8.0], [7.0, 9.0])
    np.testing.assert_array_equal(c.overflow, [4, 0])  # ticks 4, 5 and 9, 10 on lane 0
    assert not sig[1].valid.any()  # tick 10 was a slow step: cleared after it
    sig[0] = packet(2, 11.0, 11 * H, 11)
    c.output(11, sig)
    np.testing.assert_array_equal(sig[1].seq[:, 0], [11, 11])
    np.testing.assert_array_equal(sig[1].stamp[:, 0], [11 * H, 11 * H])


def test_collect_from_a_frame() -> None:
    c, sig = make_collect(width=4, in_kind="frame", in_width=3)
    assert c.inputs[0] == Port("in", "frame", 3)
    f = PacketFrame(np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]), np.zeros((2, 3)),
                    np.array([[1, 2, 3], [4, 5, 6]]),
                    np.array([[True, False, True], [True, True, True]]))
    sig[0] = f
    c.output(1, sig)
    assert frame_values(sig[1], 0) == [1.0, 3.0] and frame_values(sig[1], 1) == [4.0, 5.0, 6.0]
    c.update(1, sig)
    c.output(2, sig)  # a second batch: lane 1 fills its 4th slot and overflows twice
    assert frame_values(sig[1], 0) == [1.0, 3.0, 1.0, 3.0]
    assert frame_values(sig[1], 1) == [4.0, 5.0, 6.0, 4.0]
    np.testing.assert_array_equal(c.overflow, [0, 2])
    c.update(5, sig)
    assert not sig[1].valid.any()


def test_check_protocol_rejects_bad_blocks() -> None:
    class Bad(Block):
        inputs = (Port("a", "value"), Port("a", "value"))

    b = Bad()
    b.name = "bad"
    with pytest.raises(ProtocolError, match="input port twice"):
        check_protocol(b)
    s = Sum("s", "+-")
    s.feedthrough = frozenset({"in3"})
    with pytest.raises(ProtocolError, match="unknown input"):
        check_protocol(s)
    p = Packetize("p", 10)
    p.sample = SampleTime(10, 10)
    with pytest.raises(ProtocolError, match="invalid sample time"):
        check_protocol(p)


# --------------------------------------------------------------------- link probe
def out_value(runner: Runner, name: str, port: str) -> np.ndarray:
    blk = next(b for b in runner.blocks if b.name == name)
    i = [p.name for p in blk.outputs].index(port)
    return np.asarray(runner.sig[blk.out_ids[i]])


def test_link_probe_traces_every_packet() -> None:
    d = build(load_diagram_spec(PAPER), {"p_drop": 0.4}, horizon=5.0)
    runner = Runner(d, [11, 12, 13], keep=3)
    for _ in range(d.ticks):
        runner.step()
    raw = runner.finish()
    for link in ("sc", "ca"):
        tr = raw.traces[link]
        assert tr.stages == ("packet_drop", "random_delay", "ooo_removal")
        n_sent = 50  # packets at ticks 0, 10, ..., 490
        assert tr.sent.shape[0] == 3
        np.testing.assert_array_equal(tr.sent[:, :n_sent], np.tile(np.arange(n_sent) * 10,
                                                                   (3, 1)))
        assert (tr.sent[:, n_sent:] == -1).all()
        s0, s1, s2 = tr.seen
        passed = s0 >= 0
        assert (s0[passed] == tr.sent[passed]).all()  # the drop chart decides at once
        delay = s1[passed & (s1 >= 0)] - s0[passed & (s1 >= 0)]
        assert delay.min() >= 0 and delay.max() <= 20  # at most delay_max = 0.2 s
        assert ((s1 >= 0) <= passed).all() and ((s2 >= 0) <= (s1 >= 0)).all()
        assert (s2[s2 >= 0] % 10 == 0).all()  # passed at an ooo step
        assert (s2[s2 >= 0] >= s1[s2 >= 0]).all()
        # the probe agrees with the charts' own counters
        np.testing.assert_array_equal(out_value(runner, f"{link}.packet_drop", "sent"),
                                      tr.sent_mask().sum(axis=1))
        np.testing.assert_array_equal(out_value(runner, f"{link}.packet_drop", "dropped"),
                                      (tr.sent_mask() & ~passed).sum(axis=1))
        np.testing.assert_array_equal(out_value(runner, f"{link}.ooo_removal", "passed"),
                                      tr.delivered().sum(axis=1))
        drops = (tr.sent_mask() & ~passed).sum()
        assert 0 < drops < 150


def test_link_probe_lane_view() -> None:
    d = build(load_diagram_spec(PAPER), horizon=1.0)
    runner = Runner(d, [1, 2], keep=2)
    for _ in range(d.ticks):
        runner.step()
    tr = runner.finish().traces["sc"]
    one = tr.lane(1)
    np.testing.assert_array_equal(one.sent[0], tr.sent[1])
    np.testing.assert_array_equal(one.seen[:, 0], tr.seen[:, 1])


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 4), st.integers(1, 5),
       st.lists(st.lists(st.lists(st.booleans(), min_size=5, max_size=5), min_size=3,
                         max_size=3), min_size=1, max_size=6))
def test_collect_matches_a_slot_by_slot_reference(width: int, in_width: int,
                                                  ticks: list[list[list[bool]]]) -> None:
    """Any pattern of valid slots: the frame and the overflow equal a plain loop's."""
    c = Collect("c", "frame", in_width, width, None, 0, every=1000, phase=999)
    sig = wire_up(c, 1, 1)
    c.start(ctx(3), sig)
    ref: list[list[int]] = [[], [], []]
    lost = [0, 0, 0]
    n = 0
    for k, lanes in enumerate(ticks):
        valid = np.array([row[:in_width] for row in lanes])
        seq = np.arange(n, n + valid.size).reshape(valid.shape)
        n += valid.size
        sig[0] = PacketFrame(seq * 1.0, seq * 0.5, seq, valid)
        c.output(k, sig)
        for i in range(3):
            for j in range(in_width):
                if valid[i, j]:
                    if len(ref[i]) < width:
                        ref[i].append(int(seq[i, j]))
                    else:
                        lost[i] += 1
        for i in range(3):
            got = sig[1].seq[i][sig[1].valid[i]]
            assert list(got) == ref[i]
            np.testing.assert_array_equal(sig[1].value[i][sig[1].valid[i]], got * 1.0)
            np.testing.assert_array_equal(sig[1].stamp[i][sig[1].valid[i]], got * 0.5)
        assert list(c.overflow) == lost
