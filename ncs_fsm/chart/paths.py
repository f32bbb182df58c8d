"""State paths: their syntax and their resolution to full paths (docs/design/hierarchy.md, 6).

A path is state names joined by dots (``Connected.WaitAck``), optionally after one leading ``/``
that makes it absolute (resolved from the chart, with no search). A relative path is resolved the
way Stateflow resolves the argument of ``in()`` (its page "Check State Activity by Using the in
Operator"): the search starts at a *scope* (a state, or the chart), the path is matched below the
scope and below every ancestor of it up to the chart, every match is collected, and exactly one
must be found. The same rule serves ``to:``, ``default:`` and ``in()``; only their scopes differ
(the loader chooses them).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from ..errors import did_you_mean

PATH_RE = re.compile(r"/?[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")
BAD_SYNTAX = "is not a state path (names joined by '.', optionally starting with '/')"
# Did-you-mean compares the unknown path with every spelling valid at its place; over one file
# it compares at most this many in all, so that a file of many states and many unknown paths
# stays fast to check (the later unknown paths are reported without a suggestion).
SUGGEST_BUDGET = 200_000


@dataclass(frozen=True)
class Resolved:
    """The outcome of a resolution: the full path, or None and the message saying why."""

    path: str | None
    problem: str = ""


class StateTree:
    """The state paths of one chart: parents and children (in file order), with the chart as
    the root (written ``""`` or None)."""

    def __init__(self, children: Mapping[str, Iterable[str]]):
        """``children``: for the chart (key ``""``) and for every state (its full path), the
        full paths of its children."""
        self.kids: dict[str, tuple[str, ...]] = {k: tuple(v) for k, v in children.items()}
        self._spellings: dict[str, list[str]] = {}
        self.budget = SUGGEST_BUDGET
        self.kids.setdefault("", ())
        self.parent: dict[str, str] = {}
        for p, cs in list(self.kids.items()):
            for c in cs:
                self.parent[c] = p
                self.kids.setdefault(c, ())

    def __contains__(self, path: object) -> bool:
        return path in self.parent

    def chain(self, scope: str | None) -> list[str]:
        """The scope and its ancestors, innermost first, ending with the chart (``""``)."""
        out = []
        cur = scope or ""
        while cur:
            out.append(cur)
            cur = self.parent[cur]
        out.append("")
        return out

    def below(self, level: str, parts: list[str]) -> str | None:
        """The state reached from ``level`` by the names ``parts``, or None."""
        cur = level
        for name in parts:
            nxt = f"{cur}.{name}" if cur else name
            if nxt not in self.parent or self.parent[nxt] != cur:
                return None
            cur = nxt
        return cur

    def matches(self, text: str, scope: str | None) -> list[str]:
        """Every full path ``text`` names from ``scope`` (an absolute path: at most one)."""
        if text.startswith("/"):
            hit = self.below("", text[1:].split("."))
            return [hit] if hit is not None else []
        parts = text.split(".")
        out: list[str] = []
        for level in self.chain(scope):
            hit = self.below(level, parts)
            if hit is not None and hit not in out:
                out.append(hit)
        return out

    def spellings(self, scope: str | None) -> list[str]:
        """Every relative spelling that names a state from ``scope`` (for did-you-mean)."""
        got = self._spellings.get(scope or "")
        if got is not None:
            return got
        out: list[str] = []
        for level in self.chain(scope):
            cut = len(level) + 1 if level else 0
            out.extend(p[cut:] for p in self.descendants(level))
        got = self._spellings[scope or ""] = list(dict.fromkeys(out))
        return got

    def descendants(self, level: str) -> list[str]:
        """The states below ``level`` (the chart: ``""``), in pre-order."""
        out: list[str] = []
        stack = list(reversed(self.kids.get(level, ())))
        while stack:
            p = stack.pop()
            out.append(p)
            stack.extend(reversed(self.kids.get(p, ())))
        return out

    def shortest(self, path: str, scope: str | None) -> str:
        """The shortest spelling naming only ``path`` from ``scope`` (else the absolute one)."""
        names = path.split(".")
        for k in range(1, len(names) + 1):
            text = ".".join(names[-k:])
            if self.matches(text, scope) == [path]:
                return text
        return "/" + path

    def suggest(self, text: str, scope: str | None) -> str:
        """Did-you-mean for a path naming nothing (design 6.5): the closest spelling valid at
        ``scope``, else the states whose path ends with ``text`` (a name given without its
        superstate), spelled as they must be written there."""
        if text.startswith("/"):
            choices = ["/" + p for p in self.descendants("")]
        else:
            choices = self.spellings(scope)
        self.budget -= len(choices)
        if self.budget < 0:
            return ""  # enough suggestions made for one file (see SUGGEST_BUDGET)
        hint = did_you_mean(text, choices)
        if hint.startswith("; did you mean"):
            return hint
        tail = text.lstrip("/")
        ends = [p for p in self.descendants("") if p.endswith("." + tail)]
        if ends:
            ways = [("/" + p) if text.startswith("/") else self.shortest(p, scope)
                    for p in ends[:3]]
            return "; did you mean " + " or ".join(f"'{w}'" for w in ways) + "?"
        return hint

    def resolve(self, text: str, scope: str | None) -> Resolved:
        """``text`` resolved from ``scope`` (a state's full path, or None/"" for the chart)."""
        if not PATH_RE.fullmatch(text):
            return Resolved(None, f"'{text}' {BAD_SYNTAX}")
        found = self.matches(text, scope)
        if len(found) == 1:
            return Resolved(found[0])
        if not found:
            return Resolved(None, f"unknown state '{text}'" + self.suggest(text, scope))
        named = " and ".join(f"'/{p}'" for p in found)
        ways = " or ".join(f"'{self.shortest(p, scope)}'" for p in found)
        return Resolved(None, f"'{text}' is ambiguous here: it names {named}; write {ways}")

    # ---------------------------------------------------------------- structure
    def ancestors(self, path: str) -> list[str]:
        """The proper ancestors of ``path``, innermost first (the chart excluded)."""
        return self.chain(self.parent[path])[:-1]

    def is_inside(self, path: str, container: str) -> bool:
        """Whether ``path`` is ``container`` or below it (the chart ``""`` contains all)."""
        return not container or path == container or path.startswith(container + ".")

    def lca(self, a: str, b: str) -> str:
        """The lowest common *proper* ancestor of ``a`` and ``b`` (``""``: the chart): the
        lowest state strictly containing both (design 7.4)."""
        up = self.parent[a]
        while up and not (self.is_inside(b, up) and b != up):
            up = self.parent[up]
        return up

    def child_toward(self, level: str, path: str) -> str:
        """The child of ``level`` on the way down to ``path`` (which is strictly below it)."""
        cur = path
        while self.parent[cur] != level:
            cur = self.parent[cur]
        return cur


def place_of(path: str) -> str:
    """The YAML place of the state at ``path``: ``states.P.states.A``."""
    return "states." + ".states.".join(path.split("."))
