"""YAML reading: YAML 1.2 booleans, line numbers of values and code, located errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from ncs_fsm.chart.yamlio import Node, read_yaml, read_yaml_file
from ncs_fsm.errors import LoadError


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
    assert msg.startswith("f.yaml:2: YAML syntax error: could not determine a constructor")
    assert not marker.exists()


def test_read_file(tmp_path: Path) -> None:
    p = tmp_path / "c.yaml"
    p.write_text("a: on\n", encoding="utf-8")
    assert read_yaml_file(str(p)).plain() == {"a": "on"}
    missing = str(tmp_path / "nope.yaml")
    with pytest.raises(LoadError) as info:
        read_yaml_file(missing)
    assert str(info.value) == f"{missing}: cannot read file: No such file or directory"
