"""Fuzzing the loaders: mutated copies of the shipped charts and diagram, thousands of them.

The chart cases also mutate one hierarchical chart, ``tests/data/hier_fuzz.yaml``, one chart
with events, ``tests/data/events_fuzz.yaml``, and one with connective junctions,
``tests/data/junctions_fuzz.yaml``, and one with messages, ``tests/data/messages_fuzz.yaml``
(a seventh of them each: the seven chart seeds share the same number of cases as before).

Each case takes a shipped file and applies one to three mutations: deleted, swapped and doubled
lines, typos in keys, values of another type, unicode, control bytes and bytes that are not
UTF-8, deep nesting, anchors and aliases (recursive ones, alias bombs), tags, huge and
non-finite numbers, broken indentation, truncation and flipped bytes. The result goes through
the public functions (``load_chart`` and a ``ChartInstance`` of what loads;
``load_diagram_spec`` and, for some, ``build``, half of them with random overrides as ``--set``
and ``--horizon`` give them) and, for a subset, through
``ncs_fsm.cli.main(["validate", path])``.

Only two outcomes are allowed: success, or the project's own error (``NcsError``, of which
``LoadError`` lists located one-line diagnostics). Any other exception, a case that runs past
its time bound, and a case that needs more memory than its bound, are failures.

The cases run in a child process (this file run as a script): it sets an address-space limit
(``resource.RLIMIT_AS``) of its size after import plus :data:`MEMORY_MARGIN`, and bounds each
case with ``signal.setitimer``. The parent gives the child an overall timeout, so a hang in C
code is seen too. Case ``i`` is generated from ``random.Random(SEED + i)``: a failure is
reproduced from its number alone (``python tests/test_fuzz_loaders.py --child 0 N --only I``).

The other files a command reads get a case in seven of each period (after its chart and diagram
cases, so that their numbers stay as they were): an input CSV of ``chart run`` (read and run),
a link trace of ``chart from-trace`` (read, and its chart made and loaded) and a test-bed
node's ``--config`` file (each value checked by its option's type), mutated from
:data:`FILE_SEEDS` with the same mutations and cells over the csv module's field limit.

``NCS_FUZZ_SCALE=20`` runs twenty times as many cases (the default is sized for about 30 s on
one core, 2,100 cases).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parent.parent
CHARTS_DIR = ROOT / "charts"
CHART_NAMES = ("packet_drop.yaml", "random_delay.yaml", "ooo_removal.yaml")
# a hierarchical chart (every key of issue #12: substates, parallel states with order, deep
# history, inner transitions to a substate and to the history, in(), absolute paths), mutated as
# one seed among the chart cases (the number of cases is unchanged)
HIER_CHART = ROOT / "tests" / "data" / "hier_fuzz.yaml"
# a chart with events (issue #13: the mapping form with input and local events, send(E) and
# send(E, S), on items on events, every(n, E), the trigger notation, temporalCount(E))
EVENTS_CHART = ROOT / "tests" / "data" / "events_fuzz.yaml"
# a chart with connective junctions (issue #13: chart and state junctions, segments with events,
# conditions, condition and transition actions, terminals, a loop, a default through a junction)
JUNCTIONS_CHART = ROOT / "tests" / "data" / "junctions_fuzz.yaml"
# a chart with messages (issue #13: every queue kind, the operations, triggers, a function)
MESSAGES_CHART = ROOT / "tests" / "data" / "messages_fuzz.yaml"
CHART_SEEDS = (*CHART_NAMES, HIER_CHART.name, EVENTS_CHART.name, JUNCTIONS_CHART.name,
               MESSAGES_CHART.name)
DIAGRAM_NAME = "paper_loop.yaml"
SEED = 20_111
CASE_SECONDS = 5.0  # CPU seconds one case may take (the machine may be busy: not wall time)
MEMORY_MARGIN = 768 * 1024 * 1024  # bytes of address space a case may add
CHART_CASES, DIAGRAM_CASES = 1300, 500  # per scale unit
# the other files a command reads (after the chart and diagram cases of each period): an input
# CSV of chart run, a link trace of chart from-trace, a test-bed node's --config file
FILE_CASES = 300  # per scale unit
PERIOD = CHART_CASES + DIAGRAM_CASES + FILE_CASES
# one diagram in BUILD_EVERY is built; one chart in VALIDATE_EVERY and one diagram in
# DIAGRAM_VALIDATE_EVERY goes through the CLI (a diagram's validate builds it: 0.15 s)
BUILD_EVERY, VALIDATE_EVERY, DIAGRAM_VALIDATE_EVERY = 15, 12, 30

Mutator = Callable[[random.Random, bytes], bytes]

# ---------------------------------------------------------------------------- mutations
_KEY = re.compile(rb"^(\s*-?\s*)([A-Za-z_][A-Za-z0-9_]*)(\s*:)", re.MULTILINE)
_VALUE = re.compile(rb"(:[ \t]+)([^\s#{}\[\],][^#\n,}\]]*?)(?=\s*(?:[,}\]]|#|$))", re.MULTILINE)
_NUMBER = re.compile(rb"(?<![\w.])-?\d+(?:\.\d+)?(?![\w.])")

REPLACEMENTS: tuple[bytes, ...] = (
    b"{a: 1}", b"[1, 2]", b"[]", b"{}", b"~", b"", b"true", b"false", b"no", b"'x'", b"-1",
    b"0", b"1.0e+400", b"-1.0e+400", b".inf", b"-.inf", b".nan", b"9" * 30, b"9" * 400,
    b"9" * 5000, b"9223372036854775808", b"-9223372036854775809", b"1000000000000", b"1e400",
    b"0x10", b"0o17", b"1_000", b"1:30", b"2001-12-14", b"<<", b"=", b"$kp", b"$nosuch",
    b"\"\\e[31mred\"", b"\"a\\x00b\"", b"'\xe2\x80\xae'", b"|\n  x = 1\n", b">\n  y\n",
    b"*undefined", b"&anchor 1", b"!!float abc", b"!!int 0x", b"!!timestamp x", b"!!bool maybe",
    b"!!binary aGk=", b"!!python/object/apply:os.system [echo hi]", b"!!set {a, b}", b"!foo 1",
    b"!!str [1]", b"!!map [1]", b"? [a]\n", b"[[[[[[[[[[1]]]]]]]]]]",
)
UNICODE: tuple[str, ...] = ("é", "中文", "\u202e", "\u200b", "\ufeff", "😀", "\u0085", "\u2028",
                            "\U0010ffff", "\ufffd", "Å", "ﬁ")
CONTROL: tuple[bytes, ...] = tuple(bytes([c]) for c in (*range(0, 9), 11, 12, *range(14, 32),
                                                      127)) + (b"\r", b"\t", b"\x1b[2J")
NOT_UTF8: tuple[bytes, ...] = (b"\xff", b"\xfe\xff", b"\xc3", b"\xe2\x82", b"\xed\xa0\x80",
                               b"\xc0\xaf", b"\xf8\x88\x80\x80\x80")
TAGS: tuple[bytes, ...] = (b"!!float ", b"!!int ", b"!!str ", b"!!bool ", b"!!null ",
                           b"!!timestamp ", b"!!binary ", b"!!python/object:os.system ",
                           b"!!python/name:os.system ", b"!!set ", b"!!omap ", b"!local ",
                           b"!!map ", b"!!seq ", b"! ", b"!<tag:x> ")


def _lines(data: bytes) -> list[bytes]:
    return data.split(b"\n")


def delete_line(r: random.Random, data: bytes) -> bytes:
    lines = _lines(data)
    del lines[r.randrange(len(lines))]
    return b"\n".join(lines)


def swap_lines(r: random.Random, data: bytes) -> bytes:
    lines = _lines(data)
    i, j = r.randrange(len(lines)), r.randrange(len(lines))
    lines[i], lines[j] = lines[j], lines[i]
    return b"\n".join(lines)


def duplicate_line(r: random.Random, data: bytes) -> bytes:
    lines = _lines(data)
    i = r.randrange(len(lines))
    lines.insert(r.randrange(len(lines) + 1), lines[i])
    return b"\n".join(lines)


def key_typo(r: random.Random, data: bytes) -> bytes:
    keys = list(_KEY.finditer(data))
    if not keys:
        return data
    m = r.choice(keys)
    key = bytearray(m[2])
    op = r.randrange(4)
    i = r.randrange(len(key))
    if op == 0:
        del key[i]
    elif op == 1:
        key.insert(i, r.choice(b"abcxyz_"))
    elif op == 2 and len(key) > 1:
        j = min(i + 1, len(key) - 1)
        key[i], key[j] = key[j], key[i]
    else:
        key[i:i + 1] = key[i:i + 1].upper()
    return data[:m.start(2)] + bytes(key or b"k") + data[m.end(2):]


def change_value(r: random.Random, data: bytes) -> bytes:
    values = list(_VALUE.finditer(data))
    if not values:
        return data
    m = r.choice(values)
    return data[:m.start(2)] + r.choice(REPLACEMENTS) + data[m.end(2):]


def huge_number(r: random.Random, data: bytes) -> bytes:
    numbers = list(_NUMBER.finditer(data))
    if not numbers:
        return data
    m = r.choice(numbers)
    new = r.choice((b"9" * r.choice((20, 310, 400, 4300, 4301, 6000)), b"1.0e+400",
                    b"-1.0e+308", b"1.0e-320", b".nan", b".inf", b"-.inf", b"0", b"-1",
                    b"2147483648", b"9223372036854775807", b"18446744073709551616", b"1e-300",
                    b"0.0000001", b"100000", b"100001", b"1000000000"))
    return data[:m.start()] + new + data[m.end():]


def _insert(r: random.Random, data: bytes, piece: bytes) -> bytes:
    i = r.randrange(len(data) + 1)
    return data[:i] + piece + data[i:]


def add_unicode(r: random.Random, data: bytes) -> bytes:
    return _insert(r, data, r.choice(UNICODE).encode("utf-8"))


def add_control(r: random.Random, data: bytes) -> bytes:
    return _insert(r, data, r.choice(CONTROL))


def add_not_utf8(r: random.Random, data: bytes) -> bytes:
    return _insert(r, data, r.choice(NOT_UTF8))


def deep_nesting(r: random.Random, data: bytes) -> bytes:
    n = r.choice((10, 63, 64, 65, 100, 600, 1000, 1001, 5000, 20000))
    if r.random() < 0.5:
        piece = b"[" * n + b"1" + b"]" * n
    elif r.random() < 0.5:
        piece = b"{a: " * n + b"1" + b"}" * n
    else:
        block = b"".join(b"  " * i + b"k%d:\n" % i for i in range(min(n, 400)))
        return data.rstrip(b"\n") + b"\nnest:\n" + b"".join(b"  " + ln + b"\n"
                                                           for ln in block.split(b"\n"))
    values = list(_VALUE.finditer(data))
    if not values:
        return data + b"\nx: " + piece + b"\n"
    m = r.choice(values)
    return data[:m.start(2)] + piece + data[m.end(2):]


def aliases(r: random.Random, data: bytes) -> bytes:
    kind = r.randrange(5)
    if kind == 0:  # a recursive alias in place of a value
        values = list(_VALUE.finditer(data))
        if values:
            m = r.choice(values)
            return data[:m.start(2)] + b"&r [1, *r]" + data[m.end(2):]
    if kind == 1:  # an anchor on one value, an alias to it in place of another
        values = list(_VALUE.finditer(data))
        if len(values) >= 2:
            a, b = sorted(r.sample(values, 2), key=lambda m: m.start())
            return (data[:a.start(2)] + b"&v " + a[2] + data[a.end(2):b.start(2)] + b"*v"
                    + data[b.end(2):])
    if kind == 2:  # a billion laughs appended as a key
        levels = r.choice((3, 5, 9, 12))
        bomb = [b'l0: &l0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
        bomb += [b"l%d: &l%d [" % (i, i) + b",".join([b"*l%d" % (i - 1)] * 10) + b"]"
                 for i in range(1, levels)]
        return data.rstrip(b"\n") + b"\n" + b"\n".join(bomb) + b"\n"
    if kind == 3:  # a whole section aliased twice
        return data.replace(b"\ndata:", b"\ndata: &d", 1) + b"\nmore: *d\nagain: *d\n"
    return data + r.choice((b"\nx: *nope\n", b"\nx: &a 1\ny: &a 2\n", b"\n<<: *a\n"))


def add_tag(r: random.Random, data: bytes) -> bytes:
    values = list(_VALUE.finditer(data))
    if not values:
        return data
    m = r.choice(values)
    return data[:m.start(2)] + r.choice(TAGS) + data[m.start(2):]


def indentation(r: random.Random, data: bytes) -> bytes:
    lines = _lines(data)
    i = r.randrange(len(lines))
    op = r.randrange(3)
    if op == 0:
        lines[i] = b" " * r.choice((1, 2, 3, 7)) + lines[i]
    elif op == 1:
        lines[i] = lines[i].lstrip(b" ")
    else:
        lines[i] = b"\t" + lines[i]
    return b"\n".join(lines)


def truncate(r: random.Random, data: bytes) -> bytes:
    return data[:r.randrange(len(data) + 1)]


def flip_bytes(r: random.Random, data: bytes) -> bytes:
    out = bytearray(data)
    for _ in range(r.choice((1, 2, 5))):
        if out:
            out[r.randrange(len(out))] = r.randrange(256)
    return bytes(out)


def swap_kind(r: random.Random, data: bytes) -> bytes:
    """A chart where a diagram is expected, or the other way round (top keys renamed)."""
    if b"\ndiagram:" in data or data.startswith(b"diagram:"):
        return data.replace(b"diagram:", b"chart:", 1)
    return data.replace(b"chart:", b"diagram:", 1)


MUTATORS: tuple[Mutator, ...] = (
    delete_line, swap_lines, duplicate_line, key_typo, key_typo, change_value, change_value,
    change_value, huge_number, huge_number, add_unicode, add_control, add_not_utf8, deep_nesting,
    aliases, aliases, add_tag, add_tag, indentation, truncate, flip_bytes, swap_kind,
)


def long_cell(r: random.Random, data: bytes) -> bytes:
    """A cell over the csv module's field limit (131072 characters), or an open quote."""
    piece = r.choice((b"1" * 200_000, b'"', b'"a,b', b"9" * 5000, b"1e309", b"nan"))
    return _insert(r, data, piece)


FILE_MUTATORS: tuple[Mutator, ...] = (*MUTATORS, long_cell, long_cell)


def mutate(r: random.Random, data: bytes,
           mutators: tuple[Mutator, ...] = MUTATORS) -> tuple[bytes, list[str]]:
    names = []
    for _ in range(r.choice((1, 1, 2, 3))):
        m = r.choice(mutators)
        data = m(r, data)
        names.append(m.__name__)
    return data, names


# ------------------------------------------------------------------------------ cases
class _Timeout(BaseException):
    """A case ran past its time bound (BaseException, so no ``except Exception`` eats it)."""


def _alarm(signum: int, frame: Any) -> None:
    raise _Timeout


def run_one(call: Callable[[], object], seconds: float = CASE_SECONDS) -> str | None:
    """Run one case: None when it succeeded or raised one of our errors, else the problem."""
    old = signal.signal(signal.SIGPROF, _alarm)
    try:
        signal.setitimer(signal.ITIMER_PROF, seconds)  # CPU time of this process
        try:
            call()
        finally:
            signal.setitimer(signal.ITIMER_PROF, 0)
    except _Timeout:
        return f"no result within {seconds} s of CPU time"
    except MemoryError:
        return f"MemoryError (more than {MEMORY_MARGIN >> 20} MiB)"
    except Exception as exc:
        problem = _check_error(exc)
        if problem is not None:
            return problem + " | " + traceback.format_exc(limit=-3).replace("\n", " | ")[-700:]
    finally:
        signal.signal(signal.SIGPROF, old)
    return None


def _check_error(exc: BaseException) -> str | None:
    """None when ``exc`` is one of the project's own errors, well formed; else what is wrong."""
    from ncs_fsm.errors import LoadError, NcsError

    if isinstance(exc, LoadError):
        if not exc.diagnostics:
            return "LoadError without diagnostics"
        for d in exc.diagnostics:
            text = str(d)
            if "\n" in text or not text.isprintable():
                return f"diagnostic not one printable line: {text!r}"
        return None
    if isinstance(exc, NcsError):
        text = str(exc)
        return None if text.isprintable() else f"message not printable: {text!r}"
    return f"{type(exc).__name__}: {exc}"


def _target_chart(path: str) -> None:
    from ncs_fsm.chart.loader import load_chart
    from ncs_fsm.engine.instance import ChartInstance

    model = load_chart(path)
    ChartInstance(model, seed=1)  # binds parameters, allocates the arrays


OVERRIDE_KEYS = ("kp", "ki", "p_drop", "delay_max", "delay_law", "ratio", "nosuch",
                 "sc.packet_drop.p", "ca.random_delay.delay_max", "sc.random_delay.queue_size",
                 "sc.ooo_removal.in_width", "sc.pakcet_drop.p", "plant.dead_time", "plant.num",
                 "ref.time", "pi.form", "pi.kp", "sc.network", "cost.w1", "actuator.period")
OVERRIDE_VALUES = ("0", "1", "-1", "0.5", "1.5", "1e400", "-1e400", "nan", "inf", "abc", "",
                   "true", "maybe", "[1]", "1000000000000", "9" * 400, "\x1b[2J", "uniform",
                   "constant", "0.0001")


def _target_diagram(path: str, build_it: bool, r: random.Random | None = None) -> None:
    from ncs_fsm.diagram.build import build
    from ncs_fsm.diagram.file import load_diagram_spec

    spec = load_diagram_spec(path)
    if build_it:
        overrides: dict[str, Any] = {}
        kw: dict[str, Any] = {}
        if r is not None and r.random() < 0.6:  # as from --set, simulate(sets=...), --horizon
            for _ in range(r.randrange(1, 4)):
                overrides[r.choice(OVERRIDE_KEYS)] = r.choice(OVERRIDE_VALUES)
            if r.random() < 0.3:
                kw["horizon"] = r.choice((-1.0, 0.0, 1e-3, 2.0, 1e9, float("nan"), float("inf")))
            if r.random() < 0.2:
                kw["base_step"] = r.choice((-1.0, 0.0, 1e-12, 0.005, 0.01, float("nan")))
        build(spec, overrides, **kw)


def _target_cli(path: str) -> None:
    from ncs_fsm.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["validate", path])
    text = out.getvalue() + err.getvalue()
    if code not in (0, 2):
        raise AssertionError(f"validate returned {code}: {text[-300:]!r}")
    if "Traceback" in text or any(not line.isprintable() for line in text.splitlines()):
        raise AssertionError(f"validate printed a traceback or raw control text: {text[-300:]!r}")
    if (code == 2) != bool(err.getvalue().strip()):
        raise AssertionError(f"exit {code} with stderr {err.getvalue()[-200:]!r}")


FILE_SEEDS: dict[str, bytes] = {
    "input.csv": b"inp.value,inp.stamp,inp.seq,inp.valid\n1.5,0,0,1\n2.5,0.01,1,true\n,,,\n"
                 b"3,0.02,2,0\n",
    "trace.csv": b"seq,lost,delay_s\n0,0,0.012\n1,1,\n2,0,0.3\n3,false,0.05\n",
    "node.yaml": b"peer_timeout: 2\nstart-timeout: 5\ndata: 127.0.0.1:47110\nclock: wall\n"
                 b"flush_every: 3\nspin: 0.0005\nkey_file: key.hex\n",
}


def _target_file(name: str, path: str) -> None:
    """An input CSV through chart run's reader and a run; a trace through from-trace's reader
    and the chart it makes; a node config through the option types (ncs_fsm.cli.testbed)."""
    if name == "input.csv":
        from ncs_fsm.chart.loader import load_chart
        from ncs_fsm.engine.instance import ChartInstance
        from ncs_fsm.engine.runner import csv_inputs, run_chart

        model = load_chart(str(CHARTS_DIR / "packet_drop.yaml"))
        for _ in run_chart(ChartInstance(model, seed=1), csv_inputs(model, path, 20)):
            pass
    elif name == "trace.csv":
        from ncs_fsm.chart.loader import load_chart_text
        from ncs_fsm.chart.trace import read_trace_csv, trace_chart_text

        load_chart_text(trace_chart_text(read_trace_csv(path), "t"), "t.yaml")
    else:
        from ncs_fsm.cli import build_parser
        from ncs_fsm.cli.testbed import load_config

        load_config(path, build_parser().parse_args(["testbed", "plant"]).config_types)


def make_case(i: int, work: Path, seeds: dict[str, bytes]) -> tuple[str, Callable[[], None],
                                                                        list[str]]:
    """Case ``i``: its description, the call to make, and the mutations applied."""
    r = random.Random(SEED + i)
    if i % PERIOD >= CHART_CASES + DIAGRAM_CASES:
        name = r.choice(sorted(FILE_SEEDS))
        data, how = mutate(r, FILE_SEEDS[name], FILE_MUTATORS)
        path = work / f"case{i}_{name}"
        path.write_bytes(data)
        return f"file {name}", lambda: _target_file(name, str(path)), how
    if i % PERIOD < CHART_CASES:
        name = r.choice(CHART_SEEDS)
        data, how = mutate(r, seeds[name])
        path = work / f"case{i}_{name}"
        path.write_bytes(data)
        cli = i % VALIDATE_EVERY == 0
        call = (lambda: _target_cli(str(path))) if cli else (lambda: _target_chart(str(path)))
        return f"chart {name}" + (" (validate)" if cli else ""), call, how
    folder = work / f"case{i}"
    folder.mkdir()
    build_it = i % BUILD_EVERY == 0
    only_overrides = build_it and r.random() < 0.4  # the shipped files, random overrides
    how = ["overrides only"] if only_overrides else []
    for name in CHART_NAMES:
        data = seeds[name]
        if not only_overrides and r.random() < 0.15:  # the diagram's charts mutated too
            data, more = mutate(r, data)
            how += [f"{name}:{m}" for m in more]
        (folder / name).write_bytes(data)
    data = seeds[DIAGRAM_NAME]
    if not only_overrides:
        data, more = mutate(r, data)
        how = more + how
    path = folder / DIAGRAM_NAME
    path.write_bytes(data)
    cli = i % DIAGRAM_VALIDATE_EVERY == 1
    if cli:
        return "diagram (validate)", lambda: _target_cli(str(path)), how
    return ("diagram (build)" if build_it else "diagram"), \
        (lambda: _target_diagram(str(path), build_it, r)), how


def run_cases(first: int, count: int, only: int | None = None) -> dict[str, Any]:
    """Run cases ``first .. first + count - 1`` here; one JSON line per failure on stdout."""
    import resource

    import ncs_fsm.chart.trace  # noqa: F401
    import ncs_fsm.cli  # noqa: F401 - imported before the memory limit is set
    import ncs_fsm.diagram.build  # noqa: F401

    seeds = {n: (CHARTS_DIR / n).read_bytes() for n in (*CHART_NAMES, DIAGRAM_NAME)}
    seeds[HIER_CHART.name] = HIER_CHART.read_bytes()
    seeds[EVENTS_CHART.name] = EVENTS_CHART.read_bytes()
    seeds[JUNCTIONS_CHART.name] = JUNCTIONS_CHART.read_bytes()
    seeds[MESSAGES_CHART.name] = MESSAGES_CHART.read_bytes()
    with open("/proc/self/statm") as fh:
        vm = int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    resource.setrlimit(resource.RLIMIT_AS, (vm + MEMORY_MARGIN,
                                            resource.getrlimit(resource.RLIMIT_AS)[1]))
    stats = {"cases": 0, "ok": 0, "errors": 0, "failures": 0, "slowest": 0.0, "seconds": 0.0}
    started = time.perf_counter()
    work = Path(tempfile.mkdtemp(prefix="ncs_fuzz_"))
    try:
        _target_cli(str(CHARTS_DIR / DIAGRAM_NAME))  # warm up: every import done before case 0
        for i in ([only] if only is not None else range(first, first + count)):
            what, call, how = make_case(i, work, seeds)
            print(json.dumps({"start": i}), flush=True)
            t0 = time.perf_counter()
            outcome: list[str] = []

            def case(call: Callable[[], None] = call, outcome: list[str] = outcome) -> None:
                try:
                    call()
                    outcome.append("ok")
                except Exception:
                    outcome.append("error")
                    raise
            problem = run_one(case)
            if problem is None:
                stats["ok" if outcome == ["ok"] else "errors"] += 1
            dt = time.perf_counter() - t0
            stats["slowest"] = max(stats["slowest"], dt)
            stats["cases"] += 1
            if problem is not None:
                stats["failures"] += 1
                print(json.dumps({"case": i, "what": what, "mutations": how,
                                  "problem": problem[:2000], "seconds": round(dt, 3)}),
                      flush=True)
            shutil.rmtree(work / f"case{i}", ignore_errors=True)
            for p in work.glob(f"case{i}_*"):
                p.unlink()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    stats["seconds"] = time.perf_counter() - started
    return stats


SCALE = max(1, int(os.environ.get("NCS_FUZZ_SCALE", "1")))


def _child(args: list[str]) -> None:
    first, count = int(args[0]), int(args[1])
    only = int(args[3]) if len(args) > 3 and args[2] == "--only" else None
    stats = run_cases(first, count, only)
    print(json.dumps({"stats": stats}), flush=True)


if __name__ == "__main__" and len(sys.argv) > 1 and sys.argv[1] == "--child":
    sys.path.insert(0, str(ROOT))
    _child(sys.argv[2:])


# ------------------------------------------------------------------------------- test
LINUX = Path("/proc/self/statm").exists()  # the memory bound reads the process size there


@pytest.mark.skipif(not LINUX, reason="needs /proc/self/statm")
def test_mutated_charts_and_diagrams_give_only_our_errors() -> None:
    count = PERIOD * SCALE
    timeout = 120 * SCALE + 60
    env = dict(os.environ, PYTHONHASHSEED="0")
    proc = subprocess.Popen([sys.executable, __file__, "--child", "0", str(count)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            cwd=str(ROOT))
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    records = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    failures = [r for r in records if "case" in r]
    stats = next((r["stats"] for r in records if "stats" in r), None)
    if stats is None:  # the child died or hung in C code: the last case it started
        started = [r["start"] for r in records if "start" in r]
        raise AssertionError(f"the fuzz child stopped (exit {proc.returncode}) in case "
                             f"{started[-1] if started else None}: {err[-2000:]}")
    assert stats["cases"] == count
    assert failures == [], "\n".join(json.dumps(f) for f in failures[:20])
    # the cases are not all rejected at the first byte: many load, many fail later
    assert stats["ok"] > count // 20 and stats["errors"] > count // 2, stats


def test_the_harness_sees_failures_hangs_and_our_errors() -> None:
    from ncs_fsm.errors import Diagnostic, LoadError, ParameterError

    assert run_one(lambda: None) is None

    def located() -> None:
        raise LoadError([Diagnostic("f.yaml", 3, "a", "bad")])
    assert run_one(located) is None
    assert run_one(lambda: (_ for _ in ()).throw(ParameterError("bad value"))) is None
    def bad_int() -> None:
        int("x")
    problem = run_one(bad_int)
    assert problem is not None and problem.startswith("ValueError: invalid literal")

    def multi_line() -> None:
        raise LoadError([Diagnostic("f.yaml", 3, "a", "two\nlines")])
    assert run_one(multi_line) is None  # Diagnostic escapes the line break itself

    def spin() -> None:
        while True:
            pass
    assert run_one(spin, seconds=0.2) == "no result within 0.2 s of CPU time"
    assert _check_error(LoadError([])) == "LoadError without diagnostics"


@pytest.mark.skipif(not LINUX, reason="needs /proc/self/statm")
def test_the_memory_bound_turns_a_large_allocation_into_a_failure() -> None:
    import resource

    with open("/proc/self/statm") as fh:
        vm = int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    resource.setrlimit(resource.RLIMIT_AS, (vm + MEMORY_MARGIN, hard))  # as the child does
    try:
        problem = run_one(lambda: bytearray(2 * MEMORY_MARGIN))
        small = run_one(lambda: bytearray(MEMORY_MARGIN // 8))
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))
    assert problem == f"MemoryError (more than {MEMORY_MARGIN >> 20} MiB)"
    assert small is None
