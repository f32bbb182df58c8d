"""Input messages in the compiled chart harness (a part of :mod:`.chart_run`).

``messages={"M": per_lane}`` gives, per lane, per tick, the list of M's messages arriving
before that tick, in arrival order (a packet message's as (value, stamp, seq, valid)), as
``Step(messages=...)`` gives them to the other engines. They reach the lane function as two
arrays per input message, ``XM`` (lanes, ticks, most per tick, fields) and ``XN`` (lanes,
ticks: how many), and are inserted by the queue's rule before the tick
(:class:`~.codegen_messages.MsgLines`, the code a diagram wire's enqueue runs).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ...chart.messages import info_of
from ...chart.model import ChartModel
from .codegen import ChartSource

__all__ = ["message_arrays", "message_lines"]

_CONV = {"double": "float", "int": "int", "bool": "bool"}


def message_lines(cs: ChartSource, msgs: list[str]) -> list[str]:
    """The lines inserting tick ``k``'s input messages of lane ``ln`` (``msgs``: their names,
    in the order of the ``XM``/``XN`` arrays)."""
    ml = cs.msg_lines(cs.generic)
    out: list[str] = []
    for i, name in enumerate(msgs):
        m = ml.infos[name]
        j = cs.tmp()
        vals = [f"{_CONV[kind]}(XM{i}[ln, k, {j}, {f}])" for f, kind in enumerate(m.kinds)]
        out += [f"for {j} in range(XN{i}[ln, k]):"]
        out += ["    " + x for x in ml.insert(m, vals, None)]
    return out


def message_arrays(model: ChartModel, messages: Mapping[str, Any], lanes: int,
                   ticks: int) -> list[np.ndarray]:
    """``XM``, ``XN`` of every input message, from ``messages`` (see the module's docstring)."""
    decls = [d for d in model.inputs if d.message is not None]
    unknown = sorted(set(messages) - {d.name for d in decls})
    if unknown:
        raise ValueError(f"chart '{model.name}' has no input message '{unknown[0]}'")
    out: list[np.ndarray] = []
    for d in decls:
        m = info_of(d)
        given = messages.get(d.name) or [[[] for _ in range(ticks)] for _ in range(lanes)]
        if len(given) != lanes or any(len(lane) != ticks for lane in given):
            raise ValueError(f"messages '{d.name}': give one list per tick for each of the "
                             f"{lanes} lanes")
        depth = max((len(items) for lane in given for items in lane), default=0)
        xm = np.zeros((lanes, ticks, max(1, depth), len(m.fields)))
        xn = np.zeros((lanes, ticks), np.int64)
        for ln, lane in enumerate(given):
            for t, items in enumerate(lane):
                xn[ln, t] = len(items)
                for j, v in enumerate(items):
                    xm[ln, t, j] = tuple(v) if len(m.fields) > 1 else (v,)
        out += [xm, xn]
    return out
