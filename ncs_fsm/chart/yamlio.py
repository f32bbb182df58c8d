"""YAML reading that keeps line numbers and keeps ``on``/``off``/``yes``/``no`` as strings.

PyYAML follows YAML 1.1, where ``on:`` is the boolean True; a chart's ``on:`` key (Stateflow's
``on every(...)`` actions) must stay a string, so booleans are only ``true``/``false``.
Mappings and sequences come back as :class:`Node` trees that remember where each value stood.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import yaml

from ..errors import Diagnostic, LoadError


class _Loader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 booleans (only true/false)."""


_Loader.yaml_implicit_resolvers = {
    key: [(tag, rx) for tag, rx in resolvers if tag != "tag:yaml.org,2002:bool"]
    for key, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:bool",
    re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
    list("tTfF"),
)


@dataclass(frozen=True)
class Node:
    """A YAML value with its position: ``value`` is a dict of Nodes, a list of Nodes or a scalar."""

    value: Any
    line: int  # 1-based line of the value
    code_line: int  # 1-based line where the text of a scalar starts (block scalars: next line)

    def get(self, key: str) -> Node | None:
        if isinstance(self.value, dict):
            return self.value.get(key)
        return None

    def plain(self) -> Any:
        """The value with positions stripped (for defaults and tests)."""
        if isinstance(self.value, dict):
            return {k: v.plain() for k, v in self.value.items()}
        if isinstance(self.value, list):
            return [v.plain() for v in self.value]
        return self.value


def _convert(node: yaml.Node, loader: _Loader, file: str, path: str = "") -> Node:
    line = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        out: dict[str, Node] = {}
        first: dict[str, int] = {}
        for key_node, value_node in node.value:
            key = loader.construct_object(key_node, deep=True)
            kline = key_node.start_mark.line + 1
            if not isinstance(key, str):
                raise LoadError([Diagnostic(file, kline, "", f"key {key!r} must be a string")])
            place = f"{path}.{key}" if path else key
            if key in out:
                raise LoadError([Diagnostic(
                    file, kline, place, f"'{key}' is declared twice (first at line {first[key]})")])
            first[key] = kline
            out[key] = _convert(value_node, loader, file, place)
        return Node(out, line, line)
    if isinstance(node, yaml.SequenceNode):
        return Node([_convert(v, loader, file, f"{path}[{i}]") for i, v in enumerate(node.value)],
                    line, line)
    value = loader.construct_object(node, deep=True)
    code_line = line + 1 if getattr(node, "style", None) in ("|", ">") else line
    return Node(value, line, code_line)


def read_yaml(text: str, file: str) -> Node:
    """Parse YAML text; syntax errors become a :class:`LoadError` naming file and line."""
    loader = _Loader(text)
    try:
        root = loader.get_single_node()
        if root is None:
            raise LoadError([Diagnostic(file, 1, "", "the file is empty")])
        return _convert(root, loader, file)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else 0
        problem = exc.problem or exc.context or "invalid YAML"
        raise LoadError([Diagnostic(file, line, "", f"YAML syntax error: {problem}")]) from None
    except yaml.YAMLError as exc:
        raise LoadError([Diagnostic(file, 0, "", f"YAML error: {exc}")]) from None
    finally:
        loader.dispose()


def read_yaml_file(path: str) -> Node:
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    except OSError as exc:
        raise LoadError([Diagnostic(path, 0, "", f"cannot read file: {exc.strerror}")]) from None
    return read_yaml(text, path)
