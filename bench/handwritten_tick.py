"""The paper loop by hand in numpy with the network *stepped every tick*: a reference for
engines that step charts tick by tick.

``bench/handwritten.py`` computes each link's whole timing up front, vectorised over lanes *and*
packets, because the timing does not depend on the signals. A chart engine does not do that: it
steps every chart at every one of its ticks, since a chart's next state depends on its last.
This module is such stepping written by hand in numpy, with nothing of an engine's generality:
at every 0.01 s tick each link does the random-delay chart's work (a packet offered at a packet
tick is dropped or queued with its quantised delay in the first free slot; every packet whose
delay has elapsed leaves, in queue order, into the frame the collector gathers), and at every
packet tick the out-of-order stage takes the newest packet gathered since its last step if it is
newer than the last one passed. Plant, PI and cost are ``bench/handwritten.py``'s
(:func:`handwritten.period`), so J agrees bit for bit with the engines and with that module
(``tests/test_handwritten_loop.py`` checks it per realisation; ``bench/throughput.py`` prints
this loop's rate beside them and compares the mean J).

It is one numpy implementation, not a proof of a limit: compiled code could step faster. What it
shows is what stepping the network every tick costs numpy code written for this one loop (its
rate against ``handwritten.py``), and how far the general batch engine is from it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from handwritten import DELAY_QUANTUM, FRAME_WIDTH, LINKS, RATIO, STEP_EPS, H, period
from numpy.typing import ArrayLike

from ncs_fsm.analysis.cost import CostAccumulator, QuadratureGrid
from ncs_fsm.blocks.lti import DEFAULT_FRACTIONS, PAPER_PLANT, DiscretePlant
from ncs_fsm.engine.random import stream_key, u01_np

QUEUE = 16  # random_delay.yaml queue_size


def _lanes(v: ArrayLike, n: int) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(np.asarray(v, dtype=np.float64), (n,)))


class _Link:
    """One link's per-tick state over L lanes: the delay queue, the collector's window and the
    out-of-order stage's last passed packet."""

    def __init__(self, seeds: Sequence[int], name: str, p_drop: ArrayLike,
                 delay_max: ArrayLike) -> None:
        lanes = len(seeds)
        self.k_drop = np.array([stream_key(s, f"{name}.packet_drop") for s in seeds], np.uint64)
        self.k_delay = np.array([stream_key(s, f"{name}.random_delay") for s in seeds], np.uint64)
        self.p = _lanes(p_drop, lanes)
        self.dmax = _lanes(delay_max, lanes)
        self.occ0 = np.zeros(lanes, np.int64)
        self.rows = np.arange(lanes)
        self.q_val = np.zeros((lanes, QUEUE))
        self.q_seq = np.zeros((lanes, QUEUE), np.int64)
        self.q_due = np.zeros((lanes, QUEUE), np.int64)
        self.q_used = np.zeros((lanes, QUEUE), bool)
        self.w_seq = np.full((lanes, FRAME_WIDTH), -1, np.int64)  # gathered since the last step
        self.w_val = np.zeros((lanes, FRAME_WIDTH))
        self.w_n = np.zeros(lanes, np.int64)
        self.last = np.full(lanes, -1, np.int64)  # seq of the last packet passed
        self.held = np.zeros(lanes)  # its value (0 before the first)

    def offer(self, k: int, seq: int, value: np.ndarray) -> None:
        """A packet tick: drop or queue the packet ``seq`` of every lane."""
        accept = u01_np(self.k_drop, k, 0, self.occ0) >= self.p
        rows = accept.nonzero()[0]
        d = 0.0 + (self.dmax[rows] - 0.0) * u01_np(self.k_delay[rows], k, 0, self.occ0[rows])
        steps = np.floor(d / DELAY_QUANTUM + STEP_EPS).astype(np.int64)
        used = self.q_used[rows]
        slot = np.argmin(used, axis=1)  # the first free slot
        assert not used[np.arange(rows.size), slot].any(), "queue full: delay_max too long"
        self.q_val[rows, slot] = value[rows]
        self.q_seq[rows, slot] = seq
        self.q_due[rows, slot] = k + steps
        self.q_used[rows, slot] = True

    def tick(self, k: int) -> None:
        """Every tick: the packets due leave the queue, in queue order, into the window."""
        due = self.q_used & (self.q_due <= k)
        at = due.reshape(-1).nonzero()[0]
        if at.size == 0:
            return
        rows = at // QUEUE
        first = np.ones(at.size, bool)  # rank of each packet among its lane's leaving ones
        np.not_equal(rows[1:], rows[:-1], out=first[1:])
        start = np.flatnonzero(first)
        rank = np.arange(at.size) - np.repeat(start, np.diff(np.append(start, at.size)))
        pos = self.w_n[rows] + rank
        self.w_seq[rows, pos] = self.q_seq.reshape(-1)[at]
        self.w_val[rows, pos] = self.q_val.reshape(-1)[at]
        self.w_n += np.bincount(rows, minlength=self.w_n.size)
        self.q_used.reshape(-1)[at] = False

    def step(self) -> np.ndarray:
        """A packet tick, after ``tick``: pass the newest gathered packet if newer; the held
        value."""
        j = np.argmax(self.w_seq, axis=1)
        best = self.w_seq[self.rows, j]
        newer = best > self.last
        self.held = np.where(newer, self.w_val[self.rows, j], self.held)
        self.last = np.maximum(best, self.last)
        self.w_seq[:] = -1
        self.w_n[:] = 0
        return self.held


def run_handwritten_tick(seeds: Sequence[int], *, kp: ArrayLike = 0.1563,
                         ki: ArrayLike = 0.0939, p_drop: ArrayLike = 0.1,
                         delay_max: ArrayLike = 0.2, horizon: float = 30.0) -> np.ndarray:
    """J of ``len(seeds)`` realisations of the paper loop (uniform delay law)."""
    lanes = len(seeds)
    n_ticks = int(round(horizon / H))
    n_steps = -(-n_ticks // RATIO)
    if float(np.max(_lanes(delay_max, lanes))) / DELAY_QUANTUM // RATIO + 1 > FRAME_WIDTH:
        raise ValueError("delay_max so long that a frame of 8 packets could overflow")
    plant = DiscretePlant(PAPER_PLANT, H, fractions=DEFAULT_FRACTIONS)
    dead_blocks = plant.delay_steps // RATIO
    ad, bd, c0 = float(plant.ad[0, 0]), float(plant.bd[0]), float(plant.c[0])
    cphi = plant.dense_output(plant.reset(1, x0=[1.0]))[0]
    cgam = plant.dense_output(plant.reset(1, initial_input=1.0))[0]
    taus = np.asarray(DEFAULT_FRACTIONS, dtype=np.float64) * H
    sc, ca = (_Link(seeds, name, p_drop, delay_max) for name in LINKS)

    u_rx = np.zeros((lanes, n_steps))
    kp_a, ki_a = _lanes(kp, lanes), _lanes(ki, lanes)
    zero_in = np.zeros(lanes)
    zero_dense = np.zeros((lanes, cgam.size))
    x = np.zeros(lanes)
    integ = np.zeros(lanes)
    acc = CostAccumulator(lanes, H, QuadratureGrid.lobatto(int(taus.size)), 1.0, 1.0, horizon)
    add_step = acc.add_step
    for m in range(n_steps):
        k0 = m * RATIO
        sc.offer(k0, m, x * c0)  # sensor: y at tick 10 m
        sc.tick(k0)
        e = 1.0 - sc.step()
        kpe = kp_a * e
        kie = ki_a * e
        ca.offer(k0, m, kpe + integ)  # actuator: u at tick 10 m
        ca.tick(k0)
        u_rx[:, m] = ca.step()
        ua = u_rx[:, m - dead_blocks] if m >= dead_blocks else zero_in
        ua_dense = ua[:, None] * cgam if m >= dead_blocks else zero_dense
        ticks = range(k0, min(k0 + RATIO, n_ticks))
        x, integ = period(add_step, ticks, x, integ, (ad, bd, cphi), ua, ua_dense, kpe, kie,
                          kie[:, None] * taus)
        for k in ticks[1:]:  # the links' ticks in between: nothing reads them until the next
            sc.tick(k)  # packet tick, so they may run after the plant's
            ca.tick(k)
    return acc.result().J
