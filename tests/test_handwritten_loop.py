"""Independent cross-check of the whole framework: ``bench/handwritten.py`` (the paper loop written
by hand in numpy, no chart engine, no scheduler) against ``simulate()`` with both engines.

The hand-written loop draws the same counter-based random numbers as the YAML charts, so for the
same run seeds its J per realisation must equal the framework's: the drop decisions, delays and
out-of-order removal are re-derived from the chart semantics, the plant/PI stepping is written
again, and only the cost integrator and the plant's discretisation constants are shared. Observed
difference: 0 (bit-identical); the tolerance below is 1e-12 relative.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

from ncs_fsm.chart.lang import ir
from ncs_fsm.chart.loader import load_chart
from ncs_fsm.engine.random import derive_seeds
from ncs_fsm.simulate import simulate

ROOT = Path(__file__).resolve().parent.parent
RTOL = 1e-12
HORIZON = 10.0  # a third of the paper's horizon keeps the file fast; the check is per tick
SCENARIOS = {"paper": (0.1, 0.2), "harsh": (0.3, 0.35)}  # (p_drop, delay_max)


def _load_handwritten() -> ModuleType:
    name = "bench_handwritten"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, ROOT / "bench" / "handwritten.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


hw = _load_handwritten()


def _rand_sites(node: Any, out: list[tuple[str, int]], seen: set[int]) -> None:
    if id(node) in seen:
        return
    seen.add(id(node))
    if isinstance(node, ir.Rand):
        out.append((node.kind, node.site))
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        for f in dataclasses.fields(node):
            _rand_sites(getattr(node, f.name), out, seen)
    elif isinstance(node, list | tuple):
        for x in node:
            _rand_sites(x, out, seen)
    elif isinstance(node, dict):
        for x in node.values():
            _rand_sites(x, out, seen)


def test_rand_sites_are_the_ones_the_handwritten_loop_uses() -> None:
    """packet_drop's rand() and random_delay's uniform() are both site 0 of their charts."""
    found: dict[str, list[tuple[str, int]]] = {}
    for chart in ("packet_drop", "random_delay"):
        sites: list[tuple[str, int]] = []
        _rand_sites(load_chart(str(ROOT / "charts" / f"{chart}.yaml")), sites, set())
        found[chart] = sorted(sites, key=lambda s: s[1])
    assert found["packet_drop"] == [("rand", 0)]
    assert found["random_delay"] == [("uniform", 0), ("rand", 1)]


@pytest.fixture(scope="module", params=sorted(SCENARIOS))
def pair(request: pytest.FixtureRequest) -> tuple[str, Any, Any]:
    name = request.param
    p, dmax = SCENARIOS[name]
    seed, runs = 11 if name == "paper" else 29, 20
    fw = simulate(runs=runs, seed=seed, engine="batch", horizon=HORIZON, p_drop=p,
                  delay_max=dmax)
    mine = hw.run_handwritten(derive_seeds(seed, runs), horizon=HORIZON, p_drop=p,
                              delay_max=dmax)
    return name, fw, mine


def test_J_per_run_equals_batch_engine(pair: tuple[str, Any, Any]) -> None:
    _, fw, mine = pair
    assert mine.seeds == fw.seeds
    assert fw.J.shape == mine.J.shape == (20,)
    assert np.all(np.isfinite(fw.J))
    np.testing.assert_allclose(mine.J, fw.J, rtol=RTOL, atol=0.0)
    for k in ("IAE", "ISE", "ITAE", "ISCO"):
        np.testing.assert_allclose(getattr(mine, k), fw.per_run[k], rtol=RTOL, atol=0.0)


def test_link_counts_equal_framework_link_stats(pair: tuple[str, Any, Any]) -> None:
    _, fw, mine = pair
    for link in ("sc", "ca"):
        ls, sched = fw.links[link], mine.links[link]
        np.testing.assert_array_equal(sched.sent, ls.sent)
        np.testing.assert_array_equal(sched.dropped, ls.dropped)
        np.testing.assert_array_equal(sched.received, ls.received)


def test_scenarios_are_not_trivial(pair: tuple[str, Any, Any]) -> None:
    """The network really drops, delays and reorders, so the match above means something."""
    name, _, mine = pair
    for sched in mine.links.values():
        assert sched.dropped.min() > 0
        delivered = sched.accepted.sum(axis=1)
        assert np.all(sched.received < delivered)  # some packets overtaken and discarded
        assert sched.steps[sched.accepted].max() >= (20 if name == "paper" else 30) - 1


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_J_equals_interpreted_engine(name: str) -> None:
    p, dmax = SCENARIOS[name]
    fw = simulate(runs=2, seed=3, engine="interpreted", horizon=HORIZON, p_drop=p,
                  delay_max=dmax)
    mine = hw.run_handwritten(derive_seeds(3, 2), horizon=HORIZON, p_drop=p, delay_max=dmax)
    np.testing.assert_allclose(mine.J, fw.J, rtol=RTOL, atol=0.0)


def test_constant_delay_on_a_step_boundary_is_quantised_as_the_chart_does() -> None:
    """0.29 s / 0.01 s = 28.999999999999996: the chart counts 29 steps (floor(d / sample_time
    + 1e-9)); a loop that counted 28 would deliver every packet one tick early and differ."""
    fw = simulate(runs=4, seed=2, engine="batch", horizon=HORIZON, delay_law="constant",
                  delay_max=0.29)
    mine = hw.run_handwritten(derive_seeds(2, 4), horizon=HORIZON, delay_law="constant",
                              delay_max=0.29)
    assert np.all(mine.links["sc"].steps == 29)
    assert fw.links["sc"].mean()["delay_mean_s"] == pytest.approx(0.29)
    np.testing.assert_allclose(mine.J, fw.J, rtol=RTOL, atol=0.0)
    for link in ("sc", "ca"):
        np.testing.assert_array_equal(mine.links[link].received, fw.links[link].received)


def test_full_horizon_paper_J_equals_batch_engine() -> None:
    fw = simulate(runs=3, seed=5, engine="batch")
    mine = hw.run_handwritten(derive_seeds(5, 3))
    np.testing.assert_allclose(mine.J, fw.J, rtol=RTOL, atol=0.0)


def test_lanes_are_independent_and_take_their_own_gains() -> None:
    seeds = derive_seeds(8, 3)
    kp = np.array([0.1563, 0.3, 0.05])
    ki = np.array([0.0939, 0.05, 0.2])
    both = hw.run_handwritten(seeds, kp=kp, ki=ki, horizon=5.0)
    for i, s in enumerate(seeds):
        one = hw.run_handwritten([s], kp=kp[i], ki=ki[i], horizon=5.0)
        assert one.J[0] == both.J[i]
    assert len(set(both.J.tolist())) == 3


def test_rejects_what_it_does_not_model() -> None:
    with pytest.raises(ValueError, match="horizon"):
        hw.run_handwritten([1], horizon=0.015)
    with pytest.raises(ValueError, match="overflow"):
        hw.run_handwritten([1], delay_max=0.9)
    with pytest.raises(ValueError, match="delay_law"):
        hw.run_handwritten([1], delay_law="exponential")


def test_per_tick_loop_equals_the_framework(pair: tuple[str, Any, Any],
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    """``bench/handwritten_tick.py`` (the network stepped every tick, the per-tick reference
    the throughput bench quotes) computes the same J as the framework, bit for bit."""
    name, fw, _ = pair
    p, dmax = SCENARIOS[name]
    monkeypatch.syspath_prepend(str(ROOT / "bench"))  # it imports its sibling handwritten.py
    tick = importlib.import_module("handwritten_tick")
    J = tick.run_handwritten_tick(list(fw.seeds), horizon=HORIZON, p_drop=p, delay_max=dmax)
    np.testing.assert_array_equal(J, fw.J)
