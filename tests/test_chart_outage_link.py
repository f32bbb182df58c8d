"""charts/examples/outage_link.yaml: a link with two parallel regions, an Up/Down outage process
beside Bernoulli packet loss, coupled by ``in(Outage.Down)`` (docs/design/hierarchy.md, 5.3).

Parallel regions run in execution order, so ``Loss`` sees this tick's outage state
(https://uk.mathworks.com/help/stateflow/ug/control-state-execution-order.html); ``in()`` is
Stateflow's state-activity test (https://uk.mathworks.com/help/stateflow/ug/checking-state-activity.html).
The tests check the structure, the in() coupling tick by tick, the long-run outage fraction
p_fail / (p_fail + p_repair), that both engines agree, and that the diagram
charts/examples/outage_loop.yaml runs in ``ncs_fsm.simulate`` and ``ncs-fsm simulate``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import CHARTS_DIR

import ncs_fsm
from ncs_fsm.chart.loader import load_chart
from ncs_fsm.cli import main
from ncs_fsm.engine.instance import ChartInstance, CompiledChart, TickRecord
from ncs_fsm.packets import Packet

EXAMPLES = CHARTS_DIR / "examples"
CHART = str(EXAMPLES / "outage_link.yaml")
LOOP = str(EXAMPLES / "outage_loop.yaml")
PERIOD = 10


@pytest.fixture(scope="module")
def compiled() -> CompiledChart:
    return CompiledChart(load_chart(CHART))


def offered(k: int) -> Packet:
    seq = k // PERIOD
    return Packet(float(seq), seq * PERIOD * 0.01, seq, True)


def run(compiled: CompiledChart, ticks: int, seed: int = 0,
        **params: float) -> list[TickRecord]:
    inst = ChartInstance(compiled, params, seed=seed)
    return [inst.step_record({"inp": offered(k)}) for k in range(ticks)]


def test_two_parallel_regions_in_file_order(compiled: CompiledChart) -> None:
    m = compiled.model
    assert m.decomposition == "parallel" and m.default is None and m.top == ("Outage", "Loss")
    assert [m.state(r).order for r in m.top] == [1, 2]
    assert m.state("Outage").children == ("Outage.Up", "Outage.Down")
    first = ChartInstance(compiled).step_record({"inp": offered(0)})
    assert first.state_after == "Outage.Up | Loss.Pass" and first.fired == "default"
    assert first.actions == ()  # no entry actions on the states entered


def test_loss_sees_this_ticks_outage_state(compiled: CompiledChart) -> None:
    recs = run(compiled, 4000, seed=1, p_fail=0.02, p_repair=0.1, p_drop=0.2)
    for r in recs[1:]:
        down = r.state_after.startswith("Outage.Down")
        assert r.outputs["down"] == down, r.tick  # in(Outage.Down) after Outage ran
        if r.outputs["out"].valid:
            assert not down  # nothing passes while the link is down
    went_down = [r for r in recs if r.fired and r.fired.startswith("Outage.Up -> Outage.Down")]
    assert went_down and all(r.actions[0] == "Outage.Down.entry" for r in went_down)
    assert all(r.actions[-1] == "Loss.Pass.during" for r in recs[1:])  # Loss runs second
    out = recs[-1].outputs
    assert out["outages"] == len(went_down)
    assert out["sent"] == out["passed"] + out["dropped"] + out["lost_outage"] == 400
    assert out["lost_outage"] > 0 and out["dropped"] > 0


def test_no_outage_means_bernoulli_loss(compiled: CompiledChart) -> None:
    recs = run(compiled, 2000 * PERIOD, seed=4, p_fail=0.0, p_drop=0.25)
    out = recs[-1].outputs
    assert out["lost_outage"] == out["outages"] == 0
    assert out["sent"] == 2000 and abs(out["dropped"] / out["sent"] - 0.25) < 0.04
    seqs = [r.outputs["out"].seq for r in recs if r.outputs["out"].valid]
    assert seqs == sorted(set(seqs)) and len(seqs) == out["passed"]


def test_the_outage_fraction_over_a_long_run(compiled: CompiledChart) -> None:
    """A two-state Markov chain: down p_fail / (p_fail + p_repair) of the time."""
    from ncs_fsm.engine.batch import BatchChart

    p_fail, p_repair = 0.02, 0.08
    lanes, ticks = 200, 2000
    batch = BatchChart(compiled, lanes, {"p_fail": p_fail, "p_repair": p_repair},
                       list(range(lanes)))
    pkt = offered(0)
    down = 0
    for _ in range(ticks):
        out = batch.step({"inp": (pkt.value, pkt.stamp, pkt.seq, pkt.valid)})
        regions = batch.regions()  # Outage's children: 1 Up, 2 Down
        assert np.array_equal(regions["Outage"] == 2, out["down"])
        down += int(np.count_nonzero(regions["Outage"] == 2))
    assert abs(down / (lanes * ticks) - p_fail / (p_fail + p_repair)) < 0.02


def test_both_engines_agree_lane_by_lane(compiled: CompiledChart) -> None:
    from ncs_fsm.engine.batch import BatchChart

    seeds = [3, 4, 5]
    params = {"p_fail": 0.05, "p_repair": 0.2, "p_drop": 0.3}
    batch = BatchChart(compiled, len(seeds), params, seeds)
    insts = [ChartInstance(compiled, params, seed=s) for s in seeds]
    for k in range(500):
        pkt = offered(k)
        b = batch.step({"inp": (pkt.value, pkt.stamp, pkt.seq, pkt.valid)})
        configs = batch.state_names()
        for i, inst in enumerate(insts):
            o = inst.step({"inp": pkt})
            assert configs[i] == inst.state
            for name in ("sent", "passed", "dropped", "lost_outage", "outages", "down"):
                assert b[name][i] == o[name], (k, i, name)
            assert bool(b["out"].valid[i]) == o["out"].valid


def test_the_outage_loop_runs_in_simulate() -> None:
    res = ncs_fsm.simulate(LOOP, runs=3, horizon=4.0, seed=2, sets={"p_fail": 0.01})
    assert np.all(np.isfinite(res.per_run["J"]))
    for link in ("ca", "sc"):
        stats = res.links[link]
        assert stats.stages[0] == "outage_link"
        assert np.all(stats.sent >= 39) and np.all(stats.dropped > 0)
    clean = ncs_fsm.simulate(LOOP, runs=2, horizon=4.0, sets={"p_drop": 0.0, "p_fail": 0.0})
    assert clean.links["sc"].dropped.sum() == 0


def test_the_outage_loop_runs_from_the_command_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", LOOP, "--horizon", "3", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["diagram"] == "outage_loop" and summary["links"]["sc"]["sent"] > 0
