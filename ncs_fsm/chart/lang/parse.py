"""Parse and check action text (a small subset of Python syntax) into the typed IR.

Only the constructs listed in docs/chart-format.md pass: assignment, arithmetic, comparison,
boolean logic, if/elif/else, ``for`` over a bounded ``range``, indexing, packet fields, calls to the
chart's own functions and to a fixed list of built-ins. Everything else (imports, attribute access
on anything but packet data, dunder names, ``while``, lambdas, comprehensions, ...) is rejected with
the line in the YAML file where it stands. Nothing here ever evaluates user text.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass, field

from ...errors import Diagnostic, did_you_mean
from ..model import PACKET_FIELDS, DataDecl
from . import builtins as bi
from .ir import (
    BOOL,
    DOUBLE,
    INT,
    Assign,
    Bin,
    Block,
    BoolOp,
    Call,
    Cmp,
    Const,
    Expr,
    ExprStmt,
    FCall,
    For,
    If,
    IfExp,
    Load,
    LoadIdx,
    Now,
    Rand,
    Return,
    Stmt,
    TCount,
    Temporal,
    Unary,
    VType,
)

_BINOPS = {
    ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.FloorDiv: "//",
    ast.Mod: "%", ast.Pow: "**", ast.BitAnd: "&", ast.BitOr: "|",
}
_CMPOPS = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!="}
_FORBIDDEN_STMT = {
    ast.While: "'while' loops are not allowed (use 'for i in range(n)' with a bounded n)",
    ast.Import: "import is not allowed in charts",
    ast.ImportFrom: "import is not allowed in charts",
    ast.FunctionDef: "define functions under 'functions:', not in action text",
    ast.AsyncFunctionDef: "define functions under 'functions:', not in action text",
    ast.ClassDef: "classes are not allowed in charts",
    ast.With: "'with' is not allowed in charts",
    ast.Try: "'try' is not allowed in charts",
    ast.Raise: "'raise' is not allowed in charts",
    ast.Global: "'global' is not allowed in charts",
    ast.Nonlocal: "'nonlocal' is not allowed in charts",
    ast.Delete: "'del' is not allowed in charts",
    ast.Assert: "'assert' is not allowed in charts",
    ast.Break: "'break' is not allowed in charts (loops always run their whole range)",
    ast.Continue: "'continue' is not allowed in charts",
}


@dataclass(frozen=True)
class FuncSig:
    name: str
    inputs: tuple[tuple[str, VType], ...]
    output: tuple[str, VType] | None


@dataclass
class ChartScope:
    """What names mean in one chart, plus the counters shared by all its actions."""

    file: str
    data: dict[str, DataDecl]
    funcs: dict[str, FuncSig]
    events: tuple[str, ...]
    diags: list[Diagnostic] = field(default_factory=list)
    next_site: int = 0
    next_temp: int = 0
    temps: dict[str, tuple[str, bool]] = field(default_factory=dict)
    sample_time: float = 0.0  # 0: unknown (no check of sec operands)


@dataclass
class _Ctx:
    scope: ChartScope
    place: str
    base_line: int
    func: str | None  # function whose body this is
    state: str | None  # state owning temporal logic
    locals: dict[str, VType] = field(default_factory=dict)
    readonly_ok: bool = False


class _Fail(Exception):
    """One error already recorded; stop checking this statement."""


def _vt(decl: DataDecl, key: str) -> VType:
    return VType(decl.kind_of(key), decl.is_array)  # type: ignore[arg-type]


class _Checker:
    def __init__(self, ctx: _Ctx):
        self.c = ctx

    # ---------------------------------------------------------------- utilities
    def err(self, node: ast.AST | None, msg: str) -> _Fail:
        line = self.c.base_line + (getattr(node, "lineno", 1) - 1 if node is not None else 0)
        self.c.scope.diags.append(Diagnostic(self.c.scope.file, line, self.c.place, msg))
        return _Fail()

    def line(self, node: ast.AST) -> int:
        return self.c.base_line + getattr(node, "lineno", 1) - 1

    def _name_choices(self) -> set[str]:
        names = set(self.c.scope.data) | set(self.c.locals) | set(self.c.scope.funcs)
        return names | set(bi.PURE) | set(bi.RANDOM) | set(bi.CONSTANTS) | {"t", "True", "False"}

    def _check_name(self, node: ast.AST, name: str) -> None:
        if name.startswith("__"):
            raise self.err(node, f"dunder names like '{name}' are not allowed in charts")

    def temp(self, t: VType) -> str:
        key = f"__tmp{self.c.scope.next_temp}"
        self.c.scope.next_temp += 1
        self.c.scope.temps[key] = (t.kind, t.array)
        return key

    # -------------------------------------------------------------- expressions
    def expr(self, node: ast.expr) -> Expr:
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool):
                return Const(v, BOOL)
            if isinstance(v, int):
                return Const(v, INT)
            if isinstance(v, float):
                return Const(v, DOUBLE)
            if isinstance(v, str):
                raise self.err(node, f"a string ('{v}') can only be compared with enum data")
            raise self.err(node, f"constant {v!r} is not allowed")
        if isinstance(node, ast.Name):
            return self.name(node)
        if isinstance(node, ast.Attribute):
            ref = self.packet_field(node)
            return ref
        if isinstance(node, ast.Subscript):
            return self.subscript(node)
        if isinstance(node, ast.UnaryOp):
            x = self.expr(node.operand)
            if isinstance(node.op, ast.Not):
                if x.type.array:
                    raise self.err(node, "'not' takes a scalar; use '~' for a bool array")
                return Unary("not", x, BOOL)
            if isinstance(node.op, ast.Invert):
                if x.type.kind != "bool":
                    raise self.err(node, "'~' is elementwise logical not, for bool values only")
                return Unary("inv", x, x.type)
            op = "neg" if isinstance(node.op, ast.USub) else "pos"
            if x.type.kind == "bool":
                raise self.err(node, "arithmetic on a bool; compare it or use int()")
            return Unary(op, x, x.type)  # type: ignore[arg-type]
        if isinstance(node, ast.BinOp):
            return self.binop(node)
        if isinstance(node, ast.BoolOp):
            items = tuple(self.expr(v) for v in node.values)
            if any(i.type.array for i in items):
                raise self.err(node, "'and'/'or' take scalars; use '&'/'|' for bool arrays")
            return BoolOp("and" if isinstance(node.op, ast.And) else "or", items, BOOL)
        if isinstance(node, ast.Compare):
            return self.compare(node)
        if isinstance(node, ast.IfExp):
            test = self.expr(node.test)
            if test.type.array:
                raise self.err(node, "the test of 'a if c else b' must be a scalar; use where()")
            a, b = self.expr(node.body), self.expr(node.orelse)
            if (a.type.kind == "bool") != (b.type.kind == "bool"):
                raise self.err(node, "both branches of 'a if c else b' must be bool or numeric")
            t = bi._num(a.type, b.type) if a.type.kind != "bool" else VType("bool", a.type.array)
            return IfExp(test, a, b, VType(t.kind, a.type.array or b.type.array))
        if isinstance(node, ast.Call):
            e = self.call(node)
            if isinstance(e, FCall) and e.type is None:
                raise self.err(node, f"function '{e.func}' has no output, so it has no value; "
                                     "call it on its own line or give it 'outputs:'")
            return e
        what = type(node).__name__
        hints = {
            "Lambda": "lambdas", "ListComp": "comprehensions", "GeneratorExp": "generators",
            "DictComp": "comprehensions", "SetComp": "comprehensions", "List": "list literals",
            "Tuple": "tuples", "Dict": "dict literals", "Set": "set literals",
            "JoinedStr": "f-strings", "NamedExpr": "':=' assignments", "Await": "await",
            "Yield": "yield", "YieldFrom": "yield", "Starred": "'*' unpacking", "Slice": "slices",
        }
        raise self.err(node, f"{hints.get(what, what)} are not allowed in charts")

    def name(self, node: ast.Name) -> Expr:
        n = node.id
        self._check_name(node, n)
        if n in self.c.locals:
            return Load(f"{self.c.func}::{n}", self.c.locals[n])
        d = self.c.scope.data.get(n)
        if d is not None:
            if d.dtype == "packet":
                raise self.err(node, f"'{n}' is a packet: use a field ({', '.join(PACKET_FIELDS)})")
            return Load(n, _vt(d, n))
        if n in ("True", "False"):
            return Const(n == "True", BOOL)
        if n in bi.CONSTANTS:
            v, t = bi.CONSTANTS[n]
            return Const(v, t)
        if n == "t":
            return Now(DOUBLE)
        if n in ("tick", "sec"):
            raise self.err(node, f"'{n}' is a unit for temporal logic, e.g. after(3, {n})")
        if n in self.c.scope.funcs or n in bi.PURE or n in bi.RANDOM:
            raise self.err(node, f"'{n}' is a function; call it as {n}(...)")
        raise self.err(node, f"undefined name '{n}'" + did_you_mean(n, self._name_choices()))

    def packet_decl(self, node: ast.expr) -> DataDecl:
        if not isinstance(node, ast.Name):
            raise self.err(node, "attribute access is only allowed on packet data "
                                 f"(fields {', '.join(PACKET_FIELDS)})")
        self._check_name(node, node.id)
        d = self.c.scope.data.get(node.id)
        if d is None or d.dtype != "packet":
            if d is None and node.id not in self.c.locals:
                raise self.err(node, f"undefined name '{node.id}'"
                               + did_you_mean(node.id, self._name_choices()))
            raise self.err(node, f"attribute access is only allowed on packet data; "
                                 f"'{node.id}' is not a packet")
        return d

    def field_key(self, node: ast.Attribute, d: DataDecl) -> str:
        if node.attr.startswith("__"):
            raise self.err(node, f"dunder names like '{node.attr}' are not allowed in charts")
        if node.attr not in PACKET_FIELDS:
            raise self.err(node, f"packet '{d.name}' has no field '{node.attr}'"
                           + did_you_mean(node.attr, list(PACKET_FIELDS)))
        return f"{d.name}.{node.attr}"

    def packet_field(self, node: ast.Attribute) -> Expr:
        base = node.value
        if isinstance(base, ast.Subscript):  # q[i].stamp
            d = self.packet_decl(base.value)
            if not d.is_array:
                raise self.err(base, f"'{d.name}' is not an array")
            key = self.field_key(node, d)
            return LoadIdx(key, self.index(base.slice), VType(d.kind_of(key)))  # type: ignore
        d = self.packet_decl(base)
        key = self.field_key(node, d)
        return Load(key, _vt(d, key))

    def index(self, node: ast.expr) -> Expr:
        if isinstance(node, ast.Slice):
            raise self.err(node, "slices are not allowed; index with one integer")
        i = self.expr(node)
        if i.type.kind not in ("int", "bool") or i.type.array:
            raise self.err(node, f"an index must be an int scalar, not {i.type}")
        return i

    def subscript(self, node: ast.Subscript) -> Expr:
        base = node.value
        if isinstance(base, ast.Attribute):  # q.stamp[i]
            d = self.packet_decl(base.value)
            key = self.field_key(base, d)
            if not d.is_array:
                raise self.err(node, f"'{d.name}' is not an array")
            return LoadIdx(key, self.index(node.slice), VType(d.kind_of(key)))  # type: ignore
        arr = self.expr(base) if not self._is_packet_name(base) else None
        if arr is None:
            raise self.err(node, "a packet element is a record: use a field, e.g. q[i].stamp")
        if not isinstance(arr, Load) or not arr.type.array:
            raise self.err(node, "only array data can be indexed")
        return LoadIdx(arr.key, self.index(node.slice), VType(arr.type.kind))

    def _is_packet_name(self, node: ast.expr) -> bool:
        if isinstance(node, ast.Name):
            d = self.c.scope.data.get(node.id)
            return d is not None and d.dtype == "packet" and node.id not in self.c.locals
        return False

    def binop(self, node: ast.BinOp) -> Expr:
        op = _BINOPS.get(type(node.op))
        if op is None:
            raise self.err(node, f"operator {type(node.op).__name__} is not allowed")
        a, b = self.expr(node.left), self.expr(node.right)
        arr = a.type.array or b.type.array
        if op in ("&", "|"):
            if a.type.kind != "bool" or b.type.kind != "bool":
                raise self.err(node, f"'{op}' is elementwise logic, for bool values only")
            return Bin(op, a, b, VType("bool", arr))
        if "bool" in (a.type.kind, b.type.kind):
            raise self.err(node, f"arithmetic '{op}' on a bool; use int() or a comparison")
        if op == "/" or op == "**":
            return Bin(op, a, b, VType("double", arr))
        return Bin(op, a, b, bi._num(a.type, b.type))

    def compare(self, node: ast.Compare) -> Expr:
        parts: list[Expr] = []
        left = node.left
        for opnode, right in zip(node.ops, node.comparators, strict=True):
            op = _CMPOPS.get(type(opnode))
            if op is None:
                raise self.err(node, f"comparison {type(opnode).__name__} is not allowed")
            a, b = self.enum_side(left, right), self.enum_side(right, left)
            if (a.type.kind == "bool") != (b.type.kind == "bool") and op not in ("==", "!="):
                raise self.err(node, "ordering comparison between bool and number")
            parts.append(Cmp(op, a, b, VType("bool", a.type.array or b.type.array)))
            left = right
        if len(parts) == 1:
            return parts[0]
        if any(p.type.array for p in parts):
            raise self.err(node, "chained comparisons take scalars")
        return BoolOp("and", tuple(parts), BOOL)

    def enum_side(self, node: ast.expr, other: ast.expr) -> Expr:
        """A string literal compared with enum data becomes the member's index."""
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            d = self.c.scope.data.get(other.id) if isinstance(other, ast.Name) else None
            if d is None or d.dtype != "enum":
                raise self.err(node, f"a string ('{node.value}') can only be compared with "
                                     "enum data")
            if node.value not in d.values:
                raise self.err(node, f"'{node.value}' is not a value of enum '{d.name}'"
                               + did_you_mean(node.value, list(d.values)))
            return Const(d.values.index(node.value), INT)
        return self.expr(node)

    def call(self, node: ast.Call) -> Expr:
        if not isinstance(node.func, ast.Name):
            if isinstance(node.func, ast.Attribute):
                raise self.err(node, "attribute access is only allowed on packet data; "
                                     "methods cannot be called")
            if isinstance(node.func, ast.Lambda):
                raise self.err(node.func, "lambdas are not allowed in charts")
            raise self.err(node, "only named functions can be called")
        name = node.func.id
        self._check_name(node.func, name)
        if node.keywords:
            raise self.err(node, f"{name}(): keyword arguments are not allowed")
        if any(isinstance(a, ast.Starred) for a in node.args):
            raise self.err(node, f"{name}(): '*' unpacking is not allowed")
        nargs = len(node.args)
        if name in bi.TEMPORAL or name == "temporalCount":
            return self.temporal(node, name)
        if name in self.c.scope.funcs:
            sig = self.c.scope.funcs[name]
            if nargs != len(sig.inputs):
                raise self.err(node, f"{name}() takes {len(sig.inputs)} argument(s), got {nargs}")
            args = []
            for a, (pname, ptype) in zip(node.args, sig.inputs, strict=True):
                e = self.expr(a)
                self.check_assignable(a, f"argument '{pname}' of {name}()", ptype, e.type)
                args.append(e)
            return FCall(name, tuple(args), sig.output[1] if sig.output else None)
        if name in bi.RANDOM:
            lo, hi = bi.RANDOM[name]
            if not lo <= nargs <= hi:
                raise self.err(node, f"{name}() takes {lo} argument(s), got {nargs}")
            args = tuple(self.expr(a) for a in node.args)
            for a, e in zip(node.args, args, strict=True):
                if e.type.array or e.type.kind == "bool":
                    raise self.err(a, f"{name}(): arguments must be numeric scalars")
            site = self.c.scope.next_site
            self.c.scope.next_site += 1
            return Rand(name, args, site, bi.random_type(name))
        if name in bi.PURE:
            lo, hi = bi.PURE[name]
            if not lo <= nargs <= hi:
                expected = str(lo) if lo == hi else f"{lo} to {hi}"
                raise self.err(node, f"{name}() takes {expected} argument(s), got {nargs}")
            args = tuple(self.expr(a) for a in node.args)
            t = bi.result_type(name, [a.type for a in args])
            if isinstance(t, str):
                raise self.err(node, t)
            return Call(name, args, t)
        if name == "range":
            raise self.err(node, "range() is only allowed in 'for i in range(...)'")
        raise self.err(node, f"unknown function '{name}'" + did_you_mean(
            name, set(self.c.scope.funcs) | set(bi.PURE) | set(bi.RANDOM) | set(bi.TEMPORAL)))

    def temporal(self, node: ast.Call, name: str) -> Expr:
        if self.c.state is None:
            where = "inside functions" if self.c.func else "here"
            raise self.err(node, f"temporal logic ({name}) is not allowed {where}; use it in "
                                 "state actions or transition conditions")
        want = 1 if name == "temporalCount" else 2
        if len(node.args) != want:
            form = "temporalCount(tick)" if want == 1 else f"{name}(n, tick)"
            raise self.err(node, f"{name}() takes {want} argument(s): {form}")
        unit_node = node.args[-1]
        if not (isinstance(unit_node, ast.Name) and unit_node.id in ("tick", "sec")):
            raise self.err(unit_node, f"{name}(): the unit must be 'tick' or 'sec'")
        unit = unit_node.id
        if name == "temporalCount":
            return TCount(unit, self.c.state, INT if unit == "tick" else DOUBLE)  # type: ignore
        n = self.expr(node.args[0])
        if n.type.array or n.type.kind == "bool":
            raise self.err(node.args[0], f"{name}(n, {unit}): n must be a number")
        if unit == "tick" and n.type.kind != "int":
            raise self.err(node.args[0], f"{name}(n, tick): n must be an int")
        ts = self.c.scope.sample_time
        if unit == "sec" and name in ("every", "at") and isinstance(n, Const) and ts > 0:
            x = float(n.value) / ts
            if abs(x - round(x)) > 1e-9 * max(1.0, abs(x)):
                raise self.err(node.args[0], f"{name}({n.value}, sec): {n.value} s is not a "
                                             f"whole number of chart steps ({ts} s)")
        return Temporal(name, n, unit, self.c.state, BOOL)  # type: ignore[arg-type]

    # --------------------------------------------------------------- statements
    def block(self, nodes: list[ast.stmt]) -> tuple[Stmt, ...]:
        out: list[Stmt] = []
        for n in nodes:
            try:
                out.extend(self.stmt(n))
            except _Fail:
                continue
        return tuple(out)

    def stmt(self, node: ast.stmt) -> list[Stmt]:
        if type(node) in _FORBIDDEN_STMT:
            raise self.err(node, _FORBIDDEN_STMT[type(node)])  # type: ignore[index]
        line = self.line(node)
        if isinstance(node, ast.Pass):
            return []
        if isinstance(node, ast.Expr):
            if not isinstance(node.value, ast.Call):
                raise self.err(node, "an expression on its own does nothing; assign it or "
                                     "call a function")
            return [ExprStmt(self.call(node.value), line)]
        if isinstance(node, ast.Assign):
            if len(node.targets) != 1 or isinstance(node.targets[0], ast.Tuple):
                raise self.err(node, "assign one target at a time")
            return self.assign(node.targets[0], node.value, line)
        if isinstance(node, ast.AugAssign):
            op = _BINOPS.get(type(node.op))
            if op is None:
                raise self.err(node, f"operator {type(node.op).__name__} is not allowed")
            load = ast.copy_location(_as_load(node.target), node)
            value = ast.copy_location(ast.BinOp(load, node.op, node.value), node)
            return self.assign(node.target, value, line)
        if isinstance(node, ast.AnnAssign):
            raise self.err(node, "annotations are not allowed; declare data under 'data:'")
        if isinstance(node, ast.If):
            test = self.expr(node.test)
            if test.type.array:
                raise self.err(node.test, "an 'if' test must be a scalar; use any()/all()")
            return [If(test, self.block(node.body), self.block(node.orelse), line)]
        if isinstance(node, ast.For):
            return [self.for_loop(node, line)]
        if isinstance(node, ast.Return):
            return self.ret(node, line)
        raise self.err(node, f"{type(node).__name__} statements are not allowed in charts")

    def ret(self, node: ast.Return, line: int) -> list[Stmt]:
        if self.c.func is None:
            raise self.err(node, "'return' is only allowed inside functions")
        sig = self.c.scope.funcs[self.c.func]
        if node.value is None:
            return [Return(line)]
        if sig.output is None:
            raise self.err(node, f"function '{sig.name}' has no output to return")
        target = ast.copy_location(ast.Name(sig.output[0], ast.Store()), node)
        return [*self.assign(target, node.value, line), Return(line)]

    def for_loop(self, node: ast.For, line: int) -> Stmt:
        if node.orelse:
            raise self.err(node, "'for ... else' is not allowed")
        it = node.iter
        if not (isinstance(it, ast.Call) and isinstance(it.func, ast.Name)
                and it.func.id == "range" and 1 <= len(it.args) <= 3 and not it.keywords):
            raise self.err(node, "loops must be 'for i in range(...)' with int bounds")
        if not isinstance(node.target, ast.Name):
            raise self.err(node, "the loop variable must be a plain name")
        args = [self.expr(a) for a in it.args]
        for a, e in zip(it.args, args, strict=True):
            if e.type != INT or not _static(e, self.c.scope.data):
                raise self.err(a, "range() bounds must be int constants or parameters")
        if len(args) == 1:
            args = [Const(0, INT), args[0], Const(1, INT)]
        elif len(args) == 2:
            args.append(Const(1, INT))
        if isinstance(args[2], Const) and args[2].value == 0:
            raise self.err(it, "range() step must not be zero")
        var = node.target.id
        self._check_name(node.target, var)
        if self.c.func is None:
            raise self.err(node, "'for' loops are only allowed in function bodies; move the "
                                 "loop into a function under 'functions:'")
        if var in self.c.scope.data:
            raise self.err(node.target, f"the loop variable '{var}' clashes with chart data")
        key = self.local_key(node.target, var, INT)
        return For(key, args[0], args[1], args[2], self.block(node.body), line)

    def local_key(self, node: ast.AST, name: str, t: VType) -> str:
        if self.c.func is None:
            raise self.err(node, f"undefined name '{name}': declare it under 'data:'"
                           + did_you_mean(name, set(self.c.scope.data)))
        old = self.c.locals.get(name)
        if old is None:
            self.c.locals[name] = t
        elif old != t and not (old.kind == "double" and t.kind != "bool" and old.array == t.array):
            raise self.err(node, f"local '{name}' was {old}, now assigned {t}")
        return f"{self.c.func}::{name}"

    def check_assignable(self, node: ast.AST, what: str, target: VType, value: VType) -> None:
        if value.array and not target.array:
            raise self.err(node, f"cannot assign an array to scalar {what}")
        if target.kind == "int" and value.kind == "double":
            raise self.err(node, f"cannot assign a double to int {what}; use floor(), ceil(), "
                                 "round() or int()")
        if target.kind == "bool" and value.kind != "bool":
            raise self.err(node, f"cannot assign a {value.kind} to bool {what}; compare it, "
                                 "e.g. x != 0")
        if target.kind != "bool" and value.kind == "bool":
            raise self.err(node, f"cannot assign a bool to {target.kind} {what}; use int()")

    def writable(self, node: ast.AST, d: DataDecl) -> None:
        if d.scope in ("input", "parameter") and not self.c.readonly_ok:
            raise self.err(node, f"cannot write to {d.scope} '{d.name}' (it is read-only)")

    def assign(self, target: ast.expr, value_node: ast.expr, line: int) -> list[Stmt]:
        # whole-packet copies: p = q[i], q[i] = inp, q[i] = q[j]
        tgt_pkt = self.packet_ref(target)
        if tgt_pkt is not None:
            src = self.packet_ref(value_node)
            if src is None:
                raise self.err(value_node, "a packet can only be assigned another packet "
                                           "(or assign its fields one by one)")
            return self.copy_packet(target, tgt_pkt, src, line)
        if self.packet_ref(value_node) is not None:
            raise self.err(value_node, "a packet can only be assigned to a packet")
        value = self.expr(value_node)
        key, index, ttype = self.lvalue(target, value.type)
        self.check_assignable(target, f"'{_target_text(target)}'", ttype, value.type)
        return [Assign(key, index, value, line, ttype.kind)]

    def lvalue(self, target: ast.expr, vtype: VType) -> tuple[str, Expr | None, VType]:
        if isinstance(target, ast.Name):
            n = target.id
            self._check_name(target, n)
            d = self.c.scope.data.get(n)
            if d is not None and n not in self.c.locals:
                self.writable(target, d)
                return n, None, _vt(d, n)
            if n in bi.RESERVED:
                raise self.err(target, f"'{n}' is a reserved name")
            key = self.local_key(target, n, VType(vtype.kind, vtype.array))
            return key, None, self.c.locals[n]
        if isinstance(target, ast.Attribute):
            if isinstance(target.value, ast.Subscript):  # q[i].valid = ...
                d = self.packet_decl(target.value.value)
                self.writable(target, d)
                key = self.field_key(target, d)
                idx = self.pure_index(target.value.slice)
                return key, idx, VType(d.kind_of(key))  # type: ignore[arg-type]
            d = self.packet_decl(target.value)
            self.writable(target, d)
            key = self.field_key(target, d)
            return key, None, _vt(d, key)
        if isinstance(target, ast.Subscript):
            base = target.value
            if isinstance(base, ast.Attribute):  # q.valid[i] = ...
                d = self.packet_decl(base.value)
                self.writable(target, d)
                key = self.field_key(base, d)
            elif isinstance(base, ast.Name):
                d0 = self.c.scope.data.get(base.id)
                if d0 is None:
                    raise self.err(base, f"undefined name '{base.id}'"
                                   + did_you_mean(base.id, self._name_choices()))
                self.writable(target, d0)
                d, key = d0, base.id
            else:
                raise self.err(target, "cannot assign to this expression")
            if not d.is_array:
                raise self.err(target, f"'{d.name}' is not an array")
            return key, self.pure_index(target.slice), VType(d.kind_of(key))  # type: ignore
        raise self.err(target, f"cannot assign to {type(target).__name__}")

    def pure_index(self, node: ast.expr) -> Expr:
        idx = self.index(node)
        return idx

    def packet_ref(self, node: ast.expr) -> tuple[DataDecl, ast.expr | None] | None:
        if self._is_packet_name(node):
            assert isinstance(node, ast.Name)
            return self.c.scope.data[node.id], None
        if isinstance(node, ast.Subscript) and self._is_packet_name(node.value):
            assert isinstance(node.value, ast.Name)
            d = self.c.scope.data[node.value.id]
            if not d.is_array:
                raise self.err(node, f"'{d.name}' is not an array")
            return d, node.slice
        return None

    def copy_packet(self, node: ast.expr, dst: tuple[DataDecl, ast.expr | None],
                    src: tuple[DataDecl, ast.expr | None], line: int) -> list[Stmt]:
        ddecl, didx_node = dst
        sdecl, sidx_node = src
        self.writable(node, ddecl)
        if didx_node is None and ddecl.is_array:
            raise self.err(node, f"cannot assign one packet to the whole array '{ddecl.name}'")
        if sidx_node is None and sdecl.is_array:
            raise self.err(node, f"'{sdecl.name}' is an array; index it, e.g. {sdecl.name}[i]")
        stmts: list[Stmt] = []
        didx = self._stable(didx_node, stmts, line)
        sidx = self._stable(sidx_node, stmts, line)
        # When source and destination are the same array, a copy field by field is still exact.
        for f, kind in PACKET_FIELDS.items():
            t = VType(kind)  # type: ignore[arg-type]
            skey = f"{sdecl.name}.{f}"
            val: Expr = LoadIdx(skey, sidx, t) if sidx is not None else Load(skey, t)
            stmts.append(Assign(f"{ddecl.name}.{f}", didx, val, line, t.kind))
        return stmts

    def _stable(self, node: ast.expr | None, stmts: list[Stmt], line: int) -> Expr | None:
        """Evaluate an index once (into a temporary) unless it is a plain load or constant."""
        if node is None:
            return None
        idx = self.index(node)
        if isinstance(idx, Const | Load):
            return idx
        key = self.temp(INT)
        stmts.append(Assign(key, None, idx, line, "int"))
        return Load(key, INT)


def _static(e: Expr, data: dict[str, DataDecl]) -> bool:
    """True for expressions of constants and parameters only (the same in every lane)."""
    if isinstance(e, Const):
        return True
    if isinstance(e, Load):
        d = data.get(e.key)
        return d is not None and d.scope == "parameter"
    if isinstance(e, Bin):
        return _static(e.a, data) and _static(e.b, data)
    if isinstance(e, Unary):
        return _static(e.x, data)
    return False


def _as_load(node: ast.expr) -> ast.expr:
    """The same target expression in load context (for augmented assignment)."""
    clone = ast.parse(ast.unparse(node), mode="eval").body
    return ast.fix_missing_locations(clone)


def _target_text(node: ast.expr) -> str:
    return ast.unparse(node)


def _parse(text: str, mode: str, ctx: _Ctx) -> ast.AST | None:
    try:
        return ast.parse(text, mode=mode)
    except SyntaxError as exc:
        line = ctx.base_line + (exc.lineno or 1) - 1
        msg = exc.msg if exc.msg else "invalid syntax"
        ctx.scope.diags.append(Diagnostic(ctx.scope.file, line, ctx.place, f"syntax error: {msg}"))
        return None


def parse_block(scope: ChartScope, text: str, *, place: str, line: int, label: str,
                func: str | None = None, state: str | None = None,
                local_types: dict[str, VType] | None = None) -> Block:
    """Parse statements (a state action, a transition action or a function body)."""
    ctx = _Ctx(scope, place, line, func, state, dict(local_types or {}))
    tree = _parse(text, "exec", ctx)
    stmts: tuple[Stmt, ...] = ()
    if isinstance(tree, ast.Module):
        stmts = _Checker(ctx).block(tree.body)
    if local_types is not None:
        local_types.update(ctx.locals)
    return Block(stmts, text, line, label)


def parse_condition(scope: ChartScope, text: str, *, place: str, line: int,
                    state: str | None) -> Expr | None:
    """Parse a condition (one scalar expression, bool or numeric)."""
    ctx = _Ctx(scope, place, line, None, state)
    tree = _parse(text.strip(), "eval", ctx)
    if not isinstance(tree, ast.Expression):
        return None
    chk = _Checker(ctx)
    try:
        e = chk.expr(tree.body)
    except _Fail:
        return None
    if e.type.array:
        chk.err(tree.body, "a condition must be a scalar; use any() or all()")
        return None
    return e


def parse_temporal_when(scope: ChartScope, text: str, *, place: str, line: int,
                        state: str) -> Expr | None:
    """Parse the ``when`` of an ``on`` action: one temporal operator call."""
    e = parse_condition(scope, text, place=place, line=line, state=state)
    if e is not None and not isinstance(e, Temporal):
        scope.diags.append(Diagnostic(scope.file, line, place,
                                      "'when' must be one of every/after/at/before(n, tick|sec)"))
        return None
    return e
