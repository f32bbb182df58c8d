"""Diagram files (YAML): blocks, their parameters, links of charts, wires and logged signals.

Parsing produces a :class:`DiagramSpec` of frozen values; :mod:`.build` turns it into blocks.
Errors name the file, line and place, like chart errors.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from typing import Any

from ..chart.yamlio import Node, read_yaml_file
from ..errors import Diagnostic, LoadError, did_you_mean

# block type -> {parameter: default}; None means required
BLOCK_TYPES: dict[str, dict[str, Any]] = {
    "step": {"time": 0.0, "initial": 0.0, "final": 1.0},
    "sum": {"signs": "+-"},
    "pi": {"kp": None, "ki": None, "form": "continuous", "period": 0.1},
    "plant": {"num": [5.0], "den": [1.5, 1.0], "dead_time": 1.0, "allow_rounding": False},
    "packetize": {"period": 0.1, "offset": 0.0},
    "unpack": {"initial": 0.0},
    "cost": {"w1": 1.0, "w2": 1.0},
    "chart": {"file": None, "set": {}, "sample_time": ""},  # "": the chart's own
    "link": {"charts": None, "network": True},
}
STAGE_KEYS = ("chart", "name", "set", "sample_time", "input", "output")
TOP_KEYS = ("diagram", "description", "base_step", "horizon", "parameters", "blocks", "wires",
            "log", "nodes")
_WIRE = re.compile(r"^\s*([A-Za-z_]\w*)\.([A-Za-z_]\w*)\s*->\s*([A-Za-z_]\w*)\.([A-Za-z_]\w*)\s*$")


@dataclass(frozen=True)
class StageSpec:
    chart: str  # path, resolved relative to the diagram file
    name: str
    sets: tuple[tuple[str, Any], ...]
    sample_time: Any
    input: str
    output: str
    line: int


@dataclass(frozen=True)
class BlockSpec:
    name: str
    type: str
    params: tuple[tuple[str, Any], ...]
    line: int
    stages: tuple[StageSpec, ...] = ()
    param_lines: tuple[tuple[str, int], ...] = ()

    def get(self, key: str) -> Any:
        return dict(self.params)[key]

    def line_of(self, key: str) -> int:
        return dict(self.param_lines).get(key, self.line)


@dataclass(frozen=True)
class WireSpec:
    src: str
    src_port: str
    dst: str
    dst_port: str
    line: int


@dataclass(frozen=True)
class DiagramSpec:
    name: str
    description: str
    file: str
    base_step: float | None
    horizon: float
    parameters: tuple[tuple[str, Any], ...]
    parameter_lines: tuple[tuple[str, int], ...]
    blocks: tuple[BlockSpec, ...]
    wires: tuple[WireSpec, ...]
    log: tuple[tuple[str, str, str, int], ...]  # (name, block, port, line)
    nodes: tuple[tuple[str, tuple[str, ...], int], ...] = ()  # real-time test-bed: node -> blocks

    def block(self, name: str) -> BlockSpec:
        for b in self.blocks:
            if b.name == name:
                return b
        raise KeyError(name)


class _DiagramLoader:
    def __init__(self, file: str):
        self.file = file
        self.diags: list[Diagnostic] = []
        self.base = os.path.dirname(os.path.abspath(file))

    def err(self, node: Node | None, place: str, msg: str) -> None:
        self.diags.append(Diagnostic(self.file, node.line if node else 0, place, msg))

    def mapping(self, node: Node, place: str, allowed: tuple[str, ...] | None) -> dict[str, Node]:
        if not isinstance(node.value, dict):
            self.err(node, place, "expected a mapping")
            return {}
        out = {}
        for k, v in node.value.items():
            if allowed is not None and k not in allowed:
                self.err(v, f"{place}.{k}" if place else k, f"unknown key '{k}'"
                         + _allowed(k, allowed))
                continue
            out[k] = v
        return out

    def load(self, root: Node) -> DiagramSpec:
        top = self.mapping(root, "", TOP_KEYS)
        for req in ("diagram", "blocks", "wires"):
            if req not in top and isinstance(root.value, dict):
                self.err(root, req, f"missing required key '{req}'")
        params, plines = self.parameters(top.get("parameters"))
        blocks = self.blocks(top.get("blocks"))
        wires = self.wires(top.get("wires"))
        log = self.logs(top.get("log"))
        nodes = self.nodes(top.get("nodes"), {b.name for b in blocks})
        base = top.get("base_step")
        if base is not None and not (isinstance(base.value, int | float) and base.value > 0):
            self.err(base, "base_step", "base_step must be a positive number of seconds")
        hz = top.get("horizon")
        if hz is not None and not (isinstance(hz.value, int | float) and hz.value > 0):
            self.err(hz, "horizon", "horizon must be a positive number of seconds")
        if self.diags:
            raise LoadError(sorted(self.diags, key=lambda d: d.line))
        return DiagramSpec(
            name=str(top["diagram"].value), file=self.file,
            description=str(top["description"].value) if "description" in top else "",
            base_step=float(base.value) if base is not None else None,
            horizon=float(hz.value) if hz is not None else 30.0,
            parameters=params, parameter_lines=plines, blocks=blocks, wires=wires, log=log,
            nodes=nodes)

    def parameters(self, node: Node | None) -> tuple[tuple[tuple[str, Any], ...],
                                                     tuple[tuple[str, int], ...]]:
        if node is None:
            return (), ()
        m = self.mapping(node, "parameters", None)
        out, lines = [], []
        for k, v in m.items():
            if not k.isidentifier():
                self.err(v, f"parameters.{k}", "a parameter name must be an identifier")
                continue
            if isinstance(v.value, dict | list):
                self.err(v, f"parameters.{k}", "a parameter must be a number, bool or string")
                continue
            out.append((k, v.value))
            lines.append((k, v.line))
        return tuple(out), tuple(lines)

    def blocks(self, node: Node | None) -> tuple[BlockSpec, ...]:
        if node is None:
            return ()
        out = []
        for name, bnode in self.mapping(node, "blocks", None).items():
            place = f"blocks.{name}"
            if not name.isidentifier():
                self.err(bnode, place, "a block name must be an identifier")
                continue
            m = self.mapping(bnode, place, None)
            tnode = m.pop("type", None)
            if tnode is None:
                self.err(bnode, place, "missing required key 'type'; one of: "
                         + ", ".join(BLOCK_TYPES))
                continue
            btype = tnode.value
            if btype not in BLOCK_TYPES:
                self.err(tnode, f"{place}.type", f"unknown block type '{btype}'"
                         + _allowed(str(btype), tuple(BLOCK_TYPES)))
                continue
            spec = BLOCK_TYPES[btype]
            params: dict[str, Any] = {}
            lines: dict[str, int] = {}
            for k, v in m.items():
                if k not in spec:
                    self.err(v, f"{place}.{k}", f"unknown parameter '{k}' of a {btype} block"
                             + _allowed(k, tuple(spec)))
                    continue
                params[k] = v.plain()
                lines[k] = v.line
            for k, default in spec.items():
                if k not in params:
                    if default is None:
                        self.err(bnode, f"{place}.{k}", f"a {btype} block needs '{k}'")
                    else:
                        params[k] = default
            stages: tuple[StageSpec, ...] = ()
            if btype == "link" and "charts" in m:
                stages = self.stages(m["charts"], f"{place}.charts")
                params.pop("charts", None)
            if btype == "chart" and isinstance(params.get("file"), str):
                params["file"] = os.path.join(self.base, params["file"])
            out.append(BlockSpec(name, btype, tuple(params.items()), bnode.line, stages,
                                 tuple(lines.items())))
        return tuple(out)

    def stages(self, node: Node, place: str) -> tuple[StageSpec, ...]:
        if not isinstance(node.value, list) or not node.value:
            self.err(node, place, "a link needs a non-empty list of charts")
            return ()
        out = []
        names: set[str] = set()
        for i, item in enumerate(node.value):
            p = f"{place}[{i}]"
            if isinstance(item.value, str):
                item = Node({"chart": item}, item.line, item.line)
            m = self.mapping(item, p, STAGE_KEYS)
            if "chart" not in m:
                self.err(item, p, "missing required key 'chart' (a chart file)")
                continue
            path = os.path.join(self.base, str(m["chart"].value))
            name = str(m["name"].value) if "name" in m else \
                os.path.splitext(os.path.basename(path))[0]
            if name in names:
                self.err(item, p, f"two stages named '{name}'; give one a 'name:'")
                continue
            names.add(name)
            sets = m["set"].plain() if "set" in m else {}
            if not isinstance(sets, dict):
                self.err(m["set"], f"{p}.set", "expected a mapping of parameter: value")
                continue
            out.append(StageSpec(path, name, tuple(sets.items()),
                                 m["sample_time"].value if "sample_time" in m else None,
                                 str(m["input"].value) if "input" in m else "inp",
                                 str(m["output"].value) if "output" in m else "out", item.line))
        return tuple(out)

    def wires(self, node: Node | None) -> tuple[WireSpec, ...]:
        if node is None:
            return ()
        if not isinstance(node.value, list):
            self.err(node, "wires", "expected a list of 'block.port -> block.port'")
            return ()
        out = []
        for i, w in enumerate(node.value):
            m = _WIRE.match(str(w.value)) if isinstance(w.value, str) else None
            if m is None:
                self.err(w, f"wires[{i}]", f"expected 'block.port -> block.port', got {w.value!r}")
                continue
            out.append(WireSpec(m[1], m[2], m[3], m[4], w.line))
        return tuple(out)

    def nodes(self, node: Node | None, names: set[str]) -> tuple[tuple[str, tuple[str, ...], int],
                                                                 ...]:
        """``nodes: {plant: [blocks...], controller: [...]}`` for the real-time test-bed."""
        if node is None:
            return ()
        out = []
        for name, v in self.mapping(node, "nodes", None).items():
            if not isinstance(v.value, list) or not v.value:
                self.err(v, f"nodes.{name}", "expected a non-empty list of block names")
                continue
            blocks = []
            for item in v.value:
                b = str(item.value)
                if b not in names:
                    self.err(item, f"nodes.{name}", f"unknown block '{b}'"
                             + did_you_mean(b, sorted(names)))
                blocks.append(b)
            out.append((name, tuple(blocks), v.line))
        return tuple(out)

    def logs(self, node: Node | None) -> tuple[tuple[str, str, str, int], ...]:
        if node is None:
            return ()
        out = []
        for name, v in self.mapping(node, "log", None).items():
            text = str(v.value)
            block, sep, port = text.partition(".")
            if not sep or not block or not port:
                self.err(v, f"log.{name}", f"expected 'block.port', got {text!r}")
                continue
            out.append((name, block, port, v.line))
        return tuple(out)


def _allowed(word: str, allowed: tuple[str, ...]) -> str:
    hint = did_you_mean(word, list(allowed))
    rest = "; allowed: " + ", ".join(allowed)
    return hint + " (allowed: " + ", ".join(allowed) + ")" if hint.startswith("; did") else rest


def load_diagram_spec(path: str) -> DiagramSpec:
    return _DiagramLoader(path).load(read_yaml_file(path))


def is_diagram_file(path: str) -> bool:
    """True when the YAML file's top level has a 'diagram' key (else it is a chart)."""
    try:
        root = read_yaml_file(path)
    except LoadError:
        return False
    return isinstance(root.value, dict) and "diagram" in root.value
