"""Reference computations of the network-free sampled loop (test helper, not a test file).

Loop: sensor samples ``y`` every ``ts``; controller input ``e_c = r - y(n ts)`` held;
continuous PI ``u(t) = Kp e_c + I(t)``, ``I' = Ki e_c``; the actuator samples
``u(n ts) = Kp e_c,n + I(n ts)`` (after the new ``e_c`` is applied) and holds it; the plant
input is the actuator value delayed by the dead time; ``y(0) = 0``, unit step ``r`` at ``t=0``.
Cost integrands: ``e = r - y`` (continuous plant output) and ``u`` (continuous PI output).

* :func:`solve_ivp_cost` is independent of ``ncs_fsm``: the FOPTD ODE
  ``T y' = -y + K u_p`` and the cost integrands are integrated as extra states with
  ``scipy.integrate.solve_ivp`` (DOP853, tight tolerances) over each sample interval, split at
  the zero crossings of ``e`` by terminal events (with a fixed sign of ``e`` per segment the
  right-hand side is smooth).
* :func:`run_block_loop` drives ``ncs_fsm``'s :class:`DiscretePlant`, :class:`ContinuousPI`
  and :class:`CostAccumulator` at base step ``h`` in plain numpy (no scheduler).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from ncs_fsm.analysis.cost import CostAccumulator, CostResult, QuadratureGrid
from ncs_fsm.blocks.lti import PAPER_PLANT, DiscretePlant, TransferFunction
from ncs_fsm.blocks.pi import ContinuousPI

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ReferenceCost:
    """Cost integrals of one solve_ivp reference run."""

    J: float
    IAE: float
    ISE: float
    ITAE: float
    ISCO: float
    crossings: int


def _whole(x: float, name: str) -> int:
    n = int(round(x))
    if abs(x - n) > 1e-9 * max(1.0, abs(x)):
        raise ValueError(f"{name} must be a whole number, got {x!r}")
    return n


def solve_ivp_cost(
    kp: float,
    ki: float,
    gain: float = 5.0,
    tau: float = 1.5,
    dead_time: float = 1.0,
    ts: float = 0.1,
    horizon: float = 30.0,
    r: float = 1.0,
    w1: float = 1.0,
    w2: float = 1.0,
    rtol: float = 1e-12,
    atol: float = 1e-14,
) -> ReferenceCost:
    """Cost of the sampled FOPTD/PI loop by solve_ivp (dead time and horizon multiples of ts)."""
    n_dead = _whole(dead_time / ts, "dead_time/ts")
    n_int = _whole(horizon / ts, "horizon/ts")
    # state: y, I, IAE, ISE, ITAE, ISCO
    z = np.zeros(6)
    actuator: list[float] = []
    crossings = 0
    for n in range(n_int):
        t_a, t_b = n * ts, (n + 1) * ts
        e_c = r - z[0]
        actuator.append(kp * e_c + z[1])
        u_p = actuator[n - n_dead] if n >= n_dead else 0.0

        def rhs(t: float, s: FloatArray, sgn: float, e_c: float = e_c, u_p: float = u_p):
            e = r - s[0]
            u = kp * e_c + s[1]
            return [
                (gain * u_p - s[0]) / tau,
                ki * e_c,
                sgn * e,
                e * e,
                t * sgn * e,
                u * u,
            ]

        e0 = r - z[0]
        if e0 != 0.0:
            sgn = 1.0 if e0 > 0.0 else -1.0
        else:  # e' = -y'
            de = -(gain * u_p - z[0]) / tau
            sgn = 1.0 if de >= 0.0 else -1.0
        t0 = t_a
        while True:

            def crossing(t: float, s: FloatArray, sgn: float) -> float:
                return r - s[0]

            crossing.terminal = True  # type: ignore[attr-defined]
            crossing.direction = -sgn  # type: ignore[attr-defined]
            sol = solve_ivp(
                rhs,
                (t0, t_b),
                z,
                method="DOP853",
                rtol=rtol,
                atol=atol,
                events=crossing,
                args=(sgn,),
            )
            if not sol.success:
                raise RuntimeError(sol.message)
            if sol.status == 1 and sol.t_events[0].size and sol.t_events[0][0] < t_b:
                t0 = float(sol.t_events[0][0])
                z = np.array(sol.y_events[0][0], dtype=float)
                sgn = -sgn
                crossings += 1
                continue
            z = np.array(sol.y[:, -1], dtype=float)
            break
    iae, ise, itae, isco = (float(v) for v in z[2:])
    return ReferenceCost(
        J=w1 * itae + w2 * isco, IAE=iae, ISE=ise, ITAE=itae, ISCO=isco, crossings=crossings
    )


@dataclass(frozen=True, eq=False)
class BlockLoopResult:
    """Result of :func:`run_block_loop`: cost per lane and tick traces."""

    cost: CostResult
    t: FloatArray  # (K + 1,) tick times k h
    y: FloatArray  # (L, K + 1) plant output at ticks
    u: FloatArray  # (L, K + 1) controller output at ticks
    crossing_steps: int


def run_block_loop(
    kp: ArrayLike,
    ki: ArrayLike,
    h: float = 0.01,
    ts: float = 0.1,
    horizon: float = 30.0,
    tf: TransferFunction = PAPER_PLANT,
    r: float = 1.0,
    w1: float = 1.0,
    w2: float = 1.0,
    m: int = 5,
    plant: DiscretePlant | None = None,
) -> BlockLoopResult:
    """The same loop with ncs_fsm blocks at base step ``h`` (``L`` lanes from ``kp``/``ki``)."""
    grid = QuadratureGrid.lobatto(m)
    frac = np.asarray(grid.theta)
    if plant is None:
        plant = DiscretePlant(tf, h, fractions=frac)
    pi = ContinuousPI(kp, ki, h, fractions=frac)
    lanes = pi.lanes
    state = plant.reset(lanes)
    cost = CostAccumulator(lanes, h, grid, w1=w1, w2=w2, horizon=horizon)
    n_s = _whole(ts / h, "ts/h")
    n_k = _whole(horizon / h, "horizon/h")
    ys = np.empty((lanes, n_k + 1))
    us = np.empty((lanes, n_k + 1))
    e_c = np.zeros(lanes)
    act = np.zeros(lanes)
    for k in range(n_k):
        y = plant.output(state)
        ys[:, k] = y
        if k % n_s == 0:
            e_c = r - y
        u = pi.output(k, e_c)
        us[:, k] = u
        if k % n_s == 0:
            act = u
        e_dense = r - plant.dense_output(state, act)
        cost.add_step(k, e_dense, pi.dense_output(k, e_c))
        pi.update(k, e_c)
        plant.step(state, act)
    ys[:, n_k] = plant.output(state, act)
    us[:, n_k] = pi.output(n_k, e_c)
    return BlockLoopResult(
        cost=cost.result(),
        t=np.arange(n_k + 1, dtype=np.float64) * float(h),
        y=ys,
        u=us,
        crossing_steps=cost.crossing_steps,
    )
