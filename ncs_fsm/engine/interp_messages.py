"""Messages in the interpreted engines (design events-junctions-messages.md, 7.7 and 10).

The reference engine (:mod:`.instance`) and the IR-scalar path (:mod:`.ir_scalar`) keep each
message's queue as a plain Python list of ``(priority, data)`` entries in departure order (the
head leaves next), in a storage slot ``M::q``, with its capacity in ``M::cap``; the valid
message's data, its valid flag, the dropped count and an output message's frame are the
model's own keys (:mod:`ncs_fsm.chart.messages`). The compiled operations append their trace
labels (``receive(M)``, ``send(M)``, ``discard(M)``, ``forward(M, N)``, ``drop(M)``) to the list
in slot ``::__trace`` (None: no trace).

What the lowering does not do, the tick does: output frames are emptied before every tick,
and every valid message is destroyed at its end (:func:`begin_tick`, :func:`end_tick`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..chart.lang import ir
from ..chart.messages import MsgInfo, message_infos
from ..chart.model import ChartModel
from .failures import ChartRuntimeError

__all__ = ["TRACE_KEY", "MessageOps", "MsgLayout", "invalid_message", "message_layout"]

TRACE_KEY = "::__trace"
_PY = {"double": float, "int": int, "bool": bool}


def invalid_message(op: str, msg: str) -> str:
    """The run-time error of reading, discarding or forwarding a message that is not valid."""
    what = f"{op}({msg}): " if op else ""
    return f"{what}message '{msg}' is not valid (receive it first)"


@dataclass(frozen=True)
class MsgLayout:
    """The message storage keys an interpreted engine adds to its layout."""

    infos: dict[str, MsgInfo]
    keys: tuple[str, ...]  # to append to the storage keys: M::q, M::cap ..., ::__trace

    @property
    def any(self) -> bool:
        return bool(self.infos)


def message_layout(model: ChartModel) -> MsgLayout:
    infos = {m.name: m for m in message_infos(model)}
    keys = [k for m in infos.values() for k in (f"{m.name}::q", f"{m.name}::cap")]
    return MsgLayout(infos, (*keys, TRACE_KEY))


def init_messages(s: list[Any], index: Mapping[str, int], lay: MsgLayout,
                  params: Mapping[str, Any]) -> None:
    """Empty queues with their capacities (storage made before the first tick)."""
    for m in lay.infos.values():
        s[index[f"{m.name}::q"]] = []
        s[index[f"{m.name}::cap"]] = m.cap(params)
    s[index[TRACE_KEY]] = None


def begin_tick(s: list[Any], index: Mapping[str, int], lay: MsgLayout) -> None:
    """Empty every output message's frame (it holds the messages sent in the tick)."""
    for m in lay.infos.values():
        if m.output:
            s[index[m.n_key]] = 0
            s[index[f"{m.name}.valid"]][...] = False


def end_tick(s: list[Any], index: Mapping[str, int], lay: MsgLayout) -> None:
    """Destroy every valid message (E39)."""
    for m in lay.infos.values():
        if not m.output:
            s[index[m.valid_key]] = False


def enqueue(s: list[Any], index: Mapping[str, int], m: MsgInfo, values: Sequence[Any]) -> None:
    """Input messages arrived before a tick, in arrival order (each by the queue's rule; a full
    queue drops it and counts it in ``dropped(M)``)."""
    q, cap = s[index[f"{m.name}::q"]], s[index[f"{m.name}::cap"]]
    for v in values:
        fields = tuple(v) if len(m.fields) > 1 else (v,)
        if len(fields) != len(m.fields):
            raise ValueError(f"message '{m.name}' carries a packet: give (value, stamp, seq, "
                             "valid)")
        vals = tuple(_PY[k](x) for k, x in zip(m.kinds, fields, strict=True))
        if len(q) >= cap:
            s[index[m.dropped_key]] += 1
            continue
        q.insert(len(q) if m.queue == "fifo" else 0, (0, vals))


def queue_lengths(s: list[Any], index: Mapping[str, int], lay: MsgLayout) -> dict[str, int]:
    """Messages waiting in each queue (an output message: sent this tick)."""
    return {m.name: (s[index[m.n_key]] if m.output else len(s[index[f"{m.name}::q"]]))
            for m in lay.infos.values()}


def _position(q: list[tuple[Any, Any]], m: MsgInfo, prio: Any) -> int:
    """Where a new message goes: FIFO the tail, LIFO the head, priority after every message
    ranked the same or higher (ties leave in arrival order)."""
    if m.queue == "fifo":
        return len(q)
    if m.queue == "lifo":
        return 0
    pos = 0
    for p, _v in q:
        if (p > prio) if not m.descending else (p < prio):
            break
        pos += 1
    return pos


class MessageOps:
    """The message operations of :class:`~.interp.Compiler` (a mixin)."""

    slots: Any
    line: int
    msg_infos: dict[str, MsgInfo] = {}

    def _trace_slot(self) -> int:
        return int(self.slots[TRACE_KEY])

    def _Receive(self, e: ir.Receive) -> Any:
        m = self.msg_infos[e.msg]
        sl = self.slots
        qi, vi, tr = sl[f"{m.name}::q"], sl[m.valid_key], self._trace_slot()
        data = [sl[k] for k in m.data_keys]
        pi = sl[m.prio_key] if m.prio_kind is not None else -1
        label = f"receive({m.name})"

        def receive(s: list[Any]) -> bool:
            if s[vi]:
                return True
            q = s[qi]
            if not q:
                return False
            prio, vals = q.pop(0)
            for i, x in zip(data, vals, strict=True):
                s[i] = x
            if pi >= 0:
                s[pi] = prio
            s[vi] = True
            if s[tr] is not None:
                s[tr].append(label)
            return True
        return receive

    def _MsgQuery(self, e: ir.MsgQuery) -> Any:
        m = self.msg_infos[e.msg]
        sl = self.slots
        if e.op == "isvalid":
            vi = sl[m.valid_key]
            return lambda s: s[vi]
        if e.op == "dropped":
            di = sl[m.dropped_key]
            return lambda s: s[di]
        if m.output:
            ni = sl[m.n_key]
            return lambda s: s[ni]
        qi = sl[f"{m.name}::q"]
        return lambda s: len(s[qi])

    def _MsgData(self, e: ir.MsgData) -> Any:
        vi, ki, line = self.slots[f"{e.msg}::valid"], self.slots[e.key], self.line
        text = invalid_message("", e.msg)

        def read(s: list[Any]) -> Any:
            if not s[vi]:
                raise ChartRuntimeError(text, line)
            return s[ki]
        return read

    def msg_stmt(self, x: ir.Stmt) -> Any:
        """Enqueue, Emit, Discard or Forward."""
        sl, line = self.slots, self.line
        tr = self._trace_slot()
        if isinstance(x, ir.Discard):
            vi, label = sl[f"{x.msg}::valid"], f"discard({x.msg})"
            text = invalid_message("discard", x.msg)

            def discard(s: list[Any]) -> None:
                if not s[vi]:
                    raise ChartRuntimeError(text, line)
                s[vi] = False
                if s[tr] is not None:
                    s[tr].append(label)
            return discard
        if isinstance(x, ir.Forward):
            src, dst = self.msg_infos[x.msg], self.msg_infos[x.dst]
            put = self._put(dst, src)
            vi, label = sl[src.valid_key], f"forward({src.name}, {dst.name})"
            text = invalid_message("forward", src.name)

            def forward(s: list[Any]) -> None:
                if not s[vi]:
                    raise ChartRuntimeError(text, line)
                if s[tr] is not None:
                    s[tr].append(label)
                put(s)
                s[vi] = False
            return forward
        assert isinstance(x, ir.Enqueue | ir.Emit)
        m = self.msg_infos[x.msg]
        put = self._put(m, m)
        label = f"send({m.name})"

        def send(s: list[Any]) -> None:
            if s[tr] is not None:
                s[tr].append(label)
            put(s)
        return send

    def _put(self, m: MsgInfo, src: MsgInfo) -> Any:
        """Insert ``src``'s current data (and priority) into ``m``'s queue or frame."""
        sl, line, tr = self.slots, self.line, self._trace_slot()
        data = [sl[k] for k in src.data_keys]
        di, drop = sl[m.dropped_key], f"drop({m.name})"
        if m.output:
            ni, cap = sl[m.n_key], sl[f"{m.name}::cap"]
            frame = [sl[k] for k in m.frame_keys]
            valid = sl[f"{m.name}.valid"]

            def emit(s: list[Any]) -> None:
                n = s[ni]
                if n >= s[cap]:
                    s[di] += 1
                    if s[tr] is not None:
                        s[tr].append(drop)
                    return
                for f, i in zip(frame, data, strict=True):
                    s[f][n] = s[i]
                s[valid][n] = True
                s[ni] = n + 1
            return emit
        qi, cap = sl[f"{m.name}::q"], sl[f"{m.name}::cap"]
        pi = sl[src.prio_key] if src.prio_kind is not None else \
            sl[m.prio_key] if m.prio_kind is not None else -1
        double = m.prio_kind == "double"  # an int priority forwarded here becomes a double
        text = f"send({m.name}): the priority is nan"

        def put(s: list[Any]) -> None:
            q = s[qi]
            prio = s[pi] if pi >= 0 else 0
            if double:
                prio = float(prio)
                if math.isnan(prio):
                    raise ChartRuntimeError(text, line)
            if len(q) >= s[cap]:
                s[di] += 1
                if s[tr] is not None:
                    s[tr].append(drop)
                return
            q.insert(_position(q, m, prio), (prio, tuple(s[i] for i in data)))
        return put
