"""charts/examples/arq_link.yaml, the stop-and-wait ARQ link: a superstate ``Connected`` with
``Idle``/``Sending``/``WaitAck``, a timeout and a retransmission limit, one supertransition out to
``LinkDown`` and shallow history back in (docs/design/hierarchy.md, 5.2; history as on
https://uk.mathworks.com/help/stateflow/ug/recording-state-activity-with-history-junctions.html,
supertransitions as on
https://uk.mathworks.com/help/stateflow/ug/moving-between-different-levels-of-hierarchy-with-supertransitions.html).

The link is fed as a packetiser feeds it in a diagram: a held packet whose sequence number grows
every ``period`` ticks. The tests check its behaviour by design (each try, retransmission, give-up
and resumption is counted and traced), that both engines agree, and that the diagram
charts/examples/arq_loop.yaml runs in ``ncs_fsm.simulate`` and ``ncs-fsm simulate``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import numpy as np
import pytest
from conftest import CHARTS_DIR

import ncs_fsm
from ncs_fsm.chart.loader import load_chart
from ncs_fsm.cli import main
from ncs_fsm.engine.instance import ChartInstance, CompiledChart, TickRecord
from ncs_fsm.packets import Packet

EXAMPLES = CHARTS_DIR / "examples"
CHART = str(EXAMPLES / "arq_link.yaml")
LOOP = str(EXAMPLES / "arq_loop.yaml")
PERIOD = 10  # ticks between two packets (0.1 s at the chart's 0.01 s)
LEAVE = "Connected -> LinkDown [rand() < p_fail]"
BACK = "LinkDown -> Connected [rand() < p_repair]"
RETRY = "Connected.WaitAck -> Connected.Sending [after(timeout, tick) and tries < max_tries]"
GIVE_UP = "Connected.WaitAck -> Connected.Idle [after(timeout, tick)]"


@pytest.fixture(scope="module")
def compiled() -> CompiledChart:
    return CompiledChart(load_chart(CHART))


def offered(k: int) -> Packet:
    """The held packet at tick k: sequence number k // PERIOD, stamped when it was made."""
    seq = k // PERIOD
    return Packet(float(seq), seq * PERIOD * 0.01, seq, True)


def run(compiled: CompiledChart, ticks: int, seed: int = 0,
        **params: Any) -> tuple[ChartInstance, list[TickRecord]]:
    inst = ChartInstance(compiled, params, seed=seed)
    return inst, [inst.step_record({"inp": offered(k)}) for k in range(ticks)]


def delivered_seqs(recs: list[TickRecord]) -> list[int]:
    return [r.outputs["out"].seq for r in recs if r.outputs["out"].valid]


def test_the_chart_is_hierarchical_with_history(compiled: CompiledChart) -> None:
    m = compiled.model
    assert m.hierarchical and m.top == ("Connected", "LinkDown")
    c = m.state("Connected")
    assert (c.decomposition, c.history) == ("exclusive", "shallow")
    assert c.children == ("Connected.Idle", "Connected.Sending", "Connected.WaitAck")
    assert c.default is not None and c.default.target == "Connected.Idle"
    assert [t.label for t in c.transitions] == [LEAVE]


def test_a_lossless_link_delivers_every_packet_once_in_order(compiled: CompiledChart) -> None:
    inst, recs = run(compiled, 40 * PERIOD, p_loss=0.0, p_ack_loss=0.0, p_fail=0.0)
    seqs = delivered_seqs(recs)
    assert seqs == list(range(len(seqs))) and len(seqs) >= 39
    out = recs[-1].outputs
    assert out["sent"] == out["delivered"] == len(seqs)
    assert out["retransmissions"] == out["gave_up"] == out["duplicates"] == 0
    assert out["skipped"] == 0 and out["outages"] == 0
    # one packet: taken at the tick after it appears, sent, acked rtt ticks later
    configs = [r.state_after for r in recs[PERIOD:2 * PERIOD]]
    rtt = 2
    assert configs[:rtt + 3] == ["Connected.Sending", "Connected.WaitAck", "Connected.WaitAck",
                                 "Connected.Idle", "Connected.Idle"]
    assert inst.regions() == {"": "Connected", "Connected": "Idle"}


def test_every_try_lost_retransmits_up_to_max_tries_then_gives_up(
        compiled: CompiledChart) -> None:
    max_tries, timeout = 3, 4
    _, recs = run(compiled, 30 * PERIOD, p_loss=1.0, p_fail=0.0, max_tries=max_tries,
                  timeout=timeout)
    out = recs[-1].outputs
    assert delivered_seqs(recs) == [] and out["delivered"] == 0
    taken = out["sent"] - out["retransmissions"]
    assert taken >= 10 and out["gave_up"] in (taken, taken - 1)  # the last may be in progress
    assert out["retransmissions"] == sum(r.fired == RETRY for r in recs)
    assert out["gave_up"] == sum(r.fired == GIVE_UP for r in recs)
    # per packet exactly max_tries tries, one every 1 + timeout ticks
    sends = [r.tick for r in recs if r.state_after == "Connected.Sending"]
    tries = [r.outputs["tries"] for r in recs if r.state_after == "Connected.Sending"]
    assert max(tries) == max_tries
    first = [k for k, n in zip(sends, tries, strict=True) if n == 1]
    for k in first[:-1]:
        assert [s for s in sends if k <= s < k + max_tries * (1 + timeout)] == \
            [k + i * (1 + timeout) for i in range(max_tries)]
    # a packet given up is followed by the newest one (older ones are skipped)
    assert out["skipped"] > 0


def test_lost_acks_make_duplicates_that_are_not_delivered_again(
        compiled: CompiledChart) -> None:
    _, recs = run(compiled, 20 * PERIOD, p_loss=0.0, p_ack_loss=1.0, p_fail=0.0, max_tries=3)
    out = recs[-1].outputs
    seqs = delivered_seqs(recs)
    assert seqs == sorted(set(seqs)) and len(seqs) == out["delivered"] >= 5
    # every retransmission gets through again and is a duplicate; max_tries - 1 per packet
    # given up (the last packet may still be in progress)
    assert out["duplicates"] == out["retransmissions"] > 0
    assert 2 * out["gave_up"] <= out["retransmissions"] <= 2 * out["gave_up"] + 2


def test_random_losses_keep_the_counts_consistent(compiled: CompiledChart) -> None:
    max_tries = 3
    _, recs = run(compiled, 200 * PERIOD, seed=5, p_loss=0.3, p_ack_loss=0.1, p_fail=0.0,
                  max_tries=max_tries)
    out = recs[-1].outputs
    assert 0 < out["retransmissions"] == sum(r.fired == RETRY for r in recs)
    assert 0 < out["gave_up"] == sum(r.fired == GIVE_UP for r in recs)
    assert all(r.outputs["tries"] <= max_tries for r in recs)
    taken = out["sent"] - out["retransmissions"]
    assert taken + out["skipped"] == recs[-1].tick // PERIOD + 1 - \
        (recs[-1].outputs["tries"] == 0)  # every offered packet is taken or skipped
    seqs = delivered_seqs(recs)
    assert seqs == sorted(set(seqs)) and len(seqs) == out["delivered"]
    assert out["delivered"] + out["duplicates"] <= out["sent"]


def test_history_resumes_the_interrupted_phase(compiled: CompiledChart) -> None:
    """Every return from LinkDown re-enters the child of Connected that was active when the
    supertransition left it (shallow history), not Connected's default."""
    inst, recs = run(compiled, 3000, seed=2, p_loss=0.3, p_fail=0.03, p_repair=0.2)
    left: str | None = None
    resumed = []
    for r in recs:
        assert r.outputs["down"] == (r.state_after == "LinkDown")
        if r.fired == LEAVE:
            assert r.state_after == "LinkDown" and r.state_before is not None
            left = r.state_before
            # outer transition first: no Connected.during; exit child to parent, then entry
            assert r.actions == ("Connected.exit", "LinkDown.entry")
        elif r.fired == BACK:
            assert r.state_after == left, (r.tick, left, r.state_after)
            resumed.append(r.state_after)
    assert recs[-1].outputs["outages"] == sum(r.fired == LEAVE for r in recs) >= 10
    assert {"Connected.Idle", "Connected.WaitAck"} <= set(resumed)
    inst.reset()  # the memory is cleared: the first entry goes to the default again
    assert inst.step_record({"inp": offered(0)}).state_after == "Connected.Idle"


def test_an_outage_in_wait_ack_loses_the_ack_and_retransmits(compiled: CompiledChart) -> None:
    _, recs = run(compiled, 4000, seed=3, p_loss=0.0, p_ack_loss=0.0, p_fail=0.03,
                  p_repair=0.3, timeout=4)
    back = [i for i, r in enumerate(recs) if r.fired == BACK
            and r.state_after == "Connected.WaitAck"]
    assert back
    for i in back:
        nxt = [r for r in recs[i + 1:i + 6] if r.fired is not None]
        if nxt and nxt[0].fired != LEAVE:  # unless the link fails again at once
            assert nxt[0].fired in (RETRY, GIVE_UP)  # no ack after the outage


def _outputs(rec: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in rec.items() if k != "out"}


def test_both_engines_agree_lane_by_lane(compiled: CompiledChart) -> None:
    from ncs_fsm.engine.batch import BatchChart

    seeds = [0, 1, 2, 3]
    params = {"p_loss": 0.3, "p_fail": 0.02, "p_repair": 0.2}
    batch = BatchChart(compiled, len(seeds), params, seeds)
    insts = [ChartInstance(compiled, params, seed=s) for s in seeds]
    for k in range(600):
        pkt = offered(k)
        b = batch.step({"inp": (pkt.value, pkt.stamp, pkt.seq, pkt.valid)})
        configs = batch.state_names()
        for i, inst in enumerate(insts):
            o = inst.step({"inp": pkt})
            assert configs[i] == inst.state, (k, i)
            for name, v in _outputs(o).items():
                assert b[name][i] == v, (k, i, name)
            assert bool(b["out"].valid[i]) == o["out"].valid
    regions = batch.regions()
    for i, inst in enumerate(insts):
        want = inst.regions()["Connected"]
        kids = ("Idle", "Sending", "WaitAck")
        got = int(regions["Connected"][i])
        assert (kids[got - 1] if got else None) == want


def test_validate_the_examples(capsys: pytest.CaptureFixture[str]) -> None:
    files = sorted(str(p) for p in EXAMPLES.glob("*.yaml"))
    assert len(files) >= 4
    assert main(["validate", *files]) == 0, capsys.readouterr().err
    out = capsys.readouterr().out
    assert "arq_link.yaml: ok (chart 'arq_link', 5 state(s)" in out
    assert "arq_loop.yaml: ok (diagram 'arq_loop'" in out


def test_the_arq_loop_runs_in_simulate() -> None:
    res = ncs_fsm.simulate(LOOP, runs=3, horizon=4.0, seed=1)
    assert np.all(np.isfinite(res.per_run["J"]))
    for link in ("ca", "sc"):
        stats = res.links[link]
        assert stats.stages[0] == "arq_link"
        assert np.all(stats.sent >= 39) and np.all(stats.received > 0)
    lossless = ncs_fsm.simulate(LOOP, runs=1, horizon=4.0, sets={"p_drop": 0.0, "p_fail": 0.0})
    assert lossless.links["ca"].dropped.sum() == 0


def test_the_arq_loop_runs_from_the_command_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", LOOP, "--horizon", "3", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["diagram"] == "arq_loop" and summary["links"]["ca"]["sent"] > 0


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_outages_never_break_the_retransmission_limit(compiled: CompiledChart, seed: int) -> None:
    """An outage in the one tick Sending is active used to make history re-enter Sending with a
    new try (5 tries with max_tries = 2, found in review): a history re-entry makes no try, so
    every packet gets at most max_tries tries, and sent = first tries + retransmissions."""
    inst, recs = run(compiled, 2000, seed=seed, p_loss=1.0, p_fail=0.3, p_repair=0.5,
                     max_tries=2)
    tries = [r.outputs["tries"] for r in recs]
    assert max(tries) == 2
    resumed_in_sending = sum(r.fired == BACK and r.state_after == "Connected.Sending"
                             for r in recs)
    assert resumed_in_sending >= 5  # the case that used to add a try happens here
    out = recs[-1].outputs
    assert out["sent"] <= 2 * (out["gave_up"] + 1)
    assert out["retransmissions"] == sum(1 for r in recs if r.fired is not None
                                         and r.fired.startswith(RETRY))
