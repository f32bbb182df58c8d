"""The chart model: frozen value objects produced by the loader and consumed by the engines."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from .lang.ir import Block, Expr

Scope = Literal["input", "output", "local", "parameter"]
DType = Literal["double", "int", "bool", "enum", "packet"]

SCOPES: tuple[str, ...] = ("input", "output", "local", "parameter")
DTYPES: tuple[str, ...] = ("double", "int", "bool", "enum", "packet")
PACKET_FIELDS: dict[str, str] = {
    "value": "double", "stamp": "double", "seq": "int", "valid": "bool",
}


@dataclass(frozen=True)
class DataDecl:
    name: str
    scope: Scope
    dtype: DType
    size: int | str | None  # None: scalar; int: fixed; str: an int parameter's name
    initial: Any  # scalar initial value (arrays are filled with it); enum: the value's name
    values: tuple[str, ...] = ()  # enum members
    description: str = ""
    line: int = 0

    @property
    def is_array(self) -> bool:
        return self.size is not None

    def keys(self) -> tuple[str, ...]:
        """Storage keys of this datum (one per packet field, else one)."""
        if self.dtype == "packet":
            return tuple(f"{self.name}.{f}" for f in PACKET_FIELDS)
        return (self.name,)

    def kind_of(self, key: str) -> str:
        if self.dtype == "packet":
            return PACKET_FIELDS[key.split(".", 1)[1]]
        return "int" if self.dtype == "enum" else self.dtype


@dataclass(frozen=True)
class FunctionDef:
    name: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    body: Block
    line: int = 0
    description: str = ""
    local_kinds: tuple[tuple[str, str, bool], ...] = ()  # (key, kind, is_array) of every local


@dataclass(frozen=True)
class OnAction:
    """Stateflow's ``on every(n, tick): ...`` (or after/at/before) inside a state."""

    when: Expr
    body: Block
    text: str
    line: int = 0


@dataclass(frozen=True)
class TransitionDef:
    index: int  # evaluation order among the source state's transitions
    source: str
    target: str
    event: str | None
    condition: Expr | None
    condition_text: str
    condition_action: Block | None
    action: Block | None
    line: int = 0

    @property
    def label(self) -> str:
        parts = []
        if self.event:
            parts.append(self.event)
        if self.condition_text:
            parts.append(f"[{self.condition_text}]")
        return f"{self.source} -> {self.target}" + (" " + " ".join(parts) if parts else "")


@dataclass(frozen=True)
class StateDef:
    name: str
    entry: Block | None
    during: Block | None
    exit: Block | None
    on: tuple[OnAction, ...]
    transitions: tuple[TransitionDef, ...]
    description: str = ""
    line: int = 0
    parent: str | None = None  # reserved for hierarchy


@dataclass(frozen=True)
class DefaultTransition:
    target: str
    action: Block | None
    line: int = 0


@dataclass(frozen=True)
class ChartModel:
    name: str
    description: str
    sample_time: float
    data: tuple[DataDecl, ...]
    functions: tuple[FunctionDef, ...]
    states: tuple[StateDef, ...]
    default: DefaultTransition
    events: tuple[str, ...] = ()
    file: str = "<chart>"
    rand_sites: int = 0
    warnings: tuple[str, ...] = field(default=(), compare=False)
    temp_kinds: tuple[tuple[str, str, bool], ...] = ()  # temporaries made by the parser

    def datum(self, name: str) -> DataDecl:
        for d in self.data:
            if d.name == name:
                return d
        raise KeyError(name)

    def state(self, name: str) -> StateDef:
        for s in self.states:
            if s.name == name:
                return s
        raise KeyError(name)

    def by_scope(self, scope: str) -> tuple[DataDecl, ...]:
        return tuple(d for d in self.data if d.scope == scope)

    @property
    def inputs(self) -> tuple[DataDecl, ...]:
        return self.by_scope("input")

    @property
    def outputs(self) -> tuple[DataDecl, ...]:
        return self.by_scope("output")

    @property
    def parameters(self) -> tuple[DataDecl, ...]:
        return self.by_scope("parameter")
