"""What the parts of the chart generator (arrays, events, messages, expressions) use of one
another: :class:`~.codegen.ChartSource` combines them and provides these members."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ...chart.lang import ir
    from ...chart.lower import TickProgram
    from ...chart.model import ChartModel
    from .layout import Layout, Names

__all__ = ["CodePart"]


class CodePart:
    """The generator's state and helpers, declared for the parts (:class:`~.codegen.ChartSource`
    defines them)."""

    model: ChartModel
    prog: TickProgram
    lay: Layout
    nm: Names  # the storage names of the code being generated
    generic: Names  # those of module-level helper functions
    p: str  # the prefix of the chart's temporaries and helpers
    ts: float  # the chart's sample time
    funcs: list[str]
    names: dict[object, str]
    fdefs: dict[str, Any]
    units: list[Any]
    buf: Any
    active: set[object]
    nest: int
    pure: bool
    cond: int
    called: bool

    tmp: Callable[[], str]
    fname: Callable[[str], str]
    emit: Callable[[str], None]
    fresh: Callable[[], None]
    ex: Callable[[ir.Expr], str]
    cex: Callable[[ir.Expr], str]
    load: Callable[[str], str]
    put: Callable[[str, str], None]
    arr: Callable[[str], str]
    count: Callable[[str], str]
    reduce: Callable[[ir.Call], str]  # an array reduction (codegen_arrays)
    unit: Callable[[object, tuple[ir.Stmt, ...], str], None]
    helper: Callable[..., str]
    _body: Callable[[tuple[ir.Stmt, ...]], None]
    _flat: Callable[[tuple[ir.Stmt, ...]], None]
    _unsupported: Callable[[str], Exception]
