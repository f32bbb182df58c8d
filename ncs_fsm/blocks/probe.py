"""Follows every packet through a link: the tick it was sent and the first tick it appeared at the
output of each stage of the chain. Chart-agnostic: it only reads the packet signals between
stages, so a user's own chain is traced the same way as the paper's."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .base import Block, Port, PortKind, RunContext, SampleTime


@dataclass(frozen=True, eq=False)
class PacketTrace:
    """Per lane and packet (seq): the tick it was sent and first seen after each stage (-1: never).

    ``seen`` has shape (stages, L, n). For the paper's chain (drop, delay, out-of-order removal):
    dropped = sent and never after stage 0; delay = after stage 1 - sent; discarded = after
    stage 1 but never after stage 2.
    """

    stages: tuple[str, ...]
    sent: np.ndarray  # (L, n) int ticks
    seen: np.ndarray  # (S, L, n)
    base_step: float
    last_rate: SampleTime = SampleTime()  # sample time of the last stage
    ticks: int = 0  # ticks simulated

    def judged(self) -> np.ndarray:
        """Packets that reached the last stage's input early enough for it to have stepped
        since: only these can count as passed or discarded (the rest were still in flight)."""
        before = self.reached(len(self.stages) - 2) if len(self.stages) >= 2 else self.sent_mask()
        arrive = self.seen[len(self.stages) - 2] if len(self.stages) >= 2 else self.sent
        period = self.last_rate.period or 1
        off = self.last_rate.offset
        nxt = off + np.maximum(0, -(-(arrive - off) // period)) * period  # first hit >= arrival
        return before & (nxt < self.ticks)

    def sent_mask(self) -> np.ndarray:
        return self.sent >= 0

    def reached(self, stage: int) -> np.ndarray:
        return self.seen[stage] >= 0

    def delivered(self) -> np.ndarray:
        return self.reached(len(self.stages) - 1)

    def lane(self, i: int) -> PacketTrace:
        return self.lanes(i, i + 1)

    def lanes(self, lo: int, hi: int) -> PacketTrace:
        return PacketTrace(self.stages, self.sent[lo:hi].copy(), self.seen[:, lo:hi].copy(),
                           self.base_step, self.last_rate, self.ticks)


class LinkProbe(Block):
    type_name = "probe"
    outputs: tuple[Port, ...] = ()

    def __init__(self, name: str, stages: tuple[str, ...], kinds: tuple[PortKind, ...],
                 widths: tuple[int, ...], max_packets: int,
                 rates: tuple[SampleTime, ...] = ()):
        """``rates``: the sample times of the producers of src and of each stage's output; an
        input is only examined at its producer's hits (it cannot change in between)."""
        self.name = name
        self.rates = rates or tuple(SampleTime() for _ in range(len(stages) + 1))
        self.stages = stages
        self.inputs = (Port("src", "packet"),) + tuple(
            Port(f"s{i}", kind, w) for i, (kind, w) in enumerate(zip(kinds, widths, strict=True))
        )
        self.feedthrough = frozenset(p.name for p in self.inputs)
        self.n = max_packets

    def start(self, ctx: RunContext, sig: list[Any]) -> None:
        self.base_step = ctx.base_step
        self.sent = np.full((ctx.lanes, self.n), -1, dtype=np.int64)
        self.seen = np.full((len(self.stages), ctx.lanes, self.n), -1, dtype=np.int64)
        self.rows = np.arange(ctx.lanes)

    def _mark(self, table: np.ndarray, pkt: Any, k: int) -> None:
        valid, seq = pkt.valid, pkt.seq
        if not valid.any():
            return
        if valid.ndim == 1:
            m = valid & (seq >= 0) & (seq < self.n)
            if not m.any():
                return
            rows, cols = self.rows[m], seq[m]
        else:
            m = valid & (seq >= 0) & (seq < self.n)
            if not m.any():
                return
            rows = np.broadcast_to(self.rows[:, None], m.shape)[m]
            cols = seq[m]
        cur = table[rows, cols]
        table[rows, cols] = np.where(cur < 0, k, cur)

    def output(self, k: int, sig: list[Any]) -> None:
        rates = self.rates
        if rates[0].hit(k):
            self._mark(self.sent, sig[self.in_ids[0]], k)
        for i, iid in enumerate(self.in_ids[1:]):
            if rates[i + 1].hit(k):
                self._mark(self.seen[i], sig[iid], k)

    def trace(self, ticks: int) -> PacketTrace:
        return PacketTrace(self.stages, self.sent.copy(), self.seen.copy(), self.base_step,
                           self.rates[-1], ticks)
