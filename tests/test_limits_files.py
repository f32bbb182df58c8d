"""The limits and checks of issue 11 that span modules: each limit stated in the docs with its
value, declared parameter ranges checked on every path that binds a parameter (API, both engines,
CLI, diagram, simulate), numbers that do not fit, and names escaped in every message."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from ncs_fsm.chart import yamlio
from ncs_fsm.chart.loader import load_chart
from ncs_fsm.chart.model import MAX_ARRAY_SIZE, ChartModel
from ncs_fsm.chart.trace import MAX_TRACE_BYTES
from ncs_fsm.cli import main
from ncs_fsm.cli.common import MAX_OPTION_RATE_HZ, MAX_OPTION_SECONDS
from ncs_fsm.diagram.values import MAX_HORIZON_STEPS, MIN_HORIZON_STEPS
from ncs_fsm.engine.batch_storage import lane_params
from ncs_fsm.engine.instance import ChartInstance
from ncs_fsm.engine.runner import MAX_INPUT_CSV_BYTES
from ncs_fsm.errors import Diagnostic, LoadError, NcsError, ParameterError, printable
from ncs_fsm.sweep.cache import MAX_CACHE_ENTRY_BYTES
from ncs_fsm.testbed.logfile import MAX_LOG_BYTES
from ncs_fsm.testbed.replay import MAX_STATUS_BYTES
from ncs_fsm.testbed.supervise import MAX_KEY
from ncs_fsm.userfile import PIPE_WAIT_SECONDS

ROOT = Path(__file__).resolve().parent.parent
CHARTS = ROOT / "charts"
LIMITS = {"max_file_bytes": yamlio.MAX_FILE_BYTES, "max_yaml_depth": yamlio.MAX_YAML_DEPTH,
          "max_yaml_nodes": yamlio.MAX_YAML_NODES, "max_array_size": MAX_ARRAY_SIZE,
          "max_horizon_steps": MAX_HORIZON_STEPS, "max_input_csv_bytes": MAX_INPUT_CSV_BYTES,
          "max_trace_bytes": MAX_TRACE_BYTES, "max_key_bytes": 2 * MAX_KEY + 2,
          "max_status_bytes": MAX_STATUS_BYTES, "max_log_bytes": MAX_LOG_BYTES,
          "max_option_seconds": MAX_OPTION_SECONDS, "max_option_rate_hz": MAX_OPTION_RATE_HZ,
          "pipe_wait_seconds": PIPE_WAIT_SECONDS, "max_cache_entry_bytes": MAX_CACHE_ENTRY_BYTES}


def _chart(name: str) -> ChartModel:
    return load_chart(str(CHARTS / f"{name}.yaml"))


def test_every_limit_is_in_the_docs_with_its_value() -> None:
    text = (ROOT / "docs" / "chart-format.md").read_text(encoding="utf-8")
    section = text[text.index("\n## Limits\n"):]
    rows = dict(re.findall(r"^\| `(\w+)` \| (\d+)", section, re.MULTILINE))
    for name, value in LIMITS.items():
        assert rows.get(name) == str(value), name


def test_the_shipped_charts_declare_their_ranges() -> None:
    ranges = {(c, d.name): (d.minimum, d.maximum)
              for c in ("packet_drop", "random_delay", "ooo_removal")
              for d in _chart(c).parameters if d.has_range}
    assert ranges == {
        ("packet_drop", "p"): (0, 1), ("packet_drop", "ratio"): (1, None),
        ("random_delay", "delay_max"): (0, 1_000_000),
        ("random_delay", "delay_mean"): (0, 1_000_000),
        ("random_delay", "queue_size"): (1, None), ("random_delay", "out_width"): (1, None),
        ("ooo_removal", "in_width"): (1, None),
    }


# ----------------------------------------------------------- every path checks ranges
def test_both_engines_check_declared_ranges() -> None:
    model = _chart("packet_drop")
    with pytest.raises(ParameterError) as info:
        ChartInstance(model, {"p": 1.5})
    assert str(info.value) == "parameter 'p' is 1.5, outside its declared range [0, 1]"
    with pytest.raises(ParameterError, match=r"parameter 'p' is -0\.5, outside"):
        ChartInstance(model, {"p": "-0.5"})
    with pytest.raises(ParameterError, match=r"parameter 'p' is 2\.0, outside"):
        lane_params(model, {"p": [0.1, 2.0, 0.3]}, 3)  # the batch engine's: one lane is out
    with pytest.raises(ParameterError, match=r"parameter 'ratio' is 0, outside its declared "
                                             r"range \[1, inf\)"):
        lane_params(model, {"ratio": 0}, 2)
    assert ChartInstance(model, {"p": 0.0}).params["p"] == 0.0


def test_size_parameters_are_bounded_before_allocating() -> None:
    model = _chart("random_delay")
    for make in (lambda v: ChartInstance(model, {"queue_size": v}),
                 lambda v: lane_params(model, {"queue_size": v}, 2)):
        with pytest.raises(ParameterError) as info:
            make(10**12)  # was a MemoryError from numpy
        assert str(info.value) == (f"limit max_array_size ({MAX_ARRAY_SIZE}) exceeded: parameter "
                                   "'queue_size' is 1000000000000 and sizes 'q', 'q_due'")


@pytest.mark.parametrize(("name", "value", "message"), [
    ("p", 10**400, "parameter 'p' expects a double, got an integer of 401 digits (too large)"),
    ("p", math.nan, "parameter 'p' cannot be NaN"),
    ("p", "nan", "parameter 'p' cannot be NaN"),
    ("ratio", 2**64, "parameter 'ratio' expects a 64-bit integer, got 18446744073709551616"),
    ("ratio", -(10**30), "parameter 'ratio' expects a 64-bit integer, got an integer of 31 "
                         "digits"),
    ("ratio", math.inf, "parameter 'ratio' expects an integer, got inf"),
])
def test_numbers_that_do_not_fit_a_parameter(name: str, value: object, message: str) -> None:
    with pytest.raises(ParameterError) as info:  # were OverflowError / accepted
        ChartInstance(_chart("packet_drop"), {name: value})
    assert str(info.value) == message


def _cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    assert out == ""
    return code, err


def test_simulate_checks_ranges_before_it_runs(capsys: pytest.CaptureFixture[str]) -> None:
    code, err = _cli(["simulate", "--set", "sc.packet_drop.p=2"], capsys)
    assert (code, err) == (2, "error: --set sc.packet_drop.p=2: parameter 'p' is 2.0, outside "
                              "its declared range [0, 1]\n")
    code, err = _cli(["simulate", "--set", "sc.pakcet_drop.p=0.3"], capsys)
    assert (code, err) == (2, "error: --set sc.pakcet_drop.p: no such block parameter; did you "
                              "mean 'sc.packet_drop.p'?\n")
    code, err = _cli(["simulate", "--set", "p_drop=1.5"], capsys)
    lines = err.splitlines()
    assert code == 2 and len(lines) == 2  # the two links that use p_drop
    assert all(re.fullmatch(r".*paper_loop\.yaml:\d+: blocks\.(sc|ca)\.charts\[0\]\.set\.p: "
                            r"parameter 'p' is 1\.5, outside its declared range \[0, 1\] "
                            r"\(diagram parameter 'p_drop' = 1\.5, overridden\)", ln)
               for ln in lines), lines


def test_simulate_api_checks_before_numpy_sees_a_value() -> None:
    from ncs_fsm.simulate import simulate

    with pytest.raises(NcsError, match="delay_max"):
        simulate(delay_max=-1)  # was numpy's "negative dimensions are not allowed"
    with pytest.raises(LoadError, match=r"parameter 'delay_max' is -1\.0, outside"):
        simulate(sets={"delay_max": -1})
    with pytest.raises(LoadError, match=r"parameter 'p' is 1\.5, outside"):
        simulate(sets={"p_drop": 1.5})
    for horizon in (-1, math.nan, 1e9):  # simulate's own check, or build's (max_horizon_steps)
        with pytest.raises(ParameterError, match="horizon"):
            simulate(horizon=horizon)


# ---------------------------------------------------------------------- escaping
def test_messages_escape_control_characters_and_terminal_sequences() -> None:
    d = Diagnostic("f\x1b.yaml", 3, "states.\x1b[2J", "unknown state 'A\u202eB'\nnext")
    text = str(d)
    assert text == "f\\x1b.yaml:3: states.\\x1b[2J: unknown state 'A\\u202eB'\\nnext"
    assert text.isprintable()
    assert str(ParameterError("parameter '\x07' is bad")) == "parameter '\\x07' is bad"
    assert str(NcsError("é 中文 ok")) == "é 中文 ok"  # printable text is left alone
    assert printable("tab\there") == "tab\\there"
    long = str(Diagnostic("f.yaml", 1, "k" * 1000, "m" * 5000))
    assert len(long) < 1400 and " ... " in long


@pytest.mark.parametrize("argv", [["simulate", "--horizon", "0.01"],
                                  ["simulate", "--horizon", "1e-300"],
                                  ["sweep", "--grid", "p_drop=0", "--horizon", "0.009",
                                   "--no-cache"]])
def test_a_horizon_of_less_than_two_base_steps_is_one_line(
        argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    """The audit: a horizon of one base step ran and ended in a traceback of the step metrics
    (they need two samples)."""
    assert MIN_HORIZON_STEPS == 2
    assert main(argv) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("error: horizon: a horizon of ") \
        and err[0].endswith("is 1 base step of 0.01 s; give at least 2 (0.02 s)"), err


def test_the_same_problem_found_twice_is_reported_once(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    """The audit: a diagram whose two links use one unreadable chart printed its line twice."""
    d = Diagnostic("a.yaml", 3, "x", "bad")
    assert LoadError([d, Diagnostic("a.yaml", 4, "x", "bad"), d]).diagnostics == \
        [d, Diagnostic("a.yaml", 4, "x", "bad")]
    (tmp_path / "dir").mkdir()
    diagram = tmp_path / "loop.yaml"
    diagram.write_text((CHARTS / "paper_loop.yaml").read_text(encoding="utf-8").replace(
        "chart: packet_drop.yaml", f"chart: {tmp_path / 'dir'}"), encoding="utf-8")
    assert main(["simulate", str(diagram), "--horizon", "0.5"]) == 2
    assert capsys.readouterr().err.splitlines() == [
        f"{tmp_path / 'dir'}: cannot read file: Is a directory"]


def test_a_very_long_file_name_is_shortened_in_its_line(capsys: pytest.CaptureFixture[str]) -> None:
    """The audit: ``validate`` of a 100 000-character path printed a 100 000-character line."""
    path = "a" * 100_000
    assert main(["validate", path]) == 2
    line, = capsys.readouterr().err.splitlines()
    assert len(line) < 400 and line.startswith("aaa") and " ... " in line, line
    assert line.endswith(": cannot read file: File name too long"), line
