"""Small signal blocks: step reference, sum, packetiser, unpack + hold, collector, wire."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..packets import PacketFrame
from .base import Block, Port, RunContext, SampleTime


def _frame(lanes: int, width: int | None = None) -> PacketFrame:
    shape: tuple[int, ...] = (lanes,) if width is None else (lanes, width)
    return PacketFrame(np.zeros(shape), np.zeros(shape), np.zeros(shape, dtype=np.int64),
                       np.zeros(shape, dtype=bool))


class Step(Block):
    """r(t) = initial for t < time, final from then on; ``time`` is a whole number of ticks."""

    type_name = "step"
    outputs = (Port("out", "value"),)

    def __init__(self, name: str, tick: int, initial: float = 0.0, final: float = 1.0):
        self.name, self.tick, self.initial, self.final = name, tick, initial, final

    def start(self, ctx: RunContext, sig: list[Any]) -> None:
        sig[self.out_ids[0]] = np.full(ctx.lanes, self.initial)

    def output(self, k: int, sig: list[Any]) -> None:
        if k == self.tick:
            sig[self.out_ids[0]][:] = self.final


class Sum(Block):
    """out = sum of signs[i] * in{i+1}; ``signs`` like "+-"."""

    type_name = "sum"
    outputs = (Port("out", "value"),)

    def __init__(self, name: str, signs: str):
        self.name = name
        self.signs = tuple(1.0 if c == "+" else -1.0 for c in signs)
        self.inputs = tuple(Port(f"in{i + 1}", "value") for i in range(len(signs)))
        self.feedthrough = frozenset(p.name for p in self.inputs)

    def start(self, ctx: RunContext, sig: list[Any]) -> None:
        sig[self.out_ids[0]] = np.zeros(ctx.lanes)

    def output(self, k: int, sig: list[Any]) -> None:
        out = sig[self.out_ids[0]]
        if len(self.signs) == 2 and self.signs == (1.0, -1.0):
            np.subtract(sig[self.in_ids[0]], sig[self.in_ids[1]], out=out)
            return
        out[:] = 0.0
        for sgn, i in zip(self.signs, self.in_ids, strict=True):
            out += sgn * sig[i]


class Packetize(Block):
    """Samples its input every ``period`` ticks into a packet (value, stamp, seq, valid), held."""

    type_name = "packetize"
    inputs = (Port("in", "value"),)
    outputs = (Port("out", "packet"),)
    feedthrough = frozenset({"in"})

    def __init__(self, name: str, period: int, offset: int = 0):
        self.name = name
        self.sample = SampleTime(period, offset)
        self.base_step = 0.0

    def start(self, ctx: RunContext, sig: list[Any]) -> None:
        sig[self.out_ids[0]] = _frame(ctx.lanes)
        self.base_step = ctx.base_step
        self.count = 0

    def output(self, k: int, sig: list[Any]) -> None:
        out = sig[self.out_ids[0]]
        out.value[:] = sig[self.in_ids[0]]
        out.stamp[:] = k * self.base_step
        out.seq[:] = self.count
        out.valid[:] = True
        self.count += 1


class Unpack(Block):
    """The value of the last valid packet received, held (zero-order hold); ``initial`` before."""

    type_name = "unpack"
    inputs = (Port("in", "packet"),)
    outputs = (Port("out", "value"),)
    feedthrough = frozenset({"in"})

    def __init__(self, name: str, initial: float = 0.0):
        self.name, self.initial = name, initial

    def start(self, ctx: RunContext, sig: list[Any]) -> None:
        sig[self.out_ids[0]] = np.full(ctx.lanes, self.initial)

    def output(self, k: int, sig: list[Any]) -> None:
        p = sig[self.in_ids[0]]
        out = sig[self.out_ids[0]]
        np.copyto(out, p.value, where=p.valid)


class Wire(Block):
    """A packet passed on unchanged: a link without network emulation."""

    type_name = "wire"
    inputs = (Port("in", "packet"),)
    outputs = (Port("out", "packet"),)
    feedthrough = frozenset({"in"})

    def __init__(self, name: str):
        self.name = name

    def start(self, ctx: RunContext, sig: list[Any]) -> None:
        sig[self.out_ids[0]] = _frame(ctx.lanes)

    def output(self, k: int, sig: list[Any]) -> None:
        src, dst = sig[self.in_ids[0]], sig[self.out_ids[0]]
        for a, b in zip(src, dst, strict=True):
            b[...] = a


class Collect(Block):
    """Rate transition for packets: gathers every valid packet a faster block emits into a frame
    of ``width`` slots read by a slower block (period ``every`` ticks, ``phase`` offset), then
    starts a new frame after that block's step. Packets beyond the width are counted as overflow.
    """

    type_name = "collect"
    outputs: tuple[Port, ...] = ()
    feedthrough = frozenset({"in"})

    def __init__(self, name: str, in_kind: str, in_width: int, width: int, period: int | None,
                 offset: int, every: int, phase: int):
        self.name = name
        self.inputs = (Port("in", "frame" if in_kind == "frame" else "packet", in_width),)
        self.outputs = (Port("out", "frame", width),)
        self.width, self.in_width = width, in_width
        self.sample = SampleTime(period, offset)
        self.every, self.phase = every, phase

    def start(self, ctx: RunContext, sig: list[Any]) -> None:
        self.frame = _frame(ctx.lanes, self.width)
        sig[self.out_ids[0]] = self.frame
        self.count = np.zeros(ctx.lanes, dtype=np.int64)
        self.overflow = np.zeros(ctx.lanes, dtype=np.int64)
        self.flat = [f.reshape(-1) for f in self.frame]  # views: the frame is C-contiguous

    def output(self, k: int, sig: list[Any]) -> None:
        src = sig[self.in_ids[0]]
        valid = src.valid
        at = np.flatnonzero(valid)  # row-major: by lane, then by slot
        if at.size == 0:
            return
        count, width = self.count, self.width
        if valid.ndim == 1:  # one packet per lane
            rows = at
            pos = count[rows]
        else:  # lane i's packets, in slot order, go to its next free slots in order
            w_in = valid.shape[1]
            rows = at // w_in
            idx = np.arange(at.size)
            lead = np.empty(at.size, bool)  # the first packet of its lane
            lead[0] = True
            np.not_equal(rows[1:], rows[:-1], out=lead[1:])
            rank = idx - np.maximum.accumulate(np.where(lead, idx, 0))
            pos = count[rows] + rank
        ok = pos < width
        if not ok.all():  # no room left in the frame: counted, not stored
            np.add.at(self.overflow, rows[~ok], 1)
            at, rows, pos = at[ok], rows[ok], pos[ok]
        dst_at = rows * width + pos
        for dst, f in zip(self.flat, src, strict=True):
            dst[dst_at] = f.reshape(-1)[at]
        np.add.at(count, rows, 1)

    def lost(self, sig: list[Any]) -> np.ndarray:
        return self.overflow

    def update(self, k: int, sig: list[Any]) -> None:
        if k >= self.phase and (k - self.phase) % self.every == 0:
            self.frame.valid[:] = False
            self.count[:] = 0
