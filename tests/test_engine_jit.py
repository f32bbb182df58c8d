"""The compiled engine (ncs_fsm.engine.jit) against the batch and interpreted engines.

Lane i of a compiled run must equal the batch engine's lane i and the interpreted engine's run
with the same seed, bit for bit: J and the other cost integrals, every logged signal, the packet
tables and counts, the overflow counts. The paper loop is compiled once for the module (its
machine code is cached on disk, so later runs of the suite load it); the helpers of the
generated code (random stream, 64-bit integer checks, conversions) are checked on their own.
"""

from __future__ import annotations

import math
import os
import random
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("numba")

from ncs_fsm.chart.loader import load_chart_text  # noqa: E402
from ncs_fsm.diagram.build import build  # noqa: E402
from ncs_fsm.diagram.schedule import RawRun, run  # noqa: E402
from ncs_fsm.engine.jit import runtime as rt  # noqa: E402
from ncs_fsm.engine.jit.codegen import ChartSource, JitUnsupported  # noqa: E402
from ncs_fsm.engine.random import derive_seeds, stream_key, u01  # noqa: E402
from ncs_fsm.errors import ParameterError  # noqa: E402
from ncs_fsm.simulate import load, simulate  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
INT64_MIN, INT64_MAX = -(1 << 63), (1 << 63) - 1


# ------------------------------------------------------------------- helpers of the code
def test_random_stream_same_bits() -> None:
    rng = random.Random(4)
    for i in range(400):
        key = stream_key(rng.randrange(1 << 31), f"c{i % 7}")
        k, site, occ = rng.randrange(1 << 40), rng.randrange(4096), rng.randrange(2048)
        sub = i % 2
        assert rt.u01(np.uint64(key), k, site, occ, sub) == u01(key, k, site, occ, sub)


def test_draw_counts_occurrences_per_tick() -> None:
    """The per-site table (last tick, occurrences) of the interpreted engine's draws."""
    key = stream_key(3, "x")
    ints = np.zeros(1 + 2 * 2, dtype=np.int64)
    ints[1::2] = -1
    ints[0] = 5
    got = [rt.draw(ints, 1, np.uint64(key), 1, 0) for _ in range(3)]
    assert got == [u01(key, 5, 1, occ) for occ in range(3)]
    ints[0] = 6
    assert rt.draw(ints, 1, np.uint64(key), 1, 0) == u01(key, 6, 1, 0)


@pytest.mark.parametrize("op, fn", [("+", rt.iadd), ("-", rt.isub), ("*", rt.imul),
                                    ("//", rt.ifloordiv), ("%", rt.imod)])
def test_int_ops_fault_exactly_when_python_leaves_64_bits(op: str, fn: object) -> None:
    edge = [INT64_MIN, INT64_MIN + 1, -3037000500, -7, -2, -1, 0, 1, 2, 7, 3037000499,
            3037000500, INT64_MAX - 1, INT64_MAX]
    for a in edge:
        for b in edge:
            if op in ("//", "%") and b == 0:
                with pytest.raises(rt.LaneFault):
                    fn(a, b)  # type: ignore[operator]
                continue
            want = {"+": a + b, "-": a - b, "*": a * b, "//": a // b if b else 0,
                    "%": a % b if b else 0}[op]
            if INT64_MIN <= want <= INT64_MAX:
                assert fn(a, b) == want, (a, op, b)  # type: ignore[operator]
            else:
                with pytest.raises(rt.LaneFault):
                    fn(a, b)  # type: ignore[operator]


def test_conversions_and_math_match_numpy() -> None:
    for x in (0.5, 1.5, 2.5, -0.5, -1.5, 1e18, -1e18, 9.2e18):
        assert rt.f_round(x) == int(np.rint(x))
        assert rt.f_floor(x) == math.floor(x)
        assert rt.f_trunc(x) == int(x)
    for bad in (math.nan, math.inf, -math.inf, 9.3e18):
        with pytest.raises(rt.LaneFault):
            rt.f_floor(bad)
    xs = np.random.default_rng(1).uniform(-40.0, 40.0, 3000)
    assert all(rt.f_exp(x) == np.exp(x) for x in xs)  # the exponential law's exp and log
    assert all(rt.f_log(abs(x)) == np.log(abs(x)) for x in xs)


# ---------------------------------------------------------------------- the paper loop
def _same_run(a: RawRun, b: RawRun) -> None:
    assert a.cost is not None and b.cost is not None
    for k in ("J", "IAE", "ISE", "ITAE", "ISCO"):
        assert np.array_equal(getattr(a.cost, k), getattr(b.cost, k)), k
    assert sorted(a.logs) == sorted(b.logs)
    for k, v in a.logs.items():
        assert v.shape == b.logs[k].shape and np.array_equal(v, b.logs[k]), k
    for k, t in a.traces.items():
        assert np.array_equal(t.sent, b.traces[k].sent) and np.array_equal(t.seen,
                                                                            b.traces[k].seen)
    for k, c in a.counts.items():
        for f in ("sent", "dropped", "discarded", "received", "in_flight", "delay_counts"):
            assert np.array_equal(getattr(c, f), getattr(b.counts[k], f)), (k, f)
    assert sorted(a.overflow) == sorted(b.overflow)
    for k, v in a.overflow.items():
        assert np.array_equal(v, b.overflow[k]), k


@pytest.fixture(scope="module")
def paper() -> dict[str, object]:
    spec = load()
    return {"spec": spec, "batch": build(spec, engine="batch"),
            "compiled": build(spec, engine="compiled")}


@pytest.mark.parametrize("seed, lanes, keep", [(0, 6, 2), (11, 3, 3), (12345, 5, 0)])
def test_paper_loop_equals_batch(paper: dict, seed: int, lanes: int, keep: int) -> None:
    seeds = derive_seeds(seed, lanes)
    full = ("r", "y", "u")
    _same_run(run(paper["compiled"], seeds, keep=keep, full=full),
              run(paper["batch"], seeds, keep=keep, full=full))


def test_paper_loop_exponential_law_and_overrides(paper: dict) -> None:
    """Chart parameters live in storage: other values reuse the compiled code, and the
    exponential law (log, exp) gives the same bits."""
    spec = paper["spec"]
    sets = {"delay_law": "exponential", "p_drop": 0.3, "delay_max": 0.35, "kp": 0.2}
    seeds = derive_seeds(3, 4)
    _same_run(run(build(spec, sets, engine="compiled"), seeds, keep=2),
              run(build(spec, sets, engine="batch"), seeds, keep=2))


def test_lane_equals_interpreted_run(paper: dict) -> None:
    seeds = derive_seeds(21, 3)
    inter = build(paper["spec"], engine="interpreted")
    c = run(paper["compiled"], seeds, keep=3)
    for i in (0, 2):
        one = run(inter, [seeds[i]], keep=1)
        assert one.cost is not None and c.cost is not None
        assert one.cost.J[0] == c.cost.J[i]
        for k, v in one.logs.items():
            assert np.array_equal(v[0], c.logs[k][i]), k
        for k, t in one.traces.items():
            assert np.array_equal(t.sent[0], c.traces[k].sent[i])
            assert np.array_equal(t.seen[:, 0], c.traces[k].seen[:, i])


def test_chart_ticks_are_inlined_by_llvm(paper: dict) -> None:
    """By default each chart's tick is a module of its own, marked for LLVM to inline into the
    lane function (with a plain call the paper loop ran at 0.74-0.78 of the speed). The mark
    uses numba's internals: this notices when a numba version no longer takes it, and (where
    this process compiled the lane function) when the lane function calls a tick with other
    argument types than the marked one (a second, unmarked compilation of the tick)."""
    from ncs_fsm.blocks.base import RunContext
    from ncs_fsm.engine.jit.cache import load_module
    from ncs_fsm.engine.jit.run import STATS, _source

    before = STATS.plain_calls
    d = paper["compiled"]
    run(d, derive_seeds(2, 2), keep=0)
    assert STATS.plain_calls == before
    _, ks, _, _ = _source(d, RunContext(d.base_step, 2, (1, 2), d.ticks, 1), True, ())
    for m in ks.charts.values():
        assert len(load_module(m.text).tick.overloads) == 1, m.name


def test_simulate_engine_option(paper: dict) -> None:
    a = simulate(runs=4, seed=2, engine="compiled", keep=2)
    b = simulate(runs=4, seed=2, engine="batch", keep=2)
    assert a.scenario["engine"] == "compiled"
    for k in a.per_run:
        assert np.array_equal(a.per_run[k], b.per_run[k], equal_nan=True), k
    auto = simulate(runs=3, seed=2)  # the paper loop's code is cached by now: compiled
    assert auto.scenario["engine"] == "compiled"
    assert np.array_equal(auto.J, a.J[:3])
    with pytest.raises(ParameterError, match="engine must be one of"):
        simulate(runs=2, engine="fast")


@pytest.mark.skipif(os.environ.get("NCS_FSM_JIT_CONFORMANCE") != "all",
                    reason="compiles the paper loop a second time (about 42 s of CPU); the "
                    "inline placement is checked in the suite by the chart harness of "
                    "test_engine_jit_charts.py; NCS_FSM_JIT_CONFORMANCE=all runs this too")
def test_charts_inline_equal_batch(paper: dict, monkeypatch: pytest.MonkeyPatch) -> None:
    """NCS_FSM_JIT_CHARTS=inline (each chart's tick written into the lane function) gives the
    same bits as the batch engine on the paper loop. Compiles the paper loop a second time
    (about 42 s of CPU from an empty cache), so the suite leaves it to
    ``NCS_FSM_JIT_CONFORMANCE=all``."""
    monkeypatch.setenv("NCS_FSM_JIT_CHARTS", "inline")
    seeds = derive_seeds(5, 4)
    _same_run(run(paper["compiled"], seeds, keep=2, full=("y",)),
              run(paper["batch"], seeds, keep=2, full=("y",)))


def test_same_chart_is_one_module(paper: dict, monkeypatch: pytest.MonkeyPatch) -> None:
    """With NCS_FSM_JIT_CHARTS=module the six chart blocks of the paper loop (three charts in
    two links) tick through three generated modules, whose text does not depend on the block
    (name, parameters, place), and which count no references (nothing in them allocates).
    Only the source is generated here (nothing is compiled)."""
    from ncs_fsm.blocks.base import RunContext
    from ncs_fsm.engine.jit.run import _source

    monkeypatch.setenv("NCS_FSM_JIT_CHARTS", "module")
    d = paper["compiled"]
    ctx = RunContext(d.base_step, 2, (1, 2), d.ticks, 1)
    text, ks, _, _ = _source(d, ctx, True, ())
    assert len(ks.charts) == 3
    for alias, m in ks.charts.items():
        assert f"import tick as {alias}" in text and m.name in text
        assert "@njit(_nrt=False, **JIT)\ndef tick(" in m.text
    other = build(paper["spec"], {"p_drop": 0.4, "delay_max": 0.3}, engine="compiled")
    _, ks2, _, _ = _source(other, ctx, True, ())
    assert [m.name for m in ks2.charts.values()] == [m.name for m in ks.charts.values()]


def test_per_lane_arrays_are_packed_into_tables(paper: dict) -> None:
    """The lane function takes the per-lane arrays packed into one table per element type and
    rank (a few arguments, not one per array: the cold compile time grows with their number),
    and the tables go back into the arrays after the run; a thread of a parallel run gets its own
    row of the per-thread accumulators. Only the source is generated."""
    from ncs_fsm.blocks.base import RunContext
    from ncs_fsm.engine.jit.run import _source

    d = paper["compiled"]
    ctx = RunContext(d.base_step, 3, (1, 2, 3), d.ticks, 1)
    text, ks, _, _ = _source(d, ctx, True, ())
    head = text[text.index("def run_lanes("):].split(")", 1)[0]
    assert head.startswith("def run_lanes(lo, hi, T, pd, rd, pq, pb, rq, rb, pu, a0,")
    assert len(head.split(",")) < 60
    assert "pd[ln, 0]" in text and "rd[ln, 0:" in text
    args = ks.args()
    assert len(args) == len(ks.packs) + len(ks.arrays)
    for table, cols in zip(args[:len(ks.packs)], ks.packs.values(), strict=True):
        assert table.shape[0] == 3 and table.flags.c_contiguous
        assert table.shape[1] == sum(1 if c.ndim == 1 else c.shape[1] for c in cols)
    pd_cols = ks.packs["pd"]
    args[0][:, 0] = [1.5, 2.5, 3.5]  # as the compiled code would write lane ln's value
    ks.unpack(args)
    assert list(pd_cols[0]) == [1.5, 2.5, 3.5]
    rows = {len(ks.packs) + j for j in ks.per_thread}  # the probes' histograms, a row per thread
    mine = ks.thread_args(args, 0)
    for i, (m, a) in enumerate(zip(mine, args, strict=True)):
        assert (m.shape == (1, a.shape[1]) and np.shares_memory(m, a)) if i in rows else m is a
    assert rows


# ------------------------------------------------------------------ what it refuses

# Every name of this chart (chart, states, events, data, messages, an enum and its members, a
# function, its arguments and loop variable, a parameter) and its one string literal carry the
# marker "Zq_"; its constructs cover events (input, local with a broadcast, output), messages
# (an input FIFO, a local priority queue), a parallel top level, a function with a loop, a draw
# and temporal logic.
_NAMED = """\
chart: Zq_chart
sample_time: 1
decomposition: parallel
events:
  Zq_go: {scope: input}
  Zq_loc: {scope: local}
  Zq_out: {scope: output}
data:
  Zq_u: {scope: input, type: double}
  Zq_M: {scope: input, type: packet, message: {queue: fifo, capacity: 3}}
  Zq_N: {scope: local, type: int,
         message: {queue: priority, capacity: 2, priority: {type: int, order: ascending}}}
  Zq_mode: {scope: local, type: enum, values: [Zq_fast, Zq_slow], initial: Zq_slow}
  Zq_arr: {scope: local, type: double, size: 3, initial: 0.5}
  Zq_y: {scope: output, type: double}
  Zq_k: {scope: parameter, type: int, initial: 2}
functions:
  Zq_f:
    inputs: [Zq_a]
    outputs: [Zq_r]
    body: |
      Zq_r = 0.0
      for Zq_i in range(Zq_k):
          Zq_r = Zq_r + Zq_a * Zq_arr[Zq_i]
states:
  Zq_R1:
    default: Zq_A
    states:
      Zq_A:
        during: 'Zq_y = Zq_f(Zq_u) + uniform(0.0, 1.0)'
        on:
          - {when: Zq_go, do: 'send(Zq_loc); send(Zq_out)'}
        transitions:
          - {to: Zq_B, event: Zq_M, condition: "Zq_M.data.seq > 2 and Zq_mode == 'Zq_slow'"}
      Zq_B:
        entry: 'send(Zq_N); Zq_N.data = 3'
        transitions:
          - {to: Zq_A, condition: 'after(2, tick)'}
  Zq_R2:
    default: Zq_C
    states:
      Zq_C:
        on:
          - {when: Zq_loc, do: 'Zq_y = Zq_y + 1'}
"""


def test_no_chart_text_reaches_the_generated_source(tmp_path: Path) -> None:
    """The generator makes every identifier of its output: none of the chart's names or strings
    (nor the diagram's block and log names) appear in the chart's code (inline, as a module of
    its own, in the chart harness) or in the lane function. Only source is generated here."""
    from ncs_fsm.blocks.base import RunContext
    from ncs_fsm.engine.jit.chart_module import module_text
    from ncs_fsm.engine.jit.chart_run import chart_source
    from ncs_fsm.engine.jit.run import _source

    model = load_chart_text(_NAMED)
    cs = ChartSource(model, "q0_")
    texts = ["\n".join(cs.lines), cs.source(), module_text(ChartSource(model, "q_")),
             chart_source(model)[0]]
    (tmp_path / "zq.yaml").write_text(_NAMED)
    (tmp_path / "d.yaml").write_text(
        "diagram: Zq_d\nhorizon: 3.0\nblocks:\n  Zq_ref: {type: step, time: 0.0}\n"
        "  Zq_tx: {type: packetize, period: 1.0}\n  Zq_g: {type: chart, file: zq.yaml}\n"
        "wires:\n  - Zq_ref.out -> Zq_g.Zq_u\n  - Zq_ref.out -> Zq_g.Zq_go\n"
        "  - Zq_ref.out -> Zq_tx.in\n  - Zq_tx.out -> Zq_g.Zq_M\nlog:\n  Zq_log: Zq_g.Zq_y\n")
    d = build(load(str(tmp_path / "d.yaml")), engine="compiled")
    texts.append(_source(d, RunContext(d.base_step, 2, (1, 2), d.ticks, 1), True, ())[0])
    for text in texts:
        assert "zq" not in text.lower()
    every = "\n".join(texts)  # the code of the broadcast, a message queue, a draw, a check
    assert "frames(" in every and "q0__bc" in every and "for " in every and "r_uniform(" in every
    assert "fault_int()" in every

def test_unknown_ir_is_refused_by_name(monkeypatch: pytest.MonkeyPatch) -> None:
    """IR the generator does not know (a statement added to the IR later) is refused by the
    name of its node; the events of events_fuzz.yaml compile."""
    import dataclasses

    from ncs_fsm.chart.loader import load_chart
    from ncs_fsm.chart.lower import lower
    from ncs_fsm.engine.jit import codegen

    model = load_chart(ROOT / "tests" / "data" / "events_fuzz.yaml")
    ChartSource(model, "q0_")

    @dataclasses.dataclass(frozen=True)
    class Novel:
        line: int = 0

    def novel(m: object) -> object:
        prog = lower(m)  # type: ignore[arg-type]
        return dataclasses.replace(prog, step=(*prog.step, Novel()))

    monkeypatch.setattr(codegen, "lower", novel)
    with pytest.raises(JitUnsupported, match="does not support the IR construct Novel"):
        ChartSource(model, "q0_")


def test_a_comparison_outside_the_fixed_operators_is_refused_not_written() -> None:
    """The generator writes a comparison's operator only from its own set: a Cmp node holding
    anything else (the parser makes none) is refused by name."""
    import dataclasses

    from ncs_fsm.chart.lang import ir

    cs = ChartSource(load_chart_text(_NAMED), "q0_")
    cmp = next(n for n in ir.nodes((cs.prog.step, tuple(cs.prog.subs.values())))
               if isinstance(n, ir.Cmp))
    assert cs.ex(cmp).startswith("(")
    with pytest.raises(JitUnsupported, match="comparison"):
        cs.ex(dataclasses.replace(cmp, op="< __import__('os').getpid() <"))


def test_chart_error_reported_as_the_batch_engine_words_it(tmp_path: Path) -> None:
    """A run-time error in compiled code re-runs the lanes on the batch engine, which stops
    with the error (message, tick, lane) every engine reports."""
    (tmp_path / "grow.yaml").write_text(
        "chart: grow\nsample_time: 0.1\ndata:\n"
        "  inp: {scope: input, type: double}\n"
        "  out: {scope: output, type: int, initial: 1}\n"
        "default: {to: A}\nstates:\n  A:\n    during: |\n      out = out * 1000\n")
    (tmp_path / "d.yaml").write_text(
        "diagram: d\nhorizon: 3.0\nblocks:\n  ref: {type: step, time: 0.0}\n"
        "  g: {type: chart, file: grow.yaml}\nwires:\n  - ref.out -> g.inp\n"
        "log:\n  r: ref.out\n")
    spec = load(str(tmp_path / "d.yaml"))
    with pytest.raises(Exception) as batch_err:
        run(build(spec, engine="batch"), [1, 2], keep=1)
    with pytest.raises(Exception) as jit_err:
        run(build(spec, engine="compiled"), [1, 2], keep=1)
    assert type(jit_err.value) is type(batch_err.value)
    assert str(jit_err.value) == str(batch_err.value)
    assert "overflow" in str(jit_err.value)


def test_a_kept_module_serves_only_its_own_text(tmp_path: Path) -> None:
    """The compiled engine keeps the loaded module of a lane function across runs (run.py:
    tune's generations, a sweep worker's chunks) and looks it up by the text each run
    generates: a step's time and value are constants of the source, so a step changed between
    two runs of one diagram object runs the new code, not the module of the first run (a memo
    keyed on the diagram served it). Compiles two lane functions of a step and a sum (no chart,
    no helper: about a second each from an empty cache)."""
    from ncs_fsm.blocks.basic import Step

    (tmp_path / "d.yaml").write_text(
        "diagram: d\nhorizon: 0.5\nbase_step: 0.1\nblocks:\n"
        "  ref: {type: step, time: 0.2, initial: 0.0, final: 2.0}\n"
        "  g: {type: sum, signs: \"+\"}\n"
        "wires:\n  - ref.out -> g.in1\nlog:\n  r: g.out\n")
    spec = load(str(tmp_path / "d.yaml"))
    d, b = build(spec, engine="compiled"), build(spec, engine="batch")
    first = run(d, [1, 2], keep=1)
    assert first.logs["r"][0, -1] == 2.0
    for x in (d, b):
        next(s for s in x.blocks if isinstance(s, Step)).final = 3.0
    again, batch = run(d, [1, 2], keep=1), run(b, [1, 2], keep=1)
    assert again.logs["r"][0, -1] == 3.0
    assert np.array_equal(again.logs["r"], batch.logs["r"])


def test_parallel_lanes_equal_serial(paper: dict) -> None:
    """Lanes in 2 blocks on 2 threads give the same bits as one thread."""
    from ncs_fsm.engine.jit.run import run_compiled

    seeds = derive_seeds(8, 5)
    _same_run(run_compiled(paper["compiled"], seeds, keep=2, threads=2),
              run_compiled(paper["compiled"], seeds, keep=2, threads=1))


# ------------------------------------------------------------------ the code cache
def test_numba_imported_first_still_caches_into_our_directory(tmp_path: Path) -> None:
    """A program (or a test run) that imports numba before this package: numba has read its
    environment already, so the package sets numba's cache directory itself; the helpers'
    machine code then never goes into the package's own ``__pycache__``."""
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["NCS_FSM_CACHE_DIR"] = str(tmp_path)
    code = ("import numba, numba.core.config as c\n"
            "assert not c.CACHE_DIR, c.CACHE_DIR\n"
            "import ncs_fsm.engine.jit.runtime\n"
            "print(c.CACHE_DIR)\n")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True, cwd=str(tmp_path)).stdout.strip()
    assert out == str(tmp_path / "numba")


def test_a_tampered_cache_file_is_replaced_not_run(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """Generated code is imported from a file of the cache only when that file holds exactly
    the text this process generated: an edited or planted file is rewritten, never run (the one
    module the source scan of test_security.py allows to load code relies on this)."""
    from ncs_fsm.engine.jit import cache

    monkeypatch.setattr(cache, "_DIR", tmp_path)
    monkeypatch.setattr(cache, "_LOADED", {})
    source = "VALUE = 1\n"
    assert cache.load_module(source).VALUE == 1
    (path,) = tmp_path.glob("ncs_fsm_jit_*.py")
    good = path.read_text()
    path.write_text(good.replace("VALUE = 1", "VALUE = 2\nraise SystemExit('planted code ran')"))
    monkeypatch.setattr(cache, "_LOADED", {})  # a new process: nothing imported yet
    assert cache.load_module(source).VALUE == 1
    assert path.read_text() == good
