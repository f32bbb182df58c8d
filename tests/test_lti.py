"""Tests of ncs_fsm.blocks.lti: transfer function validation and exact ZOH discretisation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ncs_fsm.blocks.lti import (
    DEFAULT_FRACTIONS,
    PAPER_PLANT,
    DiscretePlant,
    TransferFunction,
    delay_steps,
    lobatto_fractions,
)


def paper_step(t: np.ndarray) -> np.ndarray:
    """Analytic unit-step response of 5 e^{-s}/(1.5 s + 1)."""
    return np.where(t >= 1.0, 5.0 * (1.0 - np.exp(-(t - 1.0) / 1.5)), 0.0)


def run_constant_input(plant: DiscretePlant, steps: int, u: float = 1.0, lanes: int = 1):
    """Tick outputs (steps+1,) and dense outputs (steps, m) of lane 0 for a constant input."""
    st = plant.reset(lanes)
    ys = np.empty(steps + 1)
    dense = np.empty((steps, plant.n_dense))
    a = np.full(lanes, u)
    for k in range(steps):
        ys[k] = plant.output(st, a)[0]
        dense[k] = plant.dense_output(st, a)[0]
        plant.step(st, a)
    ys[steps] = plant.output(st, a)[0]
    return ys, dense


# ---------------------------------------------------------------- TransferFunction
def test_transfer_function_normalises_and_validates():
    tf = TransferFunction([0.0, 0.0, 5.0], [1.5, 1.0], 1)  # type: ignore[arg-type]
    assert tf.num == (5.0,) and tf.den == (1.5, 1.0) and tf.dead_time == 1.0
    assert isinstance(tf.num, tuple) and isinstance(tf.dead_time, float)
    assert tf == PAPER_PLANT
    assert tf.order == 1 and tf.strictly_proper and tf.dc_gain == 5.0
    assert not TransferFunction((1.0, 2.0), (1.0, 3.0)).strictly_proper
    assert tf.with_dead_time(0.5).dead_time == 0.5
    with pytest.raises(dataclasses.FrozenInstanceError):
        tf.dead_time = 2.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("num", "den", "dead", "match"),
    [
        ((1.0, 0.0, 0.0), (1.0, 1.0), 0.0, "improper"),
        ((1.0,), (0.0, 1.0), 0.0, "leading denominator"),
        ((1.0,), (1.0, 1.0), -0.1, "dead_time"),
        ((1.0,), (1.0, 1.0), math.inf, "dead_time"),
        ((math.nan,), (1.0, 1.0), 0.0, "finite"),
        ((), (1.0, 1.0), 0.0, "non-empty"),
    ],
)
def test_transfer_function_rejects(num, den, dead, match):
    with pytest.raises(ValueError, match=match):
        TransferFunction(num, den, dead)


# ---------------------------------------------------------------- nodes and dead time
def test_lobatto_fractions():
    f = lobatto_fractions(5)
    q = math.sqrt(3.0 / 7.0)
    np.testing.assert_allclose(f, [0.0, (1 - q) / 2, 0.5, (1 + q) / 2, 1.0], rtol=0, atol=1e-15)
    assert f[0] == 0.0 and f[-1] == 1.0 and f[2] == 0.5
    np.testing.assert_array_equal(DEFAULT_FRACTIONS, f)
    np.testing.assert_array_equal(lobatto_fractions(2), [0.0, 1.0])
    g = lobatto_fractions(8)
    np.testing.assert_allclose(g + g[::-1], 1.0, atol=1e-15)
    assert np.all(np.diff(g) > 0)
    with pytest.raises(ValueError):
        lobatto_fractions(1)


def test_dead_time_steps_and_rounding_error_message():
    assert delay_steps(1.0, 0.01) == 100
    assert delay_steps(1.0, 0.005) == 200
    assert delay_steps(1.0, 0.001) == 1000
    assert DiscretePlant(h=0.01).delay_steps == 100
    with pytest.raises(ValueError, match=r"dead time 1\.0 s .*h=0\.003 s") as info:
        DiscretePlant(h=0.003)
    assert "allow_rounding" in str(info.value)
    plant = DiscretePlant(h=0.003, allow_rounding=True)
    assert plant.delay_steps == 333
    assert plant.effective_dead_time == pytest.approx(0.999)
    with pytest.raises(ValueError, match="base step"):
        DiscretePlant(h=0.0)


# ---------------------------------------------------------------- step responses
@pytest.mark.parametrize("h", [0.01, 0.005, 0.001])
def test_paper_plant_step_response_matches_analytic(h):
    plant = DiscretePlant(PAPER_PLANT, h)
    steps = int(round(6.0 / h))
    ys, dense = run_constant_input(plant, steps)
    t = np.arange(steps + 1) * h
    np.testing.assert_allclose(ys, paper_step(t), rtol=0, atol=1e-12)
    td = (np.arange(steps)[:, None] + plant.fractions[None, :]) * h
    np.testing.assert_allclose(dense, paper_step(td), rtol=0, atol=1e-12)
    # before the dead time has elapsed the output is exactly zero
    assert np.all(ys[: plant.delay_steps + 1] == 0.0)
    assert ys[plant.delay_steps + 1] > 0.0


def test_second_order_plant_with_dead_time_matches_analytic():
    w, z, dead = 2.0, 0.3, 0.25
    tf = TransferFunction((w * w,), (1.0, 2 * z * w, w * w), dead)
    h = 0.01
    plant = DiscretePlant(tf, h, fractions=[0.0, 0.3, 1.0])
    steps = 600
    ys, dense = run_constant_input(plant, steps)
    wd = w * math.sqrt(1 - z * z)

    def exact(t):
        s = np.clip(t - dead, 0.0, None)
        y = 1 - np.exp(-z * w * s) * (np.cos(wd * s) + z / math.sqrt(1 - z * z) * np.sin(wd * s))
        return np.where(t >= dead, y, 0.0)

    np.testing.assert_allclose(ys, exact(np.arange(steps + 1) * h), rtol=0, atol=1e-12)
    td = (np.arange(steps)[:, None] + np.array([0.0, 0.3, 1.0])) * h
    np.testing.assert_allclose(dense, exact(td), rtol=0, atol=1e-12)


def test_biproper_plant_uses_delayed_feedthrough():
    # (s + 2)/(s + 3) = 1 - 1/(s + 3); delayed unit step response 2/3 + e^{-3 s}/3
    tf = TransferFunction((1.0, 2.0), (1.0, 3.0), 0.05)
    h = 0.01
    plant = DiscretePlant(tf, h)
    assert plant.d == 1.0
    ys, dense = run_constant_input(plant, 200)
    t = np.arange(201) * h
    s = t - 0.05
    exact = np.where(s >= 0, 2 / 3 + np.exp(-3 * np.clip(s, 0, None)) / 3, 0.0)
    np.testing.assert_allclose(ys, exact, rtol=0, atol=1e-13)
    assert ys[4] == 0.0 and ys[5] == pytest.approx(1.0)


def test_zero_dead_time_needs_current_input():
    tf = PAPER_PLANT.with_dead_time(0.0)
    plant = DiscretePlant(tf, 0.01)
    assert plant.delay_steps == 0
    st = plant.reset(2)
    # strictly proper: output does not need the current input, dense output does
    np.testing.assert_array_equal(plant.output(st), [0.0, 0.0])
    with pytest.raises(ValueError, match="u_now"):
        plant.dense_output(st)
    with pytest.raises(ValueError, match="u_now"):
        plant.applied_input(st)
    ys, dense = run_constant_input(plant, 300)
    t = np.arange(301) * 0.01
    np.testing.assert_allclose(ys, 5 * (1 - np.exp(-t / 1.5)), rtol=0, atol=1e-12)
    td = (np.arange(300)[:, None] + plant.fractions) * 0.01
    np.testing.assert_allclose(dense, 5 * (1 - np.exp(-td / 1.5)), rtol=0, atol=1e-12)
    biproper = DiscretePlant(TransferFunction((1.0, 2.0), (1.0, 3.0)), 0.01)
    st2 = biproper.reset(1)
    with pytest.raises(ValueError, match="u_now"):
        biproper.output(st2)
    assert biproper.output(st2, [2.0])[0] == 2.0


def test_delay_line_applies_input_exactly_n_steps_later():
    rng = np.random.default_rng(7)
    plant = DiscretePlant(PAPER_PLANT.with_dead_time(0.05), 0.01, initial_input=-3.0)
    n = plant.delay_steps
    assert n == 5
    lanes = 3
    st = plant.reset(lanes)
    inputs = rng.normal(size=(40, lanes))
    for k in range(40):
        expected = inputs[k - n] if k >= n else np.full(lanes, -3.0)
        np.testing.assert_array_equal(plant.applied_input(st), expected)
        plant.step(st, inputs[k])
    assert st.tick == 40


def test_dense_end_point_matches_next_tick():
    plant = DiscretePlant(h=0.01)
    st = plant.reset(1, x0=[0.7])
    for _ in range(150):
        plant.step(st, [1.0])
    d = plant.dense_output(st)
    plant.step(st, [2.0])
    assert d[0, -1] == pytest.approx(plant.output(st)[0], rel=1e-14)
    assert plant.fractions[-1] == 1.0


def test_lanes_are_bit_identical_to_single_lane_runs():
    rng = np.random.default_rng(3)
    tf = TransferFunction((1.0, 0.5), (1.0, 1.2, 0.8), 0.03)
    plant = DiscretePlant(tf, 0.01)
    lanes = 5
    inputs = rng.normal(size=(120, lanes))
    x0 = rng.normal(size=(lanes, 2))

    def run(cols):
        st = plant.reset(len(cols), x0=x0[cols])
        out, dense = [], []
        for k in range(120):
            out.append(plant.output(st))
            dense.append(plant.dense_output(st))
            plant.step(st, inputs[k, cols])
        return np.array(out), np.array(dense), st.x

    y_all, d_all, x_all = run(list(range(lanes)))
    for i in range(lanes):
        y_i, d_i, x_i = run([i])
        np.testing.assert_array_equal(y_all[:, i], y_i[:, 0])
        np.testing.assert_array_equal(d_all[:, i], d_i[:, 0])
        np.testing.assert_array_equal(x_all[i], x_i[0])


def test_state_copy_is_independent():
    plant = DiscretePlant()
    st = plant.reset(2)
    plant.step(st, [1.0, 2.0])
    snap = st.copy()
    for _ in range(200):
        plant.step(st, [1.0, 2.0])
    assert snap.tick == 1 and st.tick == 201
    assert np.all(snap.x == 0.0) and np.all(st.x > 0.0)
    assert snap.lanes == 2
