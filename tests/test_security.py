"""Charts cannot run arbitrary Python: forbidden constructs are rejected when the chart loads,
and nothing in ncs_fsm evaluates chart text with Python's eval/exec."""

from __future__ import annotations

import io
import textwrap
import tokenize
from pathlib import Path

import pytest
from conftest import ROOT, load_errors, load_text

HEAD = """\
chart: x
sample_time: 0.1
data:
  a: {scope: input, type: double}
  y: {scope: output, type: double}
  pk: {scope: input, type: packet}
  q: {scope: local, type: packet, size: 3}
default: S
states:
  S:
    during: |
"""
LINE = 12  # the first line of the during action


def during(code: str) -> str:
    return HEAD + textwrap.indent(textwrap.dedent(code), "      ")


CASES = [
    ("__import__('os')", "dunder names like '__import__' are not allowed in charts"),
    ("y = __import__('os').getcwd()", "attribute access is only allowed on packet data; "
                                      "methods cannot be called"),
    ("y = ().__class__", "attribute access is only allowed on packet data (fields value, "
                         "stamp, seq, valid)"),
    ("y = a.__class__", "attribute access is only allowed on packet data; 'a' is not a "
                        "packet"),
    ("y = a.real", "attribute access is only allowed on packet data; 'a' is not a packet"),
    ("y = pk.value.real", "attribute access is only allowed on packet data (fields value, "
                          "stamp, seq, valid)"),
    ("y = pk.__class__", "dunder names like '__class__' are not allowed in charts"),
    ("y = q[0].__class__", "dunder names like '__class__' are not allowed in charts"),
    ("y = pk.value.hex()", "attribute access is only allowed on packet data; methods cannot "
                           "be called"),
    ("open('f')", "unknown function 'open'"),
    ("open(a)", "unknown function 'open'"),
    ("y = __name__", "dunder names like '__name__' are not allowed in charts"),
    ("__builtins__ = 1.0", "dunder names like '__builtins__' are not allowed in charts"),
    ("y = __builtins__", "dunder names like '__builtins__' are not allowed in charts"),
    ("while True:\n    y = 1.0", "'while' loops are not allowed (use 'for i in range(n)' with a "
                                 "bounded n)"),
    ("import os", "import is not allowed in charts"),
    ("from os import system", "import is not allowed in charts"),
    ("y = (lambda: 1.0)()", "lambdas are not allowed in charts"),
    ("y = lambda: 1.0", "lambdas are not allowed in charts"),
    ("y = sum([1.0 for i in range(3)])", "comprehensions are not allowed in charts"),
    ("y = sum({i: 1 for i in range(3)})", "comprehensions are not allowed in charts"),
    ("y = sum(i for i in range(3))", "generators are not allowed in charts"),
    ("exec(a)", "unknown function 'exec'"),
    ("y = eval(a)", "unknown function 'eval'"),
    ("y = compile(a)", "unknown function 'compile'"),
    ("y = getattr(pk, a)", "unknown function 'getattr'"),
    ("y = globals()", "unknown function 'globals'"),
    ("def g():\n    pass", "define functions under 'functions:', not in action text"),
    ("class C:\n    pass", "classes are not allowed in charts"),
    ("with a:\n    pass", "'with' is not allowed in charts"),
    ("try:\n    y = 1.0\nexcept Exception:\n    pass", "'try' is not allowed in charts"),
    ("global y", "'global' is not allowed in charts"),
    ("del y", "'del' is not allowed in charts"),
    ("y = [a][0]", "list literals are not allowed in charts"),
    ("y = f'{a}'", "f-strings are not allowed in charts"),
    ("y = (z := 1.0)", "':=' assignments are not allowed in charts"),
    ("y = max(*a)", "max(): '*' unpacking is not allowed"),
    ("y = max(a, b=1.0)", "max(): keyword arguments are not allowed"),
]


@pytest.mark.parametrize(("code", "message"), CASES, ids=[c for c, _ in CASES])
def test_forbidden_in_actions(code: str, message: str) -> None:
    assert load_errors(during(code)) == [f"x.yaml:{LINE}: states.S.during: {message}"]


def test_error_on_the_line_of_the_construct() -> None:
    code = "y = 1.0\ny = a\nimport os\n"
    assert load_errors(during(code)) == [
        f"x.yaml:{LINE + 2}: states.S.during: import is not allowed in charts"]


@pytest.mark.parametrize(("condition", "message"), [
    ("__import__('os')", "dunder names like '__import__' are not allowed in charts"),
    ("().__class__", "attribute access is only allowed on packet data (fields value, stamp, "
                     "seq, valid)"),
    ("(lambda: True)()", "lambdas are not allowed in charts"),
    ("any([True for i in range(2)])", "comprehensions are not allowed in charts"),
    ("eval(a)", "unknown function 'eval'"),
])
def test_forbidden_in_conditions(condition: str, message: str) -> None:
    text = HEAD + "      y = a\n    transitions:\n      - to: S\n" \
                  f"        condition: \"{condition}\"\n"
    assert load_errors(text) == [f"x.yaml:15: states.S.transitions[0].condition: {message}"]


def test_forbidden_in_functions() -> None:
    text = HEAD + "      y = a\nfunctions:\n  g:\n    body: |\n      y = 1.0\n      import os\n"
    assert load_errors(text) == ["x.yaml:17: functions.g.body: import is not allowed in charts"]
    text = HEAD + ("      y = a\nfunctions:\n  g:\n    body: |\n      for i in range(3):\n"
                   "          while True:\n              break\n")
    assert load_errors(text) == [
        "x.yaml:17: functions.g.body: 'while' loops are not allowed (use 'for i in range(n)' "
        "with a bounded n)"]
    text = text.replace("while True:", "if True:")
    assert load_errors(text) == [
        "x.yaml:18: functions.g.body: 'break' is not allowed in charts (loops always run their "
        "whole range)"]


def test_loops_only_in_functions() -> None:
    assert load_errors(during("for i in range(3):\n    y = 1.0")) == [
        f"x.yaml:{LINE}: states.S.during: 'for' loops are only allowed in function bodies; "
        "move the loop into a function under 'functions:'"]


@pytest.mark.parametrize("name", ["__init__", "__class__", "__import__"])
def test_dunder_names_for_data_states_functions(name: str) -> None:
    data = HEAD.replace("  a: {scope: input, type: double}", f"  {name}: {{scope: input, "
                        "type: double}")
    assert load_errors(data + "      y = 1.0\n") == [
        f"x.yaml:4: data.{name}: dunder names like '{name}' are not allowed in charts"]
    state = HEAD + f"      y = 1.0\n  {name}:\n    entry: y = 2.0\n"
    assert f"x.yaml:14: states.{name}: dunder names like '{name}' are not allowed in charts" \
        in load_errors(state)
    func = HEAD + f"      y = 1.0\nfunctions:\n  {name}:\n    body: y = 2.0\n"
    assert load_errors(func) == [
        f"x.yaml:15: functions.{name}: dunder names like '{name}' are not allowed in charts"]


def test_python_keywords_and_builtins_as_data_names() -> None:
    text = HEAD.replace("  a: {scope: input, type: double}",
                        "  import: {scope: input, type: double}\n  rand: {scope: local, "
                        "type: double}")
    assert load_errors(text + "      y = 1.0\n") == [
        "x.yaml:4: data.import: data name 'import' must be an identifier",
        "x.yaml:5: data.rand: 'rand' is a reserved name of the action language",
    ]


def test_allowed_constructs_still_load() -> None:
    code = """\
        y = a
        if pk.valid and q[0].stamp < pk.stamp:
            q[1] = pk
            y = max(a, pk.value) + sqrt(abs(a))
        q[2].valid = False
        """
    load_text(during(code))


# ------------------------------------------------------------- the sources
_DANGEROUS = frozenset({"eval", "exec", "compile"})


def _calls(path: Path) -> list[tuple[int, str]]:
    """(line, name) of each call ``name(`` of a bare eval/exec/compile (not ``x.name(``),
    ignoring comments and strings."""
    toks = [t for t in tokenize.generate_tokens(io.StringIO(path.read_text("utf-8")).readline)
            if t.type not in (tokenize.COMMENT, tokenize.NL, tokenize.NEWLINE)]
    found = []
    for i, t in enumerate(toks[:-1]):
        prev = toks[i - 1].string if i > 0 else ""
        if (t.type == tokenize.NAME and t.string in _DANGEROUS and toks[i + 1].string == "("
                and prev not in (".", "def")):
            found.append((t.start[0], t.string))
    return found


def test_no_eval_or_exec_in_the_package() -> None:
    sources = sorted((ROOT / "ncs_fsm").rglob("*.py"))
    assert len(sources) > 10
    found = [f"{p.relative_to(ROOT)}:{line}: {name}(" for p in sources
             for line, name in _calls(p)]
    assert found == []


def test_the_source_scan_finds_calls(tmp_path: Path) -> None:
    """The scan above is not vacuous: it sees real calls and skips comments, strings, methods."""
    sample = tmp_path / "sample.py"
    sample.write_text("x = 1  # eval(x)\ny = eval('1')\nz = re.compile('a')\n"
                      "s = 'exec(1)'\nexec (y)\n", encoding="utf-8")
    assert _calls(sample) == [(2, "eval"), (5, "exec")]
