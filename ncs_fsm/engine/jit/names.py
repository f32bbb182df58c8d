"""Small pieces the generators share: literals, conversions, the helper names of operators."""

from __future__ import annotations

import math
from typing import Any

from ...chart.lang import ir

__all__ = ["DBL_OPS", "INT_OPS", "MATH", "MAX_NEST", "TO_INT", "conv", "lit", "simple"]

# Loops a generated line may sit in (CPython allows 20 nested blocks): deeper code is a call of
# a module-level helper function (its own nesting starts again at 1).
MAX_NEST = 14


def lit(v: Any, kind: str) -> str:
    if kind == "bool":
        return "True" if v else "False"
    if kind == "int":
        n = int(v)
        return "(-9223372036854775807 - 1)" if n == -(1 << 63) else repr(n)
    x = float(v)
    if math.isnan(x):
        return "np.nan"
    if math.isinf(x):
        return "np.inf" if x > 0 else "(-np.inf)"
    return repr(x)


def conv(s: str, src: str, dst: str) -> str:
    """``s`` (of kind ``src``) converted to kind ``dst`` as an assignment converts."""
    if src == dst:
        return s
    if dst == "double":
        return f"float({s})"
    if dst == "bool":
        return f"bool({s})"
    if src == "double":
        return f"f_trunc({s})"
    return f"int({s})"


INT_OPS = {"+": "iadd", "-": "isub", "*": "imul", "//": "ifloordiv", "%": "imod"}
DBL_OPS = {"/": "fdiv", "**": "fpow", "//": "ffloordiv", "%": "fmod"}
TO_INT = {"floor": "f_floor", "ceil": "f_ceil", "round": "f_round", "int": "f_trunc"}
MATH = {"sqrt": "f_sqrt", "exp": "f_exp", "log": "f_log"}


def simple(e: ir.Expr) -> bool:
    """No draws, calls or message reads inside: safe to evaluate before the statement that
    contains it."""
    return not any(isinstance(n, ir.Rand | ir.FCall | ir.Receive | ir.MsgData)
                   for n in ir.nodes(e))
