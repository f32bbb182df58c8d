"""One chart's tick as a compiled function of its own, in a generated module keyed by content.

``tick(D, I, A0, ..., key)`` runs one tick of the chart on one lane's storage (the names of
:func:`.layout.generic_names`); its helper functions (:attr:`.codegen.ChartSource.funcs`) sit
beside it. The text depends on the chart alone (never on its parameters, its block's name or its
place in a diagram: those are in the storage the lane function passes), so the same chart in two
links, or in two diagrams, is one module and one compilation, cached on disk by :mod:`.cache`
under the hash of its text.

This is the default placement (``$NCS_FSM_JIT_CHARTS=module``; ``inline`` writes the lines into
the lane function instead). Each ``tick`` is marked for LLVM to inline into the lane function
(:func:`inline_into_callers`), so a call costs nothing at run time while numba types and lowers
each chart once: on the paper loop (three charts, each in two links) this compiles in half the
CPU time of ``inline`` and runs at the same speed; with plain calls it ran at 0.74-0.78 of it.

For the generators (:class:`.codegen.ChartSource`, unchanged): here ``lines`` run inside
``tick``, on the generic names (``ChartSource(model, "q_")``), so they may name only the chart's
storage (``D``, ``I``, ``A0`` ..., ``key``; whatever :class:`.layout.Names` lists, in
``Names.args`` order), the runtime helpers and ``funcs``, never a local of the lane function
(``k``, ``ln``, a signal). Lines that connect a chart to the diagram (input event flags,
enqueued messages, output stamps) belong in :func:`.blocks._chart`, before or after the tick,
where they may use the lane's views of the same storage.

The function is compiled without numba's reference counting (``_nrt=False``) when its text
allocates nothing: a call then passes its arrays without touching their reference counts, which
would otherwise be two atomic operations per array argument per tick, on counts the lanes share
(the parallel lanes would fight over their cache lines).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...chart.model import ChartModel
from .cache import load_module, module_name, remember
from .codegen import ChartSource
from .layout import NP_KIND, generic_names

__all__ = ["ChartModule", "chart_module", "inline_into_callers"]

HEADER = """import numpy as np
from numba import njit

from ncs_fsm.engine.jit.runtime import *  # noqa: F403
"""
_ALLOCATES = ("np.zeros", "np.empty", "np.full", "np.array", "np.ones", ".copy(", "np.arange")


@dataclass(frozen=True)
class ChartModule:
    """The generated module of one chart: its text, the module name it is imported as and the
    kinds of its array storage (``A0``, ...: "double", "int" or "bool")."""

    text: str
    name: str
    array_kinds: tuple[str, ...]


def inline_into_callers(cm: ChartModule) -> bool:
    """Import chart module ``cm`` (:func:`.cache.load_module`), compile (or load) its ``tick``
    for the arguments the lane function passes (row views of the packed tables, the stream key)
    and mark it for LLVM to inline where it is called: the lane function then runs as fast as
    with the chart written into it, while numba types and lowers the chart once per chart, not
    once per chart block. Uses numba's code library internals (0.68); returns False, leaving a
    plain call, where they differ."""
    from numba import from_dtype, types
    from numba.core.errors import NumbaError

    row = [types.Array(from_dtype(np.dtype(k)), 1, "C")
           for k in (np.float64, np.int64, *(NP_KIND[k] for k in cm.array_kinds))]
    sig = (*row, types.uint64)
    module = load_module(cm.text)
    try:
        tick = module.tick
        tick.compile(sig)
        cres = tick.overloads[sig]
        shared = cres.library._get_module_for_linking()  # what a caller links in
        shared.get_function(cres.fndesc.llvm_func_name).add_function_attribute("alwaysinline")
    except (AttributeError, KeyError, NameError, TypeError, NumbaError):
        return False
    return True


def module_text(cs: ChartSource) -> str:
    """The module of chart source ``cs`` (generated with the generic storage names)."""
    args = generic_names(cs.lay).args
    body = "\n".join("    " + x for x in cs.lines) or "    pass"
    funcs = cs.source()
    nrt = any(a in body or a in funcs for a in _ALLOCATES)
    opts = "**JIT" if nrt else "_nrt=False, **JIT"
    return (f"{HEADER}\n\n{funcs}\n\n@njit({opts})\ndef tick({args}):\n{body}\n"
            "    return 0\n")


_MEMO: dict[int, tuple[object, ChartModule]] = {}


def chart_module(model: ChartModel) -> ChartModule:
    """The module of ``model`` (generated once per model object in a process)."""
    def make() -> ChartModule:
        cs = ChartSource(model, "q_")
        text = module_text(cs)
        return ChartModule(text, module_name(text), tuple(cs.lay.array_kinds))

    return remember(_MEMO, id(model), model, make)
