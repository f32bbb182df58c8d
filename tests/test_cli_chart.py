"""The chart commands of the CLI, through ``ncs_fsm.cli.main``: ``validate``, ``chart run``,
``chart show`` and ``chart schema``; exit codes, and one line per error without a traceback."""

from __future__ import annotations

import csv
import io
import json
import os
import re
import time
from pathlib import Path

import pytest
from conftest import chart_path

from ncs_fsm.chart.spec import json_schema
from ncs_fsm.cli import main

Capture = pytest.CaptureFixture[str]

COUNTER = """\
chart: counter
sample_time: 0.1
data:
  go: {scope: input, type: bool, initial: true}
  x:  {scope: input, type: double}
  n:  {scope: output, type: int}
  y:  {scope: output, type: double}
default: Idle
states:
  Idle:
    transitions:
      - to: Run
        condition: go
  Run:
    entry: n = 0
    during: |
      n += 1
      y = 2.0 * x
    transitions:
      - to: Idle
        condition: not go
"""

BAD = """\
chart: bad
sample_time: 0.1
data:
  y: {scope: output, type: double}
default: S
states:
  S:
    transitions:
      - to: T
    during: |
      y = z + 1.0
"""


def _write(tmp_path: Path, name: str, text: str) -> str:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return str(p)


def _run(argv: list[str], capsys: Capture) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


# -------------------------------------------------------------------- validate
def test_validate_ok(capsys: Capture) -> None:
    code, out, err = _run(["validate", chart_path("packet_drop"), chart_path("random_delay")],
                          capsys)
    assert code == 0 and err == ""
    assert out.splitlines()[0] == (f"{chart_path('packet_drop')}: ok (chart 'packet_drop', "
                                   "1 state(s), 2 function(s))")
    assert out.splitlines()[1].startswith(f"{chart_path('random_delay')}: ok (chart ")


def test_validate_bad_prints_one_line_per_error(tmp_path: Path, capsys: Capture) -> None:
    bad = _write(tmp_path, "bad.yaml", BAD)
    good = _write(tmp_path, "good.yaml", COUNTER)
    code, out, err = _run(["validate", bad, good], capsys)
    assert code == 2
    assert err.splitlines() == [
        f"{bad}:9: states.S.transitions[0].to: unknown state 'T'; allowed: S",
        f"{bad}:11: states.S.during: undefined name 'z'",
    ]
    assert out == f"{good}: ok (chart 'counter', 2 state(s), 0 function(s))\n"
    assert "Traceback" not in err


def test_validate_warning_keeps_exit_code_zero(tmp_path: Path, capsys: Capture) -> None:
    path = _write(tmp_path, "w.yaml", "chart: w\nsample_time: 1\ndefault: A\nstates:\n"
                                      "  A: {}\n  B: {}\n")
    code, out, err = _run(["validate", path], capsys)
    assert code == 0
    assert err == (f"{path}:6: states.B: warning: state 'B' is unreachable (no transition "
                   "leads to it)\n")
    assert out.startswith(f"{path}: ok")


def test_validate_yaml_syntax_error_and_missing_file(tmp_path: Path, capsys: Capture) -> None:
    path = _write(tmp_path, "s.yaml", "chart: s\nsample_time: [0.1\n")
    code, _, err = _run(["validate", path, str(tmp_path / "none.yaml")], capsys)
    assert code == 2
    lines = err.splitlines()
    assert len(lines) == 2
    assert lines[0].startswith(f"{path}:") and "YAML syntax error" in lines[0]
    assert lines[1] == f"{tmp_path / 'none.yaml'}: cannot read file: No such file or directory"


def test_a_bad_chart_gives_exit_2_in_run_and_show(tmp_path: Path, capsys: Capture) -> None:
    bad = _write(tmp_path, "bad.yaml", BAD)
    for argv in (["chart", "run", bad, "--ticks", "3"], ["chart", "show", bad]):
        code, out, err = _run(argv, capsys)
        assert code == 2 and out == ""
        assert len(err.splitlines()) == 2 and all(ln.startswith(f"{bad}:")
                                                  for ln in err.splitlines())


# ------------------------------------------------------------------- chart run
def _rows(text: str) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(text)))


def test_run_with_trace_prints_n_rows_and_n_trace_lines(tmp_path: Path, capsys: Capture) -> None:
    path = _write(tmp_path, "c.yaml", COUNTER)
    code, out, err = _run(["chart", "run", path, "--ticks", "7", "--trace"], capsys)
    assert code == 0
    rows = _rows(out)
    assert len(rows) == 7
    assert list(rows[0]) == ["tick", "t", "state", "n", "y"]
    assert [r["state"] for r in rows] == ["Idle"] + ["Run"] * 6
    assert [r["n"] for r in rows] == ["0", "0", "1", "2", "3", "4", "5"]
    trace = err.splitlines()
    assert len(trace) == 7
    assert trace[0] == "tick 0 t=0 - -> Idle fired default: (nothing)"
    assert trace[1] == "tick 1 t=0.1 Idle -> Run fired Idle -> Run [go]: Run.entry"
    assert trace[2] == "tick 2 t=0.2 Run -> Run: Run.during"
    assert all(ln.startswith(f"tick {k} t=") for k, ln in enumerate(trace))


def test_run_without_trace_prints_nothing_on_stderr(capsys: Capture) -> None:
    code, out, err = _run(["chart", "run", chart_path("packet_drop"), "--ticks", "25"], capsys)
    assert code == 0 and err == ""
    rows = _rows(out)
    assert len(rows) == 25
    # the built-in source offers a packet every 0.1 s = 10 ticks; decisions at 0, 10, 20
    assert [r["sent"] for r in rows][::10] == ["1", "2", "3"]


def test_run_set_seed_and_out(tmp_path: Path, capsys: Capture) -> None:
    def dropped(seed: str, p: str) -> list[str]:
        out = tmp_path / f"o{seed}{p}.csv"
        code, stdout, _ = _run(["chart", "run", chart_path("packet_drop"), "--ticks", "400",
                                "--set", f"p={p}", "--set", "ratio=1", "--every", "1",
                                "--seed", seed,
                                "--out", str(out)], capsys)
        assert code == 0 and stdout == ""
        return [r["dropped"] for r in _rows(out.read_text(encoding="utf-8"))]

    assert dropped("1", "0.5") == dropped("1", "0.5")
    assert dropped("1", "0.5") != dropped("2", "0.5")
    assert dropped("1", "0.0")[-1] == "0" and dropped("1", "1.0")[-1] == "400"


def test_set_with_a_bad_name_is_one_line_exit_2(capsys: Capture) -> None:
    code, out, err = _run(["chart", "run", chart_path("packet_drop"), "--set", "q=0.5"], capsys)
    assert code == 2 and out == ""
    assert err == "error: --set: chart 'packet_drop' has no parameter 'q'; allowed: p, ratio\n"
    code, _, err = _run(["chart", "run", chart_path("packet_drop"), "--set", "pp=0.5"], capsys)
    assert code == 2
    assert err == "error: --set: chart 'packet_drop' has no parameter 'pp'; did you mean 'p'?\n"


@pytest.mark.parametrize(("item", "message"), [
    ("p=abc", r"error: --set: parameter 'p' expects a double, got 'abc'"),
    ("ratio=2.5", r"error: --set: parameter 'ratio' expects an? int(eger)?, got '2\.5'"),
    ("p", r"error: --set 'p': expected name=value"),
])
def test_set_with_a_bad_value_is_one_line_exit_2(item: str, message: str,
                                                 capsys: Capture) -> None:
    code, _, err = _run(["chart", "run", chart_path("packet_drop"), "--set", item], capsys)
    assert code == 2
    assert len(err.splitlines()) == 1
    assert re.fullmatch(message, err.splitlines()[0]), err


def test_bad_options_are_one_line_exit_2(capsys: Capture) -> None:
    # argparse's errors: the command's usage line, then the error (tests/test_cli_help.py)
    code, _, err = _run(["chart", "run", chart_path("packet_drop"), "--ticks", "0"], capsys)
    assert code == 2
    assert err.splitlines() == ["usage: ncs-fsm chart run [options] FILE   (see ncs-fsm chart "
                                "run --help)",
                                "error: ncs-fsm chart run: argument --ticks: must be at least 1, "
                                "got 0"]
    code, _, err = _run(["chart", "show", chart_path("packet_drop"), "--dot", "--mermaid"],
                        capsys)
    assert code == 2 and len(err.splitlines()) == 2 and "not allowed with" in err


def test_input_csv_drives_the_chart(tmp_path: Path, capsys: Capture) -> None:
    path = _write(tmp_path, "c.yaml", COUNTER)
    data = _write(tmp_path, "in.csv", "go,x\ntrue,1.5\n1,2.0\n,3.0\nfalse,\n")
    code, out, _ = _run(["chart", "run", path, "--ticks", "10", "--input", data], capsys)
    assert code == 0
    rows = _rows(out)
    assert len(rows) == 4  # the CSV has 4 rows
    assert [r["state"] for r in rows] == ["Idle", "Run", "Run", "Idle"]
    # an empty cell keeps the input's last value: x stays 3.0 in the last row
    assert [r["y"] for r in rows] == ["0.0", "0.0", "6.0", "6.0"]


def test_input_csv_with_a_bad_column_names_file_and_line(tmp_path: Path, capsys: Capture) -> None:
    data = _write(tmp_path, "in.csv", "inp.value,inp.stamp,inp.seq,inp.valid,inp.vaild\n"
                                      "1,0,0,1,1\n")
    code, out, err = _run(["chart", "run", chart_path("packet_drop"), "--ticks", "3",
                           "--input", data], capsys)
    assert code == 2 and out == ""
    assert err.splitlines() == [
        f"error: {data}:1: unknown column 'inp.vaild'; the chart's inputs are: inp.seq, "
        "inp.stamp, inp.valid, inp.value"]


def test_input_csv_with_a_bad_value_names_the_line(tmp_path: Path, capsys: Capture) -> None:
    data = _write(tmp_path, "in.csv", "inp.value,inp.stamp,inp.seq,inp.valid\n"
                                      "1,0,0,1\n2,0.1,one,1\n")
    code, _, err = _run(["chart", "run", chart_path("packet_drop"), "--ticks", "3",
                         "--input", data], capsys)
    assert code == 2
    assert err.splitlines() == [f"error: {data}:3: column 'inp.seq': 'one' is not an int"]
    code, _, err = _run(["chart", "run", chart_path("packet_drop"), "--input",
                         str(tmp_path / "none.csv")], capsys)
    assert code == 2
    assert err.splitlines() == [f"{tmp_path / 'none.csv'}: cannot read file: No such file or "
                                "directory"]


def test_a_runtime_error_is_one_line_exit_1(tmp_path: Path, capsys: Capture) -> None:
    path = _write(tmp_path, "r.yaml", "chart: r\nsample_time: 1\ndata:\n"
                                      "  a: {scope: local, type: int, size: 2}\n"
                                      "  i: {scope: output, type: int}\n"
                                      "default: S\nstates:\n  S:\n    during: |\n"
                                      "      i += 1\n      a[i] = 1\n")
    code, out, err = _run(["chart", "run", path, "--ticks", "5"], capsys)
    assert code == 1
    assert err.splitlines() == ["error: chart failed at run time: index 2 out of range for 'a' "
                                "(size 2) (in S.during, line 11; chart 'r', state S, tick 2)"]
    assert len(_rows(out)) == 2  # the ticks before the failure were written


# ------------------------------------------------------------ show and schema
@pytest.mark.parametrize("option", [[], ["--dot"], ["--mermaid"]])
def test_show(option: list[str], tmp_path: Path, capsys: Capture) -> None:
    path = _write(tmp_path, "c.yaml", COUNTER)
    code, out, err = _run(["chart", "show", path, *option], capsys)
    assert code == 0 and err == ""
    assert "Idle" in out and "Run" in out and "n = 0" in out and "not go" in out
    first = out.splitlines()[0]
    expected = {"": f"chart counter ({path}), sample time 0.1 s",
                "--dot": 'digraph "counter" {', "--mermaid": "stateDiagram-v2"}
    assert first == expected[" ".join(option)]


def test_schema_prints_the_json_schema(capsys: Capture) -> None:
    code, out, err = _run(["chart", "schema"], capsys)
    assert code == 0 and err == ""
    assert json.loads(out) == json_schema()


# ----------------------------------------------------- hostile files and ranges (issue 11)
def test_validate_reports_each_bad_file_and_goes_on(tmp_path: Path, capsys: Capture) -> None:
    not_utf8 = tmp_path / "latin1.yaml"
    not_utf8.write_bytes(COUNTER.replace("counter", "compteur é").encode("latin-1"))
    control = _write(tmp_path, "ctrl.yaml", COUNTER.replace("chart: counter", "chart: 'a\x07'"))
    bomb = _write(tmp_path, "bomb.yaml", "chart: x\ndescription: &a [*a]\n")
    good = _write(tmp_path, "good.yaml", COUNTER)
    code, out, err = _run(["validate", str(not_utf8), control, bomb, good, chart_path(
        "paper_loop")], capsys)
    assert code == 2
    assert err.splitlines() == [
        f"{not_utf8}:1: not UTF-8 text (byte 0xe9 at column 17)",
        f"{control}:1: control character U+0007 is not allowed in YAML text (column 10); write "
        "it as an escape in a double-quoted string",
        f"{bomb}:2: recursive alias '*a': it stands inside the value of its own anchor '&a'",
    ]
    assert out.splitlines()[0] == f"{good}: ok (chart 'counter', 2 state(s), 0 function(s))"
    assert out.splitlines()[1].startswith(f"{chart_path('paper_loop')}: ok (diagram ")


def test_validate_parses_each_file_once(capsys: Capture, monkeypatch: pytest.MonkeyPatch) -> None:
    from collections import Counter

    from ncs_fsm.chart import yamlio
    from ncs_fsm.diagram import values

    parsed: Counter[str] = Counter()
    real = yamlio.read_yaml

    def counting(text: str, file: str) -> yamlio.Node:
        parsed[Path(file).name] += 1
        return real(text, file)

    monkeypatch.setattr(yamlio, "read_yaml", counting)
    monkeypatch.setattr(values, "_SHARED", type(values._SHARED)())  # charts of earlier builds
    code, _, _ = _run(["validate", chart_path("packet_drop"), chart_path("paper_loop")], capsys)
    assert code == 0
    # the diagram and the chart given once each; a diagram's charts once per build
    assert parsed == {"packet_drop.yaml": 2, "paper_loop.yaml": 1, "random_delay.yaml": 1,
                      "ooo_removal.yaml": 1}


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="no /dev/zero")
def test_validate_dev_zero(capsys: Capture) -> None:
    from ncs_fsm.chart.yamlio import MAX_FILE_BYTES

    code, out, err = _run(["validate", "/dev/zero"], capsys)
    assert (code, out) == (2, "")
    assert err == (f"/dev/zero: limit max_file_bytes ({MAX_FILE_BYTES}) exceeded: the file is "
                   "larger (a chart or diagram is a few kilobytes)\n")


def test_chart_and_diagram_mixed_up(capsys: Capture) -> None:
    paper = chart_path("paper_loop")
    for argv in (["chart", "run", paper], ["chart", "show", paper, "--lowered"]):
        code, out, err = _run(argv, capsys)
        assert (code, out) == (2, "")
        assert err.endswith(": this is a diagram, not a chart (it has a top-level 'diagram:' "
                            "key and no 'chart:')\n") and len(err.splitlines()) == 1
    code, out, err = _run(["simulate", chart_path("packet_drop")], capsys)
    assert (code, out) == (2, "")
    assert err.endswith(": this is a chart, not a diagram (it has a top-level 'chart:' key "
                        "and no 'diagram:')\n") and len(err.splitlines()) == 1


def test_run_checks_the_declared_range(capsys: Capture) -> None:
    code, out, err = _run(["chart", "run", chart_path("packet_drop"), "--set", "p=1.5"], capsys)
    assert (code, out) == (2, "")
    assert err == "error: --set: parameter 'p' is 1.5, outside its declared range [0, 1]\n"
    code, out, _ = _run(["chart", "run", chart_path("packet_drop"), "--set", "p=1",
                         "--ticks", "2"], capsys)
    assert code == 0 and out.count("\n") == 3  # header and two rows


def test_names_with_terminal_escapes_are_escaped(tmp_path: Path, capsys: Capture) -> None:
    text = COUNTER.replace("chart: counter", 'chart: "\\e[2J\\e[31mred"').replace(
        "      - to: Run", '      - to: "Run\\e[0m"')
    path = _write(tmp_path, "esc.yaml", text)
    code, _, err = _run(["validate", path], capsys)
    assert code == 2
    assert "\x1b" not in err
    # one located line, the name shown with its escape spelt out (the loader says why the name
    # is not a state path)
    assert err.startswith(f"{path}:12: states.Idle.transitions[0].to: ")
    assert "'Run\\x1b[0m'" in err and err.count("\n") == 1
    code, out, _ = _run(["validate", _write(tmp_path, "ok.yaml", text.replace("Run\\e[0m",
                                                                              "Run"))], capsys)
    assert code == 0 and "\x1b" not in out and "chart '\\x1b[2J\\x1b[31mred'" in out
    for option in ([], ["--dot"], ["--mermaid"]):
        code, out, _ = _run(["chart", "show", str(tmp_path / "ok.yaml"), *option], capsys)
        assert code == 0 and "\x1b" not in out and ("\\x1b[2J" in out or option)


# ------------------------------------------------------------ hierarchical charts (issue 12)
# docs/design/hierarchy.md, section 12: --trace shows configurations and every fired
# transition, the CSV has one state.<path> column per exclusive superstate, show --lowered
# prints the tick program.

LINK = """\
chart: link
sample_time: 1.0
decomposition: parallel
data:
  n: {scope: output, type: int}
states:
  Conn:
    default: Idle
    states:
      Idle:
        transitions:
          - to: Busy
            condition: after(1, tick)
      Busy:
        entry: n += 1
        transitions:
          - to: /Conn.Idle
            condition: in(Outage.Down)
  Outage:
    default: Up
    states:
      Up:
        transitions:
          - to: Down
            condition: after(2, tick)
      Down: {}
"""


def test_trace_and_csv_of_a_parallel_chart(tmp_path: Path, capsys: Capture) -> None:
    path = _write(tmp_path, "link.yaml", LINK)
    code, out, err = _run(["chart", "run", path, "--ticks", "4", "--trace"], capsys)
    assert code == 0
    assert err.splitlines() == [
        "tick 0 t=0 - -> Conn.Idle | Outage.Up fired default: (nothing)",
        "tick 1 t=1 Conn.Idle | Outage.Up -> Conn.Busy | Outage.Up fired Conn.Idle -> "
        "Conn.Busy [after(1, tick)]: Conn.Busy.entry",
        "tick 2 t=2 Conn.Busy | Outage.Up -> Conn.Busy | Outage.Down fired Outage.Up -> "
        "Outage.Down [after(2, tick)]: (nothing)",
        "tick 3 t=3 Conn.Busy | Outage.Down -> Conn.Idle | Outage.Down fired Conn.Busy -> "
        "Conn.Idle [in(Outage.Down)]: (nothing)",
    ]
    lines = out.splitlines()
    assert lines[0] == "tick,t,state,state.Conn,state.Outage,n"  # region columns after state
    assert lines[1:] == ["0,0.0,Conn.Idle | Outage.Up,Idle,Up,0",
                         "1,1.0,Conn.Busy | Outage.Up,Busy,Up,1",
                         "2,2.0,Conn.Busy | Outage.Down,Busy,Down,1",
                         "3,3.0,Conn.Idle | Outage.Down,Idle,Down,1"]


def test_trace_joins_transitions_fired_in_one_tick(tmp_path: Path, capsys: Capture) -> None:
    text = LINK.replace("condition: after(2, tick)", "condition: after(1, tick)")
    code, _, err = _run(["chart", "run", _write(tmp_path, "l.yaml", text), "--ticks", "2",
                         "--trace"], capsys)
    assert code == 0
    assert err.splitlines()[1] == (
        "tick 1 t=1 Conn.Idle | Outage.Up -> Conn.Busy | Outage.Down fired Conn.Idle -> "
        "Conn.Busy [after(1, tick)]; Outage.Up -> Outage.Down [after(1, tick)]: "
        "Conn.Busy.entry")


def test_an_inactive_superstate_has_an_empty_column(capsys: Capture) -> None:
    arq = str(Path(chart_path("examples/arq_link")))
    code, out, _ = _run(["chart", "run", arq, "--ticks", "300", "--set", "p_fail=0.1",
                         "--seed", "3"], capsys)
    assert code == 0
    rows = _rows(out)
    assert list(rows[0])[:4] == ["tick", "t", "state", "state.Connected"]
    for row in rows:
        if row["state"] == "LinkDown":
            assert row["state.Connected"] == ""
        else:
            assert row["state"] == f"Connected.{row['state.Connected']}"
    assert {r["state"] for r in rows} >= {"LinkDown", "Connected.Idle"}


def test_a_flat_chart_has_no_region_columns(tmp_path: Path, capsys: Capture) -> None:
    code, out, _ = _run(["chart", "run", _write(tmp_path, "c.yaml", COUNTER), "--ticks", "2"],
                        capsys)
    assert code == 0 and out.splitlines()[0] == "tick,t,state,n,y"


@pytest.mark.parametrize("chart", ["packet_drop", "examples/arq_link", "examples/outage_link"])
def test_show_lowered_prints_the_tick_program(chart: str, capsys: Capture) -> None:
    code, out, err = _run(["chart", "show", chart_path(chart), "--lowered"], capsys)
    assert code == 0 and err == ""
    assert out.startswith("int keys: ::__started")
    assert "\nfirst:\n" in out and "\nstep:\n" in out
    if chart == "examples/arq_link":
        assert "Connected::__history" in out and "fired Connected -> LinkDown" in out


def test_show_takes_one_view(capsys: Capture) -> None:
    code, _, err = _run(["chart", "show", chart_path("packet_drop"), "--dot", "--lowered"],
                        capsys)
    assert code == 2 and "not allowed with argument" in err


@pytest.mark.parametrize("option", [[], ["--dot"], ["--mermaid"]])
def test_show_a_hierarchical_chart(option: list[str], capsys: Capture) -> None:
    code, out, err = _run(["chart", "show", chart_path("examples/arq_link"), *option], capsys)
    assert code == 0 and err == ""
    marker = {"": "  Connected (default) [history: shallow] (exclusive, default Idle)",
              "--dot": 'subgraph "cluster_Connected" {',
              "--mermaid": 'state "Connected" as Connected {'}[" ".join(option)]
    assert marker in out


def test_chart_run_ticks_are_bounded_by_the_named_limit(capsys: Capture) -> None:
    """``--ticks 2000000`` used to stream CSV for as long as it was left running; it is refused
    at once, naming max_horizon_steps (the bound of one run)."""
    rc, out, err = _run(["chart", "run", chart_path("packet_drop"), "--ticks", "2000000"], capsys)
    assert rc == 2 and out == ""
    assert "--ticks: limit max_horizon_steps (1000000) exceeded" in err
    rc, out, _ = _run(["chart", "run", chart_path("packet_drop"), "--ticks", "3"], capsys)
    assert rc == 0 and len(out.splitlines()) == 4  # header and three ticks


# ------------------------------------------------------------------ events (issue #13)
# Input events from the CSV: one column per input event, 1/true present, 0/false/empty absent.
BELL = """\
chart: bell
sample_time: 1
events:
  ring: {scope: input}
  knock: {scope: input}
  F: {scope: local}
data:
  u: {scope: input, type: int}
  rings: {scope: output, type: int}
  knocks: {scope: output, type: int}
  last: {scope: output, type: int}
default: Quiet
states:
  Quiet:
    on:
      - when: ring
        do: rings += 1
      - when: knock
        do: |
          knocks += 1
          last = u
"""


KINDS = """\
chart: kinds
sample_time: 1
data:
  n: {scope: input, type: int}
  x: {scope: input, type: double}
  b: {scope: input, type: bool}
  y: {scope: output, type: double}
default: A
states:
  A: {during: "y = n + x if b else 0.0"}
"""


@pytest.mark.parametrize(("row", "want"), [
    ("abc,1.5,1", "column 'n': 'abc' is not an int"),
    ("2.5,1.5,1", "column 'n': '2.5' is not an int"),
    ("1,x1,1", "column 'x': 'x1' is not a number"),
    ("1,1.5,yes", "column 'b': 'yes' is not 1, 0, true or false"),
])
def test_input_csv_with_a_bad_value_names_the_column_and_type(
        tmp_path: Path, capsys: Capture, row: str, want: str) -> None:
    """Review of #13: a bad cell names its column and the type wanted, not Python's wording."""
    path = _write(tmp_path, "k.yaml", KINDS)
    data = _write(tmp_path, "in.csv", f"n,x,b\n1,0.5,true\n{row}\n")
    code, out, err = _run(["chart", "run", path, "--input", data], capsys)
    assert code == 2 and out == ""  # every row is checked before the run prints its first
    assert err.splitlines() == [f"error: {data}:3: {want}"]


def test_input_csv_gives_input_events(tmp_path: Path, capsys: Capture) -> None:
    path = _write(tmp_path, "b.yaml", BELL)
    data = _write(tmp_path, "in.csv", "ring,u,knock\n0,1,0\n1,2,\ntrue,3,1\n,4,TRUE\nfalse,5,0\n")
    code, out, err = _run(["chart", "run", path, "--input", data, "--trace"], capsys)
    assert code == 0
    rows = _rows(out)
    assert [r["rings"] for r in rows] == ["0", "1", "2", "2", "2"]
    assert [r["knocks"] for r in rows] == ["0", "0", "1", "2", "2"]
    assert [r["last"] for r in rows] == ["0", "0", "3", "4", "4"]
    assert err.splitlines()[2] == "tick 2 t=2 Quiet -> Quiet: Quiet.on[0], Quiet.on[1]"


def test_input_csv_with_an_unknown_event_is_one_located_line(tmp_path: Path,
                                                             capsys: Capture) -> None:
    path = _write(tmp_path, "b.yaml", BELL)
    data = _write(tmp_path, "in.csv", "rign,u\n1,0\n")
    code, out, err = _run(["chart", "run", path, "--input", data], capsys)
    assert code == 2 and out == ""
    assert err.splitlines() == [f"error: {data}:1: unknown column 'rign'; did you mean 'ring'?"]
    data = _write(tmp_path, "in2.csv", "zzz\n1\n")
    code, _, err = _run(["chart", "run", path, "--input", data], capsys)
    assert code == 2
    assert err.splitlines() == [f"error: {data}:1: unknown column 'zzz'; the chart's inputs are: "
                                "u; its input events: ring, knock"]


def test_input_csv_cannot_give_a_local_event(tmp_path: Path, capsys: Capture) -> None:
    path = _write(tmp_path, "b.yaml", BELL)
    data = _write(tmp_path, "in.csv", "ring,F\n1,1\n")
    code, _, err = _run(["chart", "run", path, "--input", data], capsys)
    assert code == 2
    assert err.splitlines() == [
        f"error: {data}:1: column 'F': event 'F' is local (sent by the chart's actions); only "
        "input events can be given: ring, knock"]


def test_input_csv_with_a_bad_event_cell_names_the_line(tmp_path: Path, capsys: Capture) -> None:
    path = _write(tmp_path, "b.yaml", BELL)
    data = _write(tmp_path, "in.csv", "ring\n1\n0\nyes\n")
    code, out, err = _run(["chart", "run", path, "--input", data], capsys)
    assert code == 2
    assert err.splitlines() == [
        f"error: {data}:4: column 'ring': 'yes' is not 1, 0, true, false or empty (an input "
        "event)"]
    assert out == ""  # the whole input is checked before the first tick runs


def test_run_help_documents_event_columns(capsys: Capture) -> None:
    assert main(["chart", "run", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "a column per input event (1 or true: present at that tick" in out


# The early return example of "Early Return Logic for Event Broadcasts" (design section 2, ERL):
# the trace shows the broadcast (send(F)), what ran in it, and the abandoned block (.return).
EARLY = """\
chart: early
sample_time: 1
events: {F: {scope: local}}
data:
  x: {scope: output, type: int}
default: A
states:
  A:
    exit: pass
    transitions:
      - {to: C, event: F}
      - {to: B, condition: "after(2, tick)", condition_action: "send(F)\\nx = 1"}
  B: {entry: pass}
  C: {entry: pass}
"""


def test_trace_shows_sends_and_early_returns(tmp_path: Path, capsys: Capture) -> None:
    code, out, err = _run(["chart", "run", _write(tmp_path, "e.yaml", EARLY), "--ticks", "3",
                           "--trace"], capsys)
    assert code == 0
    assert err.splitlines()[2] == (
        "tick 2 t=2 A -> C fired A -> C F: A->B.condition_action, send(F), A.exit, C.entry, "
        "A->B.condition_action.return")
    assert [r["x"] for r in _rows(out)] == ["0", "0", "0"]  # x = 1 never ran


def test_trace_shows_a_directed_send_with_the_target_path(tmp_path: Path,
                                                          capsys: Capture) -> None:
    text = ("chart: d\nsample_time: 1\nevents: {F: {scope: local}}\ndecomposition: parallel\n"
            "states:\n  S:\n    on: [{when: 'every(1, tick)', do: 'send(F, R.A)'}]\n"
            "  R:\n    default: A\n    states:\n      A:\n        on: [{when: F, do: pass}]\n"
            "      B: {}\n")
    code, _, err = _run(["chart", "run", _write(tmp_path, "d.yaml", text), "--ticks", "2",
                         "--trace"], capsys)
    assert code == 0
    assert err.splitlines()[1] == "tick 1 t=1 S | R.A -> S | R.A: S.on[0], send(F, R.A), R.A.on[0]"


def test_show_lists_events_with_scope(tmp_path: Path, capsys: Capture) -> None:
    path = _write(tmp_path, "b.yaml", BELL)
    code, out, _ = _run(["chart", "show", path], capsys)
    assert code == 0
    assert "events: ring (input), knock (input), F (local)" in out.splitlines()
    assert "    on ring: rings += 1" in out.splitlines()


# ------------------------------------------------------------ the audit of hostile inputs
@pytest.mark.parametrize(("content", "want"), [
    (b"inp.seq\n\xd0\x01\n", ":2: not UTF-8 text (byte 0xd0 at column 1)"),
    (b"inp.seq\n" + b"1" * 200_000 + b"\n", ":2: not a CSV row: field larger than field limit"),
    (b"", ":1: the file is empty (expected a header row"),
])
def test_an_input_csv_that_is_not_csv_text_is_one_located_line(
        tmp_path: Path, capsys: Capture, content: bytes, want: str) -> None:
    """The audit: a binary file, a huge cell or an open quote ended in a traceback."""
    data = tmp_path / "in.csv"
    data.write_bytes(content)
    out_csv = tmp_path / "out.csv"
    code, out, err = _run(["chart", "run", chart_path("packet_drop"), "--input", str(data),
                           "--out", str(out_csv)], capsys)
    assert code == 2 and out == ""
    line, = err.splitlines()
    assert want in line and line.startswith((f"{data}:", f"error: {data}:")), line
    assert not out_csv.exists()  # the input is checked before the output is opened


def test_an_input_from_a_fifo_or_dev_zero_does_not_hang(tmp_path: Path, capsys: Capture) -> None:
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    for path, want in ((str(fifo), "the file is empty"),
                       ("/dev/zero", "limit max_input_csv_bytes (134217728) exceeded")):
        t0 = time.monotonic()
        code, _, err = _run(["chart", "run", chart_path("packet_drop"), "--input", path], capsys)
        assert code == 2 and time.monotonic() - t0 < 10
        assert len(err.splitlines()) == 1 and want in err, err


def test_out_equal_to_an_input_is_refused_and_the_input_kept(tmp_path: Path,
                                                             capsys: Capture) -> None:
    """The audit: ``--out`` the same file as ``--input`` (or the chart) emptied it first."""
    data = tmp_path / "in.csv"
    data.write_text("inp.seq,inp.valid\n1,1\n", encoding="utf-8")
    chart = tmp_path / "c.yaml"
    chart.write_text(Path(chart_path("packet_drop")).read_text(encoding="utf-8"),
                     encoding="utf-8")
    for argv, name in ((["--input", str(data), "--out", str(data)], "--input"),
                       (["--out", str(chart)], "FILE")):
        before = {p: p.read_bytes() for p in (data, chart)}
        code, _, err = _run(["chart", "run", str(chart), *argv], capsys)
        assert code == 2
        assert err.splitlines() == [f"error: --out {argv[-1]}: is also the input {name}; give "
                                    "another file"]
        assert {p: p.read_bytes() for p in (data, chart)} == before
