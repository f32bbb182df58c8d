"""Where one chart's storage keys live in a lane's storage for the generated code: ``D`` (the
double scalars; ``D[0]`` the chart's time offset), ``I`` (int, bool and enum scalars, state
counters, region keys; ``I[0]`` the chart tick; the flags of the input events; the per-site draw
table at the end) and one 1-D array per array datum, array local and message queue field (``A0``
...), and the names of that storage in generated code."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...chart.lower import TickProgram
from ...chart.model import ChartModel
from ..batch_messages import queue_keys

__all__ = ["NP_KIND", "Layout", "Names", "generic_names", "layout_of"]

# the numpy type of a storage kind (of an array, a queue field)
NP_KIND = {"double": np.float64, "int": np.int64, "bool": np.bool_}


@dataclass
class Layout:
    """Where each storage key of one chart lives in a lane's storage."""

    dbl: dict[str, int] = field(default_factory=dict)
    ints: dict[str, int] = field(default_factory=dict)
    bools: set[str] = field(default_factory=set)
    arrays: dict[str, int] = field(default_factory=dict)
    events: dict[str, int] = field(default_factory=dict)  # input event -> its flag's I slot
    array_kinds: list[str] = field(default_factory=list)
    occ_at: int = 0
    n_ints: int = 0
    n_dbl: int = 0

    def ref(self, key: str, nm: Names) -> str:
        """Where ``key`` is stored, in the code of the storage named ``nm``: an element of ``D``
        or ``I`` for a scalar, the array's name for an array."""
        if key in self.dbl:
            return f"{nm.D}[{self.dbl[key]}]"
        if key in self.ints:
            return f"{nm.I}[{self.ints[key]}]"
        return nm.A[self.arrays[key]]

    def read(self, key: str, nm: Names) -> str:
        """The value of ``key`` (a bool, stored as an int, read back as one)."""
        return f"({self.ref(key, nm)} != 0)" if key in self.bools else self.ref(key, nm)


def layout_of(model: ChartModel, prog: TickProgram) -> Layout:
    lay = Layout()
    lay.dbl[""] = 0  # D[0]: the time offset of the chart (seconds)
    lay.ints[""] = 0  # I[0]: the chart tick
    entries: list[tuple[str, str, bool]] = []
    for d in model.data:
        entries.extend((k, d.kind_of(k), d.is_array) for k in d.keys())
    for f in prog.functions:
        entries.extend(f.local_kinds)
    entries.extend(model.temp_kinds)
    entries.extend((f"{st.name}::__count", "int", False) for st in model.states)
    entries.extend((k, "int", False) for k in prog.int_keys)
    entries.extend((k, kind, True) for k, kind, _m in queue_keys(model))  # message queues
    for key, kind, arr in entries:
        if key in lay.dbl or key in lay.ints or key in lay.arrays:
            continue
        if arr:
            lay.arrays[key] = len(lay.array_kinds)
            lay.array_kinds.append(kind)
        elif kind == "double":
            lay.dbl[key] = len(lay.dbl)
        else:
            lay.ints[key] = len(lay.ints)
            if kind == "bool":
                lay.bools.add(key)
    for e in model.events:  # input events: 1 where present (set before each tick)
        lay.events[e] = len(lay.ints) + len(lay.events)
    lay.occ_at = len(lay.ints) + len(lay.events)
    lay.n_ints = lay.occ_at + 2 * max(1, model.rand_sites)
    lay.n_dbl = len(lay.dbl)
    return lay


@dataclass(frozen=True)
class Names:
    """The names of one lane's storage of a chart in generated code."""

    D: str
    I: str  # noqa: E741
    A: tuple[str, ...]
    key: str

    @property
    def args(self) -> str:
        return ", ".join([self.D, self.I, *self.A, self.key])


def generic_names(lay: Layout) -> Names:
    return Names("D", "I", tuple(f"A{i}" for i in range(len(lay.array_kinds))), "key")
