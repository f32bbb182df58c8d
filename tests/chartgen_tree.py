"""Random hierarchical charts as YAML text, for the statechart property tests (test helper).

:func:`trees` is a hypothesis strategy drawing a :class:`Tree`; :meth:`Tree.text` is its chart.
Every chart has the same data (bool inputs ``u0..u2``, event ``e0``, outputs ``acc``, ``b0``,
``b1``) and a random structure (docs/design/hierarchy.md section 13):

- a state tree of depth <= 3 under an exclusive or parallel top level, 1-3 children per
  superstate, exclusive or parallel superstates (a parallel state never directly inside a
  parallel one), random ``order`` permutations among parallel children, ``history`` none,
  shallow or deep on exclusive superstates;
- 0-3 outer transitions per state (plus, first, one leaving each top-level state of an
  exclusive chart on a simple guard, so that runs move between them) to any target whose
  lowest common proper ancestor with the source is not parallel (self-transitions,
  child-to-parent, parent-to-child, supertransitions in and out at any depth), inner
  transitions (to descendants, to history, leaf self-loops);
- guards built from the inputs, ``rand() < 0.5``, ``after``/``at`` on ticks, ``in()`` of a random
  state and the event ``e0``, combined with ``and``/``or``;
- every action (entry, during, exit, on, condition action, transition action, default actions)
  is ``acc = (acc * 31 + id) % 1000003`` with a unique id, so the output ``acc`` is a digest of
  the order in which actions ran; some during actions copy ``in()`` values into ``b0``/``b1``.

Targets and ``in()`` use full paths (absolute ``/A.B`` or the same without the slash; state
names are unique, so both resolve to the one state). The charts are valid by construction: a load
error is a bug of the generator (or of the loader). :meth:`Tree.parallel_pairs` lists the
(source, target) pairs the generator leaves out because their LCA is parallel, for the test that
the loader rejects them.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

from hypothesis import strategies as st

Draw = Callable[[st.SearchStrategy[Any]], Any]

MAX_STATES = 12
MAX_DEPTH = 3

DATA = """\
data:
  u0: {scope: input, type: bool}
  u1: {scope: input, type: bool}
  u2: {scope: input, type: bool}
  acc: {scope: output, type: int}
  b0: {scope: output, type: bool}
  b1: {scope: output, type: bool}
"""


@dataclass(eq=False)
class Node:
    """A state (or the chart, ``name == ""``) of a generated tree."""

    name: str
    parent: Node | None
    kind: str = "leaf"  # leaf | exclusive | parallel
    kids: list[Node] = field(default_factory=list)
    history: str | None = None
    order: int = 0  # order number among a parallel parent's children, 0 if none given
    actions: dict[str, str] = field(default_factory=dict)  # entry/during/exit -> code
    on: list[tuple[str, str]] = field(default_factory=list)  # (when, code)
    default: Node | None = None
    default_action: str | None = None
    transitions: list[dict[str, Any]] = field(default_factory=list)
    inner: list[dict[str, Any]] = field(default_factory=list)

    @property
    def path(self) -> str:
        if self.parent is None:
            return ""
        up = self.parent.path
        return f"{up}.{self.name}" if up else self.name

    def proper_ancestors(self) -> list[Node]:
        out, p = [], self.parent
        while p is not None:
            out.append(p)
            p = p.parent
        return out

    def depth(self) -> int:
        return len(self.proper_ancestors())

    def walk(self) -> Iterator[Node]:
        yield self
        for k in self.kids:
            yield from k.walk()

    def descendants(self) -> list[Node]:
        return [n for n in self.walk() if n is not self]


def lca(s: Node, t: Node) -> Node:
    """The lowest common proper ancestor (the chart node if none below it)."""
    theirs = set(map(id, t.proper_ancestors()))
    for a in s.proper_ancestors():
        if id(a) in theirs:
            return a
    raise AssertionError("nodes of different trees")


def valid_pair(s: Node, t: Node) -> bool:
    return lca(s, t).kind != "parallel"


class _Gen:
    def __init__(self, draw: Draw):
        self.draw = draw
        self.ids = 0
        self.count = 0

    def chance(self, p: float) -> bool:
        return bool(self.draw(st.integers(0, 19)) >= 20 - round(20 * p))

    def pick(self, options: list[Any]) -> Any:
        return self.draw(st.sampled_from(options))

    def act(self) -> str:
        self.ids += 1
        return f"acc = (acc * 31 + {self.ids}) % 1000003"

    # -------------------------------------------------------------- structure
    def tree(self) -> Node:
        root = Node("", None, kind=self.pick(["exclusive", "exclusive", "parallel"]))
        self.children(root, self.pick([2, 3] if root.kind == "exclusive" else [2, 1, 3]))
        return root

    def children(self, parent: Node, n: int) -> None:
        for _ in range(n):
            if self.count >= MAX_STATES:
                break
            self.count += 1
            node = Node(f"S{self.count}", parent)
            parent.kids.append(node)
            p_super = 0.8 if parent.kind == "parallel" else 0.45  # regions that can change
            if node.depth() < MAX_DEPTH and self.count < MAX_STATES - 1 and self.chance(p_super):
                kinds = ["exclusive"] if parent.kind == "parallel" else ["exclusive", "parallel"]
                node.kind = self.pick(kinds)
                self.children(node, self.pick([2, 1, 3]))
        if parent.kind == "parallel" and len(parent.kids) > 1 and self.chance(0.5):
            orders = self.draw(st.permutations(list(range(1, len(parent.kids) + 1))))
            for k, o in zip(parent.kids, orders, strict=True):
                k.order = o
        if parent.kind == "exclusive":
            parent.default = self.pick(parent.kids)
            if self.chance(0.4):
                parent.default_action = self.act()
            if parent.parent is not None:
                parent.history = (None, "shallow", "deep")[self.draw(st.integers(0, 5)) // 2]

    # ---------------------------------------------------------------- behaviour
    def path_text(self, n: Node) -> str:
        return ("/" if self.chance(0.5) else "") + n.path

    def guard(self, states: list[Node]) -> str:
        atoms = []
        for _ in range(self.draw(st.integers(1, 2))):
            kind = self.pick(["u", "u", "rand", "after", "at", "in", "notin"])
            if kind == "u":
                atoms.append(f"u{self.draw(st.integers(0, 2))}")
            elif kind == "rand":
                atoms.append("rand() < 0.5")
            elif kind in ("after", "at"):
                atoms.append(f"{kind}({self.draw(st.integers(1, 4))}, tick)")
            else:
                neg = "not " if kind == "notin" else ""
                atoms.append(f"{neg}in({self.path_text(self.pick(states))})")
        return f" {self.pick(['and', 'or'])} ".join(atoms)

    def transition(self, states: list[Node], target: dict[str, Any]) -> dict[str, Any]:
        tr = dict(target)
        if self.chance(0.25):
            tr["event"] = "e0"
        if self.chance(0.85):
            tr["condition"] = self.guard(states)
        if self.chance(0.3):
            tr["condition_action"] = self.act()
        if self.chance(0.5):
            tr["action"] = self.act()
        return tr

    def behaviour(self, root: Node) -> None:
        states = root.descendants()
        for s in states:
            for key, p in (("entry", 0.6), ("during", 0.5), ("exit", 0.5)):
                if self.chance(p):
                    s.actions[key] = self.act()
            if self.chance(0.2):
                out = self.pick(["b0", "b1"])
                probe = f"{out} = in({self.path_text(self.pick(states))})"
                s.actions["during"] = "\n".join(filter(None, [s.actions.get("during"), probe]))
            if self.chance(0.3):
                when = self.pick(["every(2, tick)", "after(2, tick)", "every(1, tick)"])
                s.on.append((when, self.act()))
            targets = [t for t in states if valid_pair(s, t)]
            away = [t for t in targets if t is not s and s not in t.proper_ancestors()]
            if s.parent is root and root.kind == "exclusive" and away:
                # a way out of every top-level state, so that runs visit several of them
                guard = self.pick(["u0", "u1", "u2", "rand() < 0.5", "after(2, tick)"])
                s.transitions.append(self.transition(states, {"to": self.path_text(
                    self.pick(away))}))
                s.transitions[-1]["condition"] = guard  # a simple guard that often holds
            for _ in range(self.pick([1, 2, 0, 3, 1]) if targets else 0):
                t = self.pick(self.weighted(s, targets))
                s.transitions.append(self.transition(states, {"to": self.path_text(t)}))
            if s.kind == "parallel":
                continue
            for _ in range(self.draw(st.integers(0, 2))):
                if s.kind == "leaf":
                    if self.chance(0.4):
                        s.inner.append(self.transition(states, {"to": self.path_text(s)}))
                elif s.history and self.chance(0.3):
                    s.inner.append(self.transition(states, {"to_history": True}))
                else:
                    d = self.pick(s.descendants())
                    rel = d.path[len(s.path) + 1:]
                    to = rel if self.chance(0.5) else self.path_text(d)
                    s.inner.append(self.transition(states, {"to": to}))
        if root.kind == "exclusive" and self.chance(0.4):
            root.default_action = self.act()

    def weighted(self, s: Node, targets: list[Node]) -> list[Node]:
        """Favour the interesting targets: itself, its parent, its children, its siblings."""
        near = [t for t in targets if t is s or t is s.parent or t.parent is s
                or t.parent is s.parent]
        return targets + near + near


# ----------------------------------------------------------------------- text
def _q(v: Any) -> str:
    return "true" if v is True else json.dumps(v)


def _flow(tr: dict[str, Any]) -> str:
    return "{" + ", ".join(f"{k}: {_q(v)}" for k, v in tr.items()) + "}"


def _state_lines(n: Node, ind: str) -> list[str]:
    out = [f"{ind}{n.name}:"]
    i = ind + "  "
    if n.order:
        out.append(f"{i}order: {n.order}")
    for key in ("entry", "during", "exit"):
        if key in n.actions:
            out.append(f"{i}{key}: {_q(n.actions[key])}")
    if n.on:
        out.append(f"{i}on:")
        out.extend(f"{i}  - {{when: {_q(w)}, do: {_q(c)}}}" for w, c in n.on)
    if n.kind != "leaf":
        if n.kind == "parallel" or n.name.endswith(("3", "6", "9")):
            out.append(f"{i}decomposition: {n.kind}")
        if n.history:
            out.append(f"{i}history: {n.history}")
        if n.default is not None:
            d: Any = {"to": n.default.name, "action": n.default_action}
            out.append(f"{i}default: " + (_flow(d) if n.default_action else n.default.name))
    for key, trs in (("transitions", n.transitions), ("inner", n.inner)):
        if trs:
            out.append(f"{i}{key}:")
            out.extend(f"{i}  - {_flow(t)}" for t in trs)
    if n.kids:
        out.append(f"{i}states:")
        for k in n.kids:
            out.extend(_state_lines(k, i + "  "))
    return out


@dataclass(eq=False)
class Tree:
    root: Node

    @property
    def states(self) -> list[Node]:
        return self.root.descendants()

    def text(self, extra: dict[str, list[dict[str, Any]]] | None = None) -> str:
        """The chart; ``extra`` adds transitions (state path -> transitions) at the end of a
        state's list (used to add an invalid one)."""
        saved = {}
        for path, trs in (extra or {}).items():
            node = next(s for s in self.states if s.path == path)
            saved[path] = list(node.transitions)
            node.transitions.extend(trs)
        try:
            r = self.root
            lines = ["chart: gen", "sample_time: 0.1", "events: [e0]", DATA.rstrip("\n")]
            if r.kind == "parallel":
                lines.append("decomposition: parallel")
            else:
                assert r.default is not None
                d: Any = {"to": r.default.name, "action": r.default_action}
                lines.append("default: " + (_flow(d) if r.default_action else r.default.name))
            lines.append("states:")
            for k in r.kids:
                lines.extend(_state_lines(k, "  "))
            return "\n".join(lines) + "\n"
        finally:
            for path, trs in saved.items():
                next(s for s in self.states if s.path == path).transitions = trs

    def parallel_pairs(self) -> list[tuple[Node, Node]]:
        """Every (source, target) pair whose lowest common proper ancestor is parallel."""
        return [(s, t) for s in self.states for t in self.states if not valid_pair(s, t)]


@st.composite
def trees(draw: Draw) -> Tree:
    g = _Gen(draw)
    root = g.tree()
    g.behaviour(root)
    return Tree(root)


def charts() -> st.SearchStrategy[str]:
    return trees().map(lambda t: t.text())
