"""The scheduler: sorted execution order, integer tick counting, sample hits, tick phases.

Order rule (the one tested here): blocks are placed one at a time, each time the earliest-listed
block of the diagram file whose direct-feedthrough inputs all come from blocks already placed. So
the order is a topological order of the feedthrough dependencies, ties broken by file order, the
same on every build. At tick k (t_k = k * h from the integer counter): every block due computes
its outputs in that order, the signals are logged, then every block due updates its state.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ncs_fsm.blocks.base import Block
from ncs_fsm.diagram.build import Diagram, build
from ncs_fsm.diagram.file import load_diagram_spec
from ncs_fsm.diagram.schedule import Runner, run

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data"
PAPER = str(ROOT / "charts" / "paper_loop.yaml")
SMALL = str(DATA / "small_loop.yaml")
TWO = str(DATA / "two_chains.yaml")


def producers(d: Diagram) -> dict[int, Block]:
    return {sid: b for b in d.blocks for sid in b.out_ids}


def assert_sorted(d: Diagram) -> None:
    """Every direct-feedthrough input is produced by a block earlier in the order."""
    pos = {b.name: i for i, b in enumerate(d.blocks)}
    prod = producers(d)
    checked = 0
    for b in d.blocks:
        for port, sid in zip(b.inputs, b.in_ids, strict=True):
            if port.name in b.feedthrough:
                assert pos[prod[sid].name] < pos[b.name], (prod[sid].name, b.name, port.name)
                checked += 1
    assert checked > 0


@pytest.mark.parametrize("path,overrides,network", [
    (PAPER, {}, True), (PAPER, {}, False), (SMALL, {"net": True}, True), (SMALL, {}, True),
    (TWO, {}, True)])
def test_order_respects_direct_feedthrough(path: str, overrides: dict[str, Any],
                                           network: bool) -> None:
    assert_sorted(build(load_diagram_spec(path), overrides, network=network))


def test_non_feedthrough_input_does_not_constrain_order() -> None:
    d = build(load_diagram_spec(PAPER))
    names = [b.name for b in d.blocks]
    plant = d.blocks[names.index("plant")]
    assert plant.feedthrough == frozenset()  # 1 s dead time: y(k) does not depend on u(k)
    # the loop is only sortable because the plant runs before the block that feeds it
    assert names.index("plant") < names.index("u_rx")


def test_ties_broken_by_file_order_and_deterministic() -> None:
    spec = load_diagram_spec(TWO)
    order = [b.name for b in build(spec).blocks]
    # listed: b_ref, a_sum, a_ref, b_pack, b_rx, a_pack, a_rx; a_sum waits for a_ref
    assert order == ["b_ref", "a_ref", "a_sum", "b_pack", "b_rx", "a_pack", "a_rx"]
    for _ in range(3):
        assert [b.name for b in build(spec).blocks] == order
    paper = [b.name for b in build(load_diagram_spec(PAPER)).blocks]
    assert paper == [b.name for b in build(load_diagram_spec(PAPER)).blocks]


@pytest.mark.parametrize("h,horizon", [(0.01, 30.0), (0.001, 5.0), (0.005, 1.3)])
def test_time_from_integer_ticks(h: float, horizon: float) -> None:
    d = build(load_diagram_spec(SMALL), base_step=h, horizon=horizon)
    assert d.ticks == round(horizon / h)
    raw = run(d, [0])
    assert raw.t.shape == (d.ticks,)
    np.testing.assert_array_equal(raw.t, np.arange(d.ticks) * h)
    assert raw.t[-1] == (d.ticks - 1) * h
    assert raw.logs["y"].shape == (1, d.ticks)


def record_calls(runner: Runner, log: list[tuple[int, str, str]]) -> None:
    """Wrap every block's output/update to append (k, phase, name) to ``log``."""
    for b in runner.blocks:
        for phase in ("output", "update"):
            orig: Callable[[int, list[Any]], None] = getattr(b, phase)

            def wrapped(k: int, sig: list[Any], orig: Callable[[int, list[Any]], None] = orig,
                        phase: str = phase, name: str = b.name) -> None:
                log.append((k, phase, name))
                orig(k, sig)

            setattr(b, phase, wrapped)


def calls_of(log: list[tuple[int, str, str]], name: str, phase: str = "output") -> list[int]:
    return [k for k, ph, n in log if n == name and ph == phase]


def test_blocks_run_only_at_their_sample_hits() -> None:
    d = build(load_diagram_spec(PAPER), horizon=1.0)
    runner = Runner(d, [0])
    log: list[tuple[int, str, str]] = []
    record_calls(runner, log)
    for _ in range(d.ticks):
        runner.step()
    every = list(range(100))
    tenth = list(range(0, 100, 10))
    assert calls_of(log, "sensor") == calls_of(log, "actuator") == tenth
    assert calls_of(log, "sc.ooo_removal") == calls_of(log, "ca.ooo_removal") == tenth
    assert calls_of(log, "sc.packet_drop") == calls_of(log, "sc.random_delay") == every
    assert calls_of(log, "plant") == calls_of(log, "pi") == calls_of(log, "y_rx") == every
    assert calls_of(log, "plant", "update") == every
    assert calls_of(log, "cost", "update") == every
    # the collector starts a new frame after each ooo step
    assert calls_of(log, "sc.ooo_removal.collect", "update") == every


def test_packet_seq_and_stamp_at_the_packet_rate() -> None:
    d = build(load_diagram_spec(SMALL), horizon=1.0)
    runner = Runner(d, [0])
    sensor = next(b for b in d.blocks if b.name == "sens")
    seqs, stamps = [], []
    for _ in range(d.ticks):
        runner.step()
        pkt = runner.sig[sensor.out_ids[0]]
        seqs.append(int(pkt.seq[0]))
        stamps.append(float(pkt.stamp[0]))
        assert bool(pkt.valid[0])
    ticks = np.arange(d.ticks)
    np.testing.assert_array_equal(seqs, ticks // 10)  # a new sequence number every 10 ticks
    np.testing.assert_array_equal(stamps, (ticks // 10 * 10) * 0.01)  # stamp = sampling tick * h


def test_offset_sample_time() -> None:
    d = build(load_diagram_spec(SMALL), {"sens.offset": 0.05}, horizon=1.0)
    sens = next(b for b in d.blocks if b.name == "sens")
    assert (sens.sample.period, sens.sample.offset) == (10, 5)
    runner = Runner(d, [0])
    log: list[tuple[int, str, str]] = []
    record_calls(runner, log)
    seqs = []
    for _ in range(d.ticks):
        runner.step()
        seqs.append(int(runner.sig[sens.out_ids[0]].seq[0]))
    assert calls_of(log, "sens") == list(range(5, 100, 10))
    assert calls_of(log, "act") == list(range(0, 100, 10))
    assert seqs[:5] == [0] * 5 and seqs[5] == 0 and seqs[15] == 1 and seqs[99] == 9
    stamp = float(runner.sig[sens.out_ids[0]].stamp[0])
    assert stamp == 95 * 0.01


def test_outputs_then_updates_in_sorted_order_each_tick() -> None:
    d = build(load_diagram_spec(PAPER), horizon=0.5)
    order = [b.name for b in d.blocks]
    runner = Runner(d, [0])
    log: list[tuple[int, str, str]] = []
    record_calls(runner, log)
    for _ in range(d.ticks):
        runner.step()
    for k in (0, 1, 10, 25, 49):
        tick = [(ph, n) for kk, ph, n in log if kk == k]
        phases = [ph for ph, _ in tick]
        n_out = phases.count("output")
        assert phases == ["output"] * n_out + ["update"] * (len(phases) - n_out)
        outs = [n for ph, n in tick if ph == "output"]
        assert outs == [n for n in order if n in set(outs)]  # the sorted order
        due = {b.name for b in d.blocks if b.sample.hit(k)}
        assert set(outs) == due


def test_same_diagram_same_call_sequence() -> None:
    def trace() -> list[tuple[int, str, str]]:
        d = build(load_diagram_spec(PAPER), horizon=0.3)
        runner = Runner(d, [1, 2])
        log: list[tuple[int, str, str]] = []
        record_calls(runner, log)
        for _ in range(d.ticks):
            runner.step()
        return log

    a, b = trace(), trace()
    assert a == b and len(a) > 0


def test_runner_step_by_step_equals_run() -> None:
    d = build(load_diagram_spec(SMALL), {"net": True}, horizon=2.0)
    raw = run(d, [5])
    d2 = build(load_diagram_spec(SMALL), {"net": True}, horizon=2.0)
    runner = Runner(d2, [5])
    ks = [runner.step() for _ in range(d2.ticks)]
    assert ks == list(range(d2.ticks))
    raw2 = runner.finish()
    for name in raw.logs:
        np.testing.assert_array_equal(raw.logs[name], raw2.logs[name])
    np.testing.assert_array_equal(raw.t, raw2.t)


def test_a_second_run_frees_the_first_runs_chart_storage_at_once() -> None:
    """Repeated runs of one diagram peak at one run's storage: a chart block drops its previous
    batch before building the next, and nothing (no closure over the batch) keeps it alive
    until a cyclic collection, which is switched off here to prove it."""
    import gc
    import weakref

    from ncs_fsm.blocks.chartblock import ChartBlock
    from ncs_fsm.simulate import load

    d = build(load(PAPER), engine="batch", horizon=0.5)
    run(d, [1, 2, 3], keep=0)
    charts = [b for b in d.blocks if isinstance(b, ChartBlock)]
    assert len(charts) == 6
    first = [weakref.ref(b.batch) for b in charts]
    gc.disable()
    try:
        run(d, [4, 5, 6], keep=0)
        assert [w() for w in first] == [None] * len(first)
    finally:
        gc.enable()
