"""Random charts with messages (test helper; docs/design/events-junctions-messages.md 13.2).

:func:`charts` draws a :class:`MsgChart`: an exclusive chart of 2-3 states, or a parallel one of
two regions with two states each, with

- one input message ``I`` (int, FIFO or LIFO, capacity 1-3) fed with 0-2 messages per tick and
  lane, and 1-2 local messages ``Q1``, ``Q2`` (int; FIFO, LIFO or priority, ascending or
  descending, int or double priority; capacity 1-3);
- random actions (entry, during, exit, transition and condition actions, ``on`` items) made of
  ``send`` (data and priority from inputs, counters and random draws), ``receive`` followed by a
  digest of the data, ``discard``, ``forward`` between messages, ``isvalid``, ``length`` and
  ``dropped`` folded into the output digest ``acc``;
- transitions triggered by messages (``event: Qi`` / ``event: I``) with guards on the data, and
  ``on`` items ``when: Qi``.

Data is read only right after ``receive`` succeeded (so no run-time error is expected); the
engines must agree on every trace label, output and queue length.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from hypothesis import strategies as st

Draw = Callable[[st.SearchStrategy[Any]], Any]

DIGEST = "acc = (acc * 7 + {v}) % 1000003"


@dataclass(frozen=True)
class MsgChart:
    text: str
    locals_: tuple[str, ...]


def _value(draw: Draw) -> str:
    return draw(st.sampled_from(["k % 5", "int(u0) + 2 * int(u1)", "floor(rand() * 10)", "3",
                                 "acc % 7"]))


def _stmt(draw: Draw, msgs: dict[str, str], depth: int = 0) -> list[str]:
    """One statement (a few lines, unindented) over the messages ``msgs`` (name -> queue)."""
    local = [m for m in msgs if m != "I"]
    kind = draw(st.sampled_from(["send", "send", "recv", "recv", "query", "draw"]
                                + (["forward"] if len(local) >= 1 else [])))
    m = draw(st.sampled_from(local)) if kind in ("send", "draw") else \
        draw(st.sampled_from(sorted(msgs)))
    if kind == "send":
        lines = [f"{m}.data = {_value(draw)}"]
        if msgs[m].startswith("priority"):
            lines.append(f"{m}.priority = {_value(draw)}")
        return [*lines, f"send({m})", "k += 1"]
    if kind == "draw":
        return ["if rand() < 0.5:", f"    {m}.data = k", f"    send({m})"]
    if kind == "query":
        return [DIGEST.format(v=f"length({m}) + 2 * dropped({m}) + 3 * int(isvalid({m}))")]
    if kind == "forward":
        ok = [x for x in local if x != m and not (msgs[m].endswith("double")
                                                  and msgs[x].endswith("int"))]
        dst = draw(st.sampled_from(ok or [m]))  # no double priority into an int one
        if dst == m:
            return [f"if receive({m}):", "    " + DIGEST.format(v=f"{m}.data"),
                    f"    discard({m})"]
        return [f"if receive({m}):", "    " + DIGEST.format(v=f"{m}.data + 1"),
                f"    forward({m}, {dst})"]
    tail = draw(st.sampled_from(["discard", "keep", "keep"]))
    return [f"if receive({m}):", "    " + DIGEST.format(v=f"{m}.data")] + \
        ([f"    discard({m})"] if tail == "discard" else [])


def _action(draw: Draw, msgs: dict[str, str]) -> str:
    lines: list[str] = []
    for _ in range(draw(st.integers(1, 3))):
        lines += _stmt(draw, msgs)
    return "\\n".join(lines)


def _state(draw: Draw, name: str, targets: list[str], msgs: dict[str, str], ind: str) -> str:
    out = [f"{ind}{name}:"]
    for key in ("entry", "during", "exit"):
        if draw(st.booleans()):
            out.append(f'{ind}  {key}: "{_action(draw, msgs)}"')
    if draw(st.booleans()):
        m = draw(st.sampled_from(sorted(msgs)))
        out.append(f'{ind}  on: [{{when: {m}, do: "{DIGEST.format(v=m + ".data")}"}}]')
    trs = []
    for _ in range(draw(st.integers(0, 2))):
        to = draw(st.sampled_from(targets))
        m = draw(st.sampled_from([None, *sorted(msgs)]))
        parts = [f"to: {to}"]
        if m is not None:
            parts.append(f"event: {m}")
            cond = draw(st.sampled_from([f"{m}.data % 2 == 0", "u0", f"{m}.data > 2"]))
            parts.append(f"condition: \"{cond}\"")
        else:
            cond = draw(st.sampled_from(["u0 and u1", "u2", "k % 4 == 3"]))
            parts.append(f"condition: \"{cond}\"")
        if draw(st.booleans()):
            parts.append(f'action: "{_action(draw, msgs)}"')
        if draw(st.booleans()):
            parts.append(f'condition_action: "{_action(draw, msgs)}"')
        trs.append("{" + ", ".join(parts) + "}")
    if trs:
        out.append(f"{ind}  transitions:")
        out += [f"{ind}    - {t}" for t in trs]
    return "\n".join(out)


@st.composite
def charts(draw: Draw) -> MsgChart:
    msgs: dict[str, str] = {"I": draw(st.sampled_from(["fifo", "lifo"]))}
    decl = [f"  I: {{scope: input, type: int, message: {{queue: {msgs['I']}, capacity: "
            f"{draw(st.integers(1, 3))}}}}}"]
    for i in range(1, draw(st.integers(1, 2)) + 1):
        q = draw(st.sampled_from(["fifo", "lifo", "priority"]))
        spec = f"queue: {q}, capacity: {draw(st.integers(1, 3))}"
        if q == "priority":
            pt = draw(st.sampled_from(["int", "double"]))
            order = draw(st.sampled_from(["ascending", "descending"]))
            spec += f", priority: {{type: {pt}, order: {order}}}"
            q = f"priority {order} {pt}"
        msgs[f"Q{i}"] = q
        decl.append(f"  Q{i}: {{scope: local, type: int, message: {{{spec}}}}}")
    head = ["chart: gen", "sample_time: 0.1", "events: [e0]", "data:",
            *(f"  u{i}: {{scope: input, type: bool}}" for i in range(3)),
            "  acc: {scope: output, type: int}", "  k: {scope: local, type: int}", *decl]
    if draw(st.booleans()):  # exclusive, flat
        names = [f"S{i}" for i in range(draw(st.integers(2, 3)))]
        body = ["default: S0", "states:"] + [_state(draw, n, names, msgs, "  ") for n in names]
    else:  # two parallel regions of two states
        body = ["decomposition: parallel", "states:"]
        for r in ("R1", "R2"):
            kids = [f"{r}.A", f"{r}.B"]
            body += [f"  {r}:", "    default: A", "    states:"]
            body += [_state(draw, k.split(".")[1], [x.split(".")[1] for x in kids], msgs,
                            "      ") for k in kids]
    return MsgChart("\n".join(head + body) + "\n", tuple(m for m in msgs if m != "I"))
