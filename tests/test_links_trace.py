"""Trace replay (issue 15): ``ncs-fsm testbed linktest --trace CSV`` writes one row per packet
sent (seq, lost, delay_s of its first arrival); ``ncs-fsm chart from-trace`` turns the rows into
a chart (ncs_fsm/chart/trace.py) that loses the i-th packet offered when row i mod n says so and
else delays it by the row's delay, quantised down to chart steps; both engines agree bit for
bit. Bad files are located errors; the trace's size is bounded by max_trace_packets."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from equivalence import run_both
from links_helpers import packets

from ncs_fsm.chart.loader import load_chart_text
from ncs_fsm.chart.trace import (
    MAX_TRACE_PACKETS,
    TracePacket,
    read_trace_csv,
    trace_chart_text,
    trace_from_arrivals,
    write_trace_csv,
)
from ncs_fsm.cli import main
from ncs_fsm.engine.batch import BatchChart
from ncs_fsm.engine.runner import InputError
from ncs_fsm.simulate import simulate

DELAYS = [0.013, None, 0.0, 0.049, None, 0.2, 0.031]  # None: lost


def trace() -> tuple[TracePacket, ...]:
    return tuple(TracePacket(i, d is None, math.nan if d is None else d)
                 for i, d in enumerate(DELAYS))


def test_rows_from_arrivals_first_arrival_counts() -> None:
    got = trace_from_arrivals([0, 2, 2, 1, 5, 9], [10_000_000, 25_000_000, 1, 55_000_000,
                                                   5_000_000, 1], 6)
    assert [(p.seq, p.lost) for p in got] == [(0, False), (1, False), (2, False), (3, True),
                                              (4, True), (5, False)]
    assert [p.delay_s for p in got if not p.lost] == [0.01, 0.055, 0.025, 0.005]


def test_csv_round_trip_and_located_errors(tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    write_trace_csv(str(path), trace())
    back = read_trace_csv(str(path))
    assert [(p.seq, p.lost) for p in back] == [(p.seq, p.lost) for p in trace()]
    assert [p.delay_s for p in back if not p.lost] == [d for d in DELAYS if d is not None]
    for text, message in (
            ("seq,delay\n", "t.csv:1: expected the header seq,lost,delay_s"),
            ("seq,lost,delay_s\n", "t.csv: the trace has no packets"),
            ("seq,lost,delay_s\n0,0,0.1\n1,2,0.1\n", "t.csv:3: lost: expected 0, 1, true or "
                                                     "false, got '2'"),
            ("seq,lost,delay_s\n0,0,-1\n", "t.csv:2: delay_s: expected a finite number of "
                                           "seconds from 0 to 1000, got '-1'"),
            ("seq,lost,delay_s\n0,1,0.5\n", "t.csv:2: delay_s: a lost packet has no delay"),
            ("seq,lost,delay_s\n0,0\n", "t.csv:2: expected 3 values (seq,lost,delay_s), got 2"),
            ("seq,lost,delay_s\n" + "0,1,\n" * (MAX_TRACE_PACKETS + 1),
             f"limit max_trace_packets ({MAX_TRACE_PACKETS}) exceeded: the trace has "
             f"{MAX_TRACE_PACKETS + 1} packets")):
        path.write_text(text, encoding="utf-8")
        with pytest.raises(InputError) as exc:
            read_trace_csv(str(path))
        assert message in str(exc.value)


def test_the_chart_replays_the_trace_cyclically() -> None:
    model = load_chart_text(trace_chart_text(trace()), "replay.yaml")
    period, n = 10, 280  # 28 packets: the 7-row trace four times
    batch = BatchChart(model, 2, {}, [0, 1])
    rows = []
    for k in range(n):
        rows.append(batch.step(packets(period, held=True)(k)))
    valid = np.array([r["out"].valid[0] for r in rows])
    seq = np.array([r["out"].seq[0] for r in rows])
    ticks, slots = np.nonzero(valid)
    got = dict(zip(seq[ticks, slots].tolist(), ticks.tolist(), strict=True))
    for s in range(n // period):
        d = DELAYS[s % len(DELAYS)]
        if d is None:
            assert s not in got
        elif s * period + d / 0.01 < n:  # leaves floor(d / 0.01 + 1e-9) steps after arriving
            assert got[s] == s * period + math.floor(d / 0.01 + 1e-9), s
        else:
            assert s not in got  # still in flight
    assert rows[-1]["dropped"][0] == 8 and rows[-1]["n_in"][0] == 28


def test_both_engines_bit_for_bit() -> None:
    model = load_chart_text(trace_chart_text(trace()), "replay.yaml")
    run_both(model, 2, {}, [0, 1], packets(3), 60, every_datum=True)


def test_linktest_to_simulate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv_path, chart = tmp_path / "link.csv", tmp_path / "measured.yaml"
    assert main(["testbed", "linktest", "--rate", "200", "--duration", "0.3", "--mode",
                 "thread", "--trace", str(csv_path)]) == 0
    rows = read_trace_csv(str(csv_path))
    assert len(rows) == 60 and [p.seq for p in rows] == list(range(60))
    assert main(["chart", "from-trace", str(csv_path), str(chart)]) == 0
    assert "chart 'measured' replaying 60 packets" in capsys.readouterr().out
    res = simulate(runs=2, horizon=3.0, links={"sc": [str(chart), "ooo_removal.yaml"]})
    assert res.links["sc"].stages == ("measured", "ooo_removal")
    assert np.all(res.links["sc"].sent == 30)
    assert main(["chart", "from-trace", str(tmp_path / "none.csv"), str(chart)]) == 2
    assert "none.csv: cannot read file: No such file" in capsys.readouterr().err


@pytest.mark.parametrize(("content", "want"), [
    (b"seq,lost,delay_s\n0,0,0.01\xd0\x01\n", ":2: not UTF-8 text (byte 0xd0 at column 9)"),
    (b"seq,lost,delay_s\n0,0," + b"1" * 200_000 + b"\n",
     ":2: not a CSV row: field larger than field limit"),
    (b"seq,lost,delay_s\n0,0,0.01\n" * 200_000, "limit max_trace_bytes (4194304) exceeded"),
])
def test_a_trace_that_is_not_csv_text_is_one_line_and_writes_nothing(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes, want: str) -> None:
    """The audit: a binary trace, a huge cell or a huge file ended in a traceback."""
    trace = tmp_path / "t.csv"
    trace.write_bytes(content)
    chart = tmp_path / "m.yaml"
    assert main(["chart", "from-trace", str(trace), str(chart)]) == 2
    line, = capsys.readouterr().err.splitlines()
    assert str(trace) in line and want in line, line
    assert not chart.exists()


def test_from_trace_checks_its_output_first_and_keeps_the_trace(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trace = tmp_path / "t.csv"
    trace.write_text("seq,lost,delay_s\n0,0,0.01\n", encoding="utf-8")
    assert main(["chart", "from-trace", str(trace), str(trace)]) == 2
    assert capsys.readouterr().err.splitlines() == [
        f"error: OUT {trace}: is also the input CSV; give another file"]
    assert trace.read_text(encoding="utf-8") == "seq,lost,delay_s\n0,0,0.01\n"
    missing = tmp_path / "no" / "m.yaml"
    assert main(["chart", "from-trace", str(tmp_path / "none.csv"), str(missing)]) == 2
    assert capsys.readouterr().err.splitlines() == [
        f"error: OUT {missing}: cannot write the file: no such directory"]


def test_from_trace_quotes_the_name_it_is_given(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    """The audit: ``--name`` went into the chart's YAML as it was: a line break in it wrote
    keys of its own into the chart."""
    trace = tmp_path / "t.csv"
    trace.write_text("seq,lost,delay_s\n0,0,0.01\n1,1,\n", encoding="utf-8")
    chart = tmp_path / "m.yaml"
    name = "m\nsample_time: 5"
    assert main(["chart", "from-trace", str(trace), str(chart), "--name", name]) == 0
    capsys.readouterr()
    from ncs_fsm.chart.loader import load_chart

    model = load_chart(str(chart))
    assert model.name == name and model.sample_time == 0.01


@pytest.mark.parametrize("sample_time", ["1e-05", "1e+300", "0.001"])
def test_from_trace_writes_a_sample_time_that_reads_back_as_a_number(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], sample_time: str) -> None:
    """The audit: ``--sample-time 1e-05`` was written as ``sample_time: 1e-05``, which YAML
    reads as a string: the chart written did not load. And the name printed was not escaped."""
    from ncs_fsm.chart.loader import load_chart

    trace = tmp_path / "t.csv"
    trace.write_text("seq,lost,delay_s\n0,0,0.01\n1,1,\n", encoding="utf-8")
    chart = tmp_path / "m.yaml"
    assert main(["chart", "from-trace", str(trace), str(chart), "--sample-time", sample_time,
                 "--name", "a\x1b[2Jb"]) == 0
    assert capsys.readouterr().out == f"{chart}: chart 'a\\x1b[2Jb' replaying 2 packets (1 lost)\n"
    assert load_chart(str(chart)).sample_time == float(sample_time)
