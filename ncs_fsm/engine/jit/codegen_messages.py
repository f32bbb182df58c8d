"""Messages in generated code (a part of :class:`~.codegen.ChartSource`; design
events-junctions-messages.md 7.7, 9.4): queues, frames and their operations as scalar lines over
one lane's storage.

Each input or local message ``M`` has its queue as one 1-D array per field (``M::q.value`` ...)
and one of priorities (``M::qp``), in the lane's arrays (:mod:`.layout`), of the capacity's
length, kept in departure order (slot 0 leaves next) with the length in ``M::n``; an output
message's frame is the datum's own arrays, its fill in ``M::n``. The operations are those of
the IR-scalar path (:mod:`ncs_fsm.engine.interp_messages`, the executable spec) in the same
order: ``receive`` takes the head into ``M::data`` when M is not valid, a send inserts by the
queue's rule (FIFO at the tail, LIFO at the head, priority after every message ranked the same
or higher) or counts a drop in ``M::dropped``, ``discard``/``forward`` and a read of ``M.data``
of a message that is not valid, and a nan priority, are run-time errors (:class:`LaneFault`:
the batch engine re-runs the lanes and names the error). Trace labels are not recorded.

:class:`MsgLines` writes the lines for given storage names, so the lane function
(:mod:`.blocks_messages`) enqueues a diagram wire's packets with the same code.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from ...chart.lang import ir
from ...chart.messages import MsgInfo, message_infos
from .codegen_part import CodePart
from .names import MAX_NEST

if TYPE_CHECKING:
    from .layout import Layout, Names

__all__ = ["MessageCode", "MsgLines"]


class MsgLines:
    """The lines of the message operations of one chart, on the storage named ``nm``."""

    def __init__(self, lay: Layout, infos: dict[str, MsgInfo], nm: Names,
                 tmp: Callable[[], str]):
        self.lay, self.infos, self.nm, self.tmp = lay, infos, nm, tmp

    def slot(self, key: str) -> str:
        return self.lay.ref(key, self.nm)

    def read(self, key: str) -> str:
        return self.lay.read(key, self.nm)

    def arr(self, key: str) -> str:
        return self.nm.A[self.lay.arrays[key]]

    def _q(self, m: MsgInfo) -> list[str]:
        """The queue's arrays (the fields', then the priorities')."""
        keys = [f"{m.name}::q{f}" for f in m.fields]
        if m.prio_kind is not None:
            keys.append(f"{m.name}::qp")
        return [self.arr(k) for k in keys]

    def insert(self, m: MsgInfo, vals: list[str], prio: str | None) -> list[str]:
        """Insert one message (``vals``: per field, expressions evaluated here; ``prio``: its
        priority, None: 0) into ``m``'s queue or frame; a full one counts a drop."""
        n, cnt, drop = self.tmp(), self.slot(m.n_key), self.slot(m.dropped_key)
        lines = [f"{n} = {cnt}"]
        if m.output:
            frame = [self.arr(k) for k in m.frame_keys]
            return lines + [f"if {n} >= len({frame[0]}):", f"    {drop} += 1", "else:"] + \
                [f"    {a}[{n}] = {v}" for a, v in zip(frame, vals, strict=True)] + \
                [f"    {self.arr(f'{m.name}.valid')}[{n}] = True", f"    {cnt} = {n} + 1"]
        arrays = self._q(m)
        vals = list(vals)
        if m.prio_kind is not None:
            p = self.tmp()
            lines.append(f"{p} = {prio if prio is not None else '0'}")
            if m.prio_kind == "double":
                lines += [f"if {p} != {p}:", "    fault_int()"]
            vals.append(p)
        lines += [f"if {n} >= len({arrays[0]}):", f"    {drop} += 1", "else:"]
        pos, j = self.tmp(), self.tmp()
        if m.queue == "fifo":
            body = [f"{pos} = {n}"]
        else:
            body = [f"{pos} = 0"]
            if m.queue == "priority":
                qp = arrays[-1]
                rank = ">=" if m.descending else "<="
                body += [f"while {pos} < {n} and {qp}[{pos}] {rank} {vals[-1]}:",
                         f"    {pos} += 1"]
            body += [f"for {j} in range({n}, {pos}, -1):"] + \
                [f"    {a}[{j}] = {a}[{j} - 1]" for a in arrays]
        body += [f"{a}[{pos}] = {v}" for a, v in zip(arrays, vals, strict=True)]
        body.append(f"{cnt} = {n} + 1")
        return lines + ["    " + x for x in body]

    def receive(self, m: MsgInfo, r: str) -> list[str]:
        """``r = receive(M)``."""
        valid, cnt = self.slot(m.valid_key), self.slot(m.n_key)
        arrays, j = self._q(m), self.tmp()
        keys = list(m.data_keys) + ([m.prio_key] if m.prio_kind is not None else [])
        take = [f"    {self.slot(k)} = {'int(' + a + '[0])' if k in self.lay.bools else a + '[0]'}"
                for k, a in zip(keys, arrays, strict=True)]
        return [f"{r} = {valid} != 0", f"if not {r} and {cnt} > 0:", *take,
                f"    for {j} in range({cnt} - 1):",
                *[f"        {a}[{j}] = {a}[{j} + 1]" for a in arrays],
                f"    {cnt} -= 1", f"    {valid} = 1", f"    {r} = True"]

    def data(self, m: MsgInfo) -> list[str]:
        """M's current data, per field (a send's values)."""
        return [self.read(k) for k in m.data_keys]

    def need_valid(self, m: MsgInfo) -> list[str]:
        return [f"if {self.slot(m.valid_key)} == 0:", "    fault_int()"]

    def stmt(self, x: ir.Stmt) -> list[str]:
        """Enqueue, Emit, Discard or Forward."""
        if isinstance(x, ir.Discard):
            m = self.infos[x.msg]
            return self.need_valid(m) + [f"{self.slot(m.valid_key)} = 0"]
        if isinstance(x, ir.Forward):
            src, dst = self.infos[x.msg], self.infos[x.dst]
            pk = src.prio_key if src.prio_kind is not None else \
                dst.prio_key if dst.prio_kind is not None else None
            prio = self.read(pk) if pk is not None else None
            return self.need_valid(src) + self.insert(dst, self.data(src), prio) + \
                [f"{self.slot(src.valid_key)} = 0"]
        assert isinstance(x, ir.Enqueue | ir.Emit)
        m = self.infos[x.msg]
        prio = self.read(m.prio_key) if m.prio_kind is not None else None
        return self.insert(m, self.data(m), prio)

    def begin(self) -> list[str]:
        """Before a tick: every output message's frame is emptied."""
        out = []
        for m in self.infos.values():
            if m.output:
                valid, j = self.arr(f"{m.name}.valid"), self.tmp()
                out += [f"{self.slot(m.n_key)} = 0", f"for {j} in range(len({valid})):",
                        f"    {valid}[{j}] = False"]
        return out

    def end(self) -> list[str]:
        """After a tick: every valid message is destroyed."""
        return [f"{self.slot(m.valid_key)} = 0" for m in self.infos.values() if not m.output]


class MessageCode(CodePart):
    """The message part of the generator; the chart generator provides the rest."""

    def msg_lines(self, nm: Names | None = None) -> MsgLines:
        infos = {m.name: m for m in message_infos(self.model)}
        return MsgLines(self.lay, infos, nm or self.nm, self.tmp)

    def _in_helper(self, key: object, lines: list[str], ret: str) -> str:
        """A module-level function running ``lines`` (generic names) and returning ``ret``:
        its name."""
        name = self.names.get(key)
        if name is None:
            name = self.names[key] = self.fname("m")
            self.funcs.append(f"@njit(**JIT)\ndef {name}({self.generic.args}):\n"
                              + "\n".join("    " + x for x in lines) + f"\n    return {ret}\n")
        return name

    def msg_stmt(self, x: ir.Stmt) -> None:
        if self.nest + 2 > MAX_NEST:  # too deep for the loops of an insert: a helper function
            name = self._in_helper(("msg", id(x)), self.msg_lines(self.generic).stmt(x), "0")
            self.emit(f"{name}({self.nm.args})")
            return
        for line in self.msg_lines().stmt(x):
            self.emit(line)

    def _Receive(self, e: ir.Receive) -> str:
        m = self.msg_lines().infos[e.msg]
        if self.pure and self.cond == 0 and self.nest + 1 <= MAX_NEST:  # nothing read before
            r = self.tmp()
            for line in self.msg_lines().receive(m, r):
                self.emit(line)
            self.fresh()  # the result is stored: what follows may run before the rest
            return r
        name = self._in_helper(("recv", e.msg), self.msg_lines(self.generic).receive(m, "r"),
                               "r")
        self.pure, self.called = False, True
        return f"{name}({self.nm.args})"

    def _MsgQuery(self, e: ir.MsgQuery) -> str:
        self.pure = False
        ml = self.msg_lines()
        m = ml.infos[e.msg]
        key = {"isvalid": m.valid_key, "dropped": m.dropped_key, "length": m.n_key}[e.op]
        return ml.read(key)

    def _MsgData(self, e: ir.MsgData) -> str:
        ml = self.msg_lines()
        m = ml.infos[e.msg]
        if self.pure and self.cond == 0:
            for line in ml.need_valid(m):
                self.emit(line)
            self.pure = False
            return ml.read(e.key)
        self.pure = False
        ok = ml.slot(m.valid_key)
        got = f"need_d({ml.slot(e.key)}, {ok})" if e.key in self.lay.dbl else \
            f"need_i({ml.slot(e.key)}, {ok})"
        return f"({got} != 0)" if e.key in self.lay.bools else got
