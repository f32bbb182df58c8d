"""Plant, PI controller and cost as diagram blocks, over the numerics of lti/pi/cost."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..analysis.cost import CostAccumulator, CostResult, QuadratureGrid
from .base import Block, Port, RunContext
from .lti import DEFAULT_FRACTIONS, DiscretePlant, TransferFunction
from .pi import ContinuousPI, DiscretePI

FRACTIONS = DEFAULT_FRACTIONS
DENSE_POINTS = int(len(DEFAULT_FRACTIONS))


class PlantBlock(Block):
    """LTI plant with input dead time, exact ZOH at the base step; ``dense`` = y inside the step."""

    type_name = "plant"
    inputs = (Port("in", "value"),)
    outputs = (Port("out", "value"), Port("dense", "dense", DENSE_POINTS))

    def __init__(self, name: str, tf: TransferFunction, allow_rounding: bool = False):
        self.name, self.tf, self.allow_rounding = name, tf, allow_rounding

    def prepare(self, base_step: float) -> DiscretePlant:
        """Discretise (raises ValueError on a dead time that is not whole base steps)."""
        self.plant = DiscretePlant(self.tf, base_step, fractions=FRACTIONS,
                                   allow_rounding=self.allow_rounding)
        direct = self.plant.delay_steps == 0
        self.feedthrough = frozenset({"in"}) if direct else frozenset()
        return self.plant

    def start(self, ctx: RunContext, sig: list[Any]) -> None:
        self.state = self.plant.reset(ctx.lanes)
        sig[self.out_ids[0]] = np.zeros(ctx.lanes)
        sig[self.out_ids[1]] = np.zeros((ctx.lanes, DENSE_POINTS))

    def output(self, k: int, sig: list[Any]) -> None:
        u = sig[self.in_ids[0]] if self.plant.delay_steps == 0 else None
        sig[self.out_ids[0]][:] = self.plant.output(self.state, u)
        sig[self.out_ids[1]][...] = self.plant.dense_output(self.state, u)

    def update(self, k: int, sig: list[Any]) -> None:
        self.plant.step(self.state, sig[self.in_ids[0]])


class PIBlock(Block):
    """Parallel PI, Kp + Ki/s: continuous (exact for held input) or discrete at ``period``."""

    type_name = "pi"
    inputs = (Port("in", "value"),)
    outputs = (Port("out", "value"), Port("dense", "dense", DENSE_POINTS))
    feedthrough = frozenset({"in"})

    def __init__(self, name: str, kp: float | np.ndarray, ki: float | np.ndarray,
                 form: str = "continuous", period_s: float = 0.1):
        self.name, self.kp, self.ki, self.form, self.period_s = name, kp, ki, form, period_s

    def start(self, ctx: RunContext, sig: list[Any]) -> None:
        kp = np.broadcast_to(np.asarray(self.kp, dtype=np.float64), (ctx.lanes,))
        ki = np.broadcast_to(np.asarray(self.ki, dtype=np.float64), (ctx.lanes,))
        if self.form == "discrete":
            self.pi: ContinuousPI | DiscretePI = DiscretePI(kp, ki, ctx.base_step, self.period_s,
                                                            fractions=FRACTIONS)
        else:
            self.pi = ContinuousPI(kp, ki, ctx.base_step, fractions=FRACTIONS)
        sig[self.out_ids[0]] = np.zeros(ctx.lanes)
        sig[self.out_ids[1]] = np.zeros((ctx.lanes, DENSE_POINTS))

    def output(self, k: int, sig: list[Any]) -> None:
        e = sig[self.in_ids[0]]
        sig[self.out_ids[0]][:] = self.pi.output(k, e)
        sig[self.out_ids[1]][...] = self.pi.dense_output(k, e)

    def update(self, k: int, sig: list[Any]) -> None:
        self.pi.update(k, sig[self.in_ids[0]])


class CostBlock(Block):
    """J = ∫ (w1 t |r - y| + w2 u²) dt over the horizon, from the dense plant and PI outputs."""

    type_name = "cost"
    inputs = (Port("r", "value"), Port("y", "dense", DENSE_POINTS),
              Port("u", "dense", DENSE_POINTS))

    def __init__(self, name: str, w1: float = 1.0, w2: float = 1.0, horizon: float = 30.0):
        self.name, self.w1, self.w2, self.horizon = name, w1, w2, horizon

    def start(self, ctx: RunContext, sig: list[Any]) -> None:
        self.acc = CostAccumulator(ctx.lanes, ctx.base_step, QuadratureGrid.lobatto(DENSE_POINTS),
                                   self.w1, self.w2, self.horizon)

    def update(self, k: int, sig: list[Any]) -> None:
        r = sig[self.in_ids[0]]
        e = r[:, None] - sig[self.in_ids[1]]
        self.acc.add_step(k, e, sig[self.in_ids[2]])

    def result(self) -> CostResult:
        return self.acc.result()
