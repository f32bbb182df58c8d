"""Random small flat charts as YAML text, for the engine property tests (test helper).

:func:`charts` is a hypothesis strategy. Every chart it draws has the same data (inputs, outputs,
locals and parameters of the three element kinds, two small arrays, an enum) and a random
structure: 1 to 4 states with entry, during, exit and temporal ``on`` actions, ordered
transitions with events, conditions, condition actions and actions, a default action, and up to
two functions (one with arguments, a result and a ``for`` loop, one without). Actions are typed
statements (assignments, augmented assignments, element and whole-array stores, ``if``/``else``,
calls) over expressions built from the action language's operators and built-ins, random draws
and temporal logic, with nothing but literals the loader would reject.

The charts are valid by construction (a load error is a bug of the generator, not a skip). They
may fail at run time (``floor`` of ``nan``, ...): the engines must then fail alike. Two things are
kept out on purpose: integers leaving 64 bits (every int store is reduced modulo 1009 or
clipped, and doubles are clipped before they become ints), defined elsewhere. Run-time errors
are rare but possible: an int divided by the input ``m`` (which may be 0), an index of ``m`` (which
may be negative), ``floor`` of a ``nan``.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from hypothesis import strategies as st

Draw = Callable[[st.SearchStrategy[Any]], Any]

DATA = """\
data:
  x:  {scope: input, type: double}
  m:  {scope: input, type: int}
  c:  {scope: input, type: bool}
  gd: {scope: parameter, type: double, initial: 0.5}
  gi: {scope: parameter, type: int, initial: 2}
  gb: {scope: parameter, type: bool, initial: false}
  mode: {scope: parameter, type: enum, values: [lo, hi], initial: lo}
  yd: {scope: output, type: double, initial: %s}
  yi: {scope: output, type: int, initial: %d}
  yb: {scope: output, type: bool, initial: %s}
  ai: {scope: output, type: int, size: 3}
  ld: {scope: local, type: double, initial: -0.0}
  li: {scope: local, type: int, initial: 1}
  lb: {scope: local, type: bool}
  ad: {scope: local, type: double, size: 3, initial: 0.25}
  fl: {scope: local, type: bool, size: 3}
  eo: {scope: output, type: enum, values: [a, b, c], initial: b}
  p:  {scope: input, type: packet}
  q:  {scope: output, type: packet}
  pa: {scope: local, type: packet, size: 2}
"""

DOUBLES = ("x", "gd", "yd", "ld", "p.value", "q.stamp", "pa[0].value", "pa.stamp[1]")
INTS = ("m", "gi", "yi", "li", "q.seq")
BOOLS = ("c", "gb", "yb", "lb", "p.valid", "pa[1].valid", "fl[2]")
DOUBLE_LITS = ("0.0", "1.0", "-2.5", "0.1", "3.0", "1e-3", "0.5", "-0.0", "7.25")
INT_LITS = ("0", "1", "2", "-3", "7")


@dataclass(frozen=True)
class Ctx:
    """Where an expression or statement is: which names and constructs are allowed."""

    temporal: bool  # in a state action or a transition (not a function or the default action)
    loop_var: str | None = None  # the loop variable inside a for loop
    args: tuple[tuple[str, str], ...] = ()  # a function's arguments (name, kind)
    f0: bool = False  # f0(a, k) -> double may be called
    g0: bool = False  # g0() may be called as a statement


class Gen:
    """Draws typed expressions and statements (``draw`` is hypothesis's)."""

    def __init__(self, draw: Draw):
        self.draw = draw

    def pick(self, options: tuple[str, ...] | list[str]) -> str:
        return str(self.draw(st.sampled_from(list(options))))

    def lines(self, options: tuple[list[str], ...]) -> list[str]:
        return list(self.draw(st.sampled_from(options)))

    def chance(self, p: float) -> bool:
        """True with about probability ``p``, in steps of 1/20 (hypothesis draws the values of
        a small range about equally often, not those of a large one); shrinking goes towards
        False, a smaller chart."""
        if p < 0.05:
            n = round(1 / p)
            return bool(self.draw(st.integers(0, n - 1)) == n - 1)
        return bool(self.draw(st.integers(0, 19)) >= 20 - round(20 * p))

    # ------------------------------------------------------------ expressions
    def names(self, kind: str, ctx: Ctx) -> list[str]:
        base = {"double": DOUBLES, "int": INTS, "bool": BOOLS}[kind]
        extra = [a for a, k in ctx.args if k == kind]
        if kind == "int" and ctx.loop_var:
            extra.append(ctx.loop_var)
        return [*base, *extra]

    def index(self, ctx: Ctx) -> str:
        if ctx.loop_var and self.chance(0.5):
            return ctx.loop_var
        if self.chance(0.02):
            return "m"  # out of range when m < 0 or m > 2
        if self.chance(0.5):
            return self.pick(("0", "1", "2"))
        return f"(abs({self.int(ctx, 1)}) % 3)"

    def double(self, ctx: Ctx, depth: int = 2) -> str:
        if depth <= 0 or self.chance(0.3):
            leaves = ["lit", "name", "name", "elem", "t", "rand", "uniform", "float"]
            if ctx.temporal:
                leaves.append("tcount")
            if ctx.f0:
                leaves.append("f0")
            kind = self.pick(leaves)
            if kind == "lit":
                if self.chance(0.1):  # inf, and nan from it (inf - inf, 0 * inf)
                    return self.pick(("inf", "-inf", "(inf - inf)"))
                return self.pick(DOUBLE_LITS)
            if kind == "name":
                return self.pick(self.names("double", ctx))
            if kind == "elem":
                return f"ad[{self.index(ctx)}]"
            if kind == "t":
                return "t"
            if kind == "rand":
                return self.pick(("rand()", "normal(0.0, 1.0)", "exponential(0.5)"))
            if kind == "uniform":
                lo, hi = sorted((self.pick(DOUBLE_LITS), self.pick(DOUBLE_LITS)), key=float)
                return f"uniform({lo}, {hi})"
            if kind == "float":
                return f"float({self.int(ctx, 0)})"
            if kind == "tcount":
                return "temporalCount(sec)"
            return f"f0({self.double(ctx, 0)}, {self.int(ctx, 0)})"
        d = depth - 1
        kind = self.pick(["arith", "arith", "mixed", "minmax", "abs", "cond", "red", "neg",
                          "math", "mod", "pow"])
        if kind == "arith":
            return f"({self.double(ctx, d)} {self.pick(('+', '-', '*', '/'))} "\
                   f"{self.double(ctx, d)})"
        if kind == "mixed":
            return f"({self.double(ctx, d)} {self.pick(('+', '-', '*', '/'))} {self.int(ctx, d)})"
        if kind == "minmax":
            return f"{self.pick(('min', 'max'))}({self.double(ctx, d)}, {self.double(ctx, d)})"
        if kind == "abs":
            return f"abs({self.double(ctx, d)})"
        if kind == "cond":
            return f"({self.double(ctx, d)} if {self.bool(ctx, d)} else {self.double(ctx, d)})"
        if kind == "red":
            return self.pick(("sum(ad)", "max(ad)", "min(ad)"))
        if kind == "neg":
            return f"-{self.double(ctx, d)}"
        if kind == "math":
            f = self.pick(("sqrt(abs({}))", "exp(min({}, 5.0))", "log(abs({}) + 1.0)"))
            return f.format(self.double(ctx, d))
        if kind == "mod":
            return f"({self.double(ctx, d)} {self.pick(('%', '//'))} {self.pick(('0.7', '2.0'))})"
        return f"({self.double(ctx, d)} ** {self.pick(('2', '3', '0.5'))})"

    def to_int(self, ctx: Ctx, depth: int) -> str:
        """A double made an int, clipped first so that it fits 64 bits (nan stays nan)."""
        f = self.pick(("floor", "ceil", "round", "int"))
        return f"{f}(min(max({self.double(ctx, depth)}, -1e6), 1e6))"

    def int(self, ctx: Ctx, depth: int = 2) -> str:
        if depth <= 0 or self.chance(0.3):
            leaves = ["lit", "name", "name", "elem", "randint", "fromb", "red"]
            if ctx.temporal:
                leaves.append("tcount")
            kind = self.pick(leaves)
            if kind == "lit":
                return self.pick(INT_LITS)
            if kind == "name":
                return self.pick(self.names("int", ctx))
            if kind == "elem":
                return f"ai[{self.index(ctx)}]"
            if kind == "randint":
                return "randint(0, 5)"
            if kind == "fromb":
                return f"int({self.bool(ctx, 0)})"
            if kind == "red":
                return self.pick(("argmax(ad)", "argmin(ad)", "count(ad > 0.5)",
                                  "first(ad > 0.5)", "size(ad)", "sum(ai)", "max(ai)",
                                  "count(fl)", "first(~fl)", "argmax(where(pa.valid, pa.stamp, "
                                  "-inf))", "sum(fl)"))
            return "temporalCount(tick)"
        d = depth - 1
        kind = self.pick(["arith", "arith", "scale", "div", "minmax", "abs", "cond", "conv"])
        if kind == "arith":
            return f"({self.int(ctx, d)} {self.pick(('+', '-'))} {self.int(ctx, d)})"
        if kind == "scale":
            return f"({self.int(ctx, d)} * {self.pick(('2', '-3'))})"
        if kind == "div":
            by = self.pick(('2', '3', '5', '-2')) if self.chance(0.97) else "m"  # m may be 0
            return f"({self.int(ctx, d)} {self.pick(('//', '%'))} {by})"
        if kind == "minmax":
            return f"{self.pick(('min', 'max'))}({self.int(ctx, d)}, {self.int(ctx, d)})"
        if kind == "abs":
            return f"abs({self.int(ctx, d)})"
        if kind == "cond":
            return f"({self.int(ctx, d)} if {self.bool(ctx, d)} else {self.int(ctx, d)})"
        return self.to_int(ctx, d)

    def bool(self, ctx: Ctx, depth: int = 2) -> str:
        if depth <= 0 or self.chance(0.3):
            leaves = ["lit", "name", "name", "enum", "any"]
            if ctx.temporal:
                leaves += ["temporal"] * 4
            kind = self.pick(leaves)
            if kind == "lit":
                return self.pick(("True", "False"))
            if kind == "name":
                return self.pick(self.names("bool", ctx))
            if kind == "enum":
                return f"(mode == '{self.pick(('lo', 'hi'))}')"
            if kind == "any":
                if self.chance(0.3):
                    return self.pick(("any(fl)", "all(~fl)", "any(pa.valid)",
                                      f"(eo == '{self.pick(('a', 'b', 'c'))}')"))
                return f"{self.pick(('any', 'all'))}(ad {self.pick(('>', '<='))} "\
                       f"{self.double(ctx, 0)})"
            return self.temporal()
        d = depth - 1
        kind = self.pick(["cmpd", "cmpi", "logic", "not", "bits", "chain"])
        if kind == "cmpd":
            return f"({self.double(ctx, d)} {self.pick(('<', '<=', '>', '>=', '==', '!='))} "\
                   f"{self.double(ctx, d)})"
        if kind == "cmpi":
            return f"({self.int(ctx, d)} {self.pick(('<', '<=', '>', '>=', '==', '!='))} "\
                   f"{self.int(ctx, d)})"
        if kind == "logic":
            return f"({self.bool(ctx, d)} {self.pick(('and', 'or'))} {self.bool(ctx, d)})"
        if kind == "not":
            return f"(not {self.bool(ctx, d)})"
        if kind == "bits":
            return f"({self.bool(ctx, d)} {self.pick(('&', '|'))} {self.bool(ctx, d)})"
        return f"({self.double(ctx, 0)} < {self.double(ctx, d)} <= {self.double(ctx, 0)})"

    def temporal(self) -> str:
        """A temporal operator call (state actions and transitions only)."""
        op = self.pick(("after", "before", "at", "every"))
        if self.chance(0.4):  # seconds: whole ticks or not (after/before round up)
            n = self.pick(("0.25", "gd", "gd", "(gd + 0.1)") if op in ("after", "before")
                          else ("0.2", "0.3"))
            return f"{op}({n}, sec)"
        return f"{op}({self.pick(('1', '2', '3', 'gi', 'gi', '(gi + 1)', 'abs(m)'))}, tick)"

    def probe(self) -> str:
        """A statement folding three temporal tests into ``li``, so that their values at this
        tick are seen (an action's other statements often overwrite what they read)."""
        bits = " + ".join(f"{w} * int({self.temporal()})" for w in (1, 2, 4))
        return f"li = (li * 8 + {bits}) % 1009"

    # ------------------------------------------------------------- statements
    def bounded(self, expr: str) -> str:
        return f"({expr}) % 1009" if self.chance(0.5) else f"min(max({expr}, -1009), 1009)"

    def statement(self, ctx: Ctx, depth: int = 1) -> list[str]:
        kinds = ["d", "d", "i", "i", "b", "aug", "elem", "array", "packet", "other"]
        if depth > 0:
            kinds += ["if", "if"]
        if ctx.g0:
            kinds.append("call")
        kind = self.pick(kinds)
        if kind == "d":
            return [f"{self.pick(('yd', 'ld'))} = {self.double(ctx)}"]
        if kind == "i":
            return [f"{self.pick(('yi', 'li'))} = {self.bounded(self.int(ctx))}"]
        if kind == "b":
            return [f"{self.pick(('yb', 'lb'))} = {self.bool(ctx)}"]
        if kind == "aug":
            if self.chance(0.5):
                return [f"{self.pick(('yd', 'ld'))} {self.pick(('+=', '-=', '*='))} "
                        f"{self.double(ctx, 1)}"]
            return [f"li += {self.pick(('1', 'm', 'randint(0, 3)'))}"]
        if kind == "elem":
            if self.chance(0.5):
                return [f"ad[{self.index(ctx)}] = {self.double(ctx, 1)}"]
            return [f"ai[{self.index(ctx)}] = {self.bounded(self.int(ctx, 1))}"]
        if kind == "array":
            return [self.pick(("ad = ad * 0.5 + {}", "ad = where(ad > {}, ad, 0.0 - ad)",
                               "ad = {}", "ad = min(ad, {})", "ad = max(-ad, {})",
                               "ad = abs(ad) - {}", "ad = sqrt(ad) + {}", "ad = ad % {}",
                               "ai = round(min(max(ad * {}, -1e3), 1e3))", "ai = floor(ad) % 7",
                               "ad = where(fl, ad, {})")).format(self.double(ctx, 1))]
        if kind == "call":
            return ["g0()"]
        if kind == "packet":
            i = self.pick(("0", "1"))
            return self.lines((["if p.valid:", "    q = p"], [f"pa[{i}] = p"], [f"q = pa[{i}]"],
                              [f"q.stamp = {self.double(ctx, 1)}"],
                              [f"pa[{i}].seq = {self.bounded(self.int(ctx, 1))}"],
                              [f"pa.valid = {self.bool(ctx, 0)}"], ["q.valid = False"]))
        if kind == "other":
            return self.lines(([f"eo = {self.pick(('0', '1', '2'))}"],
                              [f"fl = ad > {self.double(ctx, 1)}"],
                              [f"fl[{self.index(ctx)}] = {self.bool(ctx, 1)}"], ["fl = ~fl"],
                              [f"ai = (ai + {self.int(ctx, 1)}) % 1009"]))
        lines = [f"if {self.bool(ctx)}:"]
        lines += ["    " + s for s in self.block(ctx, depth - 1, 1, 2)]
        if self.chance(0.3):
            lines.append(f"elif {self.bool(ctx, 1)}:")
            lines += ["    " + s for s in self.block(ctx, depth - 1, 1, 1)]
        if self.chance(0.5):
            lines.append("else:")
            lines += ["    " + s for s in self.block(ctx, depth - 1, 1, 2)]
        return lines

    def block(self, ctx: Ctx, depth: int = 1, lo: int = 1, hi: int = 3) -> list[str]:
        n = int(self.draw(st.integers(lo, hi)))
        return [line for _ in range(n) for line in self.statement(ctx, depth)]


def action(key: str, lines: list[str], indent: str) -> list[str]:
    """``key: |`` and the statements as a YAML block scalar."""
    return [f"{indent}{key}: |", *(f"{indent}  {s}" for s in lines)]


def state_block(g: Gen, ctx: Ctx, depth: int = 1, lo: int = 1, hi: int = 3) -> list[str]:
    """The statements of a state action or a transition's action, often with a probe."""
    lines = g.block(ctx, depth, lo, hi)
    return [*lines, g.probe()] if g.chance(0.7) else lines


def quoted(expr: str) -> str:
    return json.dumps(expr)  # a YAML double-quoted scalar


@st.composite
def charts(draw: Draw) -> str:
    """The text of a random chart (see the module docstring)."""
    g = Gen(draw)
    n_states = int(draw(st.integers(1, 4)))
    names = [f"S{i}" for i in range(n_states)]
    has_f0, has_g0 = g.chance(0.6), g.chance(0.4)
    out = ["chart: gen", "sample_time: 0.1", "events: [go]"]
    out.append(DATA % (g.pick(("0.0", "-0.0", "1.5")), int(draw(st.integers(-3, 3))),
                       g.pick(("false", "true"))))
    if has_f0 or has_g0:
        out.append("functions:")
    if has_f0:
        fctx = Ctx(temporal=False, args=(("a", "double"), ("k", "int")))
        body = [f"r = {g.double(fctx)}"]
        if g.chance(0.6):
            lctx = Ctx(temporal=False, loop_var="j", args=fctx.args)
            body += ["for j in range(3):", *("    " + s for s in g.block(lctx, 1, 1, 2))]
            body.append(f"r = r + ad[{g.index(lctx)}]" if g.chance(0.5) else "r = r * 0.5")
        if g.chance(0.4):
            body += [f"if {g.bool(fctx)}:", f"    return {g.double(fctx, 1)}"]
        body += g.block(fctx, 1, 0, 2)
        out += ["  f0:", "    inputs: {a: double, k: int}", "    outputs: {r: double}",
                *action("body", body, "    ")]
    if has_g0:
        gctx = Ctx(temporal=False, f0=has_f0)
        out += ["  g0:", *action("body", g.block(gctx, 1, 1, 3), "    ")]
    sctx = Ctx(temporal=True, f0=has_f0, g0=has_g0)
    dctx = Ctx(temporal=False, f0=has_f0, g0=has_g0)
    if g.chance(0.5):
        out += ["default:", f"  to: {names[0]}", *action("action", g.block(dctx, 1, 1, 2), "  ")]
    else:
        out.append(f"default: {names[0]}")
    out.append("states:")
    for name in names:
        out.append(f"  {name}:")
        body: list[str] = []
        for key, p in (("entry", 0.7), ("during", 0.7), ("exit", 0.4)):
            if g.chance(p):
                body += action(key, state_block(g, sctx), "    ")
        n_on = int(draw(st.integers(0, 2)))
        if n_on:
            body.append("    on:")
            for _ in range(n_on):
                when = f"{g.pick(('every', 'after', 'at', 'before'))}"\
                       f"({g.pick(('1', '2', '3', 'gi', 'gi', '(gi + 1)'))}, tick)"
                body.append(f"      - when: {quoted(when)}")
                body += action("do", state_block(g, sctx, 0, 1, 2), "        ")
        n_tr = int(draw(st.integers(0, 3)))
        if n_tr:
            body.append("    transitions:")
            for _ in range(n_tr):
                body.append(f"      - to: {g.pick(names)}")
                if g.chance(0.25):
                    body.append("        event: go")
                if g.chance(0.85):
                    body.append(f"        condition: {quoted(g.bool(sctx))}")
                if g.chance(0.3):
                    body += action("condition_action", state_block(g, sctx, 0, 1, 2),
                                   "        ")
                if g.chance(0.4):
                    body += action("action", state_block(g, sctx, 0, 1, 2), "        ")
        out += body or ["    during: pass"]
    return "\n".join(out) + "\n"
