"""Scalar expressions in generated code (a part of :class:`~.codegen.ChartSource`): constants
through :func:`~.names.lit`, storage reads, operators as the helpers of :mod:`.runtime` (64-bit
integer checks, the interpreted engine's division and power), built-ins, random draws, function
calls (inline where nothing was read before them, else a helper function), temporal logic.
Every name in the output is the generator's; operators are the IR's own fixed set."""

from __future__ import annotations

import math

from ...chart.lang import ir
from .codegen_part import CodePart
from .names import DBL_OPS as _DBL_OPS
from .names import INT_OPS as _INT_OPS
from .names import MATH as _MATH
from .names import MAX_NEST
from .names import TO_INT as _TO_INT
from .names import conv as _conv
from .names import lit as _lit

__all__ = ["ExprCode"]

_CMP_OPS = frozenset({"<", "<=", ">", ">=", "==", "!="})


class ExprCode(CodePart):
    """The expression part of the generator; the chart generator provides the rest."""

    def _Const(self, e: ir.Const) -> str:
        return _lit(e.value, e.type.kind)

    def _Load(self, e: ir.Load) -> str:
        self.pure = False
        return self.load(e.key)

    def _LoadIdx(self, e: ir.LoadIdx) -> str:
        a = self.arr(e.key)
        j = self.ex(e.index)
        self.pure = False
        return f"{a}[check_index({j}, len({a}))]"

    def _Unary(self, e: ir.Unary) -> str:
        x = self.ex(e.x)
        if e.op == "neg":
            return f"ineg({x})" if e.type.kind == "int" else f"(-{x})"
        if e.op == "pos":
            return x
        return f"(not {x})"

    def _pair(self, a: ir.Expr, b: ir.Expr) -> tuple[str, str]:
        sa, sb = self.ex(a), self.ex(b)
        if {a.type.kind, b.type.kind} == {"int", "double"}:
            sa, sb = _conv(sa, a.type.kind, "double"), _conv(sb, b.type.kind, "double")
        return sa, sb

    def _Bin(self, e: ir.Bin) -> str:
        if e.op in ("&", "|"):
            sa, sb = self.cex(e.a), self.cex(e.b)
            return f"(bool({sa}) {'and' if e.op == '&' else 'or'} bool({sb}))"
        if e.type.kind == "int" and e.op in _INT_OPS:
            sa = self.ex(e.a)
            return f"{_INT_OPS[e.op]}({sa}, {self.ex(e.b)})"
        sa = _conv(self.ex(e.a), e.a.type.kind, "double")
        sb = _conv(self.ex(e.b), e.b.type.kind, "double")
        if e.op in _DBL_OPS:
            return f"{_DBL_OPS[e.op]}({sa}, {sb})"
        if e.op in ("+", "-", "*"):
            return f"({sa} {e.op} {sb})"
        raise self._unsupported(f"the operator {e.op!r} of kind {e.type.kind}")

    def _Cmp(self, e: ir.Cmp) -> str:
        if e.op not in _CMP_OPS:  # the source holds only operators written here
            raise self._unsupported(f"the comparison {e.op!r}")
        sa, sb = self._pair(e.a, e.b)
        return f"({sa} {e.op} {sb})"

    def _BoolOp(self, e: ir.BoolOp) -> str:
        word = f" {e.op} "
        return "(" + word.join(f"bool({self.cex(x)})" for x in e.items) + ")"

    def _IfExp(self, e: ir.IfExp) -> str:
        k = e.type.kind
        t = self.cex(e.test)
        a = _conv(self.cex(e.a), e.a.type.kind, k)
        b = _conv(self.cex(e.b), e.b.type.kind, k)
        return f"({a} if {t} else {b})"

    def _Call(self, e: ir.Call) -> str:
        if any(a.type.array for a in e.args):
            return self.reduce(e)
        k, name = e.type.kind, e.name
        if name in ("min", "max"):
            sa, sb = self._pair(e.args[0], e.args[1])
            if k == "double":
                return f"{'fmin' if name == 'min' else 'fmax'}({sa}, {sb})"
            return _conv(f"{'imin' if name == 'min' else 'imax'}({sa}, {sb})", "int", k)
        if name == "where":
            c = self.cex(e.args[0])
            x = _conv(self.cex(e.args[1]), e.args[1].type.kind, k)
            y = _conv(self.cex(e.args[2]), e.args[2].type.kind, k)
            return f"({x} if {c} else {y})"
        a = e.args[0]
        sa = self.ex(a)
        if name == "abs":
            if a.type.kind == "double":
                return f"abs({sa})"
            return f"iabs({sa})" if a.type.kind == "int" else f"int({sa})"
        if name in _TO_INT:
            return f"{_TO_INT[name]}({sa})" if a.type.kind == "double" else f"int({sa})"
        if name == "float":
            return f"float({sa})"
        if name in _MATH:
            return f"{_MATH[name]}(float({sa}))"
        raise self._unsupported(f"the built-in {name}() on a scalar")

    def _Rand(self, e: ir.Rand) -> str:
        xs = [self.ex(a) for a in e.args]
        self.pure = False
        head = f"{self.nm.I}, {self.lay.occ_at}, {self.nm.key}, {int(e.site)}"
        if e.kind == "rand":
            return f"draw({head}, 0)"
        if e.kind == "uniform":
            return f"r_uniform({head}, float({xs[0]}), float({xs[1]}))"
        if e.kind == "exponential":
            return f"r_exponential({head}, float({xs[0]}))"
        if e.kind == "randint":
            lo, hi = (_conv(x, a.type.kind, "int") for x, a in zip(xs, e.args, strict=True))
            return f"r_randint({head}, {lo}, {hi})"
        if e.kind == "normal":
            return f"r_normal({head}, float({xs[0]}), float({xs[1]}))"
        raise self._unsupported(f"the random built-in {e.kind}()")

    def _FCall(self, e: ir.FCall) -> str:
        fd = self.fdefs[e.func]
        inputs = tuple(f"{e.func}::{a}" for a in fd.inputs)
        out = f"{e.func}::{fd.outputs[0]}" if fd.outputs else None
        key = ("fn", e.func)
        if self.pure and self.cond == 0 and key not in self.active and self.nest + 2 <= MAX_NEST:
            for arg, kind, k in zip(e.args, e.casts, inputs, strict=True):
                self.fresh()
                self.put(k, _conv(self.ex(arg), arg.type.kind, kind))
            self.unit(key, fd.body.stmts, "")
            self.fresh()
            if out is None:
                return "0"
            t = self.tmp()
            self.emit(f"{t} = {self.load(out)}")
            return t
        if key in self.active:
            raise self._unsupported("a recursive function call")
        name = self.helper(key, fd.body.stmts, inputs, out)
        xs = [_conv(self.ex(a), a.type.kind, k) for a, k in zip(e.args, e.casts, strict=True)]
        self.pure, self.called = False, True
        return f"{name}({', '.join([self.nm.args, *xs])})"

    def _ticks(self, n: ir.Expr, unit: str, exact: bool) -> str:
        if isinstance(n, ir.Const):
            if unit == "tick":
                return repr(int(n.value))
            x = float(n.value) / self.ts
            r = round(x)
            if abs(x - r) <= 1e-9 * max(1.0, abs(x)):
                return repr(int(r))
            return "fault_int()" if exact else repr(math.ceil(x))
        v = self.ex(n)
        if unit == "tick":
            return _conv(v, n.type.kind, "int")
        return f"sec_ticks(float({v}), {self.ts!r}, {exact})"

    def _Temporal(self, e: ir.Temporal) -> str:
        n = self._ticks(e.n, e.unit, e.op in ("every", "at"))
        self.pure = False
        c = self.count(e.state)
        if e.op == "after":
            return f"({c} >= {n})"
        if e.op == "before":
            return f"({c} < {n})"
        if e.op == "at":
            return f"({c} == {n})"
        return f"every({c}, {n})"

    def _TCount(self, e: ir.TCount) -> str:
        self.pure = False
        c = self.count(e.state)
        return c if e.unit == "tick" else f"({c} * {self.ts!r})"

    def _Now(self, e: ir.Now) -> str:
        self.pure = False
        return f"({self.nm.I}[0] * {self.ts!r} + {self.nm.D}[0])"

    def _SampleTime(self, e: ir.SampleTime) -> str:
        return repr(self.ts)
