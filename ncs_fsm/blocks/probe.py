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

    def counts(self, max_delay: int) -> LinkCounts:
        """The same counts as a probe makes online, from the per-packet tables."""
        sent = self.sent_mask()
        r0 = self.reached(0)
        last = self.delivered()
        judged = self.judged()
        hist = np.zeros(max_delay + 1, dtype=np.int64)
        if len(self.stages) >= 2:
            discarded = (judged & ~last).sum(axis=1)
            arrived = self.reached(1) & r0
            d = (self.seen[1] - self.seen[0])[arrived]
            d = d[(d >= 0) & (d <= max_delay)]
            hist += np.bincount(d, minlength=hist.size)[:hist.size]
        else:
            discarded = np.zeros(sent.shape[0], dtype=np.int64)
        return LinkCounts(self.stages, sent.sum(axis=1), (sent & ~r0).sum(axis=1), discarded,
                          last.sum(axis=1), (sent & r0 & ~last & ~judged).sum(axis=1), hist,
                          self.base_step)

    def lane(self, i: int) -> PacketTrace:
        return self.lanes(i, i + 1)

    def lanes(self, lo: int, hi: int) -> PacketTrace:
        return PacketTrace(self.stages, self.sent[lo:hi].copy(), self.seen[:, lo:hi].copy(),
                           self.base_step, self.last_rate, self.ticks)


@dataclass(frozen=True, eq=False)
class LinkCounts:
    """Per-lane packet counts of one link over a run (arrays of shape (L,)), and the pooled
    histogram of the delay between leaving stage 0 and leaving stage 1, in base steps.

    Every packet sent is exactly one of: dropped (never left stage 0), received (left the last
    stage), discarded (reached the last stage, which stepped since, but was never passed), or
    in flight at the horizon.
    """

    stages: tuple[str, ...]
    sent: np.ndarray
    dropped: np.ndarray
    discarded: np.ndarray
    received: np.ndarray
    in_flight: np.ndarray
    delay_counts: np.ndarray
    base_step: float


RING = 256  # sequence numbers remembered per lane and stage (25.6 s of packets at 0.1 s): a
# packet is counted once as long as it reappears within RING packets, far beyond any delay here


class LinkProbe(Block):
    """Counts packets at each stage of a link for every lane (first sight per packet, in a ring
    of the last RING sequence numbers), and keeps full per-packet tables for the first
    ``keep`` lanes (for the packet logs and the Fig. 12 plot)."""

    type_name = "probe"
    outputs: tuple[Port, ...] = ()

    def __init__(self, name: str, stages: tuple[str, ...], kinds: tuple[PortKind, ...],
                 widths: tuple[int, ...], max_packets: int,
                 rates: tuple[SampleTime, ...] = (), max_delay: int = 4096):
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
        self.max_delay = max_delay

    def start(self, ctx: RunContext, sig: list[Any]) -> None:
        self.base_step = ctx.base_step
        lanes, s = ctx.lanes, len(self.stages)
        self.keep = max(0, min(ctx.keep, lanes))
        self.sent = np.full((self.keep, self.n), -1, dtype=np.int64)
        self.seen = np.full((s, self.keep, self.n), -1, dtype=np.int64)
        self.tag = np.full((s + 1, lanes, RING), -1, dtype=np.int32)  # seq held by each slot
        self.left0 = np.zeros((lanes, RING), dtype=np.int32)  # tick each packet left stage 0
        self.count = np.zeros((s + 1, lanes), dtype=np.int64)
        self.late = np.zeros(lanes, dtype=np.int64)  # reached the last stage since its last step
        self.hist = np.zeros(self.max_delay + 1, dtype=np.int64)
        self.rows = np.arange(lanes)

    def _new(self, level: int, pkt: Any, k: int) -> tuple[np.ndarray, np.ndarray] | None:
        """Record the packets seen for the first time at ``level`` (0: sent, i + 1: stage i)."""
        valid = pkt.valid
        if not valid.any():
            return None
        if valid.ndim == 1:
            rows = np.flatnonzero(valid)
            seqs = pkt.seq[rows]
        else:  # flat positions: much cheaper than a 2-D nonzero or boolean index
            at = np.flatnonzero(valid)
            rows, seqs = at // valid.shape[1], pkt.seq.reshape(-1)[at]
        slot = seqs % RING
        tag = self.tag[level]
        new = tag[rows, slot] != seqs
        if not new.all():
            rows, seqs, slot = rows[new], seqs[new], slot[new]
            if rows.size == 0:
                return None
        tag[rows, slot] = seqs
        if level == 1:
            self.left0[rows, slot] = k
        self.count[level] += np.bincount(rows, minlength=self.rows.size)
        if self.keep:
            kept = (rows < self.keep) & (seqs >= 0) & (seqs < self.n)
            table = self.sent if level == 0 else self.seen[level - 1]
            table[rows[kept], seqs[kept]] = k
        return rows, slot

    def output(self, k: int, sig: list[Any]) -> None:
        rates = self.rates
        if rates[0].hit(k):
            self._new(0, sig[self.in_ids[0]], k)
        last = len(self.stages)
        for i, iid in enumerate(self.in_ids[1:], start=1):
            if not rates[i].hit(k):
                continue
            got = self._new(i, sig[iid], k)
            if got is None:
                continue
            rows, slot = got
            if i == 2:  # left stage 1 (the delay): its delay since leaving stage 0
                d = k - self.left0[rows, slot]
                d = d[(d >= 0) & (d <= self.max_delay)]
                self.hist += np.bincount(d, minlength=self.hist.size)[:self.hist.size]
            if i == last - 1 and last >= 2:
                self.late += np.bincount(rows, minlength=self.rows.size)
        if last >= 2 and rates[last].hit(k):
            self.late[:] = 0  # the last stage has now seen everything that reached it

    def counts(self) -> LinkCounts:
        c = self.count
        last = len(self.stages)
        sent, r0, rlast = c[0], c[1], c[last]
        if last >= 2:
            discarded = c[last - 1] - rlast - self.late
            in_flight = r0 - c[last - 1] + self.late
        else:
            discarded = np.zeros_like(sent)
            in_flight = r0 - rlast
        return LinkCounts(self.stages, sent.copy(), sent - r0, discarded, rlast.copy(),
                          in_flight, self.hist.copy(), self.base_step)

    def trace(self, ticks: int) -> PacketTrace:
        return PacketTrace(self.stages, self.sent.copy(), self.seen.copy(), self.base_step,
                           self.rates[-1], ticks)
