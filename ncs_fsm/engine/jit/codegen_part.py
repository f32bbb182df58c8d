"""What the parts of the chart generator (arrays, events, messages, expressions) use of one
another: :class:`~.codegen.ChartSource` combines them and provides these members."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ...chart.lang import ir

if TYPE_CHECKING:
    from ...chart.lower import TickProgram
    from ...chart.model import ChartModel
    from .layout import Layout, Names

__all__ = ["Buf", "CodePart", "Unit"]


class Buf:
    """Lines being generated, at an indentation depth."""

    def __init__(self, depth: int = 0):
        self.lines: list[str] = []
        self.depth = depth

    def emit(self, line: str) -> None:
        self.lines.append("    " * self.depth + line)


@dataclass
class Unit:
    """An action block, sub or function being generated: as a function of its own (``ret``:
    what ``return`` returns) or inline (``flag``: set by a ``return`` inside a loop, None when
    the unit has no ``return``; ``loops``: the loops of the unit around the current line)."""

    inline: bool
    ret: str = "0"
    flag: str | None = None
    loops: int = 0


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
    units: list[Unit]
    buf: Buf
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

    def unit_of(self, x: ir.Do | ir.Run) -> tuple[object, tuple[ir.Stmt, ...]]:
        """The key and statements of the action block or sub that ``x`` runs (a sub that runs
        itself, directly or through others, is refused)."""
        if isinstance(x, ir.Do):
            return ("block", id(x.block)), x.block.stmts
        if ("sub", x.sub) in self.active:
            raise self._unsupported("a recursive subroutine")
        return ("sub", x.sub), self.prog.subs[x.sub]

    @contextmanager
    def apart(self) -> Iterator[None]:
        """Generate a module-level function inside: the state of the code being generated
        here (its buffer, names, units, nesting and line flags) comes back afterwards."""
        saved = (self.buf, self.nm, self.units, self.active, self.nest, self.pure, self.cond,
                 self.called)
        try:
            yield
        finally:
            (self.buf, self.nm, self.units, self.active, self.nest, self.pure, self.cond,
             self.called) = saved
