"""``ncs_fsm.simulate``: verification of J against an independent computation, base-step
independence, reproducibility from the seed, the result object, link statistics, chunking."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from reference_loop import solve_ivp_cost

from ncs_fsm.blocks.probe import PacketTrace
from ncs_fsm.diagram.build import build
from ncs_fsm.diagram.file import load_diagram_spec
from ncs_fsm.diagram.schedule import Runner, run
from ncs_fsm.errors import ParameterError
from ncs_fsm.simulate import (
    METRICS,
    PAPER_GAINS,
    LinkStats,
    SimulationResult,
    Summary,
    link_stats,
    simulate,
)

ROOT = Path(__file__).resolve().parent.parent
PAPER = str(ROOT / "charts" / "paper_loop.yaml")
GAINS = [PAPER_GAINS, (0.3, 0.2), (0.05, 0.05)]  # the paper's, oscillatory, sluggish


# ------------------------------------------------------------------ verification
@pytest.mark.parametrize("gains", GAINS, ids=lambda g: f"kp{g[0]}-ki{g[1]}")
def test_network_free_J_matches_independent_solve_ivp(gains: tuple[float, float]) -> None:
    kp, ki = gains
    res = simulate(kp=kp, ki=ki, network=False)
    ref = solve_ivp_cost(kp, ki, horizon=30.0)  # scipy solve_ivp on the sampled loop
    for name in ("J", "IAE", "ISE", "ITAE", "ISCO"):
        got, want = float(res.per_run[name][0]), getattr(ref, name)
        assert abs(got - want) <= 1e-13 * abs(want), (name, got, want)  # as the docs claim


def test_paper_gains_J_value() -> None:
    res = simulate(network=False)
    assert res.scenario["kp"] == 0.1563 and res.scenario["ki"] == 0.0939
    assert res.J[0] == pytest.approx(4.0283121390812, rel=1e-13)


def test_network_free_J_independent_of_base_step() -> None:
    # 30 s horizon: the 0.001 s run (30000 ticks) takes about 2-3 s
    js = {h: simulate(network=False, base_step=h) for h in (0.01, 0.005, 0.001)}
    j_ref = js[0.01].J[0]
    for h, res in js.items():
        assert res.scenario["base_step"] == h and res.t.size == round(30.0 / h)
        # docs/paper-reproduction.md: J to 3e-13 (observed 2.5e-13 at h = 0.001), its terms
        # to 4e-13 (observed 3.7e-13, ITAE)
        assert abs(res.J[0] - j_ref) <= 3e-13 * j_ref, (h, res.J[0], j_ref)
        for name in ("ITAE", "ISCO", "IAE"):
            a, b = res.per_run[name][0], js[0.01].per_run[name][0]
            assert abs(a - b) <= 4e-13 * abs(b), (h, name)
    # the plant output at the common instants agrees as well (exact discretisation)
    y01, y001 = js[0.01].signals["y"][0], js[0.001].signals["y"][0]
    np.testing.assert_allclose(y001[::10], y01, rtol=0, atol=1e-10)


def test_network_free_J_over_shorter_horizon_matches_reference() -> None:
    res = simulate(network=False, horizon=7.3)
    ref = solve_ivp_cost(*PAPER_GAINS, horizon=7.3)
    assert abs(res.J[0] - ref.J) <= 1e-13 * ref.J


# -------------------------------------------------------------- reproducibility
def test_same_seed_identical_logs_different_seed_differs() -> None:
    a = simulate(horizon=5.0, seed=42)
    b = simulate(horizon=5.0, seed=42)
    c = simulate(horizon=5.0, seed=43)
    assert set(a.signals) == {"r", "y", "u", "e", "y_rx", "u_rx"}
    for name in a.signals:
        np.testing.assert_array_equal(a.signals[name], b.signals[name], err_msg=name)
    for k in a.per_run:
        np.testing.assert_array_equal(a.per_run[k], b.per_run[k], err_msg=k)
    for link in a.traces:
        np.testing.assert_array_equal(a.traces[link].sent, b.traces[link].sent)
        np.testing.assert_array_equal(a.traces[link].seen, b.traces[link].seen)
    assert a.seeds == b.seeds != c.seeds
    assert not np.array_equal(a.signals["y_rx"], c.signals["y_rx"])
    assert not np.array_equal(a.traces["sc"].seen, c.traces["sc"].seen)
    assert a.J[0] != c.J[0]
    np.testing.assert_array_equal(a.signals["r"], c.signals["r"])  # no randomness in r


def test_realisation_i_does_not_depend_on_the_number_of_runs() -> None:
    four = simulate(horizon=3.0, runs=4, seed=7)
    two = simulate(horizon=3.0, runs=2, seed=7)
    assert four.seeds[:2] == two.seeds
    np.testing.assert_array_equal(four.J[:2], two.J)


def test_chunks_give_the_same_runs_bit_for_bit() -> None:
    one = simulate(horizon=3.0, runs=5, seed=1, chunk=5)
    parts = simulate(horizon=3.0, runs=5, seed=1, chunk=2)
    for k in one.per_run:
        np.testing.assert_array_equal(one.per_run[k], parts.per_run[k], err_msg=k)
    for link in one.links:
        for f in ("sent", "dropped", "discarded", "received", "delay_counts"):
            np.testing.assert_array_equal(getattr(one.links[link], f),
                                          getattr(parts.links[link], f), err_msg=f)
    for name in one.signals:  # the kept run (the first) as well
        np.testing.assert_array_equal(one.signals[name], parts.signals[name])
    for name, env in one.envelopes.items():  # merged from fixed blocks of runs: the same bits
        for f in ("mean", "std", "lo", "hi"):
            np.testing.assert_array_equal(getattr(env, f), getattr(parts.envelopes[name], f))


def test_engines_agree_bit_for_bit() -> None:
    inter = simulate(horizon=3.0, runs=3, seed=5, engine="interpreted")
    batch = simulate(horizon=3.0, runs=3, seed=5, engine="batch")
    np.testing.assert_array_equal(inter.J, batch.J)
    np.testing.assert_array_equal(inter.signals["y_rx"], batch.signals["y_rx"])


# ------------------------------------------------------------------- result object
@pytest.fixture(scope="module")
def mc() -> SimulationResult:
    """20 realisations of the paper loop over 15 s (the transient and the settled loop), all
    kept; the batch engine named (the default would take the compiled one once it is cached,
    with the same bits: tests/test_engine_jit.py)."""
    return simulate(runs=20, seed=11, keep=20, horizon=15.0, engine="batch")


def test_result_has_named_arrays(mc: SimulationResult) -> None:
    assert isinstance(mc, SimulationResult)
    assert mc.runs == 20 and len(mc.seeds) == 20
    assert mc.t.shape == (1500,)
    for name, arr in mc.signals.items():
        assert arr.shape == (20, 1500), name
    assert set(mc.per_run) == set(METRICS)
    for k, v in mc.per_run.items():
        assert v.shape == (20,), k
    assert mc.J is mc.per_run["J"]
    np.testing.assert_array_equal(mc.y, mc.signals["y"][0])  # attribute: the first kept run
    with pytest.raises(AttributeError):
        _ = mc.no_such_signal
    assert np.isfinite(mc.J).all() and (mc.J > 0).all()
    assert len(set(mc.J.tolist())) == 20  # realisations differ
    assert mc.scenario["engine"] == "batch" and mc.scenario["network"] is True


def test_summary_fields(mc: SimulationResult) -> None:
    s = mc.stats()
    assert isinstance(s, Summary)
    j = mc.J
    assert s.runs == 20
    assert s.J_mean == pytest.approx(float(np.mean(j)), rel=1e-12)
    assert s.J_std == pytest.approx(float(np.std(j, ddof=1)), rel=1e-12)
    half = 1.96 * s.J_std / math.sqrt(20)
    assert s.J_ci95[0] == pytest.approx(s.J_mean - half) and \
        s.J_ci95[1] == pytest.approx(s.J_mean + half)
    assert (s.kp, s.ki) == PAPER_GAINS
    for k in ("IAE", "ISE", "ITAE", "ISCO", "overshoot_pct", "rise_time"):
        assert s.means[k] == pytest.approx(float(np.nanmean(mc.per_run[k])))
    d = s.as_dict()
    for key in ("J_mean", "J_std", "J_ci95", "runs", "kp", "ki", "IAE_mean", "ITAE_mean",
                "ISCO_mean", "links", "p_drop", "horizon"):
        assert key in d, key
    assert d["J_mean"] == s.J_mean and d["links"]["sc"]["sent"] == 150.0
    one = simulate(horizon=2.0).stats()
    assert one.runs == 1 and one.J_std == 0.0 and all(math.isnan(x) for x in one.J_ci95)


def test_cost_parts_add_up(mc: SimulationResult) -> None:
    np.testing.assert_allclose(mc.per_run["J"], mc.per_run["ITAE"] + mc.per_run["ISCO"],
                               rtol=1e-12)  # w1 = w2 = 1


# ----------------------------------------------------------------------- link stats
def in_flight(tr: PacketTrace) -> np.ndarray:
    """Per run: packets accepted by packet_drop that never left random_delay."""
    return (tr.reached(0) & ~tr.reached(1)).sum(axis=1)


def test_link_stats_sanity(mc: SimulationResult) -> None:
    assert set(mc.links) == {"sc", "ca"}
    for name, st in mc.links.items():
        assert isinstance(st, LinkStats) and st.stages == ("packet_drop", "random_delay",
                                                           "ooo_removal")
        np.testing.assert_array_equal(st.sent, np.full(20, 150))  # 15 s / 0.1 s
        for f in ("dropped", "discarded", "received"):
            assert getattr(st, f).shape == (20,) and (getattr(st, f) >= 0).all()
        # every packet is dropped, received, discarded, or still in the delay queue at the end
        tr = mc.traces[name]
        flying = in_flight(tr)
        np.testing.assert_array_equal(st.dropped + st.received + st.discarded + st.in_flight,
                                      st.sent)
        assert (st.in_flight >= flying).all()  # also: left the queue after ooo's last step
        assert st.in_flight.max() <= 3  # only the last 0.2 s of packets can still be in flight
        late = tr.sent[tr.reached(0) & ~tr.reached(1)]
        assert (late >= 1500 - 20).all()
        rate = st.dropped.sum() / st.sent.sum()
        assert 0.07 < rate < 0.13  # p_drop = 0.1
        # uniform delays on [0, 0.2 s), floored to 0.01 s: bins 0..19
        assert st.delay_counts[:20].min() > 0 and st.delay_counts[20:].sum() == 0
        assert st.delay_counts.sum() == (st.sent - st.dropped - flying).sum()
        m = st.mean()
        assert m["sent"] == 150.0
        assert 0.085 < m["delay_mean_s"] < 0.105  # E[floor(U(0, 20))] * 0.01 = 0.095 s


def test_drop_rate_near_p_over_many_runs() -> None:
    res = simulate(horizon=5.0, runs=200, p_drop=0.3, seed=2)
    for st in res.links.values():
        rate = st.dropped.sum() / st.sent.sum()  # 10000 packets per link
        assert abs(rate - 0.3) < 0.02, rate


def test_no_drop_and_all_drop() -> None:
    none = simulate(horizon=3.0, p_drop=0.0, delay_law="constant", delay_max=0.0)
    for st in none.links.values():
        assert st.dropped[0] == 0 and st.discarded[0] == 0 and st.received[0] == st.sent[0] == 30
    allp = simulate(horizon=3.0, p_drop=1.0)
    for st in allp.links.values():
        assert st.dropped[0] == st.sent[0] == 30 and st.received[0] == 0
    assert (allp.signals["u_rx"] == 0.0).all() and (allp.signals["y"] == 0.0).all()


def chart_counter(runner: Runner, name: str, port: str) -> np.ndarray:
    blk = next(b for b in runner.blocks if b.name == name)
    return np.asarray(runner.sig[blk.out_ids[[p.name for p in blk.outputs].index(port)]])


@pytest.fixture(scope="module")
def counted() -> tuple[dict[str, LinkStats], Runner]:
    """40 realisations over 5 s, run tick by tick so the charts' counters can be read."""
    d = build(load_diagram_spec(PAPER), horizon=5.0)
    runner = Runner(d, list(range(100, 140)), keep=40)
    for _ in range(d.ticks):
        runner.step()
    raw = runner.finish()
    return {k: link_stats(k, [c], 25) for k, c in raw.counts.items()}, runner


def test_probe_agrees_with_the_ooo_chart_counters(
        counted: tuple[dict[str, LinkStats], Runner]) -> None:
    stats, runner = counted
    raw = runner.finish()
    last_step = (runner.ticks - 1) // 10 * 10  # the last ooo_removal step
    for link, st in stats.items():
        tr = raw.traces[link]
        np.testing.assert_array_equal(st.received,
                                      chart_counter(runner, f"{link}.ooo_removal", "passed"))
        np.testing.assert_array_equal(st.dropped,
                                      chart_counter(runner, f"{link}.packet_drop", "dropped"))
        # packets that reached ooo_removal at one of its steps and were not passed
        reached_ooo = tr.reached(1) & (tr.seen[1] <= last_step)
        discarded = (reached_ooo & ~tr.delivered()).sum(axis=1)
        np.testing.assert_array_equal(
            discarded, chart_counter(runner, f"{link}.ooo_removal", "discarded"))


def test_link_stats_discarded_equals_the_ooo_chart_counter(
        counted: tuple[dict[str, LinkStats], Runner]) -> None:
    stats, runner = counted
    for link, st in stats.items():
        np.testing.assert_array_equal(
            st.discarded, chart_counter(runner, f"{link}.ooo_removal", "discarded"))


# ---------------------------------------------------------------------- bad options
def test_bad_arguments() -> None:
    with pytest.raises(ParameterError, match="runs must be at least 1"):
        simulate(runs=0)
    with pytest.raises(ParameterError, match="engine must be"):
        simulate(engine="fast")
    with pytest.raises(ParameterError, match="no parameter 'nosuch'"):
        simulate(sets={"nosuch": 1}, horizon=1.0)


@pytest.mark.parametrize("kwargs,message", [
    ({"horizon": -1}, "horizon must be > 0 (seconds), got -1"),
    ({"horizon": 0.0}, "horizon must be > 0 (seconds), got 0.0"),
    ({"horizon": math.inf}, "horizon: expected a finite number, got inf"),
    ({"delay_max": -1}, "delay_max must be >= 0 (seconds), got -1"),
    ({"delay_max": math.nan}, "delay_max: expected a finite number, got nan"),
    ({"p_drop": 1.5}, "p_drop must be <= 1 (a probability), got 1.5"),
    ({"p_drop": -0.1}, "p_drop must be >= 0 (a probability), got -0.1"),
    ({"runs": -3}, "runs must be at least 1, got -3"),
    ({"runs": 2.5}, "runs: expected a whole number, got 2.5"),
    ({"runs": 10**7}, "runs: limit max_runs (1000000) exceeded: runs = 10000000"),
    ({"keep": -1}, "keep must be at least 0, got -1"),
    ({"chunk": 0}, "chunk must be at least 1, got 0"),
    ({"kp": math.nan}, "kp: expected a finite number, got nan"),
    ({"ki": "fast"}, "ki: expected a number, got 'fast'"),
    ({"base_step": -0.01}, "base_step must be > 0 (seconds), got -0.01"),
    ({"seed": 1.5}, "seed: expected a whole number, got 1.5"),
])
def test_api_arguments_are_checked_by_name(kwargs: dict, message: str) -> None:
    with pytest.raises(ParameterError) as info:
        simulate(**kwargs)
    assert str(info.value) == message  # not numpy's "negative dimensions"


def test_huge_horizon_and_keep_hit_named_limits_before_allocating() -> None:
    with pytest.raises(ParameterError, match=r"limit max_horizon_steps \(1000000\) exceeded"):
        simulate(horizon=1e9)
    # 10 kept runs x 6 logged signals x 900000 steps: over max_log_values, said at once
    with pytest.raises(ParameterError, match=r"keep: limit max_log_values \(20000000\) "
                                             r"exceeded: 10 kept run\(s\) x 6 logged"):
        simulate(horizon=9000.0, runs=10, keep=10)


def test_kept_runs_span_chunks() -> None:
    one = simulate(horizon=2.0, runs=5, seed=3, keep=5, chunk=5)
    parts = simulate(horizon=2.0, runs=5, seed=3, keep=5, chunk=2)
    assert parts.kept == 5 and parts.signals["y"].shape == (5, 200)
    for name in one.signals:
        np.testing.assert_array_equal(parts.signals[name], one.signals[name], err_msg=name)
    for link in one.traces:
        np.testing.assert_array_equal(parts.traces[link].seen, one.traces[link].seen)
    np.testing.assert_allclose(parts.envelopes["y"].mean, one.signals["y"].mean(axis=0),
                               rtol=0, atol=1e-14)


def test_unstable_loop_is_detected_as_diverged() -> None:
    res = simulate(kp=-5.0, horizon=10.0)
    assert res.J[0] > 1e12 and res.diverged.tolist() == [True]
    assert res.stats().diverged == 1 and res.stats().as_dict()["diverged_fraction"] == 1.0
    assert any("1 of 1 run(s) diverged" in w for w in res.warnings())
    ok = simulate(horizon=5.0, runs=2)
    assert not ok.diverged.any() and ok.warnings() == []
    assert ok.envelopes["y"].runs == 2
    # the definition: J above the bound (or not finite); a bound below every J flags all
    low = simulate(horizon=5.0, runs=2, divergence_bound=1.0)
    assert low.diverged.all() and low.envelopes["y"].runs == 0


def test_divergence_definition_on_arrays() -> None:
    from ncs_fsm.analysis.montecarlo import diverged_runs

    j = np.array([5.0, np.inf, np.nan, 2e6, 10.0, 10.0])
    y = np.zeros((6, 4))
    y[4, 2] = np.nan
    y[5, 1] = -3e6
    np.testing.assert_array_equal(diverged_runs(j, y), [False, True, True, True, True, True])
    np.testing.assert_array_equal(diverged_runs(None, y), [False] * 4 + [True, True])
    np.testing.assert_array_equal(diverged_runs(j, None), [False, True, True, True, False,
                                                           False])


def test_result_repr_is_short_and_summary_is_a_table(mc: SimulationResult) -> None:
    r = repr(mc)
    assert len(r) < 600 and "\n" not in r
    assert r.startswith("SimulationResult(diagram='paper_loop', runs=20, kept=20, "
                        "horizon=15.0, ticks=1500, t: (1500,), signals={r: (20, 1500)")
    assert "per_run={J: (20,)" in r and "links=['ca', 'sc'], diverged=0)" in r
    text = mc.summary()
    assert isinstance(text, str)
    lines = text.splitlines()
    assert lines[0] == ("paper_loop: 20 run(s) from seed 11, horizon 15 s (1500 steps of "
                        "0.01 s), batch engine, network on")
    assert "0 of 20 run(s) diverged" in text
    row = next(line for line in lines if line.startswith("J "))
    s = mc.stats()
    assert row.split()[:3] == ["J", f"{s.J_mean:.4f}", f"{s.J_std:.4f}"]
    link = next(line for line in lines if line.startswith("sc "))
    assert link.split()[1] == "150"  # a count, not 150.0
    assert str(s) == text


def test_overrides_in_force_are_recorded_per_link() -> None:
    res = simulate(horizon=1.0, sets={"sc.packet_drop.p": 0.3}, p_drop=0.05)
    assert res.overrides == {"sc.packet_drop.p": 0.3, "p_drop": 0.05}
    sc = dict(res.link_params["sc"])
    ca = dict(res.link_params["ca"])
    assert sc["packet_drop"]["p"] == 0.3 and ca["packet_drop"]["p"] == 0.05
    assert sc["random_delay"]["delay_max"] == 0.2
    d = res.stats().as_dict()
    assert d["link_params"]["sc"][0] == {"stage": "packet_drop", "p": 0.3, "ratio": 10}
    assert d["link_totals"]["sc"]["sent"] == 10 and isinstance(d["link_totals"]["sc"]["sent"],
                                                               int)


def test_sets_and_gains_reach_the_diagram() -> None:
    res = simulate(kp=0.2, ki=0.05, sets={"plant.dead_time": 0.5}, network=False, horizon=10.0)
    assert res.scenario["kp"] == 0.2 and res.scenario["ki"] == 0.05
    ref = solve_ivp_cost(0.2, 0.05, dead_time=0.5, horizon=10.0)
    assert abs(res.J[0] - ref.J) <= 1e-13 * ref.J


def test_online_link_counts_equal_the_per_packet_tables() -> None:
    """The probe counts every lane online (rings of recent sequence numbers); for kept lanes it
    also keeps per-packet tables. Both must give the same counts and delay histogram."""
    d = build(load_diagram_spec(PAPER), horizon=8.0)
    raw = run(d, list(range(300, 312)), keep=12)
    for link, c in raw.counts.items():
        t = raw.traces[link].counts(c.delay_counts.size - 1)
        for field in ("sent", "dropped", "discarded", "received", "in_flight", "delay_counts"):
            np.testing.assert_array_equal(getattr(c, field), getattr(t, field), err_msg=field)
        assert c.sent.sum() > 0 and c.discarded.sum() > 0 and c.dropped.sum() > 0
        np.testing.assert_array_equal(c.dropped + c.received + c.discarded + c.in_flight, c.sent)


def test_packets_lost_to_a_full_queue_are_reported() -> None:
    ok = simulate(runs=8, horizon=6.0)
    assert ok.warnings() == [] and set(ok.overflow) >= {"sc.random_delay", "ca.random_delay"}
    assert all(n == 0 for n in ok.overflow.values())
    # 4 s delay bound at 0.1 s packets: up to 41 in flight, on average 20 once the first packets
    # could be out (after 4 s): more than the queue of 16
    lossy = simulate(runs=8, horizon=6.0, delay_max=4.0)
    assert lossy.overflow["sc.random_delay"] > 0 and lossy.overflow["ca.random_delay"] > 0
    assert any("sc.random_delay" in w and "queue_size" in w for w in lossy.warnings())
    roomy = simulate(runs=8, horizon=6.0, delay_max=4.0,  # 48 slots hold the 41
                     sets={"sc.random_delay.queue_size": 48, "ca.random_delay.queue_size": 48})
    assert roomy.warnings() == []
