"""Random draws and temporal logic of the interpreted engine (a mixin of
:class:`~.interp.Compiler`).

A draw is a pure function of (key, tick, site, occurrence) (:mod:`.random`); its arguments are
checked first (:func:`~ncs_fsm.chart.lang.builtins.random_problem`), as in the batch engine.
Temporal operators read the owning state's tick counter (or, on an event, its event counter).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..chart.lang import builtins as bi
from ..chart.lang import ir
from .failures import ChartRuntimeError
from .interp_ops import Fn, np1, to_int
from .random import u01


class DrawsAndTime:
    """``_Rand``, ``_Temporal``, ``_TCount``, ``_Now``, ``_SampleTime``; the compiler provides
    ``slots``, ``counts``, ``line``, ``expr`` and ``_located``."""

    slots: Any
    counts: dict[str, int]
    line: int

    def expr(self, e: ir.Expr) -> Fn:  # pragma: no cover - provided by Compiler
        raise NotImplementedError

    def _located(self, fn: Fn) -> Fn:  # pragma: no cover - provided by Compiler
        raise NotImplementedError

    def _Rand(self, e: ir.Rand) -> Fn:
        site = e.site
        k_slot, key_slot, occ_slot = self.slots.tick, self.slots.key, self.slots.occ
        args = [self.expr(a) for a in e.args]

        def draw(s: list[Any], sub: int = 0) -> float:
            k = s[k_slot]
            tbl = s[occ_slot]
            if tbl[2 * site] != k:
                tbl[2 * site] = k
                tbl[2 * site + 1] = 0
            occ = tbl[2 * site + 1]
            if sub == 0:
                tbl[2 * site + 1] = occ + 1
            else:
                occ -= 1
            return u01(s[key_slot], k, site, occ, sub)

        kind, line = e.kind, self.line

        def check(*xs: Any) -> None:
            problem = bi.random_problem(kind, *xs)
            if problem is not None:
                raise ChartRuntimeError(problem, line)

        if kind == "rand":
            return draw
        if kind == "uniform":
            fa, fb = args

            def uniform(s: list[Any]) -> float:
                a, b = float(fa(s)), float(fb(s))
                check(a, b)
                return a + (b - a) * draw(s)
            return uniform
        if kind == "exponential":
            fm = args[0]
            log1p = np1(np.log1p)

            def exponential(s: list[Any]) -> float:
                mean = float(fm(s))
                check(mean)
                return -mean * log1p(-draw(s))
            return exponential
        if kind == "randint":
            trunc = to_int(np.trunc)

            def bound(f: Fn) -> Fn:
                return self._located(lambda s: trunc(f(s)))
            fa, fb = bound(args[0]), bound(args[1])

            def randint(s: list[Any]) -> int:
                lo, hi = fa(s), fb(s)
                check(lo, hi)
                return lo + math.floor(draw(s) * (hi - lo))
            return randint
        fmu, fsd = args
        sq, lg, cs = np1(np.sqrt), np1(np.log1p), np1(np.cos)

        def normal(s: list[Any]) -> float:
            u1 = draw(s)
            u2 = draw(s, 1)
            r = sq(-2.0 * lg(-u1))
            mu, sd = float(fmu(s)), float(fsd(s))
            check(mu, sd)
            return mu + sd * (r * cs(2.0 * math.pi * u2))
        return normal

    def _ticks(self, n: Any, unit: str, exact: bool) -> int:
        if unit == "tick":
            return int(n)
        x = float(n) / self.slots.sample_time
        r = round(x)
        if abs(x - r) <= 1e-9 * max(1.0, abs(x)):
            return int(r)
        if exact:
            raise ChartRuntimeError(f"{n} s is not a whole number of chart steps "
                                    f"({self.slots.sample_time} s)")
        return math.ceil(x)

    def _Temporal(self, e: ir.Temporal) -> Fn:
        c = self.counts[e.state]
        fn = self.expr(e.n)
        unit, op = e.unit, e.op
        exact = op in ("every", "at")
        if isinstance(e.n, ir.Const):
            n0 = self._ticks(e.n.value, unit, exact)
            if op == "after":
                return lambda s: s[c] >= n0
            if op == "before":
                return lambda s: s[c] < n0
            if op == "at":
                return lambda s: s[c] == n0
            return lambda s: s[c] > 0 and s[c] % n0 == 0 if n0 > 0 else False

        def temporal(s: list[Any]) -> bool:
            n = self._ticks(fn(s), unit, exact)
            cnt = s[c]
            if op == "after":
                return bool(cnt >= n)
            if op == "before":
                return bool(cnt < n)
            if op == "at":
                return bool(cnt == n)
            return bool(n > 0 and cnt > 0 and cnt % n == 0)
        return temporal

    def _TEvent(self, e: ir.TEvent) -> Fn:
        """after/before/at/every(n, E): the event counter of (state, E) (design
        events-junctions-messages.md 7.3), kept by the tree runner."""
        c = self.slots[f"{e.state}::__ecount:{e.event}"]
        fn = self.expr(e.n)
        op = e.op

        def temporal(s: list[Any]) -> bool:
            n = int(fn(s))
            cnt = s[c]
            if op == "after":
                return bool(cnt >= n)
            if op == "before":
                return bool(cnt < n)
            if op == "at":
                return bool(cnt == n)
            return bool(n > 0 and cnt > 0 and cnt % n == 0)
        return temporal

    def _TECount(self, e: ir.TECount) -> Fn:
        c = self.slots[f"{e.state}::__ecount:{e.event}"]
        return lambda s: s[c]

    def _TCount(self, e: ir.TCount) -> Fn:
        c = self.counts[e.state]
        if e.unit == "tick":
            return lambda s: s[c]
        ts = self.slots.sample_time
        return lambda s: s[c] * ts

    def _Now(self, e: ir.Now) -> Fn:
        k, off, ts = self.slots.tick, self.slots.offset, self.slots.sample_time
        return lambda s: s[k] * ts + s[off]

    def _SampleTime(self, e: ir.SampleTime) -> Fn:
        ts = float(self.slots.sample_time)  # the compiled model's: a diagram's override applies
        return lambda s: ts
