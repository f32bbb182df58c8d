"""The scheduler: integer base ticks, blocks due at each tick in sorted order.

At tick k (time t_k = k * h, from the integer counter): every block with a sample hit computes
its outputs in execution order, the logger records the signals, then every block due updates
its state. Which blocks are due repeats with the hyperperiod (lcm of the periods), so the lists are
computed once.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..analysis.cost import CostResult
from ..blocks.base import Block, RunContext
from ..blocks.probe import PacketTrace
from .build import Diagram


@dataclass(frozen=True, eq=False)
class RawRun:
    """What one scheduler run produced, for L lanes (logs only for the first ``kept`` lanes)."""

    t: np.ndarray  # (ticks,)
    logs: dict[str, np.ndarray]  # name -> (kept, ticks); (lanes, ticks) for the ``full`` ones
    cost: CostResult | None
    traces: dict[str, PacketTrace]
    lanes: int
    seeds: tuple[int, ...]


def _due_lists(blocks: list[Block], ticks: int) -> tuple[int, int, list[list[Block]]]:
    periods = [b.sample.period for b in blocks if b.sample.period is not None]
    hyper = 1
    for p in periods:
        hyper = hyper * p // math.gcd(hyper, p)
    start = max([b.sample.offset for b in blocks] + [0])
    lists = [[b for b in blocks if b.sample.hit(k)] for k in range(start, start + hyper)]
    return hyper, start, lists


def run(diagram: Diagram, seeds: Sequence[int], keep: int = 1, full: tuple[str, ...] = (),
        progress: Callable[[int, int], None] | None = None) -> RawRun:
    """Run ``len(seeds)`` lanes over the diagram's horizon; log the first ``keep`` lanes of every
    logged signal, and every lane of the signals named in ``full``."""
    lanes = len(seeds)
    ticks = diagram.ticks
    ctx = RunContext(diagram.base_step, lanes, tuple(int(s) for s in seeds), ticks)
    sig: list[Any] = [None] * diagram.n_signals
    blocks = diagram.blocks
    for b in blocks:
        b.start(ctx, sig)
    keep = max(0, min(keep, lanes))
    rows = {name: lanes if name in full else keep for name, _, _ in diagram.log}
    logs = {name: np.zeros((rows[name], ticks)) for name, _, _ in diagram.log}
    plan = [(logs[name], sid, kind, rows[name]) for name, sid, kind in diagram.log]
    hyper, start, lists = _due_lists(blocks, ticks)
    updaters = [[b for b in lst if type(b).update is not Block.update] for lst in lists]
    every = max(1, ticks // 100)
    for k in range(ticks):
        if k >= start:
            j = (k - start) % hyper
            due, upd = lists[j], updaters[j]
        else:
            due = [b for b in blocks if b.sample.hit(k)]
            upd = due
        for b in due:
            b.output(k, sig)
        for arr, sid, kind, n in plan:
            v = sig[sid]
            arr[:, k] = v[:n] if kind == "value" else v.value[:n]
        for b in upd:
            b.update(k, sig)
        if progress is not None and (k % every == 0 or k == ticks - 1):
            progress(k + 1, ticks)
    t = np.arange(ticks) * diagram.base_step
    cost = diagram.cost.result() if diagram.cost is not None else None
    traces = {name: p.trace() for name, p in diagram.probes.items()}
    return RawRun(t, logs, cost, traces, lanes, ctx.seeds)
