"""What tests/test_execution.py and tests/test_execution_dask.py share: a cheap simulation and
tuning, and the bit-for-bit comparison of two simulation results."""

from __future__ import annotations

import numpy as np

from ncs_fsm.simulate import SimulationResult, load
from ncs_fsm.tune.objective import scenario_from

# 2 s of the paper loop on the batch engine: cheap, past the 1 s dead time; 3 kept runs
SIM = dict(runs=21, seed=4, horizon=2.0, engine="batch", keep=3)
SCENARIO = scenario_from(load(), {}, engine="batch", horizon=2.0)
TUNE = dict(optimizer="ga", pop_size=4, generations=2, runs=2, validation_runs=5, seed=5)
BOUNDS = ((0.0, 0.5), (0.0, 0.3))


def same_simulation(a: SimulationResult, b: SimulationResult) -> None:
    """Every array of two results equal, bit for bit (the envelopes too)."""
    assert a.seeds == b.seeds
    for k in a.per_run:
        np.testing.assert_array_equal(a.per_run[k], b.per_run[k], err_msg=k)
    np.testing.assert_array_equal(a.diverged, b.diverged)
    for k in a.signals:
        np.testing.assert_array_equal(a.signals[k], b.signals[k], err_msg=k)
    for name, env in a.envelopes.items():
        for f in ("mean", "std", "lo", "hi"):
            np.testing.assert_array_equal(getattr(env, f), getattr(b.envelopes[name], f),
                                          err_msg=f"{name}.{f}")
        assert env.runs == b.envelopes[name].runs
    for link, st in a.links.items():
        for f in ("sent", "dropped", "discarded", "received", "in_flight", "delay_counts"):
            np.testing.assert_array_equal(getattr(st, f), getattr(b.links[link], f))
    for link, tr in a.traces.items():
        np.testing.assert_array_equal(tr.seen, b.traces[link].seen)
    assert a.overflow == b.overflow
    assert a.stats().as_dict() | {"seconds": 0} == b.stats().as_dict() | {"seconds": 0}
