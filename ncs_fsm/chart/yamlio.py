"""YAML reading that keeps line numbers and keeps ``on``/``off``/``yes``/``no`` as strings.

PyYAML follows YAML 1.1, where ``on:`` is the boolean True; a chart's ``on:`` key (Stateflow's
``on every(...)`` actions) must stay a string, so booleans are only ``true``/``false``. Dates
(``2024-01-31``), ``<<`` and ``=`` stay strings too.
Mappings and sequences come back as :class:`Node` trees that remember where each value stood.

Reading is bounded, so that no file can make it run long or use much memory: a file is read as
at most :data:`MAX_FILE_BYTES` bytes, lists and mappings nest at most :data:`MAX_YAML_DEPTH`
deep, and a document holds at most :data:`MAX_YAML_NODES` values once its aliases are expanded
(an alias counts as a copy of what it names, so "billion laughs" files stop after a few
thousand events); an alias inside the value it names (``a: &x [*x]``) is rejected. Only plain
data is accepted: strings, numbers, booleans, null, lists and mappings (no other tag). Every
problem becomes a :class:`~ncs_fsm.errors.LoadError` of one located line.

The text is parsed by libyaml when PyYAML has it (about twenty times faster) and by PyYAML's
own parser otherwise. Both feed the same bounded composer below. When libyaml rejects a text of
up to :data:`MAX_REPARSE_CHARS` characters, it is parsed again by PyYAML's parser, whose messages
name what was found (``expected ',' or ']', but got ':'``); a longer text keeps libyaml's
message, since the pure-Python parser would take seconds on it. The two parsers agree on every
shipped file and on the fuzz tests' mutations of them, except that libyaml accepts a tab inside a
flow collection (``{a: 1,\tb: 2}``), which YAML allows and PyYAML rejects.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import yaml
from yaml.composer import Composer
from yaml.constructor import SafeConstructor
from yaml.events import AliasEvent, MappingStartEvent, SequenceStartEvent
from yaml.resolver import Resolver

from ..errors import Diagnostic, LoadError, limit_exceeded
from ..userfile import read_text

MAX_FILE_BYTES = 1024 * 1024  # bytes read from one chart or diagram file
MAX_YAML_DEPTH = 64  # lists and mappings nested inside each other
MAX_YAML_NODES = 20_000  # values (scalars, lists, mappings) after alias expansion
MAX_REPARSE_CHARS = 256 * 1024  # a longer text keeps libyaml's wording of a syntax error

_TAG = "tag:yaml.org,2002:"
_PLAIN_TAGS = frozenset(_TAG + t for t in ("str", "int", "float", "bool", "null", "seq", "map"))


class _Resolver(Resolver):
    """YAML 1.2 booleans (only true/false); no timestamps, merge keys or value keys."""


_Resolver.yaml_implicit_resolvers = {
    key: [(tag, rx) for tag, rx in resolvers
          if tag not in (_TAG + "bool", _TAG + "timestamp", _TAG + "merge", _TAG + "value")]
    for key, resolvers in Resolver.yaml_implicit_resolvers.items()
}
_Resolver.add_implicit_resolver(
    _TAG + "bool",
    re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
    list("tTfF"),
)


class _LimitHit(Exception):
    """A bound of the composer was reached; carries the located diagnostic."""

    def __init__(self, diag: Diagnostic):
        super().__init__(str(diag))
        self.diag = diag


class _BoundedComposer(Composer):
    """PyYAML's composer with a depth bound, an expanded-size bound and no recursive aliases.

    ``_count`` is the number of values the document would have with every alias replaced by a
    copy of what it names: each composed node adds one, each alias adds the size of its anchor's
    value (``_size``). It is checked at every step, so the bound trips after a number of events
    proportional to the file, whatever the expansion would be.
    """

    _file = "<yaml>"
    peek_event: Callable[[], Any]  # from the parser it is mixed with

    def _bounds_init(self, file: str) -> None:
        self._file = file
        self._depth = 0
        self._count = 0
        self._open: set[str] = set()  # anchors whose value is being composed
        self._size: dict[str, int] = {}  # anchor -> expanded size of its value

    def _fail(self, event: Any, message: str) -> _LimitHit:
        return _LimitHit(Diagnostic(self._file, event.start_mark.line + 1, "", message))

    def _grow(self, n: int, event: Any) -> None:
        self._count += n
        if self._count > MAX_YAML_NODES:
            raise self._fail(event, limit_exceeded(
                "max_yaml_nodes", MAX_YAML_NODES,
                "the document holds more values than that, counting each alias as a copy of "
                "what it names"))

    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()
        if isinstance(event, AliasEvent):
            anchor = event.anchor
            if anchor in self._open:
                raise self._fail(event, f"recursive alias '*{anchor}': it stands inside the "
                                        f"value of its own anchor '&{anchor}'")
            node = super().compose_node(parent, index)  # an undefined alias is reported here
            self._grow(self._size.get(str(anchor), 1), event)
            return node
        collection = isinstance(event, SequenceStartEvent | MappingStartEvent)
        if collection and self._depth >= MAX_YAML_DEPTH:
            raise self._fail(event, limit_exceeded(
                "max_yaml_depth", MAX_YAML_DEPTH, "lists and mappings are nested deeper"))
        anchor = event.anchor
        before = self._count
        self._grow(1, event)
        if anchor is not None:
            self._open.add(anchor)
        self._depth += collection
        node = super().compose_node(parent, index)
        self._depth -= collection
        if anchor is not None:
            self._open.discard(anchor)
            self._size[anchor] = self._count - before
        return node


class _PyLoader(yaml.reader.Reader, yaml.scanner.Scanner, yaml.parser.Parser, _BoundedComposer,
                SafeConstructor, _Resolver):
    """PyYAML's own reader, scanner and parser."""

    def __init__(self, text: str, file: str):
        yaml.reader.Reader.__init__(self, text)
        yaml.scanner.Scanner.__init__(self)
        yaml.parser.Parser.__init__(self)
        _BoundedComposer.__init__(self)
        SafeConstructor.__init__(self)
        _Resolver.__init__(self)
        self._bounds_init(file)


try:
    from yaml import cyaml as _cyaml

    _CParser: Any = getattr(_cyaml, "CParser", None)
except ImportError:  # pragma: no cover - PyYAML built without libyaml
    _CParser = None
_FAST: type | None = None
if _CParser is not None:  # pragma: no branch - PyYAML wheels ship libyaml
    class _CLoader(_BoundedComposer, _CParser, SafeConstructor, _Resolver):
        """libyaml's parser (events only); composing stays in Python, bounded."""

        def __init__(self, text: str, file: str):
            _CParser.__init__(self, text)
            _BoundedComposer.__init__(self)
            SafeConstructor.__init__(self)
            _Resolver.__init__(self)
            self._bounds_init(file)

    _FAST = _CLoader


class OneLine(int):
    """The line of a flow scalar (plain or quoted) whose text holds line breaks that are not the
    file's (a ``\\n`` escape, folded lines): every line of its text is reported at this line."""

    __slots__ = ()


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


def _short_tag(tag: str) -> str:
    return "!!" + tag[len(_TAG):] if tag.startswith(_TAG) else tag


def _shown(text: str, limit: int = 40) -> str:
    return repr(text if len(text) <= limit else text[:limit] + "...")


class _Converter:
    """yaml nodes to :class:`Node` trees; scalars are constructed one by one, errors located."""

    def __init__(self, loader: Any, file: str):
        self.loader, self.file = loader, file

    def fail(self, node: yaml.Node, place: str, message: str) -> LoadError:
        return LoadError([Diagnostic(self.file, node.start_mark.line + 1, place, message)])

    def scalar(self, node: yaml.Node, place: str) -> Any:
        if not isinstance(node, yaml.ScalarNode):  # pragma: no cover - callers check
            raise self.fail(node, place, "expected a scalar")
        try:
            return self.loader.construct_object(node, deep=True)
        except (ValueError, TypeError, KeyError, AttributeError, OverflowError,
                yaml.YAMLError) as exc:
            digits = str(node.value).lstrip("+-").replace("_", "")
            if node.tag == _TAG + "int" and digits.isdigit() \
                    and len(digits) > sys.get_int_max_str_digits() > 0:
                msg = (f"an integer of {len(digits)} digits is longer than Python reads "
                       f"({sys.get_int_max_str_digits()} digits)")
            else:
                msg = f"{_shown(str(node.value))} is not a valid {_short_tag(node.tag)}"
                if isinstance(exc, yaml.MarkedYAMLError) and exc.problem:
                    msg += f" ({exc.problem})"
            raise self.fail(node, place, msg) from None

    def convert(self, node: yaml.Node, path: str = "") -> Node:
        line = node.start_mark.line + 1
        if node.tag not in _PLAIN_TAGS:
            raise self.fail(node, path, f"the tag {_short_tag(node.tag)!r} is not allowed (only "
                            "strings, numbers, booleans, null, lists and mappings are)")
        if isinstance(node, yaml.MappingNode):
            if node.tag != _TAG + "map":
                raise self.fail(node, path, f"a mapping cannot have the tag "
                                            f"{_short_tag(node.tag)!r}")
            out: dict[str, Node] = {}
            first: dict[str, int] = {}
            for key_node, value_node in node.value:
                kline = key_node.start_mark.line + 1
                if not isinstance(key_node, yaml.ScalarNode):
                    kind = "a list" if isinstance(key_node, yaml.SequenceNode) else "a mapping"
                    raise self.fail(key_node, path, f"a key must be a string, not {kind}")
                key = self.scalar(key_node, path)
                if not isinstance(key, str):
                    raise self.fail(key_node, path, f"key {_shown(repr(key))[1:-1]} must be a "
                                                    "string")
                place = f"{path}.{key}" if path else key
                if key in out:
                    raise self.fail(key_node, place, f"'{key}' is declared twice (first at "
                                                     f"line {first[key]})")
                first[key] = kline
                out[key] = self.convert(value_node, place)
            return Node(out, line, line)
        if isinstance(node, yaml.SequenceNode):
            if node.tag != _TAG + "seq":
                raise self.fail(node, path, f"a list cannot have the tag "
                                            f"{_short_tag(node.tag)!r}")
            return Node([self.convert(v, f"{path}[{i}]") for i, v in enumerate(node.value)],
                        line, line)
        if node.tag in (_TAG + "seq", _TAG + "map"):
            raise self.fail(node, path, f"a scalar cannot have the tag {_short_tag(node.tag)!r}")
        value = self.scalar(node, path)
        code_line = line + 1 if getattr(node, "style", None) in ("|", ">") else \
            OneLine(line) if isinstance(value, str) and "\n" in value else line
        return Node(value, line, code_line)


def _parse(text: str, file: str, loader_class: type) -> Node:
    loader = loader_class(text, file)
    try:
        root = loader.get_single_node()
        if root is None:
            raise LoadError([Diagnostic(file, 1, "", "the file is empty")])
        return _Converter(loader, file).convert(root)
    except _LimitHit as exc:
        raise LoadError([exc.diag]) from None
    finally:
        loader.dispose()


def _position(text: str, index: int) -> tuple[int, int]:
    """1-based line and column of character ``index`` of ``text``."""
    index = max(0, min(index, len(text)))
    return text.count("\n", 0, index) + 1, index - (text.rfind("\n", 0, index) + 1) + 1


def _error(exc: yaml.YAMLError, text: str, file: str, from_libyaml: bool) -> LoadError:
    """One located line for a YAML error of either parser."""
    if isinstance(exc, yaml.reader.ReaderError):
        index = exc.position
        if from_libyaml:  # libyaml counts bytes of the UTF-8 text
            index = len(text.encode("utf-8", "surrogatepass")[:index].decode("utf-8", "replace"))
        line, col = _position(text, index)
        code = exc.character if isinstance(exc.character, int) else \
            ord(text[index]) if index < len(text) else 0
        what = "control character" if code < 0x20 or 0x7f <= code < 0xa0 else "character"
        return LoadError([Diagnostic(file, line, "", f"{what} U+{code:04X} is not allowed in "
                                     f"YAML text (column {col}); write it as an escape in a "
                                     "double-quoted string")])
    if isinstance(exc, yaml.MarkedYAMLError):
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else 0
        problem = exc.problem or exc.context or "invalid YAML"
        return LoadError([Diagnostic(file, line, "", f"YAML syntax error: {problem}")])
    return LoadError([Diagnostic(file, 0, "", f"YAML error: {exc}")])


def read_yaml(text: str, file: str) -> Node:
    """Parse YAML text; every problem becomes a :class:`LoadError` naming file and line."""
    if _FAST is not None:
        try:
            return _parse(text, file, _FAST)
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            if "maximum nesting depth" in str(getattr(exc, "problem", "")) and mark is not None:
                # libyaml stops at 1000 levels, far beyond MAX_YAML_DEPTH: PyYAML's scanner
                # would take most of a second to reach the same verdict
                raise LoadError([Diagnostic(file, mark.line + 1, "", limit_exceeded(
                    "max_yaml_depth", MAX_YAML_DEPTH, "lists and mappings are nested deeper"))]
                ) from None
            if len(text) > MAX_REPARSE_CHARS:
                raise _error(exc, text, file, True) from None
        except UnicodeError:  # a lone surrogate, which libyaml cannot encode
            pass
    try:
        return _parse(text, file, _PyLoader)
    except yaml.YAMLError as exc:
        raise _error(exc, text, file, False) from None


def read_text_file(path: str) -> str:
    """A chart's, diagram's or study's text: at most :data:`MAX_FILE_BYTES` bytes of UTF-8,
    read without blocking (:mod:`ncs_fsm.userfile`), else a located error."""
    return read_text(path, MAX_FILE_BYTES, "max_file_bytes",
                     "the file is larger (a chart or diagram is a few kilobytes)")


def read_yaml_file(path: str) -> Node:
    return read_yaml(read_text_file(path), path)
