"""Messages in the batch engine: queues over lanes (design events-junctions-messages.md, 9.4).

Each input or local message ``M`` has its queue as ``(lanes, capacity)`` arrays ``M::q.<field>``
(``M::q`` for a scalar message) and ``M::qp`` (priorities), kept in departure order (slot 0
leaves next), with the length ``M::n`` per lane; an output message's frame is the datum's own
``(lanes, capacity)`` packet arrays with its fill in ``M::n``. Every operation runs on the lanes
of its mask only, vectorised: an insert is a shifted gather of the rows of the lanes inserting
(the position per lane: FIFO the length, LIFO 0, priority the number of queued messages ranked
the same or higher), a dequeue shifts those rows left by one. Trace labels are appended with
the mask of the lanes they happened in, as the tick program's ``Do`` labels are.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..chart.lang import ir
from ..chart.messages import MsgInfo, message_infos
from ..chart.model import ChartModel
from ..errors import Diagnostic
from .batch_lanes import NP, BatchChartError, BatchRuntimeError, BatchSlots, mark_dirty
from .interp_messages import invalid_message

__all__ = ["BatchMessageOps", "queue_keys", "init_queues", "begin_tick", "end_tick",
           "enqueue_lanes", "enqueue_frame", "queue_lengths"]


def queue_keys(model: ChartModel) -> list[tuple[str, str, MsgInfo]]:
    """(key, kind, message) of every queue array the batch storage holds."""
    out = []
    for m in message_infos(model):
        if m.output:
            continue
        out += [(f"{m.name}::q{f}", k, m) for f, k in zip(m.fields, m.kinds, strict=True)]
        if m.prio_kind is not None:
            out.append((f"{m.name}::qp", m.prio_kind, m))
    return out


def init_queues(S: list[Any], index: Mapping[str, int], model: ChartModel, lanes: int,
                params: Mapping[str, np.ndarray]) -> None:
    for key, kind, m in queue_keys(model):
        if isinstance(m.capacity, str) and not (params[m.capacity] == params[m.capacity][0]).all():
            d = model.datum(m.name)
            raise BatchChartError(Diagnostic(
                model.file, d.line, "batch engine",
                f"parameter '{m.capacity}' is the capacity of message '{m.name}', so it must be "
                "the same in every lane; run lanes of different capacities as separate batches"))
        cap = m.cap({p: v[0] for p, v in params.items()})
        S[index[key]] = np.zeros((lanes, cap), NP[kind])


def _lane(v: Any, n: int) -> np.ndarray:
    """A fresh (L,) copy of a slot's value (a lane-uniform numpy scalar is broadcast)."""
    return v.copy() if np.ndim(v) == 1 else np.full(n, v)


def _view(v: Any, n: int) -> np.ndarray:
    """A slot's value as an (L,) array, to read only (not copied when it is one)."""
    return v if np.ndim(v) == 1 else np.full(n, v)


def _trace(S: list[Any], sl: BatchSlots, label: str, m: np.ndarray) -> None:
    tr = S[sl.tr]
    if tr is not None:
        tr.append((label, False, m))


def _fail(S: list[Any], sl: BatchSlots, bad: np.ndarray, text: str, line: int) -> None:
    lane = int(S[sl.lid][int(np.argmax(bad))])
    raise BatchRuntimeError(f"{text} in lane {lane}", line)


def insert(S: list[Any], sl: BatchSlots, m: MsgInfo, mask: np.ndarray, vals: list[Any],
           prio: Any, line: int) -> None:
    """Insert one message per lane of ``mask`` (``vals``: per field, (L,) values; ``prio``:
    (L,) priorities or None) into ``m``'s queue or frame; full lanes drop it (``drop(M)``).
    A nan priority is an error in any lane of ``mask``, full or not, as in the interpreted
    engines (the first such lane is named)."""
    L = S[sl.nl]
    n = _view(S[sl[m.n_key]], L)
    keys = m.frame_keys if m.output else tuple(f"{m.name}::q{f}" for f in m.fields)
    arrays = [S[sl[k]] for k in keys]
    cap = arrays[0].shape[1]
    if m.prio_kind == "double" and prio is not None:  # refused before a full queue drops it
        pv = _view(prio, L)
        bad = mask & (pv != pv)
        if np.count_nonzero(bad):
            _fail(S, sl, bad, f"send({m.name}): the priority is nan", line)
    full = mask & (n >= cap)
    if np.count_nonzero(full):
        S[sl[m.dropped_key]] = _view(S[sl[m.dropped_key]], L) + full
        _trace(S, sl, f"drop({m.name})", full)
    ins = mask & ~full
    if not np.count_nonzero(ins):
        return
    rows = ins.nonzero()[0]
    at = n[rows]
    if m.output or m.queue == "fifo":  # at the tail: no shift
        for a, v in zip(arrays, vals, strict=True):
            a[rows, at] = _rows(v, rows)
        if m.output:
            S[sl[f"{m.name}.valid"]][rows, at] = True
            for k in keys:
                mark_dirty(S, sl[k], sl)
        S[sl[m.n_key]] = n + ins
        return
    vals = [_rows(v, rows) for v in vals]
    if m.prio_kind is not None:
        arrays.append(S[sl[f"{m.name}::qp"]])
        p = np.asarray(_rows(prio, rows) if prio is not None else 0)
        vals.append(p)
    J = np.arange(cap)[None, :]
    if m.queue == "lifo":
        pos = np.zeros(rows.size, np.int64)
    else:
        qp = arrays[-1][rows]
        pc = p[:, None] if p.ndim else p
        ranked = (qp >= pc) if m.descending else (qp <= pc)
        pos = np.count_nonzero(ranked & (at[:, None] > J), axis=1)
    P = pos[:, None]
    src = np.maximum(np.where(J < P, J, J - 1), 0)
    here = J == P
    rr = rows[:, None]
    for a, v in zip(arrays, vals, strict=True):
        a[rows] = np.where(here, v[:, None] if np.ndim(v) else v, a[rr, src])
    S[sl[m.n_key]] = n + ins


def _rows(v: Any, rows: np.ndarray) -> Any:
    """The values of ``rows`` of a per-lane value (a lane-uniform scalar stays a scalar)."""
    return v[rows] if np.ndim(v) else v


class BatchMessageOps:
    """The message operations of :class:`~.batch_compile.BatchCompiler` (a mixin)."""

    sl: BatchSlots
    line: int
    msg_infos: dict[str, MsgInfo] = {}

    def _Receive(self, e: ir.Receive) -> Any:
        m, sl = self.msg_infos[e.msg], self.sl
        vi, ni, nl = sl[m.valid_key], sl[m.n_key], sl.nl
        pairs = [(sl[f"{m.name}::q{f}"], sl[k]) for f, k in zip(m.fields, m.data_keys,
                                                                  strict=True)]
        if m.prio_kind is not None:
            pairs.append((sl[f"{m.name}::qp"], sl[m.prio_key]))
        label = f"receive({m.name})"

        def receive(S: list[Any], mask: np.ndarray) -> Any:
            valid = S[vi]
            n = S[ni]
            take = mask & ~valid & (n > 0)
            if not np.count_nonzero(take):
                return valid
            L = S[nl]
            rows = take.nonzero()[0]
            for qi, di in pairs:
                q = S[qi]
                d = _lane(S[di], L)
                d[rows] = q[rows, 0]
                S[di] = d
                q[rows, :-1] = q[rows, 1:]
            S[ni] = _view(n, L) - take
            S[vi] = valid = valid | take
            _trace(S, sl, label, take)
            return valid
        return receive

    def _MsgQuery(self, e: ir.MsgQuery) -> Any:
        m, sl = self.msg_infos[e.msg], self.sl
        i = sl[{"isvalid": m.valid_key, "dropped": m.dropped_key, "length": m.n_key}[e.op]]
        return lambda S, mask: S[i]

    def _MsgData(self, e: ir.MsgData) -> Any:
        sl, line = self.sl, self.line
        vi, ki = sl[f"{e.msg}::valid"], sl[e.key]
        text = invalid_message("", e.msg)

        def read(S: list[Any], mask: np.ndarray) -> Any:
            bad = mask & ~S[vi]
            if np.count_nonzero(bad):
                _fail(S, sl, bad, text, line)
            return S[ki]
        return read

    def msg_stmt(self, x: ir.Stmt) -> Any:
        sl, line = self.sl, self.line
        if isinstance(x, ir.Discard | ir.Forward):
            src = self.msg_infos[x.msg]
            vi = sl[src.valid_key]
            op = "discard" if isinstance(x, ir.Discard) else "forward"
            text = invalid_message(op, src.name)
            dst = self.msg_infos[x.dst] if isinstance(x, ir.Forward) else None
            label = f"discard({src.name})" if dst is None else f"forward({src.name}, {dst.name})"
            data = [sl[k] for k in src.data_keys]
            pk = src.prio_key if src.prio_kind is not None else \
                dst.prio_key if dst is not None and dst.prio_kind is not None else None
            pi = sl[pk] if pk is not None else -1

            def done(S: list[Any], mask: np.ndarray) -> None:
                valid = S[vi]
                bad = mask & ~valid
                if np.count_nonzero(bad):
                    _fail(S, sl, bad, text, line)
                _trace(S, sl, label, mask)
                if dst is not None:
                    insert(S, sl, dst, mask, [S[i] for i in data], S[pi] if pi >= 0 else None,
                           line)
                S[vi] = valid & ~mask
            return done
        assert isinstance(x, ir.Enqueue | ir.Emit)
        m = self.msg_infos[x.msg]
        data = [sl[k] for k in m.data_keys]
        pi = sl[m.prio_key] if m.prio_kind is not None else -1
        label = f"send({m.name})"

        def send(S: list[Any], mask: np.ndarray) -> None:
            _trace(S, sl, label, mask)
            insert(S, sl, m, mask, [S[i] for i in data], S[pi] if pi >= 0 else None, line)
        return send


# ----------------------------------------------------------------- the tick and the API
def begin_tick(S: list[Any], sl: BatchSlots, infos: Sequence[MsgInfo]) -> None:
    """Empty every output message's frame."""
    L = S[sl.nl]
    for m in infos:
        if m.output:
            S[sl[m.n_key]] = np.zeros(L, np.int64)
            i = sl[f"{m.name}.valid"]
            S[i][...] = False
            mark_dirty(S, i, sl)


def end_tick(S: list[Any], sl: BatchSlots, infos: Sequence[MsgInfo]) -> None:
    """Destroy every valid message."""
    L = S[sl.nl]
    for m in infos:
        if not m.output:
            S[sl[m.valid_key]] = np.zeros(L, bool)


def enqueue_lanes(S: list[Any], sl: BatchSlots, m: MsgInfo, values: Any) -> None:
    """Input messages before a tick: one list of data values for every lane, or one list per
    lane (packets as (value, stamp, seq, valid) tuples), in arrival order."""
    L = S[sl.nl]
    per_lane = [list(v) for v in values] if len(values) == L and all(
        isinstance(v, list | tuple) and not _is_one(m, v) for v in values) else \
        [list(values)] * L
    depth = max((len(v) for v in per_lane), default=0)
    for j in range(depth):
        mask = np.array([len(v) > j for v in per_lane])
        cols: list[list[Any]] = [[0] * L for _ in m.fields]
        for lane, v in enumerate(per_lane):
            if len(v) > j:
                item = tuple(v[j]) if len(m.fields) > 1 else (v[j],)
                if len(item) != len(m.fields):
                    raise ValueError(f"message '{m.name}' carries a packet: give (value, stamp, "
                                     "seq, valid)")
                for f, x in enumerate(item):
                    cols[f][lane] = x
        vals = [np.asarray(c, NP[k]) for c, k in zip(cols, m.kinds, strict=True)]
        insert(S, sl, m, mask, vals, None, 0)


def _is_one(m: MsgInfo, v: Any) -> bool:
    """Whether ``v`` is one packet (a 4-tuple of numbers) rather than a lane's list."""
    return len(m.fields) > 1 and len(v) == 4 and not any(isinstance(x, list | tuple) for x in v)


def enqueue_frame(S: list[Any], sl: BatchSlots, m: MsgInfo, frame: Any,
                  lanes: np.ndarray) -> None:
    """The valid slots of a packet frame ((L,) or (L, W) fields), in slot order, in the lanes
    of ``lanes`` (a diagram wire, before the receiver's tick)."""
    fields = [np.asarray(a) for a in frame]
    if fields[0].ndim == 1:
        fields = [a[:, None] for a in fields]
    for j in range(fields[0].shape[1]):
        mask = lanes & fields[3][:, j].astype(bool)
        if np.count_nonzero(mask):
            insert(S, sl, m, mask, [a[:, j] for a in fields], None, 0)


def queue_lengths(S: list[Any], sl: BatchSlots, infos: Sequence[MsgInfo]) -> dict[str, Any]:
    L = S[sl.nl]
    return {m.name: _lane(S[sl[m.n_key]], L) for m in infos}

