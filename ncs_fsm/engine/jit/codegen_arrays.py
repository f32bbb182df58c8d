"""Array expressions of the chart language as loops over one lane's arrays (a part of
:class:`~.codegen.ChartSource`): reductions (``first``, ``count``, ``argmax``, ``min`` ...) and
whole-array assignments, evaluated elementwise with their scalar parts computed once before the
loop, as numpy evaluates them. A loop is written in place when that keeps the order of
evaluation; otherwise it is a helper function called where the expression stands.
"""

from __future__ import annotations

from ...chart.lang import ir
from .codegen_part import CodePart
from .names import DBL_OPS, INT_OPS, MATH, TO_INT, conv, lit, simple

__all__ = ["ArrayCode"]


class ArrayCode(CodePart):
    """The array part of the generator; the chart generator provides the rest."""

    _RED_OUT = {"first": "int", "count": "int", "any": "bool", "all": "bool", "argmax": "int",
                "argmin": "int"}

    def _red_body(self, name: str, src: str, x: str, j: str, r: str,
                  n: str = "n") -> list[str]:
        if name == "first":
            return [f"{r} = -1", f"for {j} in range({n}):", f"    if {x}:", f"        {r} = {j}",
                    "        break"]
        if name == "count":
            return [f"{r} = 0", f"for {j} in range({n}):", f"    if {x}:", f"        {r} += 1"]
        if name in ("any", "all"):
            hit, test = ("True", x) if name == "any" else ("False", f"not {x}")
            return [f"{r} = {'False' if name == 'any' else 'True'}", f"for {j} in range({n}):",
                    f"    if {test}:", f"        {r} = {hit}", "        break"]
        if name in ("argmax", "argmin", "min", "max"):
            better = ">" if name in ("argmax", "max") else "<"
            conv = "float" if src == "double" else "int"
            b, v = r + "b", r + "v"
            body = [f"if {n} == 0:", "    raise LaneFault('empty array')", f"{j} = 0",
                    f"{b} = {conv}({x})", f"{r} = 0", f"if {b} == {b}:",
                    f"    for {j} in range(1, {n}):", f"        {v} = {conv}({x})",
                    f"        if {v} != {v}:", f"            {r} = {j}", f"            {b} = {v}",
                    "            break", f"        if {v} {better} {b}:", f"            {b} = {v}",
                    f"            {r} = {j}"]
            if name in ("min", "max"):
                body.append(f"{r} = {b}")
            return body
        if name == "sum" and src in ("int", "bool"):
            return [f"{r} = 0", f"for {j} in range({n}):", f"    {r} = iadd({r}, int({x}))"]
        if name == "sum":  # numpy's pairwise summation, over the elements written out first
            return [f"{r}e = np.empty({n})", f"for {j} in range({n}):", f"    {r}e[{j}] = {x}",
                    f"{r} = pairwise_sum({r}e)"]
        raise self._unsupported(f"{name}() of a {src} array")

    def reduce(self, e: ir.Call) -> str:
        """A reduction of an elementwise array expression: a loop here (its scalar parts
        evaluated first), or in a helper function when that would change the order."""
        name, k = e.name, e.type.kind
        if name == "where" or len(e.args) != 1:
            raise self._unsupported(f"{name}() of arrays as a scalar")
        arg = e.args[0]
        if name == "size":
            arrs = [self.arr(x.key) for x in ir.nodes(arg)
                    if isinstance(x, ir.Load) and x.type.array]
            return f"len({arrs[0]})" if arrs else "1"
        src = arg.type.kind
        out = self._RED_OUT.get(name, src)
        if name == "sum":
            out = "double" if src == "double" else "int"
        if simple(arg) and not self.called:
            j, r = self.tmp(), self.tmp()
            el = _Elementwise(self, j, inline=True)
            x = el.at(arg)
            n = self._loop_head(el)
            for line in self._red_body(name, src, x, j, r, n):
                self.emit(line)
            self.pure = False
            return conv(r, out, k)
        fn = self.fname("r")
        el = _Elementwise(self, "j", inline=False)
        x = el.at(arg)
        self._elementwise_func(fn, el, self._red_body(name, src, x, "j", "r"),
                               conv("r", out, k))
        call = [self.nm.args, *(self.ex(h) for h in el.hoisted)]
        self.pure, self.called = False, True
        return f"{fn}({', '.join(call)})"

    def _loop_head(self, el: _Elementwise) -> str:
        arrs = list(dict.fromkeys(el.arr_names))
        n = self.tmp()
        self.emit(f"{n} = len({arrs[0]})" if arrs else f"{n} = 1")
        for a in arrs[1:]:
            self.emit(f"if len({a}) != {n}:")
            self.emit("    raise LaneFault('array sizes differ')")
        return n

    def fill(self, x: ir.Assign) -> None:
        if simple(x.value):
            target = self.arr(x.key)
            j = self.tmp()
            el = _Elementwise(self, j, inline=True)
            el.arr_names.append(target)
            v = conv(el.at(x.value), x.value.type.kind, x.cast)
            n = self._loop_head(el)
            self.emit(f"for {j} in range({n}):")
            self.emit(f"    {target}[{j}] = {v}")
            return
        el = _Elementwise(self, "j", inline=False)
        gt = self.generic.A[self.lay.arrays[x.key]]
        el.arr_names.append(gt)
        v = conv(el.at(x.value), x.value.type.kind, x.cast)
        fn = self.fname("w")
        self._elementwise_func(fn, el, ["for j in range(n):", f"    {gt}[j] = {v}"], "0")
        call = [self.nm.args, *(self.ex(h) for h in el.hoisted)]
        self.emit(f"{fn}({', '.join(call)})")

    def _elementwise_func(self, fn: str, el: _Elementwise, body: list[str], ret: str) -> None:
        params = ", ".join([self.generic.args, *(f"h{i}" for i in range(len(el.hoisted)))])
        lines = [f"@njit(**JIT)\ndef {fn}({params}):"]
        arrs = list(dict.fromkeys(el.arr_names))
        lines.append(f"    n = len({arrs[0]})" if arrs else "    n = 1")
        for a in arrs[1:]:
            lines += [f"    if len({a}) != n:", "        raise LaneFault('array sizes differ')"]
        lines += ["    " + x for x in body]
        lines.append(f"    return {ret}")
        self.funcs.append("\n".join(lines) + "\n")


class _Elementwise:
    """Element ``j`` of an array expression. Its scalar parts are evaluated once, before the
    loop, as numpy would: into temporaries here (``inline``), or as parameters ``h0, h1...``
    of a helper function (``hoisted``: the caller evaluates them), which names the arrays
    by the generic storage names."""

    def __init__(self, gen: ArrayCode, j: str, inline: bool):
        self.gen, self.j, self.inline = gen, j, inline
        self.hoisted: list[ir.Expr] = []
        self.arr_names: list[str] = []

    def arr(self, key: str) -> str:
        g = self.gen
        return g.arr(key) if self.inline else g.generic.A[g.lay.arrays[key]]

    def scalar(self, e: ir.Expr) -> str:
        if self.inline:
            t = self.gen.tmp()
            self.gen.emit(f"{t} = {self.gen.ex(e)}")
            return t
        self.hoisted.append(e)
        return f"h{len(self.hoisted) - 1}"

    def at(self, e: ir.Expr) -> str:
        if not e.type.array:
            if isinstance(e, ir.Const):
                return lit(e.value, e.type.kind)
            return self.scalar(e)
        g = self.gen
        if isinstance(e, ir.Load):
            a = self.arr(e.key)
            self.arr_names.append(a)
            return f"{a}[{self.j}]"
        if isinstance(e, ir.Unary):
            x = self.at(e.x)
            if e.op == "neg":
                return f"ineg({x})" if e.type.kind == "int" else f"(-{x})"
            return x if e.op == "pos" else f"(not {x})"
        if isinstance(e, ir.Bin):
            sa, sb = self.at(e.a), self.at(e.b)
            if e.op in ("&", "|"):
                return f"(bool({sa}) {e.op} bool({sb}))"
            if e.type.kind == "int" and e.op in INT_OPS:
                return f"{INT_OPS[e.op]}({sa}, {sb})"
            sa, sb = conv(sa, e.a.type.kind, "double"), conv(sb, e.b.type.kind, "double")
            if e.op in ("+", "-", "*"):
                return f"({sa} {e.op} {sb})"
            if e.op in ("/", "**"):
                return f"{DBL_OPS[e.op]}({sa}, {sb})"
            if e.op in ("//", "%"):  # numpy's, elementwise: no error at 0 (nan, inf)
                return f"{'np_floordiv' if e.op == '//' else 'np_remainder'}({sa}, {sb})"
            raise g._unsupported(f"the operator {e.op!r} on double arrays")
        if isinstance(e, ir.Cmp):
            sa, sb = self.at(e.a), self.at(e.b)
            if {e.a.type.kind, e.b.type.kind} == {"int", "double"}:
                sa, sb = conv(sa, e.a.type.kind, "double"), conv(sb, e.b.type.kind, "double")
            return f"({sa} {e.op} {sb})"
        if isinstance(e, ir.Call):
            k = e.type.kind
            if e.name == "where":
                c = self.at(e.args[0])
                x = conv(self.at(e.args[1]), e.args[1].type.kind, k)
                y = conv(self.at(e.args[2]), e.args[2].type.kind, k)
                return f"({x} if {c} else {y})"
            if e.name in ("min", "max") and len(e.args) == 2:
                sa, sb = self.at(e.args[0]), self.at(e.args[1])
                if k == "double":
                    sa = conv(sa, e.args[0].type.kind, "double")
                    sb = conv(sb, e.args[1].type.kind, "double")
                    return f"{'fmin' if e.name == 'min' else 'fmax'}({sa}, {sb})"
                return f"{'imin' if e.name == 'min' else 'imax'}({sa}, {sb})"
            if len(e.args) == 1:
                a1 = e.args[0]
                x = self.at(a1)
                if e.name == "abs":
                    if a1.type.kind == "double":
                        return f"abs({x})"
                    return f"iabs({x})" if a1.type.kind == "int" else f"int({x})"
                if e.name in TO_INT:
                    return f"{TO_INT[e.name]}({x})" if a1.type.kind == "double" else f"int({x})"
                if e.name == "float":
                    return f"float({x})"
                if e.name in MATH:
                    return f"{MATH[e.name]}(float({x}))"
        raise g._unsupported(f"the array expression {type(e).__name__}")


