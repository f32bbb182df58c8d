"""A chart's broadcasts without recursion: the broadcast helper as a trampoline over an explicit,
bounded stack of pending dispatches (a part of :class:`~.codegen.ChartSource`, used by
:mod:`.codegen_events`).

Why: numba crashes loading a recursive function, or a cached caller of one, from its on-disk
cache (numba issue #6061, https://github.com/numba/numba/issues/6061, open; seen here with
numba 0.68), so a broadcast that is a recursive call could never be cached. Here the helper
``<p>_bc(..., xc, xd)`` (run broadcast case ``xc`` at nesting depth ``xd``) is one loop::

    xs = frames(MAX_BROADCAST_DEPTH, W)   # on the function's own stack (runtime.frames)
    xp = 0                                # pending frames
    xl = xc                               # the label to run next
    while True:
        if xl == 0:                       # the running dispatch has ended
            if xp == 0:
                return 0
            xp -= 1; xd -= 1; xl = xs[xp, 0]
        elif xl == 1: ...                 # case 1 from its start
        ...

Each label's block is code generated as before that ends by setting ``xl`` (its next label).
A statement is cut into labels where it broadcasts (transitively, through the subs it runs) or
holds a ``return`` of the block it is in: ``If``, ``Select``, ``Switch``, a ``Do`` or ``Run``
block, ``Exec``, ``Stable`` and ``Walk``; every other statement is generated as before, inside
one block (action blocks with returns of their own included). A broadcast
(:class:`~ncs_fsm.chart.lang.ir.Dispatch`) checks the limits as before, pushes a frame (its
resume label, the running event ``::__ev``, and what the recursive version kept in locals across
the call: the rounds of the enclosing junction loops and the starting values of the enclosing
re-entry guards), sets the event and jumps to the case's first label; the end of a case (label
0) pops the frame and jumps to its resume label, which restores the event and those values. The
early-return check after a ``send`` is an ordinary ``if`` of the action block after the
broadcast, its ``return`` a jump to the end of the block. A push at depth
``max_broadcast_depth`` faults before it writes, as every engine stops there, so the stack
never holds more than ``max_broadcast_depth`` frames. Blocks that only jump are dropped
(their jumps go where they lead).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from ...chart.lang import ir
from ...chart.lower_events import EV_KEY, NB_KEY
from ..failures import MAX_BROADCAST_DEPTH, MAX_TICK_BROADCASTS
from .codegen_part import Buf, CodePart, Unit

if TYPE_CHECKING:
    from collections.abc import Iterable

__all__ = ["BroadcastCode"]

# labels per level of the label dispatch (``if xl < k:`` groups of as many ``elif xl == n``),
# so that no ``elif`` chain of the generated source is longer than this
_GROUP = 32
_JUMP = re.compile(r"( *)xl = (\d+)")


class BroadcastCode(CodePart):
    """The trampoline generator; the chart generator provides the rest."""

    bc_bodies: list[tuple[ir.Stmt, ...]]
    bc_cases: dict[str, int]
    bc_units: list[Unit] | None
    stmt: Callable[[ir.Stmt], None]
    select: Callable[..., None]
    _int: Callable[[str], str]

    # ------------------------------------------------------------ the function
    def trampoline(self, name: str) -> str:
        """The text of the broadcast helper ``name``: every case of ``bc_bodies`` (case n
        starts at label n) in one loop over labels."""
        self.bc_subs = self._sending_subs()
        root = Unit(False, "0")  # (no return reaches the generator of a statement: _cuts)
        self.nm, self.active, self.nest = self.generic, set(), 2  # the def and the while
        self.units = self.bc_units = [root]
        self.bc_blocks: dict[int, list[str]] = {}
        self.bc_labels = len(self.bc_bodies) + 1
        self.bc_live: list[str] = []  # the counters a frame saves, innermost last
        self.bc_exits = [0]  # where a return of each block being cut into labels jumps
        self.bc_width = 2
        self.bc_open = False
        self.buf = Buf()
        for n, body in enumerate(self.bc_bodies):
            self._open(n + 1)
            self._seq(body)
            self._jump(0)
        self.bc_blocks[0] = ["if xp == 0:", "    return 0", "xp -= 1", "xd -= 1",
                             "xl = xs[xp, 0]"]
        self._thread(len(self.bc_bodies))
        head = [f"@njit(**JIT)\ndef {name}({self.generic.args}, xc, xd):",
                f"    xs = frames({MAX_BROADCAST_DEPTH}, {self.bc_width})",
                "    xp = 0", "    xl = xc", "    while True:"]
        return "\n".join(head + self._label_chain(2)) + "\n"

    def _thread(self, keep: int) -> None:
        """Blocks that only jump (``xl = n``) are dropped and the jumps to them go where they
        lead; a block that ends in a jump to a block nothing else reaches is joined with it
        (labels up to ``keep``, the ends and the cases' starts, stay)."""
        alias = {label: int(lines[0][len("xl = "):]) for label, lines in self.bc_blocks.items()
                 if label > keep and len(lines) == 1 and lines[0].startswith("xl = ")}

        def final(n: int) -> int:
            seen = set()
            while n in alias and n not in seen:
                seen.add(n)
                n = alias[n]
            return n

        for label in alias:
            del self.bc_blocks[label]
        refs: dict[int, int] = {}  # the jumps to each label (2: a resume label, popped to)
        for lines in self.bc_blocks.values():
            for j, line in enumerate(lines):
                m = _JUMP.fullmatch(line)
                if m is not None:
                    to = final(int(m.group(2)))
                    lines[j] = f"{m.group(1)}xl = {to}"
                    refs[to] = refs.get(to, 0) + 1
                elif line.startswith("xs[xp, 0] = "):
                    refs[int(line[len("xs[xp, 0] = "):])] = 2
        self._join(keep, refs)

    def _join(self, keep: int, refs: dict[int, int]) -> None:
        """A block whose last line jumps to a block that nothing else reaches takes that
        block's lines in place of the jump."""
        for label in sorted(self.bc_blocks):
            lines = self.bc_blocks.get(label)
            while lines:
                m = _JUMP.fullmatch(lines[-1])
                if m is None or m.group(1):  # not a jump, or one inside an if
                    break
                to = int(m.group(2))
                if to <= keep or to == label or refs.get(to) != 1:
                    break
                lines[-1:] = self.bc_blocks.pop(to)

    def _label_chain(self, depth: int) -> list[str]:
        """The blocks in label order, each under ``if xl == n`` (in groups of ``_GROUP``)."""
        labels = sorted(self.bc_blocks)
        groups = [labels[i:i + _GROUP] for i in range(0, len(labels), _GROUP)]
        out: list[str] = []
        pad = "    " * depth
        for g, group in enumerate(groups):
            inner = depth
            if len(groups) > 1:
                out.append(f"{pad}{'if' if g == 0 else 'elif'} xl <= {group[-1]}:")
                inner += 1
            ipad = "    " * inner
            for n, label in enumerate(group):
                out.append(f"{ipad}{'if' if n == 0 else 'elif'} xl == {label}:")
                out.extend(f"{ipad}    {line}" for line in self.bc_blocks[label] or ["pass"])
        return out

    def _sending_subs(self) -> set[str]:
        """The subs that broadcast, directly or through the subs they run (a fixed point, no
        recursion)."""
        runs = {k: {n.sub for n in ir.nodes(v) if isinstance(n, ir.Run)}
                for k, v in self.prog.subs.items()}
        out = {k for k, v in self.prog.subs.items()
               if any(isinstance(n, ir.Dispatch) for n in ir.nodes(v))}
        grew = True
        while grew:
            more = {k for k, called in runs.items() if k not in out and called & out}
            out |= more
            grew = bool(more)
        return out

    def _cuts(self, tree: object) -> bool:
        """Whether ``tree`` is cut into labels: it broadcasts, or it holds a ``return`` of the
        block it is in (which jumps to the block's end)."""
        return any(isinstance(n, ir.Return) for n in ir.nodes(tree, skip=ir.Do)) or any(
            isinstance(n, ir.Dispatch) or (isinstance(n, ir.Run) and n.sub in self.bc_subs)
            for n in ir.nodes(tree))

    # ---------------------------------------------------------------- labels
    def _label(self) -> int:
        self.bc_labels += 1
        return self.bc_labels - 1

    def _open(self, label: int) -> None:
        """Start the block of ``label`` (the block before it has ended in a jump)."""
        if self.bc_open:
            raise AssertionError("a block of the broadcast helper does not end in a jump")
        self.buf = Buf()
        self.bc_blocks[label] = self.buf.lines
        self.bc_open = True

    def _end(self) -> None:
        """The block has ended (its last lines set ``xl``); what follows up to the next label
        is never reached (it is generated into a buffer that is dropped)."""
        self.buf = Buf()
        self.bc_open = False

    def _jump(self, label: int) -> None:
        self.emit(f"xl = {label}")
        self._end()

    # ------------------------------------------------------------ statements
    def broadcast_limits(self, depth: str) -> None:
        """A broadcast at nesting ``depth`` faults where it would nest too deep or be one too
        many of the tick (counted in ``::__broadcasts``), as every engine stops there."""
        nb = self._int(NB_KEY)
        self.emit(f"if {depth} >= {MAX_BROADCAST_DEPTH}:")
        self.emit("    fault_int()")
        self.emit(f"{nb} += 1")
        self.emit(f"if {nb} > {MAX_TICK_BROADCASTS}:")
        self.emit("    fault_int()")

    def _seq(self, stmts: Iterable[ir.Stmt]) -> None:
        for x in stmts:
            self.fresh()
            if isinstance(x, ir.Return):
                self._jump(self.bc_exits[-1])
            elif not self._cuts(x):
                self.stmt(x)
            elif isinstance(x, ir.Dispatch):
                self._push(x)
            elif isinstance(x, ir.Do | ir.Run):
                self._block(*self.unit_of(x))
            elif isinstance(x, ir.Exec):
                self._seq(x.body)
            else:
                cut = _CUT.get(type(x))
                if cut is None:
                    raise self._unsupported(f"a broadcast or return inside {type(x).__name__}")
                cut(self, x)

    def _block(self, key: object, stmts: tuple[ir.Stmt, ...]) -> None:
        """An action block or sub that broadcasts, cut into labels: a return jumps to its end."""
        end = self._label()
        self.active.add(key)
        self.bc_exits.append(end)
        self._seq(stmts)
        self.bc_exits.pop()
        self.active.discard(key)
        self._jump(end)
        self._open(end)

    def _push(self, x: ir.Dispatch) -> None:
        """A broadcast: the limits, a frame pushed, the case's first label; the code after it
        resumes at a label of its own."""
        self.broadcast_limits("xd")
        back, ev = self._label(), self._int(EV_KEY)
        saved = [ev, *self.bc_live]
        self.bc_width = max(self.bc_width, 1 + len(saved))
        self.emit(f"xs[xp, 0] = {back}")
        for j, v in enumerate(saved):
            self.emit(f"xs[xp, {j + 1}] = {v}")
        self.emit("xp += 1")
        self.emit("xd += 1")
        self.emit(f"{ev} = {int(x.event)}")
        self._jump(self.bc_cases[x.sub])
        self._open(back)
        for j, v in enumerate(saved):
            self.emit(f"{v} = xs[xp, {j + 1}]")

    def _cut_if(self, x: ir.If) -> None:
        self._cases([(self.ex(x.test), x.body)], x.orelse)

    def _cut_switch(self, x: ir.Switch) -> None:
        v = self.tmp()
        self.emit(f"{v} = {self._int(x.key)}")
        self._cases([(f"{v} == {int(k)}", body) for k, body in x.cases])

    def _cut_stable(self, x: ir.Stable) -> None:
        """As :meth:`~.codegen_events.EventCode.stable`, the starting value saved in frames."""
        v, key = self.tmp(), self._int(x.key)
        self.emit(f"{v} = {key}")
        self.bc_live.append(v)
        self._seq(x.parts[0])
        for part in x.parts[1:]:
            self._cases([(f"{key} == {v}", part)])
        self.bc_live.pop()

    def _cases(self, arms: list[tuple[str, tuple[ir.Stmt, ...]]],
               orelse: tuple[ir.Stmt, ...] = ()) -> None:
        """``if``/``elif``/``else`` on the tests of ``arms`` (their lines already generated),
        in place; where a body is cut into labels, every path through the statement ends at
        a label after it (the default ``xl``: a path that takes no such body)."""
        end = None
        if any(self._cuts(b) for b in [*(b for _t, b in arms), orelse]):
            end = self._label()
            self.emit(f"xl = {end}")
        for n, (test, body) in enumerate(arms):
            self.emit(f"{'if' if n == 0 else 'elif'} {test}:")
            self._to(body, end)
        if orelse:
            self.emit("else:")
            self._to(orelse, end)
        if end is not None:
            self._end()
            self._open(end)

    def _to(self, body: tuple[ir.Stmt, ...], end: int | None) -> None:
        """A body under its test, in place. One that is cut into labels starts here and ends
        with a jump to ``end`` in whatever block it finishes in; the lines after it in this
        block (the next tests of the same statement) are then generated on."""
        if end is None or not self._cuts(body):
            self._body(body)
            return
        here = self.buf
        here.depth += 1
        self._seq(body)
        self._jump(end)
        here.depth -= 1
        self.buf, self.bc_open = here, True

    def _cut_select(self, x: ir.Select) -> None:
        """:meth:`~.codegen.ChartSource.select` (a taken arm sets the flag that stops the
        later tries), every path ending at a label after it."""
        end = self._label()
        self.emit(f"xl = {end}")
        self.select(x, lambda body: self._to(body, end))
        self._end()
        self._open(end)

    def _cut_walk(self, x: ir.Walk) -> None:
        r, key, top, end = self.tmp(), self._int(x.key), self._label(), self._label()
        self.emit(f"{r} = 0")
        self._jump(top)
        self._open(top)
        self.emit(f"if {key} == 0:")
        self.emit(f"    xl = {end}")
        self.emit("    continue")
        self.emit(f"{r} += 1")
        self.emit(f"if {r} > {int(x.limit)}:")
        self.emit("    fault_int()")
        self.bc_live.append(r)
        self._seq(x.body)
        self.bc_live.pop()
        self._jump(top)
        self._open(end)


# the statements that are cut into labels where they broadcast (Do, Run and Exec: _seq). A
# super step (Repeat) is the tick's step only, never inside a broadcast; a for statement is in
# function bodies only, which cannot send: either would be refused by name
_CUT: dict[type, Callable[[BroadcastCode, Any], None]] = {
    ir.If: BroadcastCode._cut_if, ir.Switch: BroadcastCode._cut_switch,
    ir.Select: BroadcastCode._cut_select, ir.Stable: BroadcastCode._cut_stable,
    ir.Walk: BroadcastCode._cut_walk,
}
