"""The batch engine's compiler of the tick program (docs/design/hierarchy.md, section 9.6).

:func:`~ncs_fsm.chart.lower.lower` turns a chart into a flat program of IR statements; this
module turns that program into closures ``(S, m)`` over lanes. Each new statement reproduces a
piece of the batch engine's former hand-written tick, with its shortcuts, so a flat chart runs
the same numpy operations as before:

- ``Switch``: the key read once; a numpy scalar (every lane agrees) runs its case on the whole
  mask; otherwise one mask per case, empty cases skipped, ``full`` passed when every lane
  matches; a single-case switch runs its case without comparing (a region is dispatched only
  while its owner is active, so its value is then never 0);
- ``Select``: pending lanes, per arm ``pending & present``, the condition evaluated on those
  lanes only (decided once when the same in every lane), the body on the firing lanes (``full``
  when all fire), an early exit when no lane is pending, ``orelse`` on the rest;
- counter ``+= 1`` under ``full`` keeps a numpy scalar; constant stores (entries, regions)
  are a scalar under ``full`` and ``np.where`` under a partial mask;
- ``Do``: the block compiled once (shared by every place it runs) with its label for errors;
- ``Run``: the subroutine's own closure, compiled once and shared.

- ``Dispatch`` (inside an action block that sends; design events-junctions-messages.md 9.4):
  the broadcast's sub on the lanes executing the ``send``, with ``::__ev`` set on them and the
  event the only one present; the early return after it is the block's ``return`` (lanes leave
  the block's live mask). Such blocks are compiled per compilation (their ``Trace`` labels
  depend on it); every other block is shared, and a chart without ``send`` runs exactly the
  closures it ran before.

With ``trace=True`` (a second compilation) ``Do`` and ``Fired`` append ``(label, fired, mask)``
to the tick's trace list in ``S``; otherwise they cost nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..chart.lang import ir
from ..chart.lower import TickProgram
from ..chart.lower_events import EV_KEY, NB_KEY
from .batch_compile import BatchCompiler
from .batch_lanes import BatchRuntimeError, BStmt, labelled, lanes_of, truth_fn
from .failures import (
    MAX_BROADCAST_DEPTH,
    MAX_TICK_BROADCASTS,
    broadcast_depth_message,
    super_step_message,
    tick_broadcasts_message,
)

Prog = Callable[[list[Any], np.ndarray], None]


def _nothing(S: list[Any], m: np.ndarray) -> None:
    return None


class ProgramCompiler:
    """Closures for the statements of one tick program, over the batch storage ``S``."""

    def __init__(self, comp: BatchCompiler, program: TickProgram, trace: bool,
                 blocks: dict[int, BStmt] | None = None):
        self.comp = comp
        self.sl = comp.sl
        self.program = program
        self.trace = trace
        # id(Block) -> compiled, labelled block (shared by a traced and an untraced compilation)
        self.blocks: dict[int, BStmt] = {} if blocks is None else blocks
        self.subs: dict[str, Prog] = {}
        # blocks that broadcast (their Trace/Dispatch depend on ``trace``): this compilation's
        self.own: dict[int, BStmt] = {}
        self.depth = [0]  # broadcasts running (nesting is the same in every lane of a mask)

    def seq(self, stmts: tuple[ir.Stmt, ...]) -> Prog:
        fs = [f for f in (self.stmt(x) for x in stmts) if f is not _nothing]
        if not fs:
            return _nothing
        if len(fs) == 1:
            return fs[0]
        if len(fs) == 2:
            f0, f1 = fs

            def run2(S: list[Any], m: np.ndarray) -> None:
                f0(S, m)
                f1(S, m)
            return run2

        def run(S: list[Any], m: np.ndarray) -> None:
            for f in fs:
                f(S, m)
        return run

    def stmt(self, x: ir.Stmt) -> Prog:
        if isinstance(x, ir.Do):
            return self.do(x.block)
        if isinstance(x, ir.Select):
            return self.select(x)
        if isinstance(x, ir.Switch):
            return self.switch(x)
        if isinstance(x, ir.Run):
            return self.run(x.sub)
        if isinstance(x, ir.Fired):
            return self.fired(x.label)
        if isinstance(x, ir.Exec):
            return self.state_exec(x)
        if isinstance(x, ir.Assign):
            return self.assign(x)
        if isinstance(x, ir.If):
            return self.if_(x)
        if isinstance(x, ir.Repeat):
            return self.repeat(x)
        if isinstance(x, ir.Stable):
            return self.stable(x)
        if isinstance(x, ir.Walk):
            return self.walk(x)
        raise TypeError(f"not a tick-program statement: {type(x).__name__}")

    # ------------------------------------------------------------------ pieces
    def block(self, b: ir.Block) -> BStmt:
        f = self.blocks.get(id(b)) or self.own.get(id(b))
        if f is None:
            if not any(isinstance(n, ir.Dispatch | ir.Trace) for n in ir.nodes(b.stmts)):
                f = self.blocks[id(b)] = labelled(self.comp.block(b.stmts), b.label, b.line)
                return f
            holder: list[BStmt] = []  # a broadcast may run this very block again
            self.own[id(b)] = lambda S, m: holder[0](S, m)
            self.comp.program = self
            f = labelled(self.comp.block(b.stmts), b.label, b.line)
            holder.append(f)
            self.own[id(b)] = f
        return f

    def event_stmt(self, x: ir.Trace | ir.Dispatch) -> BStmt:
        """``Trace`` and ``Dispatch`` inside an action block (design events 9.4): a broadcast
        runs its sub on the lanes executing the ``send``, with ``::__ev`` set on them and the
        event present only there, then restores both (and the state named by errors)."""
        sl = self.sl
        if isinstance(x, ir.Trace):
            if not self.trace:
                return lambda S, m: None
            tr, label = sl.tr, x.label

            def trace(S: list[Any], m: np.ndarray) -> None:
                S[tr].append((label, False, m))
            return trace
        line = self.comp.line
        evk, ev, at, all_slot = sl[EV_KEY], sl.ev, sl.at, sl.all
        k, kv, name, depth = x.event, np.int64(x.event), x.name, self.depth
        reason = broadcast_depth_message(x.label)
        nbk, too_many = sl[NB_KEY], tick_broadcasts_message(x.label)
        # the sub is compiled when first run: compiling it here would nest the compilation
        # of every sub a chain of broadcasts reaches (one Python frame stack per link)
        sub: list[Prog] = []
        sub_name = x.sub

        def dispatch(S: list[Any], m: np.ndarray) -> None:
            d = depth[0]
            if d >= MAX_BROADCAST_DEPTH:
                lane = int(S[sl.lid][lanes_of(S, m, sl)[0]])
                raise BatchRuntimeError(f"{reason} in lane {lane}", line)
            n = S[nbk] = S[nbk] + 1 if m is S[all_slot] else S[nbk] + m
            if np.any(n > MAX_TICK_BROADCASTS):
                over = m & np.broadcast_to(n > MAX_TICK_BROADCASTS, m.shape)
                lane = int(S[sl.lid][np.flatnonzero(over)[0]])
                raise BatchRuntimeError(f"{too_many} in lane {lane}", line)
            if not sub:
                sub.append(self.run(sub_name))
            old_k, old_ev, old_at = S[evk], S[ev], S[at]
            S[evk] = kv if m is S[all_slot] else np.where(m, k, old_k)
            S[ev] = {name: m}
            depth[0] = d + 1
            try:
                sub[0](S, m)
            finally:
                depth[0] = d
                S[evk], S[ev], S[at] = old_k, old_ev, old_at
        return dispatch

    def do(self, b: ir.Block) -> Prog:
        f = self.block(b)
        if not self.trace:
            return f  # type: ignore[return-value]
        tr, label = self.sl.tr, b.label

        def traced(S: list[Any], m: np.ndarray) -> None:
            S[tr].append((label, False, m))
            f(S, m)
        return traced

    def fired(self, label: str) -> Prog:
        if not self.trace:
            return _nothing
        tr = self.sl.tr

        def fired(S: list[Any], m: np.ndarray) -> None:
            S[tr].append((label, True, m))
        return fired

    def run(self, name: str) -> Prog:
        f = self.subs.get(name)
        if f is None:
            holder: list[Prog] = []
            self.subs[name] = lambda S, m: holder[0](S, m)  # only if a sub runs itself
            f = self.seq(self.program.subs[name])
            holder.append(f)
            self.subs[name] = f
        return f

    def state_exec(self, x: ir.Exec) -> Prog:
        """The state's counter increment (its first statement) runs inline and the rest without
        a sequence closure: this is the paper charts' whole tick, so calls count."""
        at, path, all_slot = self.sl.at, x.path, self.sl.all
        stmts = x.body
        first = stmts[0] if stmts else None
        if isinstance(first, ir.Assign) and first.key == f"{path}::__count":
            c = self.sl[first.key]
            stmts = stmts[1:]
        else:
            c = -1
        if c < 0:
            body = self.seq(x.body)

            def exec_(S: list[Any], m: np.ndarray) -> None:
                S[at] = path
                body(S, m)
            return exec_
        fs = [f for f in (self.stmt(s) for s in stmts) if f is not _nothing]

        def exec_count(S: list[Any], m: np.ndarray) -> None:
            S[at] = path
            S[c] = S[c] + 1 if m is S[all_slot] else S[c] + m
            for f in fs:
                f(S, m)
        return exec_count

    def assign(self, x: ir.Assign) -> Prog:
        """The lowering's own stores: ``k = c`` and ``k = k + 1`` on int keys."""
        i, all_slot = self.sl[x.key], self.sl.all
        v = x.value
        if isinstance(v, ir.Const):
            c = int(v.value)
            cv = np.int64(c)

            def set_(S: list[Any], m: np.ndarray) -> None:
                # the same in every lane (all entered together): a numpy scalar, so temporal
                # tests and switches on it are decided once for the whole batch
                S[i] = cv if m is S[all_slot] else np.where(m, c, S[i])
            return set_
        if isinstance(v, ir.Bin) and v.op == "+" and isinstance(v.a, ir.Load) \
                and v.a.key == x.key and isinstance(v.b, ir.Const):
            def incr(S: list[Any], m: np.ndarray) -> None:
                S[i] = S[i] + 1 if m is S[all_slot] else S[i] + m
            return incr
        f = self.comp.stmt(x)
        return lambda S, m: (f(S, m), None)[1]

    def if_(self, x: ir.If) -> Prog:
        """A guard of the program (an ``on`` action's ``when``, the parallel guard of 7.6)."""
        body, orelse = self.seq(x.body), self.seq(x.orelse)
        label = None
        if len(x.body) == 1 and isinstance(x.body[0], ir.Do):
            label = x.body[0].block.label + ".when"
        self.comp.line = x.line
        test = truth_fn(self.comp.expr(x.test), x.test.type.kind)
        if label is not None:
            test = labelled(test, label, x.line)
        all_slot, nl = self.sl.all, self.sl.nl
        has_else = orelse is not _nothing

        def if_(S: list[Any], m: np.ndarray) -> None:
            h = test(S, m)
            if h.ndim == 0:  # the same in every lane
                if h:
                    body(S, m)
                elif has_else:
                    orelse(S, m)
                return
            full, n_lanes = S[all_slot], S[nl]
            hit = m & h
            nh = int(np.count_nonzero(hit))
            if nh:
                body(S, full if nh == n_lanes else hit)
            if has_else:
                rest = m & ~hit
                nr = int(np.count_nonzero(rest))
                if nr:
                    orelse(S, full if nr == n_lanes else rest)
        return if_

    def stable(self, x: ir.Stable) -> Prog:
        """Parts after the first on the lanes whose key kept its value (values are replaced,
        never written in place, so the array read at the start is that value)."""
        k, sl = self.sl[x.key], self.sl
        first, *rest = (self.seq(p) for p in x.parts)

        def stable(S: list[Any], m: np.ndarray) -> None:
            v = S[k]
            first(S, m)
            full, n_lanes = S[sl.all], S[sl.nl]
            for f in rest:
                w = S[k]
                if w is not v:
                    same = m & np.broadcast_to(w == v, m.shape)
                    n = int(np.count_nonzero(same))
                    if n == 0:
                        return
                    m = full if n == n_lanes else same
                f(S, m)
        return stable

    def repeat(self, x: ir.Repeat) -> Prog:
        """The super step over lanes (design 9.4): the lanes whose pass fired run the next one;
        the limit's error names the first of them."""
        body, sl, trace = self.seq(x.body), self.sl, self.trace
        pk, fk, n, labels = sl[x.pass_key], sl[x.fired_key], x.max_iterations, x.labels
        fail, line, zero = x.on_limit == "error", x.line, np.int64(0)

        def repeat(S: list[Any], m: np.ndarray) -> None:
            full, n_lanes = S[sl.all], S[sl.nl]
            if m is full:
                S[pk] = S[fk] = zero
            else:
                S[pk], S[fk] = np.where(m, 0, S[pk]), np.where(m, 0, S[fk])
            body(S, m)
            for k in range(1, n + 2):
                f = S[fk]
                live = m & (np.broadcast_to(f, m.shape) != 0)
                nf = int(np.count_nonzero(live))
                if nf == 0:
                    return
                if k > n:
                    if fail:
                        i = int(np.flatnonzero(live)[0])
                        label = labels[int(np.broadcast_to(f, m.shape)[i]) - 1]
                        raise BatchRuntimeError(f"{super_step_message(n, label)} in lane "
                                                f"{int(S[sl.lid][i])}", line)
                    return
                run = full if nf == n_lanes else live
                if trace:
                    S[sl.tr].append((f"pass {k}", False, run))
                S[pk] = np.int64(k) if run is full else np.where(run, k, S[pk])
                S[fk] = zero if run is full else np.where(run, 0, S[fk])
                body(S, run)
        return repeat

    def walk(self, x: ir.Walk) -> Prog:
        """A junction search through a loop (design events 9.4): rounds on the lanes still
        inside the network (``key`` != 0), at most ``limit``; all lanes enter together, so the
        round count is every lane's count of junctions visited."""
        body = self.seq(x.body)
        i, all_slot, nl, lid = self.sl[x.key], self.sl.all, self.sl.nl, self.sl.lid
        limit, reason, label, line = x.limit, x.reason, x.label, x.line

        def walk(S: list[Any], m: np.ndarray) -> None:
            full, n_lanes = S[all_slot], S[nl]
            rounds = 0
            while True:
                inside = m & (S[i] != 0)
                n = int(np.count_nonzero(inside))
                if n == 0:
                    return
                rounds += 1
                if rounds > limit:
                    lane = int(S[lid][lanes_of(S, inside, self.sl)[0]])
                    raise BatchRuntimeError(f"{reason} in lane {lane}", line, place=label)
                body(S, full if n == n_lanes else inside)
        return walk

    def switch(self, x: ir.Switch) -> Prog:
        cases = [(k, self.seq(body)) for k, body in x.cases]
        if len(cases) == 1 and EV_KEY not in self.program.int_keys:
            # (with broadcasts, a state may run while its region is still or again 0)
            return cases[0][1]
        table = dict(cases)
        i, all_slot, nl = self.sl[x.key], self.sl.all, self.sl.nl

        def switch(S: list[Any], m: np.ndarray) -> None:
            v = S[i]
            if v.ndim == 0:  # every lane has the same value
                f = table.get(int(v))
                if f is not None:
                    f(S, m)
                return
            full, n_lanes = S[all_slot], S[nl]
            for k, f in cases:
                mk = v == k if m is full else m & (v == k)
                n = int(np.count_nonzero(mk))
                if n == 0:
                    continue
                f(S, full if n == n_lanes else mk)
        return switch

    def select(self, x: ir.Select) -> Prog:
        arms = []
        for a in x.arms:
            cond = None
            if a.cond is not None:
                self.comp.line = a.line
                cond = labelled(truth_fn(self.comp.expr(a.cond), a.cond.type.kind),
                                f"{a.label}: condition", a.line)
            arms.append((a.event, cond, self.seq(a.body)))
        orelse = self.seq(x.orelse)
        has_else = orelse is not _nothing
        all_slot, nl, ev = self.sl.all, self.sl.nl, self.sl.ev

        def select(S: list[Any], m: np.ndarray) -> None:
            full, n_lanes = S[all_slot], S[nl]
            pending = m
            npend = n_lanes if m is full else int(np.count_nonzero(m))
            for event, cond, body in arms:
                cand = pending
                if event is not None:
                    present = S[ev].get(event)
                    if present is None:  # absent in every lane
                        continue
                    cand = cand & present
                if cond is not None:
                    c = cond(S, cand)
                    if c.ndim == 0:  # the same in every lane
                        if not c:
                            continue
                    else:
                        cand = cand & c
                nf = int(np.count_nonzero(cand))
                if nf == 0:
                    continue
                if nf == n_lanes:
                    cand = full
                body(S, cand)
                pending, npend = pending & ~cand, npend - nf
                if npend == 0:
                    return
            if has_else:
                orelse(S, full if npend == n_lanes else pending)
        return select
