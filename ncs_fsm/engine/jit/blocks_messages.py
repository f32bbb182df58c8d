"""A chart block's message ports and the storage the generated code adds to a chart's lane
(a part of :mod:`.blocks`; design events-junctions-messages.md 11, :mod:`ncs_fsm.blocks.
chartblock_messages` is the spec).

An output message port is a frame signal with a hit stamp, a local of the lane function set to
the diagram tick after each tick of the sender (-1 before the first). Before each tick of the
receiver, an input message port enqueues the valid slots of the signal wired to it, in slot
order, by the queue's rule (the lines of :class:`~.codegen_messages.MsgLines`): from a message
port only when its stamp is newer than the one the receiver consumed last, from a plain packet
or frame at every tick.

Storage the IR-scalar path does not hold as arrays: the queues (zeros of the capacity) and the
array locals of functions (zeros of the size of the arrays assigned to them: an array local
holds a copy of its value, and every array of a run has its size when the run starts).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ...chart.lang import ir
from ...chart.lower import TickProgram
from ...chart.messages import message_infos
from ..batch_messages import queue_keys
from .codegen import JitUnsupported
from .codegen_messages import MsgLines
from .layout import NP_KIND

if TYPE_CHECKING:
    from ...blocks.base import Block
    from ...blocks.chartblock import ChartBlock
    from ..ir_scalar import IRScalarChart
    from .kernel import KernelSource
    from .layout import Layout, Names

__all__ = ["declare_hits", "extra_arrays", "message_inputs", "stamp_outputs"]


def _local_sizes(prog: TickProgram, data_size: dict[str, int], name: str) -> dict[str, int]:
    """The size of every array local: that of the first array its assigned values read."""
    locals_ = {k for f in prog.functions for k, _kind, arr in f.local_kinds if arr}
    assigns = [n for f in prog.functions for n in ir.nodes(f.body.stmts)
               if isinstance(n, ir.Assign) and n.key in locals_ and n.index is None]
    sizes: dict[str, int] = {}
    for _ in range(len(assigns) + 1):  # a local assigned from another local: to a fixed point
        for a in assigns:
            src = next((n.key for n in ir.nodes(a.value) if isinstance(n, ir.Load)
                        and n.type.array and (n.key in data_size or n.key in sizes)), None)
            if src is None:
                continue
            n = data_size.get(src, sizes.get(src))
            assert n is not None
            if sizes.setdefault(a.key, n) != n:
                raise JitUnsupported(f"the compiled engine does not support the array local "
                                     f"'{a.key}' holding arrays of different sizes (chart "
                                     f"'{name}'); use --engine batch")
    return sizes


def extra_arrays(one: IRScalarChart, lay: Layout) -> dict[str, np.ndarray]:
    """The initial queues and array locals of one lane (the IR-scalar path's lane ``one``)."""
    s, slots, model = one.s, one.slots, one.model
    out: dict[str, np.ndarray] = {}
    for key, kind, m in queue_keys(model):
        out[key] = np.zeros(m.cap(one.params), NP_KIND[kind])
    data_size = {k: len(s[slots[k]]) for d in model.data if d.is_array for k in d.keys()}
    sizes = _local_sizes(one.program, data_size, model.name)
    for f in one.program.functions:
        for key, kind, arr in f.local_kinds:
            if arr:
                out[key] = np.zeros(sizes.get(key, 1), NP_KIND[kind])
    return out


def declare_hits(ks: KernelSource, b: Block) -> None:
    """The hit stamps of ``b``'s output message ports (-1: no tick of ``b`` yet)."""
    for port, sid in zip(b.outputs, b.out_ids, strict=True):
        if port.hit:
            h = ks.hits[sid] = f"s{sid}_hit"
            ks.init.append(f"{h} = -1")


def stamp_outputs(ks: KernelSource, b: Block) -> list[str]:
    """The lines setting ``b``'s hit stamps after a tick of ``b``."""
    return [f"{ks.hits[sid]} = k" for port, sid in zip(b.outputs, b.out_ids, strict=True)
            if port.hit]


def message_inputs(ks: KernelSource, b: ChartBlock, lay: Layout, names: Names) -> list[str]:
    """The lines enqueueing, before a tick of chart ``b``, what its input message ports bring."""
    infos = {m.name: m for m in message_infos(b.model)}
    ml = MsgLines(lay, infos, names, lambda: ks.tmp("mq"))
    out: list[str] = []
    for port, sid in zip(b.inputs, b.in_ids, strict=True):
        if port.kind != "message":
            continue
        m = infos[port.name]
        kind, src = ks.sig[sid][0], ks.get(sid)
        if len(m.fields) != 4 or kind not in ("packet", "frame"):
            raise JitUnsupported(f"the compiled engine does not support input message "
                                 f"'{port.name}' of block '{b.name}' wired to a {kind} signal; "
                                 "use --engine batch")
        conv = ("float", "float", "int", "bool")
        if kind == "packet":
            vals = [f"{c}({x})" for c, x in zip(conv, src[:3], strict=False)] + ["True"]
            lines = [f"if {src[3]}:"] + ["    " + x for x in ml.insert(m, vals, None)]
        else:
            j = ks.tmp("j")
            vals = [f"{c}({x}[{j}])" for c, x in zip(conv, src[:3], strict=False)] + ["True"]
            lines = [f"for {j} in range(len({src[3]})):", f"    if {src[3]}[{j}]:"] + \
                ["        " + x for x in ml.insert(m, vals, None)]
        hit = ks.hits.get(sid)
        if hit is not None:  # a message port: only a frame not enqueued before
            last = ks.tmp("last")
            ks.init.append(f"{last} = -1")
            lines = [f"if {hit} != {last}:", f"    {last} = {hit}"] + ["    " + x for x in lines]
        out += lines
    return out
