"""From a chart's tick program (the IR of :func:`ncs_fsm.chart.lower.lower`) to Python source of
scalar numba functions for one lane.

The generator walks our own IR and writes our own source: every identifier in the output is
made here (``m0_b3``, ``A2``, ``_t7``), never taken from the chart's text, and no chart text
appears in it, so a chart cannot inject code. One lane's storage is laid out by :mod:`.layout`
(``D``, ``I``, ``A0`` ...); every generated function takes it and the lane's stream key.

Semantics follow the IR-scalar path (:mod:`ncs_fsm.engine.ir_scalar`) and the interpreted
engine's operations (:mod:`ncs_fsm.engine.interp_ops`): evaluation order left to right,
short-circuit ``and``/``or``/``&``/``|`` of scalars, ints converted to doubles where they meet
one, the integer checks of :mod:`.runtime`. Tracing statements (``Fired``, ``Trace``, the labels
of ``Do``/``Exec``) are no-ops: the compiled engine runs diagrams, which record no chart trace.

Events, broadcasts, the super step and junction loops are :mod:`.codegen_events`, messages
:mod:`.codegen_messages`, scalar expressions :mod:`.codegen_exprs`, array expressions
:mod:`.codegen_arrays` (what they use of one another: :mod:`.codegen_part`). IR this generator
does not know (statements added to the IR later) raises :class:`JitUnsupported` naming the
construct when the diagram is built.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ...chart.lang import ir
from ...chart.lower import STARTED, lower
from ...chart.model import ChartModel
from ...errors import ParameterError
from .codegen_arrays import ArrayCode
from .codegen_events import EventCode
from .codegen_exprs import ExprCode
from .codegen_messages import MessageCode
from .codegen_part import Buf, Unit
from .layout import Names, generic_names, layout_of
from .names import MAX_NEST
from .names import conv as _conv

__all__ = ["ChartSource", "JitUnsupported"]


class JitUnsupported(ParameterError):
    """The compiled engine cannot run this chart or diagram (the message names the construct)."""


_KNOWN = (ir.Const, ir.Load, ir.LoadIdx, ir.Unary, ir.Bin, ir.Cmp, ir.BoolOp, ir.IfExp, ir.Call,
          ir.Rand, ir.FCall, ir.Temporal, ir.TCount, ir.Now, ir.SampleTime, ir.Assign, ir.If,
          ir.For, ir.ExprStmt, ir.Return, ir.Do, ir.Arm, ir.Select, ir.Switch, ir.Run, ir.Fired,
          ir.Exec, ir.Trace, ir.Block, ir.VType, ir.Dispatch, ir.Repeat, ir.Stable, ir.Walk,
          ir.Receive, ir.MsgQuery, ir.MsgData, ir.Enqueue, ir.Emit, ir.Discard, ir.Forward)
_MSG_STMTS = (ir.Enqueue, ir.Emit, ir.Discard, ir.Forward)
_REFUSED = {"Active": "in() (not lowered)"}


def _has_return(stmts: tuple[ir.Stmt, ...]) -> bool:
    return any(isinstance(n, ir.Return) for n in ir.nodes(stmts))


class ChartSource(ArrayCode, EventCode, MessageCode, ExprCode):
    """The generated code of one chart instance: ``lines`` are its tick, to be placed in the
    lane function where the chart block outputs (storage named by ``names``; temporaries and
    helper functions prefixed ``p``); ``funcs`` the module-level helper functions it calls
    (a function call that cannot be inlined in order, a reduction that cannot be hoisted)."""

    def __init__(self, model: ChartModel, prefix: str, names: Names | None = None):
        self.model = model
        self.prog = prog = lower(model)
        self.p = prefix
        self.lay = layout_of(model, prog)
        self.generic = generic_names(self.lay)
        self.nm = names or self.generic
        self.ts = float(model.sample_time)
        self.funcs: list[str] = []
        self.names: dict[object, str] = {}
        self.n = 0
        self.fdefs = {f.name: f for f in prog.functions}
        self._refuse()
        self.events_setup()
        self.buf = Buf()
        self.units = [Unit(True)]
        self.active: set[object] = set()
        self.nest = 0
        self.pure = True  # nothing read yet by the statement being generated
        self.cond = 0  # inside a conditional operator
        self.called = False  # a helper function was called by this statement
        started = self.lay.ints[STARTED]
        self.tick_head()
        msgs = self.msg_lines()
        for line in msgs.begin():
            self.buf.emit(line)
        self.buf.emit(f"if {self.nm.I}[{started}] == 0:")
        self._body(prog.first)
        self.buf.emit("else:")
        self.step_body(prog.step)
        for line in msgs.end():
            self.buf.emit(line)
        self.buf.emit(f"{self.nm.I}[0] += 1")
        self.lines = self.buf.lines

    # ------------------------------------------------------------------ checks
    def _refuse(self) -> None:
        trees: list[object] = [self.prog.first, self.prog.step, tuple(self.prog.subs.values()),
                               tuple(f.body for f in self.prog.functions)]
        for tree in trees:
            for node in ir.nodes(tree):
                name = type(node).__name__
                if name in _REFUSED:
                    raise self._unsupported(_REFUSED[name])
                if not isinstance(node, _KNOWN):
                    raise self._unsupported(f"the IR construct {name}")

    def _unsupported(self, what: str) -> JitUnsupported:
        return JitUnsupported(f"the compiled engine does not support {what} (chart "
                              f"'{self.model.name}'); use --engine batch")

    # ------------------------------------------------------------- helpers
    def tmp(self) -> str:
        self.n += 1
        return f"{self.p}t{self.n}"

    def fname(self, kind: str) -> str:
        self.n += 1
        return f"{self.p}_{kind}{self.n}"

    def source(self) -> str:
        return "\n\n".join(self.funcs)

    def emit(self, line: str) -> None:
        self.buf.emit(line)

    def _body(self, stmts: tuple[ir.Stmt, ...]) -> None:
        b = self.buf
        b.depth += 1
        before = len(b.lines)
        for x in stmts:
            self.stmt(x)
        if len(b.lines) == before:
            b.emit("pass")
        b.depth -= 1

    def _flat(self, stmts: tuple[ir.Stmt, ...]) -> None:
        for x in stmts:
            self.stmt(x)

    def unit(self, key: object, stmts: tuple[ir.Stmt, ...], call: str) -> None:
        """Run ``stmts`` (a block, sub or function body) here: inline, or, when nested too
        deep or recursive, a call of a helper function made by ``call``."""
        ret = _has_return(stmts)
        if key in self.active or self.nest + (2 if ret else 0) > MAX_NEST:
            self.emit(call)
            return
        self.active.add(key)
        u = Unit(True)
        self.units.append(u)
        if ret:
            u.flag = self.tmp()
            self.emit(f"{u.flag} = False")
            self.emit("while True:")
            self.buf.depth += 1
            self.nest += 1
            self._flat(stmts)
            self.emit("break")
            self.buf.depth -= 1
            self.nest -= 1
        else:
            self._flat(stmts)
        self.units.pop()
        self.active.discard(key)

    def block(self, key: object, stmts: tuple[ir.Stmt, ...]) -> None:
        """An action block or sub: inline, or a helper function's call when nested too deep."""
        deep = self.nest + 2 > MAX_NEST
        self.unit(key, stmts, f"{self.helper(key, stmts)}({self.nm.args})" if deep else "")

    def helper(self, key: object, stmts: tuple[ir.Stmt, ...], inputs: tuple[str, ...] = (),
               out: str | None = None) -> str:
        """A module-level function running ``stmts`` on the generic storage names; its
        parameters ``x0..`` are stored in the ``inputs`` keys first; it returns ``out``."""
        name = self.names.get(key)
        if name is not None:
            return name
        name = self.names[key] = self.fname("f")
        with self.apart():
            self.nm, self.buf, self.active, self.nest = self.generic, Buf(1), set(), 1
            params = [f"x{i}" for i in range(len(inputs))]
            for p, k in zip(params, inputs, strict=True):
                self.put(k, p)
            ret = self.load(out) if out is not None else "0"
            self.units = [Unit(False, ret)]
            self._flat(stmts)
            text = (f"@njit(**JIT)\ndef {name}({', '.join([self.generic.args, *params])}):\n"
                    + "\n".join(self.buf.lines or ["    pass"]) + f"\n    return {ret}\n")
        self.funcs.append(text)
        return name

    def fresh(self) -> None:
        """A new line: everything evaluated before is stored."""
        self.pure, self.cond, self.called = True, 0, False

    # ---------------------------------------------------------------- storage
    def load(self, key: str) -> str:
        if key not in self.lay.dbl and key not in self.lay.ints:
            raise self._unsupported("an array where a scalar is stored")
        return self.lay.read(key, self.nm)

    def store(self, key: str) -> str:
        return self.lay.ref(key, self.nm)

    def put(self, key: str, value: str) -> None:
        """Emit the store of ``value`` (already of the key's kind) in scalar ``key``."""
        self.emit(f"{self.store(key)} = {f'int({value})' if key in self.lay.bools else value}")

    def arr(self, key: str) -> str:
        return self.nm.A[self.lay.arrays[key]]

    def count(self, state: str) -> str:
        return f"{self.nm.I}[{self.lay.ints[f'{state}::__count']}]"

    # ------------------------------------------------------------- statements
    def stmt(self, x: ir.Stmt) -> None:
        self.fresh()
        if isinstance(x, ir.Assign):
            self.assign(x)
        elif isinstance(x, ir.If):
            self.emit(f"if {self.ex(x.test)}:")
            self._body(x.body)
            if x.orelse:
                self.emit("else:")
                self._body(x.orelse)
        elif isinstance(x, ir.For):
            self.for_loop(x)
        elif isinstance(x, ir.ExprStmt):
            v = self.ex(x.value)
            if v != "0" and not v.startswith(self.p + "t"):
                self.emit(v)
        elif isinstance(x, ir.Return):
            u = self.units[-1]
            if not u.inline:
                self.emit(f"return {u.ret}")
            elif u.loops == 0:
                self.emit("break")
            else:
                self.emit(f"{u.flag} = True")
                self.emit("break")
        elif isinstance(x, ir.Do | ir.Run):
            self.block(*self.unit_of(x))
        elif isinstance(x, ir.Exec):
            self._flat(x.body)
        elif isinstance(x, ir.Switch):
            v = self.tmp()
            self.emit(f"{v} = {self.nm.I}[{self.lay.ints[x.key]}]")
            for n, (k, body) in enumerate(x.cases):
                self.emit(f"{'if' if n == 0 else 'elif'} {v} == {int(k)}:")
                self._body(body)
        elif isinstance(x, ir.Select):
            self.select(x)
        elif isinstance(x, ir.Fired | ir.Trace):
            pass
        elif isinstance(x, _MSG_STMTS):
            self.msg_stmt(x)
        elif not self.event_stmt(x):
            raise self._unsupported(f"the statement {type(x).__name__}")

    def for_loop(self, x: ir.For) -> None:
        a, b, c, i = self.tmp(), self.tmp(), self.tmp(), self.tmp()
        self.emit(f"{a} = {self.ex(x.start)}")
        self.fresh()
        self.emit(f"{b} = {self.ex(x.stop)}")
        self.fresh()
        self.emit(f"{c} = check_step({self.ex(x.step)})")
        self._loop(f"for {i} in range({a}, {b}, {c}):", [f"{self.store(x.var)} = {i}", x.body])

    def select(self, x: ir.Select,
               place: Callable[[tuple[ir.Stmt, ...]], None] | None = None) -> None:
        """The arms tried in order until one is taken; ``place`` generates a taken arm's body
        under its test (default: in place; the broadcast helper may jump instead)."""
        body = place or self._body
        done = self.tmp()
        self.emit(f"{done} = False")
        for arm in x.arms:
            self.emit(f"if not {done}:")
            self.buf.depth += 1
            if arm.event is not None:  # the condition is evaluated where the event is present
                self.emit(f"if {self.event_test(arm.event)}:")
                self.buf.depth += 1
            self.fresh()
            test = "True" if arm.cond is None else self.ex(arm.cond)
            self.emit(f"if {test}:")
            self.buf.depth += 1
            self.emit(f"{done} = True")
            self.buf.depth -= 1
            body(arm.body)
            self.buf.depth -= 1 if arm.event is None else 2
        if x.orelse:
            self.emit(f"if not {done}:")
            body(x.orelse)

    def assign(self, x: ir.Assign) -> None:
        if x.key in self.lay.arrays:
            if x.index is None:
                self.fill(x)
                return
            a = self.arr(x.key)
            j = self.tmp()
            self.emit(f"{j} = check_index({self.ex(x.index)}, len({a}))")
            self.fresh()
            self.emit(f"{a}[{j}] = {_conv(self.ex(x.value), x.value.type.kind, x.cast)}")
            return
        if x.value.type.array or x.index is not None:
            raise self._unsupported("an array value stored in a scalar")
        self.put(x.key, _conv(self.ex(x.value), x.value.type.kind, x.cast))

    # ------------------------------------------------------------ expressions
    def ex(self, e: ir.Expr) -> str:
        if e.type.array:
            raise self._unsupported("an array value where a scalar is needed")
        m = _EXPRS.get(type(e))
        if m is None:
            raise self._unsupported(f"the expression {type(e).__name__}")
        return m(self, e)

    def cex(self, e: ir.Expr) -> str:
        """``e`` evaluated only sometimes (an operand of a conditional operator)."""
        self.cond += 1
        try:
            return self.ex(e)
        finally:
            self.cond -= 1


# the generator of each expression node (the IR's types, not names looked up at run time)
_EXPRS: dict[type, Callable[[ChartSource, Any], str]] = {
    ir.Const: ChartSource._Const, ir.Load: ChartSource._Load, ir.LoadIdx: ChartSource._LoadIdx,
    ir.Unary: ChartSource._Unary, ir.Bin: ChartSource._Bin, ir.Cmp: ChartSource._Cmp,
    ir.BoolOp: ChartSource._BoolOp, ir.IfExp: ChartSource._IfExp, ir.Call: ChartSource._Call,
    ir.Rand: ChartSource._Rand, ir.FCall: ChartSource._FCall,
    ir.Temporal: ChartSource._Temporal, ir.TCount: ChartSource._TCount,
    ir.Now: ChartSource._Now, ir.SampleTime: ChartSource._SampleTime,
    ir.Receive: ChartSource._Receive, ir.MsgQuery: ChartSource._MsgQuery,
    ir.MsgData: ChartSource._MsgData,
}
