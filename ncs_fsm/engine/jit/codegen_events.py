"""Events, broadcasts, the super step, junction loops and the re-entry guard of a parallel
state (a part of :class:`~.codegen.ChartSource`; design events-junctions-messages.md 9.2-9.6).

Semantics are those of the IR-scalar path (:mod:`ncs_fsm.engine.ir_scalar`):

- *Which events are present.* The main dispatch has the tick's input events, a broadcast only
  its own event. The lowering keeps the running dispatch in ``::__ev`` (0: the main dispatch,
  k: local event k, 1-based in declaration order), so an arm on local event k tests
  ``::__ev == k`` and an arm on input event E tests E's flag (``I`` slot of ``lay.events``,
  set by the caller before the tick: 1 where E is present) and ``::__ev == 0`` when the chart
  has local events. Output events are int data the tick sets to 0 before it runs.
- *A broadcast* (:class:`~ncs_fsm.chart.lang.ir.Dispatch`) checks the nesting depth
  (``max_broadcast_depth``) and counts the tick's broadcasts in ``::__broadcasts``
  (``max_tick_broadcasts``), sets ``::__ev``, runs its sub and restores ``::__ev``. Every
  broadcast sub of the chart is a case of ONE helper function ``<p>_bc(..., case, depth)``,
  which runs nested broadcasts on an explicit stack of frames, without recursion
  (:mod:`.codegen_broadcast`: numba cannot load recursive code from its cache), so a chart
  that broadcasts is cached like any other; the subs with the same statements (``send(E)`` of
  every E runs the chart's top level) share a case. The tick calls the helper; nothing inside
  the helper calls it.
- :class:`~ncs_fsm.chart.lang.ir.Repeat` is a loop over passes, :class:`~ncs_fsm.chart.lang.
  ir.Walk` a ``while`` over the current junction, :class:`~ncs_fsm.chart.lang.ir.Stable` runs
  its parts while the key keeps its starting value (a local of the function running it, so a
  nested execution in a broadcast has its own).

A run-time limit reached (broadcasts, junction rounds, super step passes) raises
:class:`~.runtime.LaneFault` through ``fault_int()``: the engine re-runs the lanes on the batch
engine, which words the error.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ...chart.lang import ir
from ...chart.lower_events import EV_KEY
from .codegen_broadcast import BroadcastCode
from .names import MAX_NEST

if TYPE_CHECKING:
    from .layout import Layout

__all__ = ["EventCode", "event_flag_lines"]

def event_flag_lines(lay: Layout, ints: str, present: dict[str, str]) -> list[str]:
    """Lines setting the input-event flags of one chart in its int storage ``ints`` before a
    tick: ``present[E]`` is an expression true where event E is present."""
    return [f"{ints}[{lay.events[e]}] = 1 if {present[e]} else 0" for e in lay.events]


class EventCode(BroadcastCode):
    """The event part of the generator; the chart generator provides the rest."""

    # ------------------------------------------------------------------ setup
    def events_setup(self) -> None:
        """The numbering of local events and broadcast subs (call before generating)."""
        self.local_no = {e: k + 1 for k, e in enumerate(self.model.events_of("local"))}
        self.bc_name: str | None = None
        self.bc_units: list[Any] | None = None
        self.bc_cases: dict[str, int] = {}  # dispatch sub -> case of the helper
        shapes: dict[tuple[int, ...], int] = {}
        self.bc_bodies: list[tuple[ir.Stmt, ...]] = []
        for name in sorted(k for k in self.prog.subs if k.startswith("dispatch:")):
            stmts = self.prog.subs[name]
            shape = tuple(id(s) for s in stmts)
            if shape not in shapes:
                shapes[shape] = len(self.bc_bodies) + 1
                self.bc_bodies.append(stmts)
            self.bc_cases[name] = shapes[shape]

    def tick_head(self) -> None:
        """The output events' sends of this tick start at 0 (as every engine does)."""
        for e in self.model.events_of("output"):
            self.emit(f"{self.nm.I}[{self.lay.ints[e]}] = 0")

    def step_body(self, stmts: tuple[ir.Stmt, ...]) -> None:
        """The tick's step as a block: where it holds the statements a broadcast runs (the
        chart's top level, the body of a super step), those are a call of the broadcast
        helper, so the code is not written twice."""
        self.buf.depth += 1
        self.shared(stmts)
        self.buf.depth -= 1

    def shared(self, stmts: tuple[ir.Stmt, ...]) -> None:
        """``stmts`` in place, the part a broadcast case runs as a call of the helper."""
        ids = tuple(id(x) for x in stmts)
        for n, body in enumerate(self.bc_bodies):
            m = len(body)
            want = tuple(id(x) for x in body)
            at = next((i for i in range(len(ids) - m + 1) if ids[i:i + m] == want), None)
            if m and at is not None and self.units is not self.bc_units:
                self._flat(stmts[:at])  # then the case, at depth 0 (outside the helper)
                self.emit(f"{self.broadcaster()}({self.nm.args}, {n + 1}, 0)")
                self._flat(stmts[at + m:])
                return
        self._flat(stmts)

    def _int(self, key: str) -> str:
        return f"{self.nm.I}[{self.lay.ints[key]}]"

    # ---------------------------------------------------------- event tests
    def event_test(self, event: str) -> str:
        """Whether ``event`` is present in the running dispatch."""
        k = self.local_no.get(event)
        if k is not None:
            return f"({self._int(EV_KEY)} == {k})"
        if event in self.lay.events:
            flag = f"({self.nm.I}[{self.lay.events[event]}] != 0)"
            return f"({self._int(EV_KEY)} == 0 and {flag})" if self.local_no else flag
        raise self._unsupported(f"a trigger on event '{event}'")

    # ------------------------------------------------------------ statements
    def event_stmt(self, x: ir.Stmt) -> bool:
        """Generate ``x`` if it is one of this part's statements; whether it was."""
        if isinstance(x, ir.Dispatch):
            self.dispatch(x)
        elif isinstance(x, ir.Stable):
            self.stable(x)
        elif isinstance(x, ir.Repeat):
            self.repeat(x)
        elif isinstance(x, ir.Walk):
            self.walk(x)
        else:
            return False
        return True

    def dispatch(self, x: ir.Dispatch) -> None:
        if self.units is self.bc_units:  # the broadcast helper cuts every broadcast into labels
            raise AssertionError("a broadcast generated as a call inside the broadcast helper")
        if not self.units[0].inline:
            raise self._unsupported(f"{x.label} inside loops nested more than {MAX_NEST - 2} "
                                    "deep (MAX_NEST)")
        name, d = self.broadcaster(), "0"  # outside the helper (nested ones are its frames)
        self.broadcast_limits(d)
        old, ev = self.tmp(), self._int(EV_KEY)
        self.emit(f"{old} = {ev}")
        self.emit(f"{ev} = {int(x.event)}")
        self.emit(f"{name}({self.nm.args}, {self.bc_cases[x.sub]}, {d} + 1)")
        self.emit(f"{ev} = {old}")

    def broadcaster(self) -> str:
        """The name of the chart's broadcast helper (generated on first use)."""
        if self.bc_name is not None:
            return self.bc_name
        name = self.bc_name = self.fname("bc")
        with self.apart():
            self.funcs.append(self.trampoline(name))
        return name

    def stable(self, x: ir.Stable) -> None:
        v, ok = self.tmp(), self.tmp()
        key = self._int(x.key)
        self.emit(f"{v} = {key}")
        self._flat(x.parts[0])
        for part in x.parts[1:]:
            self.emit(f"{ok} = {key} == {v}")
            self.emit(f"if {ok}:")
            self._body(part)  # skipped: nothing ran, so the later checks fail too

    def _loop(self, head: str, body: list[tuple[ir.Stmt, ...] | str],
              shared: bool = False) -> None:
        """A loop ``head`` around ``body`` (statements, or lines given as text): a ``return``
        inside breaks out of it (also the loop of a ``for`` statement)."""
        u = self.units[-1]
        self.emit(head)
        u.loops += 1
        self.nest += 1
        self.buf.depth += 1
        for part in body:
            if isinstance(part, str):
                self.emit(part)
            elif shared:
                self.shared(part)
            else:
                self._flat(part)
        self.buf.depth -= 1
        self.nest -= 1
        u.loops -= 1
        if u.inline and u.flag is not None:
            self.emit(f"if {u.flag}:")
            self.emit("    break")

    def repeat(self, x: ir.Repeat) -> None:
        pk, fk, n = self._int(x.pass_key), self._int(x.fired_key), int(x.max_iterations)
        k = self.tmp()
        self.emit(f"{pk} = 0")
        self.emit(f"{fk} = 0")
        self._loop(f"for {k} in range({n + 1}):",
                   [f"if {k} > 0:", f"    {pk} = {k}", f"    {fk} = 0", x.body,
                    f"if {fk} == 0:", "    break"], shared=True)
        if x.on_limit == "error":  # pass n fired too: the super step did not settle
            self.emit(f"if {fk} != 0:")
            self.emit("    fault_int()")

    def walk(self, x: ir.Walk) -> None:
        r, key = self.tmp(), self._int(x.key)
        self.emit(f"{r} = 0")
        self._loop(f"while {key} != 0:",
                   [f"{r} += 1", f"if {r} > {int(x.limit)}:", "    fault_int()", x.body])
