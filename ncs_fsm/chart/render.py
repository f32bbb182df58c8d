"""Text, Graphviz and Mermaid views of a chart (``ncs-fsm chart show``)."""

from __future__ import annotations

from .model import ChartModel, DataDecl, TransitionDef


def _decl(d: DataDecl) -> str:
    size = f"[{d.size}]" if d.size is not None else ""
    t = f"enum({', '.join(d.values)})" if d.dtype == "enum" else d.dtype
    init = "" if d.dtype == "packet" else f" = {d.initial}"
    return f"{d.name}: {t}{size}{init}"


def summary(m: ChartModel) -> str:
    lines = [f"chart {m.name} ({m.file}), sample time {m.sample_time:g} s"]
    if m.description:
        lines.append("  " + m.description.strip())
    for scope in ("input", "output", "parameter", "local"):
        ds = m.by_scope(scope)
        if ds:
            lines.append(f"{scope}s:")
            lines.extend(f"  {_decl(d)}" for d in ds)
    if m.events:
        lines.append("events: " + ", ".join(m.events))
    if m.functions:
        lines.append("functions:")
        for f in m.functions:
            out = f"{f.outputs[0]} = " if f.outputs else ""
            lines.append(f"  {out}{f.name}({', '.join(f.inputs)})")
    lines.append("states:")
    default = f" (default, action: {m.default.action.source.strip()})" if m.default.action \
        else " (default)"
    for s in m.states:
        lines.append(f"  {s.name}{default if s.name == m.default.target else ''}")
        for kind in ("entry", "during", "exit"):
            b = getattr(s, kind)
            if b is not None:
                lines.append(f"    {kind}: {_one_line(b.source)}")
        for o in s.on:
            lines.append(f"    on {o.text}: {_one_line(o.body.source)}")
        for tr in s.transitions:
            lines.append(f"    [{tr.index}] -> {tr.target}{_label(tr)}")
    return "\n".join(lines)


def _one_line(text: str) -> str:
    parts = [p.strip() for p in text.strip().splitlines() if p.strip()]
    return "; ".join(parts) if len(parts) <= 3 else "; ".join(parts[:3]) + "; ..."


def _guard(event: str | None, cond: str) -> str:
    out = ""
    if event:
        out += f" {event}"
    if cond:
        out += f" [{cond}]"
    return out


def _label(tr: TransitionDef) -> str:
    """Stateflow's transition label: ``event [condition] {condition_action} / action``."""
    out = _guard(tr.event, tr.condition_text)
    if tr.condition_action is not None:
        out += " {" + _one_line(tr.condition_action.source) + "}"
    if tr.action is not None:
        out += " / " + _one_line(tr.action.source)
    return out


def _default_label(m: ChartModel) -> str:
    return f" / {_one_line(m.default.action.source)}" if m.default.action else ""


def _esc(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')


def dot(m: ChartModel) -> str:
    lines = [f'digraph "{_esc(m.name)}" {{', "  rankdir=LR;", "  node [shape=box, style=rounded];",
             '  __start [shape=point, label=""];']
    for s in m.states:
        acts = []
        for kind in ("entry", "during", "exit"):
            b = getattr(s, kind)
            if b is not None:
                acts.append(f"{kind}: {_one_line(b.source)}")
        acts.extend(f"on {o.text}: {_one_line(o.body.source)}" for o in s.on)
        label = "\\n".join([s.name, *(_esc(a) for a in acts)])
        lines.append(f'  "{s.name}" [label="{label}"];')
    start = f' [label="{_esc(_default_label(m).strip())}"]' if m.default.action else ""
    lines.append(f'  __start -> "{m.default.target}"{start};')
    for s in m.states:
        for tr in s.transitions:
            label = _esc(f"{tr.index + 1}:{_label(tr)}")
            lines.append(f'  "{s.name}" -> "{tr.target}" [label="{label}"];')
    lines.append("}")
    return "\n".join(lines)


def mermaid(m: ChartModel) -> str:
    start = f" :{_default_label(m)}" if m.default.action else ""
    lines = ["stateDiagram-v2", f"  [*] --> {m.default.target}{start}"]
    for s in m.states:
        for kind in ("entry", "during", "exit"):
            b = getattr(s, kind)
            if b is not None:
                lines.append(f"  {s.name} : {kind}: {_one_line(b.source)}")
        for o in s.on:
            lines.append(f"  {s.name} : on {o.text}: {_one_line(o.body.source)}")
    for s in m.states:
        for tr in s.transitions:
            guard = _label(tr).strip()
            lines.append(f"  {s.name} --> {tr.target} : {tr.index + 1} {guard}".rstrip())
    return "\n".join(lines)
