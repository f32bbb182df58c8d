"""Run one chart on its own (``ncs-fsm chart run``): input sources, and rows of results.

Inputs come from a CSV file (one row per tick; a column per scalar input, ``name.field`` per packet
field, and a column per input event: ``1`` or ``true`` where the event is present at that tick,
``0``, ``false`` or empty where it is not) or from a built-in source, which gives no events: a
scalar packet input receives a packet every ``every`` ticks (value = its sequence number, stamp =
chart time); a packet-array input receives that packet in slot 0; numeric inputs stay at their
initial value.

Each row holds the tick, the time, the configuration (``state``: the state of a flat chart, the
active leaves' paths joined by `` | `` for a hierarchical one), then for a hierarchical chart one
``state.<path>`` column per exclusive superstate in pre-order (the short name of its active child,
empty while it is inactive: Stateflow's "child activity"), then the outputs.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..chart.model import PACKET_FIELDS, ChartModel, DataDecl
from ..errors import NcsError, did_you_mean
from ..packets import Packet, PacketFrame
from .csv_cells import cell, cell_kind
from .instance import ChartInstance, TickRecord
from .runner_messages import message_columns, parse_messages


class InputError(NcsError, ValueError):
    """The input CSV does not fit the chart."""


@dataclass(frozen=True)
class TickInput:
    """What one tick of ``chart run`` is given: input values (an input left out keeps its last
    value) and the input events present at that tick."""

    values: dict[str, Any]
    events: tuple[str, ...] = ()
    messages: dict[str, list[Any]] = field(default_factory=dict)  # input messages, in order


@dataclass(frozen=True)
class RunRow:
    """One tick of ``chart run``: its record, and the active child of every exclusive
    superstate after the tick (``(path, short name or None)``, pre-order; none for a flat
    chart)."""

    record: TickRecord
    regions: tuple[tuple[str, str | None], ...] = ()

    def flat(self, outputs: tuple[DataDecl, ...]) -> dict[str, Any]:
        row: dict[str, Any] = {"tick": self.record.tick, "t": round(self.record.time, 12),
                               "state": self.record.state_after}
        for path, child in self.regions:  # Stateflow's "child activity" per superstate
            row[f"state.{path}"] = child or ""
        for d in outputs:
            v = self.record.outputs[d.name]
            if d.dtype == "packet" and d.is_array:
                row[f"{d.name}.n"] = int(np.count_nonzero(v.valid))
                row[f"{d.name}.seq"] = ";".join(str(p.seq) for p in v.packets())
            elif d.dtype == "packet":
                for f in PACKET_FIELDS:
                    row[f"{d.name}.{f}"] = getattr(v, f) if v.valid or f == "valid" else ""
            elif d.is_array:
                row[d.name] = ";".join(str(x) for x in v.tolist())
            else:
                row[d.name] = v
        return row


def default_every(model: ChartModel, period: float = 0.1) -> int:
    return max(1, round(period / model.sample_time))


def builtin_inputs(model: ChartModel, inst: ChartInstance, ticks: int,
                   every: int) -> Iterator[TickInput]:
    seq = 0
    for k in range(ticks):
        row: dict[str, Any] = {}
        new = k % every == 0
        pkt = Packet(float(seq), k * model.sample_time, seq, True) if new else Packet()
        msgs: dict[str, list[Any]] = {}
        for d in model.inputs:
            if d.dtype != "packet":
                continue
            if d.message is not None:  # a packet input message (runner_messages.py)
                if new:
                    msgs[d.name] = [pkt]
                continue
            if d.is_array:
                n = int(inst.params[d.size]) if isinstance(d.size, str) else int(d.size or 1)
                frame = PacketFrame.empty(n)
                if new:
                    frame.value[0], frame.stamp[0], frame.seq[0] = pkt.value, pkt.stamp, seq
                    frame.valid[0] = True
                row[d.name] = frame
            else:
                row[d.name] = pkt
        if new:
            seq += 1
        yield TickInput(row, (), msgs)


_TRUE, _FALSE = ("1", "true"), ("", "0", "false")


# bytes of a ``chart run --input`` CSV (limit max_input_csv_bytes): a million ticks of a few
# columns; read without blocking, like every file a user names (ncs_fsm/userfile.py)
MAX_INPUT_CSV_BYTES = 128 * 1024 * 1024


def csv_inputs(model: ChartModel, path: str, ticks: int) -> Iterator[TickInput]:
    """The inputs of the first ``ticks`` rows of a CSV file. The file is read and every one of
    those rows checked before this returns (a bad file fails before the run writes anything);
    they are parsed again one by one as the run takes them (memory does not grow with ticks)."""
    from ..userfile import read_text

    text = read_text(path, MAX_INPUT_CSV_BYTES, "max_input_csv_bytes",
                     "the input CSV is larger")
    for _ in _csv_inputs(model, text, path, ticks):
        pass
    return _csv_inputs(model, text, path, ticks)


def _csv_inputs(model: ChartModel, text: str, path: str, ticks: int) -> Iterator[TickInput]:
    reader = csv.DictReader(io.StringIO(text, newline=""))
    try:
        fields = reader.fieldnames  # reads the header row
        if not fields:
            raise InputError(f"{path}:1: the file is empty (expected a header row naming the "
                             "inputs, then a row per tick)")
        _check_header(model, fields, path)
        events = [e for e in model.events if e in fields]
        for lineno, line in enumerate(reader, start=2):
            if lineno - 2 >= ticks:
                return
            try:
                msgs = parse_messages(model, line)
            except ValueError as exc:
                raise InputError(f"{path}:{lineno}: {exc}") from None
            yield TickInput(_parse_row(model, line, path, lineno),
                            _parse_events(events, line, path, lineno), msgs)
    except csv.Error as exc:  # an unterminated quote, a cell over the csv module's limit
        raise InputError(f"{path}:{max(1, reader.reader.line_num)}: not a CSV row: {exc}") from None


def _check_header(model: ChartModel, fieldnames: Sequence[str], path: str) -> None:
    for d in model.inputs:
        if d.is_array:
            raise InputError(f"{path}: input '{d.name}' is an array; CSV input supports "
                             "scalar inputs and scalar packets only")
    known = {f"{d.name}.{f}" for d in model.inputs if d.dtype == "packet" and d.message is None
             for f in PACKET_FIELDS} | {d.name for d in model.inputs
                                        if d.dtype != "packet" and d.message is None}
    known |= message_columns(model)
    events = set(model.events)
    unknown = sorted(set(fieldnames) - known - events)
    if not unknown:
        return
    col = unknown[0]
    local = {e.name: e.scope for e in model.event_defs if e.scope != "input"}
    if col in local:  # a local event is sent by the chart itself
        raise InputError(f"{path}:1: column '{col}': event '{col}' is {local[col]} (sent by "
                         "the chart's actions); only input events can be given"
                         + (": " + ", ".join(model.events) if model.events else ""))
    names = events | {k for k in known if "." not in k}
    hint = did_you_mean(col, sorted(names)) if events and "." not in col else ""
    if hint.startswith("; did you mean"):
        raise InputError(f"{path}:1: unknown column '{col}'{hint}")
    text = f"{path}:1: unknown column '{col}'; the chart's inputs are: " + ", ".join(sorted(known))
    if events:
        text += "; its input events: " + ", ".join(model.events)
    raise InputError(text)


def _parse_events(events: list[str], line: dict[str, str], path: str,
                  lineno: int) -> tuple[str, ...]:
    present = []
    for e in events:
        text = (line.get(e) or "").strip().lower()
        if text in _TRUE:
            present.append(e)
        elif text not in _FALSE:
            raise InputError(f"{path}:{lineno}: column '{e}': {line[e]!r} is not 1, 0, true, "
                             "false or empty (an input event)")
    return tuple(present)


def _parse_row(model: ChartModel, line: dict[str, str], path: str, lineno: int) -> dict[str, Any]:
    row: dict[str, Any] = {}
    try:
        for d in model.inputs:
            if d.message is not None:  # messages: parse_messages
                continue
            if d.dtype == "packet":
                vals = {f: line.get(f"{d.name}.{f}") for f in PACKET_FIELDS}
                if all(v in (None, "") for v in vals.values()):
                    continue
                got: dict[str, Any] = {f: cell(v, PACKET_FIELDS[f], f"{d.name}.{f}") if v
                                       else 0 for f, v in vals.items()}
                row[d.name] = Packet(float(got["value"]), float(got["stamp"]), int(got["seq"]),
                                     bool(got["valid"]))
            elif line.get(d.name) not in (None, ""):
                row[d.name] = cell(line[d.name], cell_kind(d.dtype), d.name)
    except ValueError as exc:
        raise InputError(f"{path}:{lineno}: {exc}") from None
    return row


def region_columns(model: ChartModel) -> tuple[str, ...]:
    """The exclusive superstates of a chart, pre-order: one ``state.<path>`` CSV column each."""
    return tuple(s.name for s in model.states if s.decomposition == "exclusive")


def run_chart(inst: ChartInstance, inputs: Iterator[TickInput]) -> Iterator[RunRow]:
    paths = region_columns(inst.compiled.model)
    for row in inputs:
        rec = inst.step_record(row.values, events=row.events, messages=row.messages or None)
        if not paths:
            yield RunRow(rec)
            continue
        active = inst.regions()
        yield RunRow(rec, tuple((p, active.get(p)) for p in paths))
