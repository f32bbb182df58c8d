"""Message operations in the action language (design events-junctions-messages.md, 5.5, 6.2).

``M.data`` (``M.data.stamp`` for a packet message), ``M.priority``, ``send(M)``, ``receive(M)``,
``discard(M)``, ``forward(M, N)``, ``isvalid(M)``, ``length(M)`` and ``dropped(M)``, checked
against each message's scope and typed into the IR nodes of :mod:`.ir`. A mixin of the
expression and statement checkers (:mod:`.parse_expr`, :mod:`.parse`).

Message operations are allowed inside ``functions:`` (unlike ``send(E)`` of an event): they run
no nested dispatch, so no early return depends on the action they are in.
"""

from __future__ import annotations

import ast
from typing import Any

from ...errors import did_you_mean
from ..model import PACKET_FIELDS, DataDecl
from .ir import (
    BOOL,
    INT,
    Assign,
    Discard,
    Emit,
    Enqueue,
    Expr,
    Forward,
    Load,
    MsgData,
    MsgQuery,
    Receive,
    Stmt,
    VType,
    vtype_of,
)

MSG_EXPRS = ("receive", "isvalid", "length", "dropped")
MSG_STMTS = ("discard", "forward")
_INPUT_ONLY = ("receive", "isvalid", "discard")

__all__ = ["MSG_EXPRS", "MSG_STMTS", "MessageChecker"]


class MessageChecker:
    """Message names, attributes and calls (the host class supplies ``c``, ``err``, ``line``)."""

    c: Any
    err: Any
    line: Any

    # ----------------------------------------------------------------- helpers
    def message(self, node: ast.AST) -> DataDecl | None:
        """The message datum ``node`` names (a plain name), or None."""
        if isinstance(node, ast.Name) and node.id not in self.c.locals:
            d = self.c.scope.data.get(node.id)
            if d is not None and d.message is not None:
                return d
        return None

    def _msg_arg(self, node: ast.Call, name: str, n: int) -> list[DataDecl]:
        usage = f"{name}() takes {'a message' if n == 1 else 'two messages'}, e.g. " + \
            (f"{name}(M)" if n == 1 else f"{name}(M, N)")
        if node.keywords or len(node.args) != n:
            raise self.err(node, usage)
        out = []
        for a in node.args:
            d = self.message(a)
            if d is None:
                if not isinstance(a, ast.Name):
                    raise self.err(a, usage)
                names = [x.name for x in self.c.scope.data.values() if x.message is not None]
                hint = did_you_mean(a.id, names) if names else ""
                known = a.id in self.c.scope.data
                raise self.err(a, (f"'{a.id}' is not a message" if known else
                                   f"unknown message '{a.id}'")
                               + (hint if hint.startswith("; did you mean") else
                                  "; declare it under 'data:' with a 'message:' key"))
            out.append(d)
        return out

    def _no_output(self, node: ast.AST, d: DataDecl, what: str) -> None:
        if d.scope == "output":
            raise self.err(node, f"'{d.name}' is an output message: it is sent, not {what}")

    # ------------------------------------------------------------- expressions
    def msg_name_error(self, node: ast.AST, d: DataDecl) -> Exception:
        return self.err(node, f"'{d.name}' is a message, not a value: read its data as "
                              f"{d.name}.data, test it with receive({d.name}) or "
                              f"isvalid({d.name})")

    def msg_target(self, target: ast.expr) -> None:
        """Refuse an assignment to a message itself (``M = ...``, ``M[i] = ...``, ``M += ...``),
        which would write no part of it: only its data and priority are written."""
        name = target.value if isinstance(target, ast.Subscript) else target
        d = self.message(name)
        if d is None:
            return
        if d.scope == "input":
            raise self.err(target, f"'{d.name}' is an input message, not a value: it is "
                                   f"received, not assigned; read its data as {d.name}.data "
                                   f"after receive({d.name})")
        raise self.err(target, f"'{d.name}' is a message, not a value: write its data as "
                               f"{d.name}.data = ... and send it with send({d.name})")

    def msg_attr(self, node: ast.Attribute) -> Expr | None:
        """``M.data``, ``M.data.field``, ``M.priority`` read (None: not a message)."""
        base = node.value
        if isinstance(base, ast.Attribute) and base.attr == "data":
            d = self.message(base.value)
            if d is None:
                return None
            if d.dtype != "packet":
                raise self.err(node, f"'{d.name}' carries {d.dtype}: {d.name}.data has no "
                                     f"field '{node.attr}'")
            if node.attr not in PACKET_FIELDS:
                raise self.err(node, f"packet '{d.name}.data' has no field '{node.attr}'"
                               + did_you_mean(node.attr, list(PACKET_FIELDS)))
            self._readable(node, d)
            return MsgData(d.name, f"{d.name}::data.{node.attr}",
                           vtype_of(PACKET_FIELDS[node.attr]))
        d = self.message(base)
        if d is None:
            return None
        key, t = self._attr(node, d)
        self._readable(node, d)
        if d.dtype == "packet" and node.attr == "data":
            raise self.err(node, f"'{d.name}.data' is a packet: use a field "
                                 f"({', '.join(PACKET_FIELDS)}), or copy it whole")
        return MsgData(d.name, key, t)

    def _readable(self, node: ast.AST, d: DataDecl) -> None:
        if d.scope == "output":
            raise self.err(node, f"'{d.name}' is an output message: its data is written and "
                                 "sent, not read")

    def _attr(self, node: ast.Attribute, d: DataDecl) -> tuple[str, VType]:
        assert d.message is not None
        if node.attr == "data":
            kind = "int" if d.dtype == "enum" else d.dtype
            return f"{d.name}::data", vtype_of(kind) if kind != "packet" else INT
        if node.attr == "priority":
            if d.message.queue != "priority":
                raise self.err(node, f"'{d.name}' has no priority: only a message with queue: "
                                     "priority has one")
            return f"{d.name}::prio", vtype_of(d.message.priority_type or "int")
        choices = ["data"] + (["priority"] if d.message.queue == "priority" else [])
        hint = did_you_mean(node.attr, choices)
        raise self.err(node, f"message '{d.name}' has no '{node.attr}'"
                       + (hint if hint.startswith("; did you mean") else
                          f" (it has {', '.join(choices)})"))

    def msg_call(self, node: ast.Call, name: str) -> Expr:
        """receive/isvalid/length/dropped(M)."""
        (d,) = self._msg_arg(node, name, 1)
        if name in _INPUT_ONLY:
            self._no_output(node, d, "received")
        if name == "receive":
            return Receive(d.name, BOOL)
        op = {"isvalid": "isvalid", "length": "length", "dropped": "dropped"}[name]
        return MsgQuery(op, d.name, BOOL if op == "isvalid" else INT)  # type: ignore[arg-type]

    # -------------------------------------------------------------- statements
    def msg_send(self, node: ast.Call, line: int) -> Stmt | None:
        """``send(M)`` of a message (None: the argument is not a message)."""
        if len(node.args) != 1 or node.keywords:
            if node.args and self.message(node.args[0]) is not None:
                raise self.err(node, "send() of a message takes the message only: send(M)")
            return None
        d = self.message(node.args[0])
        if d is None:
            return None
        if d.scope == "input":
            raise self.err(node, f"'{d.name}' is an input message: it can be received, "
                                 "discarded, forwarded, not sent")
        return Emit(d.name, line) if d.scope == "output" else Enqueue(d.name, line)

    def msg_stmt(self, node: ast.Call, name: str, line: int) -> Stmt:
        """``discard(M)`` or ``forward(M, N)``."""
        if name == "discard":
            (d,) = self._msg_arg(node, name, 1)
            self._no_output(node, d, "discarded")
            return Discard(d.name, line)
        src, dst = self._msg_arg(node, name, 2)
        self._no_output(node, src, "forwarded")
        if dst.scope == "input":
            raise self.err(node.args[1], f"forward({src.name}, {dst.name}): '{dst.name}' is an "
                                         "input message; forward to a local or output message")
        if src.dtype != dst.dtype or src.values != dst.values:
            raise self.err(node, f"forward({src.name}, {dst.name}): '{src.name}' carries "
                                 f"{src.dtype}, '{dst.name}' carries {dst.dtype}")
        if src.name == dst.name:
            raise self.err(node, f"forward({src.name}, {dst.name}): a message cannot be "
                                 "forwarded to itself; send it again with send()")
        if _priority_type(src) == "double" and _priority_type(dst) == "int":
            raise self.err(node, f"forward({src.name}, {dst.name}): '{src.name}' has double "
                                 f"priorities, '{dst.name}' int ones; declare {dst.name}'s "
                                 "priority type: double (a double does not become an int)")
        return Forward(src.name, dst.name, line)

    def msg_lvalue(self, target: ast.Attribute) -> tuple[str, Expr | None, VType] | None:
        """The key written by ``M.data = ...``, ``M.data.f = ...``, ``M.priority = ...``."""
        base = target.value
        if isinstance(base, ast.Attribute) and base.attr == "data":
            d = self.message(base.value)
            if d is None:
                return None
            self._writable(target, d)
            if d.dtype != "packet" or target.attr not in PACKET_FIELDS:
                raise self.err(target, f"'{d.name}.data' has no field '{target.attr}'"
                               + (did_you_mean(target.attr, list(PACKET_FIELDS))
                                  if d.dtype == "packet" else ""))
            return f"{d.name}::data.{target.attr}", None, vtype_of(PACKET_FIELDS[target.attr])
        d = self.message(base)
        if d is None:
            return None
        self._writable(target, d)
        key, t = self._attr(target, d)
        if d.dtype == "packet" and target.attr == "data":
            raise self.err(target, f"'{d.name}.data' is a packet: assign another packet "
                                   "(M.data = p) or its fields one by one")
        return key, None, t

    def _writable(self, node: ast.AST, d: DataDecl) -> None:
        if d.scope == "input":
            raise self.err(node, f"'{d.name}' is an input message: its data is read-only")

    def msg_packet(self, node: ast.expr, target: bool) -> DataDecl | None:
        """``M.data`` of a packet message as a whole packet (a copy's source or target): a
        stand-in declaration whose keys are ``M::data.value`` ... (None: not one)."""
        if not (isinstance(node, ast.Attribute) and node.attr == "data"):
            return None
        d = self.message(node.value)
        if d is None or d.dtype != "packet":
            return None
        if target:
            self._writable(node, d)
        else:
            self._readable(node, d)
        return DataDecl(f"{d.name}::data", "local", "packet", None, None)


def checked_copy(stmts: list[Stmt], msg: str) -> list[Stmt]:
    """A whole-packet copy from message ``msg``'s data: its loads become checked reads."""
    out: list[Stmt] = []
    for x in stmts:
        if isinstance(x, Assign) and isinstance(x.value, Load) \
                and x.value.key.startswith(f"{msg}::data."):
            x = Assign(x.key, x.index, MsgData(msg, x.value.key, x.value.type), x.line, x.cast)
        out.append(x)
    return out


def _priority_type(d: DataDecl) -> str | None:
    """The type of a priority queue's priorities (None: not a priority queue)."""
    assert d.message is not None
    return d.message.priority_type if d.message.queue == "priority" else None
