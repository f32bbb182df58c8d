"""Typed intermediate form of the action language.

The parser (:mod:`.parse`) turns action text into these frozen nodes after checking names, types
and permissions; the engines compile them: :mod:`ncs_fsm.engine.interp` to Python closures over one
instance, the batch engine to numpy over many lanes. Storage is addressed by *keys*: ``x`` for a
scalar or array datum, ``p.value``/``p.stamp``/``p.seq``/``p.valid`` for the fields of a packet,
``f::x`` for a local of function ``f``. Every expression has a :class:`VType`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from typing import Literal

Kind = Literal["double", "int", "bool"]


@dataclass(frozen=True)
class VType:
    kind: Kind
    array: bool = False

    def __str__(self) -> str:
        return f"{self.kind}[]" if self.array else self.kind


DOUBLE = VType("double")
INT = VType("int")
BOOL = VType("bool")
KINDS: dict[str, Kind] = {"double": "double", "int": "int", "bool": "bool"}


def vtype_of(kind: str, array: bool = False) -> VType:
    """The type of a kind named by the chart model (``DataDecl.kind_of``); KeyError if unknown."""
    return VType(KINDS[kind], array)


# ---------------------------------------------------------------- expressions
@dataclass(frozen=True)
class Const:
    value: float | int | bool
    type: VType


@dataclass(frozen=True)
class Load:
    key: str
    type: VType


@dataclass(frozen=True)
class LoadIdx:
    key: str
    index: Expr
    type: VType  # element type (scalar)


@dataclass(frozen=True)
class Unary:
    op: Literal["neg", "pos", "not", "inv"]
    x: Expr
    type: VType


@dataclass(frozen=True)
class Bin:
    op: str  # + - * / // % ** & |
    a: Expr
    b: Expr
    type: VType


@dataclass(frozen=True)
class Cmp:
    op: str  # < <= > >= == !=
    a: Expr
    b: Expr
    type: VType


@dataclass(frozen=True)
class BoolOp:
    op: Literal["and", "or"]
    items: tuple[Expr, ...]
    type: VType


@dataclass(frozen=True)
class IfExp:
    test: Expr
    a: Expr
    b: Expr
    type: VType


@dataclass(frozen=True)
class Call:
    """A pure built-in (min, max, abs, floor, where, any, ...)."""

    name: str
    args: tuple[Expr, ...]
    type: VType


@dataclass(frozen=True)
class Rand:
    """A draw from the instance's counter-based stream; ``site`` is unique in the chart."""

    kind: str  # rand uniform exponential randint normal
    args: tuple[Expr, ...]
    site: int
    type: VType


@dataclass(frozen=True)
class FCall:
    """A call of one of the chart's own functions.

    Each argument is converted to the kind of its input (``casts``), as an assignment converts a
    value to its target's kind. A function without output is ``void``: the parser lets its call
    stand only as a statement, never as a value, and ``type`` is then a placeholder.
    """

    func: str
    args: tuple[Expr, ...]
    casts: tuple[Kind, ...]  # the declared kind of each input
    type: VType  # the output's type (a placeholder when ``void``)
    void: bool = False


@dataclass(frozen=True)
class Temporal:
    """after/before/at/every(n, tick|sec), relative to entry of ``state``."""

    op: Literal["after", "before", "at", "every"]
    n: Expr
    unit: Literal["tick", "sec"]
    state: str
    type: VType


@dataclass(frozen=True)
class TCount:
    unit: Literal["tick", "sec"]
    state: str
    type: VType


@dataclass(frozen=True)
class TEvent:
    """after/before/at/every(n, E) of the event E, relative to entry of ``state``: tests the
    event counter ``{state}::__ecount:{E}`` (design events-junctions-messages.md, 7.3)."""

    op: Literal["after", "before", "at", "every"]
    n: Expr
    event: str
    state: str
    type: VType


@dataclass(frozen=True)
class TECount:
    """``temporalCount(E)``: the event counter ``{state}::__ecount:{E}`` (int)."""

    event: str
    state: str
    type: VType


@dataclass(frozen=True)
class Changed:
    """``hasChanged(x)`` (``kind`` "changed"), ``hasChangedFrom(x, v)`` ("from"),
    ``hasChangedTo(x, v)`` ("to"): compares the snapshots ``{k}::__begin`` (x at the start of
    this tick) and ``{k}::__prev`` (at the start of the previous tick) of every storage key in
    ``keys`` (one datum, or the fields of a packet), at element ``index`` when given; an array
    (without index) has changed when any element has, and equals ``value`` when every element
    does (design events-junctions-messages.md 7.8; :mod:`ncs_fsm.chart.lower_change`)."""

    kind: Literal["changed", "from", "to"]
    keys: tuple[str, ...]
    index: Expr | None
    value: Expr | None
    array: bool  # the keys hold arrays and no index is given
    type: VType


@dataclass(frozen=True)
class Duration:
    """``duration(cond)`` (``unit`` "sec", double) and ``duration(cond, tick)`` (int): per use
    ``site`` the run length ``{state}::__dur{site}`` of ``cond`` at the main dispatches that
    executed ``state``, 0 at its entry; the value is that minus one (not below 0), in ticks or
    times the sample time (design 7.8). ``text`` is ``cond`` as written (runtime labels)."""

    cond: Expr
    unit: Literal["tick", "sec"]
    state: str
    site: int
    text: str
    type: VType


@dataclass(frozen=True)
class Now:
    """Chart time ``t`` in seconds, from the integer tick counter."""

    type: VType


@dataclass(frozen=True)
class SampleTime:
    """``sample_time``: the running chart's sample time in seconds.

    Taken from the model the engine compiled, not fixed by the parser: a diagram may run a chart
    at another sample time than its file gives (``dataclasses.replace(model, sample_time=...)``).
    """

    type: VType


@dataclass(frozen=True)
class Active:
    """``in(Path)``: whether the state at the full path ``path`` is active (type bool).

    The interpreted engine evaluates it by walking the configuration; the lowering
    (:mod:`ncs_fsm.chart.lower`) replaces it by a comparison of a region variable."""

    path: str
    type: VType


@dataclass(frozen=True)
class Event:
    """Whether the input event ``name`` is present at this tick (bool); used by the tick
    program (:mod:`ncs_fsm.chart.lower`), whose transition arms name their event directly."""

    name: str
    type: VType


@dataclass(frozen=True)
class Receive:
    """``receive(M)`` (and the trigger ``event: M`` / ``when: M``) of the input or local message
    M (bool): true when M is valid; else, when M's queue holds a message, its head leaves the
    queue into M's data (``M::data``, ``M::prio``) and becomes valid (trace label ``receive(M)``);
    else false (design events-junctions-messages.md 7.7)."""

    msg: str
    type: VType


@dataclass(frozen=True)
class MsgQuery:
    """``length(M)`` (int: messages in M's queue, or in an output message's frame this tick),
    ``isvalid(M)`` (bool) or ``dropped(M)`` (int: messages lost to a full queue or frame)."""

    op: Literal["length", "isvalid", "dropped"]
    msg: str
    type: VType


@dataclass(frozen=True)
class MsgData:
    """A read of the valid message's data or priority (``key``: ``M::data``, ``M::data.stamp``,
    ``M::prio``); a run-time error when M is not valid."""

    msg: str
    key: str
    type: VType


Expr = (
    Const | Load | LoadIdx | Unary | Bin | Cmp | BoolOp | IfExp | Call | Rand | FCall
    | Temporal | TCount | TEvent | TECount | Now | SampleTime | Active | Event | Changed
    | Duration | Receive | MsgQuery | MsgData
)


# ----------------------------------------------------------------- statements
@dataclass(frozen=True)
class Assign:
    key: str
    index: Expr | None
    value: Expr
    line: int
    cast: Kind  # the target's kind: the value is converted to it


@dataclass(frozen=True)
class If:
    test: Expr
    body: tuple[Stmt, ...]
    orelse: tuple[Stmt, ...]
    line: int


@dataclass(frozen=True)
class For:
    var: str
    start: Expr
    stop: Expr
    step: Expr
    body: tuple[Stmt, ...]
    line: int


@dataclass(frozen=True)
class ExprStmt:
    value: Expr
    line: int


@dataclass(frozen=True)
class Return:
    line: int


@dataclass(frozen=True)
class Send:
    """``send(E)`` (``target`` None: broadcast to the chart) or ``send(E, S)`` (directed to the
    state at the full path ``target``, only if it is active) of the local event E, as written in an
    action: the receiver runs inside the sender's action, then the early-return check of the
    action's kind applies (design events-junctions-messages.md, 7.1 and 7.2). ``label`` is the
    trace label, ``send(E)`` or ``send(E, A.B)`` (full path). The loader allows it in state,
    transition and default actions, not in functions."""

    event: str
    target: str | None
    label: str
    line: int
    # an output event (design 7.1, 11.1): no broadcast, no early return; the send adds one to
    # the output datum of the same name, which every engine sets to 0 when a tick begins
    output: bool = False


@dataclass(frozen=True)
class Enqueue:
    """``send(M)`` of a local message: M's current data (and priority) is inserted into its
    queue by the queue's rule (FIFO at the tail, LIFO at the head, priority after the messages
    ranked the same or higher); a full queue drops it (``dropped(M)`` + 1, label ``drop(M)``).
    Label ``send(M)``."""

    msg: str
    line: int


@dataclass(frozen=True)
class Emit:
    """``send(M)`` of an output message: M's data is appended to the tick's outgoing frame
    (the datum's slots, ``valid`` set), or dropped when ``capacity`` were sent already."""

    msg: str
    line: int


@dataclass(frozen=True)
class Discard:
    """``discard(M)``: the valid message M stops being valid (an error when it is not)."""

    msg: str
    line: int


@dataclass(frozen=True)
class Forward:
    """``forward(M, N)``: the valid message M's data (and priority) is sent to N (a local
    message's queue or an output message's frame, as :class:`Enqueue`/:class:`Emit`), and M
    stops being valid (an error when it is not). Label ``forward(M, N)``."""

    msg: str
    dst: str
    line: int


# ------------------------------------------- statements of the tick program (chart/lower.py)
@dataclass(frozen=True)
class Do:
    """Run a labelled action block (its label names runtime errors and is the trace label)."""

    block: Block
    line: int


@dataclass(frozen=True)
class Arm:
    """One transition of a :class:`Select`: valid when ``event`` (if any) is present and
    ``cond`` (if any) holds; ``label`` is the transition's label."""

    event: str | None
    cond: Expr | None
    label: str
    line: int
    body: tuple[Stmt, ...]


@dataclass(frozen=True)
class Select:
    """The first valid arm fires. Per lane: for each arm in order, among the lanes still
    pending, those where the event is present have the condition evaluated (only those); the
    lanes where it holds run the arm's body and stop being pending; the lanes still pending at
    the end run ``orelse``."""

    arms: tuple[Arm, ...]
    orelse: tuple[Stmt, ...]
    line: int


@dataclass(frozen=True)
class Switch:
    """Dispatch on the int at ``key``, read once when the switch starts (a lane runs at most
    one case; a value without a case runs nothing)."""

    key: str
    cases: tuple[tuple[int, tuple[Stmt, ...]], ...]
    line: int


@dataclass(frozen=True)
class Run:
    """Run the program's subroutine ``sub`` (``TickProgram.subs[sub]``)."""

    sub: str
    line: int = 0


@dataclass(frozen=True)
class Fired:
    """Record that the transition ``label`` fired (a no-op unless tracing)."""

    label: str
    line: int = 0


@dataclass(frozen=True)
class Exec:
    """Execute state ``path``: runs ``body``; engines name ``path`` in runtime errors."""

    path: str
    body: tuple[Stmt, ...]
    line: int


@dataclass(frozen=True)
class Trace:
    """A trace label with no action (``send(E)``, ``A.entry.return``): a no-op unless the
    engine records a trace. Emitted by the lowering inside action blocks that send."""

    label: str
    line: int = 0


@dataclass(frozen=True)
class Dispatch:
    """A broadcast of local event ``name`` (``event``: its number k >= 1 among the local events,
    in declaration order): set ``::__ev`` to k and make ``name`` the only event present, run the
    program's subroutine ``sub`` (``dispatch:E``: the chart's top level; ``dispatch:E@S``:
    ``If(in(S), exec(S))``), then restore both. Engines count the nesting and fail beyond
    ``max_broadcast_depth``, naming ``label`` (the ``send`` label). The lowering replaces every
    :class:`Send` of an action block by ``Trace(label)``, this statement and the early-return
    check (design events-junctions-messages.md, 9.2 and 9.3)."""

    event: int
    name: str
    target: str | None
    sub: str
    label: str
    line: int


@dataclass(frozen=True)
class Repeat:
    """The super step (design events-junctions-messages.md, 7.6 and 9.5). Per lane: set
    ``pass_key`` and ``fired_key`` to 0 and run ``body`` (pass 0); then, for k = 1, 2, ...,
    while some lane has ``fired_key`` != 0: if k > ``max_iterations`` the limit is reached
    (``on_limit`` "error": the tick fails naming the limit, ``labels[fired - 1]`` of the first
    such lane as the last fired transition, and that lane; "proceed": the tick ends); else the
    engine records the trace label ``pass k`` on those lanes, sets ``pass_key`` to k and
    ``fired_key`` to 0 there and runs ``body`` on them. The lowering sets ``fired_key`` to the
    1-based index of a transition's label in ``labels`` where it records it fired."""

    body: tuple[Stmt, ...]
    max_iterations: int
    on_limit: str
    pass_key: str
    fired_key: str
    labels: tuple[str, ...]
    line: int


@dataclass(frozen=True)
class Stable:
    """Run ``parts`` in order; on each lane, part k > 0 runs only while the int at ``key`` still
    has the value it had on that lane when this statement began (a parallel state's children
    stop once the state was left or re-entered: hierarchy design 7.6). The starting value is
    held by this execution of the statement, so a nested execution of the same statement (in
    a broadcast) does not disturb it."""

    key: str
    parts: tuple[tuple[Stmt, ...], ...]
    line: int


@dataclass(frozen=True)
class Walk:
    """The search through a junction network with a loop (design events-junctions-messages.md,
    9.2): the int at ``key`` is each lane's current junction (0: out of the network). While some
    lane of the mask is inside, run ``body`` (a :class:`Switch` on ``key``) on the lanes inside;
    the ``limit``-th + 1 round stops the tick with the runtime error ``reason`` in ``label``
    (engines name the first lane still inside)."""

    key: str
    body: tuple[Stmt, ...]
    limit: int
    reason: str
    label: str
    line: int


Stmt = (
    Assign | If | For | ExprStmt | Return | Send | Do | Select | Switch | Run | Fired | Exec
    | Trace | Dispatch | Enqueue | Emit | Discard | Forward | Walk | Repeat | Stable
)
MESSAGE_NODES = (Receive, MsgQuery, MsgData, Enqueue, Emit, Discard, Forward)


@dataclass(frozen=True)
class Block:
    """A compiled action: statements plus the text and line it came from."""

    stmts: tuple[Stmt, ...]
    source: str
    line: int
    label: str


def expand(stmts: tuple[Stmt, ...],
           fn: Callable[[Stmt], list[Stmt] | None]) -> tuple[Stmt, ...]:
    """``stmts`` with every statement ``x`` for which ``fn(x)`` is not None replaced by the
    statements it returns, the bodies of ``if`` and ``for`` rewritten the same way (action text
    as parsed: its only statements with bodies)."""
    out: list[Stmt] = []
    for x in stmts:
        got = fn(x)
        if got is not None:
            out += got
        elif isinstance(x, If):
            out.append(replace(x, body=expand(x.body, fn), orelse=expand(x.orelse, fn)))
        elif isinstance(x, For):
            out.append(replace(x, body=expand(x.body, fn)))
        else:
            out.append(x)
    return tuple(out)


def nodes(tree: object, skip: type | tuple[type, ...] = ()) -> Iterator[object]:
    """Every IR node in ``tree`` (a node, or a tuple of them), depth first, parents first
    (without recursion, so the depth of the tree does not matter); a node of a type in ``skip``
    is yielded, the nodes inside it are not."""
    stack = [tree]
    while stack:
        item = stack.pop()
        if isinstance(item, tuple):
            stack.extend(reversed(item))
        elif hasattr(item, "__dataclass_fields__"):
            yield item
            if not isinstance(item, skip):
                stack.extend(getattr(item, name) for name in reversed(item.__dataclass_fields__))
