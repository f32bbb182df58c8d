"""Tests of ncs_fsm.analysis.metrics on responses with known metrics."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ncs_fsm.analysis.metrics import StepMetrics, step_metrics, step_metrics_lanes


def second_order(t, w=2.0, z=0.3):
    wd = w * math.sqrt(1 - z * z)
    return 1 - np.exp(-z * w * t) * (np.cos(wd * t) + z / math.sqrt(1 - z * z) * np.sin(wd * t))


def test_first_order_response():
    tau = 1.5
    t = np.linspace(0.0, 20.0, 20001)
    m = step_metrics(t, 1.0 - np.exp(-t / tau))
    assert isinstance(m, StepMetrics)
    assert m.overshoot_pct == 0.0
    assert m.rise_time == pytest.approx(tau * math.log(9.0), abs=1e-6)
    assert m.settling_time == pytest.approx(tau * math.log(50.0), abs=1e-6)
    m5 = step_metrics(t, 1.0 - np.exp(-t / tau), band=0.05)
    assert m5.settling_time == pytest.approx(tau * math.log(20.0), abs=1e-6)
    assert m.final_value == pytest.approx(1.0, abs=1e-5)
    assert m.steady_state_error == pytest.approx(0.0, abs=1e-5)
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.rise_time = 0.0  # type: ignore[misc]


def test_underdamped_second_order_overshoot_and_peak():
    w, z = 2.0, 0.3
    t = np.linspace(0.0, 30.0, 300001)
    m = step_metrics(t, second_order(t, w, z))
    wd = w * math.sqrt(1 - z * z)
    assert m.overshoot_pct == pytest.approx(100 * math.exp(-z * math.pi / math.sqrt(1 - z * z)),
                                            rel=1e-6)
    assert m.peak_time == pytest.approx(math.pi / wd, abs=1e-4)
    assert m.peak == pytest.approx(1 + m.overshoot_pct / 100, rel=1e-12)
    # settling: last time the envelope-bounded response leaves the 2 % band, checked directly
    dev = np.abs(second_order(t, w, z) - 1)
    last_out = t[np.flatnonzero(dev > 0.02)[-1]]
    assert last_out <= m.settling_time <= last_out + 1e-4
    assert 0 < m.rise_time < m.peak_time


def test_dead_time_scaling_step_time_and_negative_step():
    t = np.linspace(0.0, 15.0, 15001)
    y = np.where(t >= 1.0, 5.0 * (1 - np.exp(-(t - 1.0) / 1.5)), 0.0)
    m = step_metrics(t, y, r=5.0)
    assert m.rise_time == pytest.approx(1.5 * math.log(9.0), abs=1e-5)
    assert m.settling_time == pytest.approx(1.0 + 1.5 * math.log(50.0), abs=1e-5)
    shifted = step_metrics(t, y, r=5.0, step_time=1.0)
    assert shifted.settling_time == pytest.approx(1.5 * math.log(50.0), abs=1e-5)
    neg = step_metrics(t, 3.0 - y, r=-2.0)
    assert neg.rise_time == pytest.approx(m.rise_time, abs=1e-12)
    assert neg.settling_time == pytest.approx(m.settling_time, abs=1e-12)
    assert neg.overshoot_pct == 0.0


def test_never_rises_and_never_settles_give_nan():
    t = np.linspace(0.0, 10.0, 1001)
    flat = step_metrics(t, np.zeros_like(t), y0=0.0)
    assert math.isnan(flat.rise_time) and math.isnan(flat.settling_time)
    assert flat.overshoot_pct == 0.0
    slow = step_metrics(t, 0.5 * (1 - np.exp(-t)))  # reaches only 50 %
    assert math.isnan(slow.rise_time) and math.isnan(slow.settling_time)
    osc = step_metrics(t, 1.0 - np.cos(2 * t))  # undamped
    assert math.isnan(osc.settling_time)
    assert osc.overshoot_pct == pytest.approx(100.0, rel=1e-3)
    assert osc.rise_time == pytest.approx((math.acos(0.1) - math.acos(0.9)) / 2, abs=1e-4)


def test_inside_band_from_start_and_validation():
    t = np.linspace(0.0, 1.0, 11)
    m = step_metrics(t, np.full(11, 1.001), y0=0.0)
    assert m.settling_time == 0.0 and m.rise_time == 0.0
    with pytest.raises(ValueError, match="zero step"):
        step_metrics(t, np.ones(11), r=1.0)
    with pytest.raises(ValueError):
        step_metrics(t[::-1], np.linspace(0, 1, 11))
    with pytest.raises(ValueError):
        step_metrics(t, np.ones(5))


def test_lanes_helper_matches_single_calls():
    t = np.linspace(0.0, 20.0, 4001)
    ys = np.stack([second_order(t, 2.0, z) for z in (0.2, 0.5, 0.9)])
    ms = step_metrics_lanes(t, ys, y0=0.0)
    assert len(ms) == 3
    for i, m in enumerate(ms):
        assert m == step_metrics(t, ys[i], y0=0.0)
    assert ms[0].overshoot_pct > ms[1].overshoot_pct > ms[2].overshoot_pct
