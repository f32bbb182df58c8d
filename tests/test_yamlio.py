"""YAML reading: YAML 1.2 booleans, line numbers of values and code, located errors."""

from __future__ import annotations

import os
import sys
import tracemalloc
from pathlib import Path

import pytest

from ncs_fsm.chart import yamlio
from ncs_fsm.chart.yamlio import (
    MAX_FILE_BYTES,
    MAX_REPARSE_CHARS,
    MAX_YAML_DEPTH,
    MAX_YAML_NODES,
    Node,
    read_yaml,
    read_yaml_file,
)
from ncs_fsm.errors import LoadError

ROOT = Path(__file__).resolve().parent.parent
# both parsers behind read_yaml: libyaml's events (when PyYAML has it) and PyYAML's own
PARSERS = [c for c in (yamlio._FAST, yamlio._PyLoader) if c is not None]


def _error(text: str) -> str:
    with pytest.raises(LoadError) as info:
        read_yaml(text, "f.yaml")
    assert len(info.value.diagnostics) == 1
    return str(info.value.diagnostics[0])


def test_on_off_yes_no_stay_strings() -> None:
    root = read_yaml("a: on\nb: off\nc: yes\nd: no\ne: y\nf: n\non: 1\n", "f.yaml")
    assert root.plain() == {"a": "on", "b": "off", "c": "yes", "d": "no", "e": "y", "f": "n",
                            "on": 1}


@pytest.mark.parametrize(("text", "value"), [
    ("true", True), ("false", False), ("True", True), ("FALSE", False),
    ("1", 1), ("1.5", 1.5), ("~", None), ("inf", "inf"), (".inf", float("inf")),
])
def test_scalars(text: str, value: object) -> None:
    assert read_yaml(f"x: {text}\n", "f.yaml").plain() == {"x": value}


def test_lines_of_values_and_code() -> None:
    text = (
        "a: 1\n"           # 1
        "b:\n"             # 2
        "  c: hello\n"     # 3
        "  d: |\n"         # 4
        "    x = 1\n"      # 5
        "    y = 2\n"      # 6
        "  e: [1, 2]\n"    # 7
        "f:\n"             # 8
        "  - g\n"          # 9
        "  - h: 3\n"       # 10
    )
    root = read_yaml(text, "f.yaml")
    assert root.line == 1
    a, b, f = root.value["a"], root.value["b"], root.value["f"]
    assert (a.line, a.code_line) == (1, 1)
    c, d, e = b.value["c"], b.value["d"], b.value["e"]
    assert b.line == 3  # a block mapping starts at its first key
    assert (c.line, c.code_line) == (3, 3)
    assert (d.line, d.code_line) == (4, 5)  # block scalar: the code starts on the next line
    assert d.value == "x = 1\ny = 2\n"
    assert e.line == 7 and [x.line for x in e.value] == [7, 7]
    assert [x.line for x in f.value] == [9, 10]
    assert f.value[1].value["h"].line == 10


def test_node_get_and_plain() -> None:
    root = read_yaml("a: {b: [1, {c: 2}]}\n", "f.yaml")
    a = root.get("a")
    assert isinstance(a, Node)
    assert a.get("b") is not None and a.get("zz") is None
    b = a.get("b")
    assert b is not None and b.get("c") is None  # a list has no keys
    assert root.plain() == {"a": {"b": [1, {"c": 2}]}}


def test_duplicate_key_names_the_full_place() -> None:
    text = "data:\n  n: 1\n  m: 2\n  n: 3\n"
    assert _error(text) == "f.yaml:4: data.n: 'n' is declared twice (first at line 2)"


def test_duplicate_key_in_a_list_item() -> None:
    text = "states:\n  A:\n    transitions:\n      - to: A\n        to: B\n"
    assert _error(text) == ("f.yaml:5: states.A.transitions[0].to: 'to' is declared twice "
                            "(first at line 4)")


def test_syntax_error_names_the_line() -> None:
    assert _error("a: 1\nb: [1, 2\nc: 3\n") == (
        "f.yaml:3: YAML syntax error: expected ',' or ']', but got ':'")
    assert _error("a: 1\n  b: 2\n") == "f.yaml:2: YAML syntax error: mapping values are not " \
                                       "allowed here"


def test_tab_indentation() -> None:
    assert _error("a: 1\n\tb: 2\n") == (
        "f.yaml:2: YAML syntax error: found character '\\t' that cannot start any token")


def test_empty_file() -> None:
    assert _error("") == "f.yaml:1: the file is empty"
    assert _error("# only a comment\n") == "f.yaml:1: the file is empty"


def test_non_string_key() -> None:
    assert _error("a: 1\n2: b\n") == "f.yaml:2: key 2 must be a string"
    assert _error("true: 1\n") == "f.yaml:1: key True must be a string"


def test_python_tags_are_not_constructed(tmp_path: Path) -> None:
    marker = tmp_path / "hacked"
    msg = _error(f"x: !!python/object/apply:os.system ['touch {marker}']\n"
                 "y: !!python/name:os.system\n")
    assert msg == ("f.yaml:1: x: the tag '!!python/object/apply:os.system' is not allowed (only "
                   "strings, numbers, booleans, null, lists and mappings are)")
    assert not marker.exists()


def test_read_file(tmp_path: Path) -> None:
    p = tmp_path / "c.yaml"
    p.write_text("a: on\n", encoding="utf-8")
    assert read_yaml_file(str(p)).plain() == {"a": "on"}
    missing = str(tmp_path / "nope.yaml")
    with pytest.raises(LoadError) as info:
        read_yaml_file(missing)
    assert str(info.value) == f"{missing}: cannot read file: No such file or directory"


def _file_error(path: Path) -> str:
    with pytest.raises(LoadError) as info:
        read_yaml_file(str(path))
    assert len(info.value.diagnostics) == 1
    return str(info.value.diagnostics[0])


# ----------------------------------------------------------------- hostile files
def test_non_utf8_file_is_one_located_line(tmp_path: Path) -> None:
    p = tmp_path / "c.yaml"
    p.write_bytes("a: 1\nb: \"é\xff\"\n".encode("utf-8", "surrogateescape").replace(
        b"\xc3\xbf", b"\xff"))
    assert _file_error(p) == f"{p}:2: not UTF-8 text (byte 0xff at column 6)"
    p.write_bytes(b"a: 1\n\xfe\xff\x00b\x00")  # UTF-16
    assert _file_error(p) == f"{p}:2: not UTF-8 text (byte 0xfe at column 1)"


def test_a_file_over_max_file_bytes_stops_at_once(tmp_path: Path) -> None:
    p = tmp_path / "big.yaml"
    p.write_bytes(b"#" * MAX_FILE_BYTES + b"\n")
    assert _file_error(p) == (f"{p}: limit max_file_bytes ({MAX_FILE_BYTES}) exceeded: the file "
                              "is larger (a chart or diagram is a few kilobytes)")
    p.write_bytes(b"#" * (MAX_FILE_BYTES - 1) + b"\n")  # at the limit: read (a comment only)
    assert _file_error(p) == f"{p}:1: the file is empty"


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero")
def test_dev_zero_is_read_only_up_to_the_limit() -> None:
    tracemalloc.start()
    try:
        msg = _file_error(Path("/dev/zero"))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert msg.startswith("/dev/zero: limit max_file_bytes")
    assert peak < 3 * MAX_FILE_BYTES


def test_a_directory_cannot_be_read(tmp_path: Path) -> None:
    assert _file_error(tmp_path).startswith(f"{tmp_path}: cannot read file: ")


@pytest.mark.parametrize("char", ["\x01", "\x1b", "\x7f", "\ufffe"])
def test_control_characters_are_located(char: str) -> None:
    code = f"U+{ord(char):04X}"
    what = "character" if char == "\ufffe" else "control character"
    assert _error(f"a: 1\nbé: 'x{char}'\n") == (
        f"f.yaml:2: {what} {code} is not allowed in YAML text (column 7); write it as an escape "
        "in a double-quoted string")


def test_escaped_control_characters_are_values() -> None:
    assert read_yaml('a: "\\x1b[2J"\n', "f.yaml").plain() == {"a": "\x1b[2J"}


@pytest.mark.parametrize("parser", PARSERS, ids=lambda c: c.__name__)
def test_recursive_alias(parser: type) -> None:
    with pytest.raises(LoadError) as info:
        yamlio._parse("chart: x\ndescription: &a [*a]\n", "f.yaml", parser)
    assert str(info.value) == ("f.yaml:2: recursive alias '*a': it stands inside the value of "
                               "its own anchor '&a'")
    with pytest.raises(LoadError) as info:
        yamlio._parse("a: &a {b: [1, {c: *a}]}\n", "f.yaml", parser)
    assert "recursive alias '*a'" in str(info.value)


@pytest.mark.parametrize("parser", PARSERS, ids=lambda c: c.__name__)
def test_nesting_is_bounded(parser: type) -> None:
    limit = (f"limit max_yaml_depth ({MAX_YAML_DEPTH}) exceeded: lists and mappings are nested "
             "deeper")
    for n in (MAX_YAML_DEPTH + 1, 600, 900):  # flow (libyaml itself stops at 1000)
        with pytest.raises(LoadError) as info:
            yamlio._parse("a: " + "[" * n + "]" * n + "\n", "f.yaml", parser)
        assert str(info.value) == f"f.yaml:1: {limit}"
    assert _error("a: " + "[" * 5000 + "]" * 5000 + "\n") == f"f.yaml:1: {limit}"
    block = "".join("  " * i + f"k{i}:\n" for i in range(MAX_YAML_DEPTH)) + \
        "  " * MAX_YAML_DEPTH + "x: 1\n"  # 65 mappings
    with pytest.raises(LoadError) as info:
        yamlio._parse(block, "f.yaml", parser)
    assert str(info.value) == f"f.yaml:{MAX_YAML_DEPTH + 1}: {limit}"
    ok = "a: " + "[" * (MAX_YAML_DEPTH - 1) + "]" * (MAX_YAML_DEPTH - 1) + "\n"  # 64 with the root
    assert yamlio._parse(ok, "f.yaml", parser).line == 1


def _laughs(levels: int) -> str:
    """The "billion laughs": each level a list of ten aliases of the one before."""
    lines = ['l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    lines += [f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 10) + "]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("parser", PARSERS, ids=lambda c: c.__name__)
def test_alias_expansion_is_bounded(parser: type) -> None:
    text = _laughs(9)  # 10**9 strings once expanded, in about 500 bytes
    assert len(text) < 600
    tracemalloc.start()
    try:
        with pytest.raises(LoadError) as info:
            yamlio._parse(text, "f.yaml", parser)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert str(info.value) == (
        f"f.yaml:5: limit max_yaml_nodes ({MAX_YAML_NODES}) exceeded: the document holds more "
        "values than that, counting each alias as a copy of what it names")
    assert peak < 2_000_000  # bytes: it stopped after a few events
    assert yamlio._parse(_laughs(3), "f.yaml", parser).get("l2") is not None  # 1,000 values: ok


def test_aliases_within_the_bounds_are_copies() -> None:
    root = read_yaml("a: &x {b: [1, 2]}\nc: *x\n", "f.yaml")
    assert root.plain() == {"a": {"b": [1, 2]}, "c": {"b": [1, 2]}}
    with pytest.raises(LoadError, match="undefined alias"):
        read_yaml("a: *nope\n", "f.yaml")


def test_integer_longer_than_python_reads() -> None:
    digits = sys.get_int_max_str_digits()
    assert _error(f"a: 1\nb: {'9' * (digits + 1)}\n") == (
        f"f.yaml:2: b: an integer of {digits + 1} digits is longer than Python reads ({digits} "
        "digits)")
    assert read_yaml(f"b: {'9' * 400}\n", "f.yaml").plain() == {"b": int("9" * 400)}


@pytest.mark.parametrize(("text", "message"), [
    ("x: !!float abc", "x: 'abc' is not a valid !!float"),
    ("x: !!int 0x", "x: '0x' is not a valid !!int"),
    ("x: !!bool maybe", "x: 'maybe' is not a valid !!bool"),
    ("x: !!int 1.5", "x: '1.5' is not a valid !!int"),
    ("x: !!timestamp x", "x: the tag '!!timestamp' is not allowed"),
    ("x: !!binary aGk=", "x: the tag '!!binary' is not allowed"),
    ("x: !!set {a, b}", "x: the tag '!!set' is not allowed"),
    ("x: !!omap [a: 1]", "x: the tag '!!omap' is not allowed"),
    ("x: !local 1", "x: the tag '!local' is not allowed"),
    ("x: !!map [1]", "x: a list cannot have the tag '!!map'"),
    ("x: !!str [1]", "x: a list cannot have the tag '!!str'"),
    ("x: !!seq abc", "x: a scalar cannot have the tag '!!seq'"),
])
def test_bad_and_foreign_tags(text: str, message: str) -> None:
    assert _error(f"a: 1\n{text}\n").startswith(f"f.yaml:2: {message}")


def test_dates_merge_and_value_keys_stay_strings() -> None:
    assert read_yaml("a: 2001-12-14\n<<: 1\n=: 2\n", "f.yaml").plain() == {
        "a": "2001-12-14", "<<": 1, "=": 2}
    assert read_yaml("x: !!str 1\ny: !!int '3'\n", "f.yaml").plain() == {"x": "1", "y": 3}


def test_keys_that_are_not_strings() -> None:
    assert _error("? [a, b]\n: 1\n") == "f.yaml:1: a key must be a string, not a list"
    assert _error("a:\n  ? {b: 1}\n  : 1\n") == "f.yaml:2: a: a key must be a string, not a mapping"
    assert _error(f"{'9' * 100}: 1\n") == f"f.yaml:1: key {'9' * 40}... must be a string"


@pytest.mark.parametrize("name", ["packet_drop", "random_delay", "ooo_removal", "paper_loop"])
def test_both_parsers_read_the_shipped_files_alike(name: str) -> None:
    text = (ROOT / "charts" / f"{name}.yaml").read_text(encoding="utf-8")
    trees = [yamlio._parse(text, "f.yaml", parser) for parser in PARSERS]
    assert all(t == trees[0] for t in trees)  # values and lines


def test_syntax_errors_keep_pyyaml_wording_up_to_max_reparse_chars() -> None:
    bad = "b: [1, 2\nc: 3\n"
    assert _error(bad) == "f.yaml:2: YAML syntax error: expected ',' or ']', but got ':'"
    if yamlio._FAST is None:
        pytest.skip("PyYAML without libyaml")
    padding = "# " + "x" * 78 + "\n"
    long = padding * (MAX_REPARSE_CHARS // len(padding) + 1) + bad
    lines = long.count("\n")  # the last one, c: 3, is where the list is found unclosed
    assert _error(long) == f"f.yaml:{lines}: YAML syntax error: did not find expected ',' or ']'"


def test_paths_that_cannot_be_opened_or_would_block(tmp_path: Path) -> None:
    with pytest.raises(LoadError) as info:  # found by the fuzz test: a chart path with a NUL
        read_yaml_file("a\x00b.yaml")
    assert str(info.value) == "a\\x00b.yaml: cannot read file: embedded null byte"
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)  # no writer: opening it for reading used to wait for one, for ever
    assert _file_error(fifo) == f"{fifo}:1: the file is empty"
