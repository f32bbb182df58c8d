"""PI controllers in parallel form ``C(s) = Kp + Ki/s`` (paper eq. 2), lane-vectorised.

Two variants share one tick-based interface (``k`` is the integer tick, ``e`` the controller
input held over the tick, shape ``(L,)``):

* ``output(k, e)``: controller output at ``t_k`` (after the new input ``e`` is applied).
* ``dense_output(k, e)``: output at ``t_k + fractions[j] h`` inside the coming step, ``(L, m)``.
* ``update(k, e)``: advance the internal state to tick ``k + 1``.

:class:`ContinuousPI` (the paper's controller, the default everywhere, used by the simulation
of the paper's loop): the continuous integrator integrated *exactly* for an input that is
constant within each base step (true in the loop, where the controller input is the
zero-order-held sensor sample): ``u_k = Kp e_k + I_k``, ``I_{k+1} = I_k + Ki e_k h`` and
``u(t_k + tau) = Kp e_k + I_k + Ki e_k tau`` (linear within the step).

:class:`DiscretePI` (ablation / digital-controller emulation, selected with
``make_pi(..., discrete=True)``): sampled every ``Ts = N h`` at ticks ``k = phase (mod N)``,
forward-Euler integral ``I_{n+1} = I_n + Ki Ts e_n``, output ``Kp e_n + I_n`` held constant
between samples (so its dense output is constant over each base step).

All operations are element-wise on per-lane arrays (lane ``i`` is bit-identical to an
``L = 1`` run with lane ``i``'s gains and inputs).
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ncs_fsm.blocks.lti import DEAD_TIME_REL_TOL, DEFAULT_FRACTIONS

FloatArray = NDArray[np.float64]

__all__ = ["ContinuousPI", "DiscretePI", "PIBlock", "make_pi"]


class PIBlock(Protocol):
    """Common interface of :class:`ContinuousPI` and :class:`DiscretePI`."""

    kp: FloatArray
    ki: FloatArray
    integral: FloatArray

    @property
    def lanes(self) -> int: ...

    def reset(self, integral0: ArrayLike = 0.0) -> None: ...

    def output(self, k: int, e: ArrayLike) -> FloatArray: ...

    def dense_output(self, k: int, e: ArrayLike) -> FloatArray: ...

    def update(self, k: int, e: ArrayLike) -> None: ...


def _gains(kp: ArrayLike, ki: ArrayLike) -> tuple[FloatArray, FloatArray]:
    kp_a = np.atleast_1d(np.asarray(kp, dtype=np.float64))
    ki_a = np.atleast_1d(np.asarray(ki, dtype=np.float64))
    if kp_a.ndim != 1 or ki_a.ndim != 1:
        raise ValueError("kp and ki must be scalars or 1-D per-lane arrays")
    kp_a, ki_a = np.broadcast_arrays(kp_a, ki_a)
    if not (np.all(np.isfinite(kp_a)) and np.all(np.isfinite(ki_a))):
        raise ValueError("PI gains must be finite")
    return np.array(kp_a), np.array(ki_a)


def _fractions(fractions: ArrayLike | None) -> FloatArray:
    frac = DEFAULT_FRACTIONS if fractions is None else np.asarray(fractions, dtype=np.float64)
    if frac.ndim != 1 or frac.size == 0 or np.any(frac < 0.0) or np.any(frac > 1.0):
        raise ValueError("fractions must be a non-empty 1-D array with values in [0, 1]")
    out = np.array(frac, dtype=np.float64)
    out.setflags(write=False)
    return out


class ContinuousPI:
    """Continuous parallel PI, exact for input constant over each base step ``h``.

    ``kp``, ``ki``: scalars or per-lane arrays of shape ``(L,)`` (broadcast together).
    ``fractions``: dense-output points in ``[0, 1]`` (default: the plant's default nodes).
    ``integral`` holds ``I_k`` (shape ``(L,)``).
    """

    def __init__(
        self,
        kp: ArrayLike,
        ki: ArrayLike,
        h: float = 0.01,
        fractions: ArrayLike | None = None,
    ) -> None:
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"base step h must be finite and > 0, got {h!r}")
        self.kp, self.ki = _gains(kp, ki)
        self.h = float(h)
        self.fractions = _fractions(fractions)
        self._taus = self.fractions * self.h
        self.integral = np.zeros(self.kp.shape[0])

    @property
    def lanes(self) -> int:
        return int(self.kp.shape[0])

    def reset(self, integral0: ArrayLike = 0.0) -> None:
        self.integral = np.zeros(self.lanes)
        self.integral[...] = np.asarray(integral0, dtype=np.float64)

    def output(self, k: int, e: ArrayLike) -> FloatArray:
        """``u_k = Kp e_k + I_k`` (``k`` unused)."""
        return self.kp * np.asarray(e, dtype=np.float64) + self.integral

    def dense_output(self, k: int, e: ArrayLike) -> FloatArray:
        """``u(t_k + tau_j) = (Kp e_k + I_k) + (Ki e_k) tau_j``, shape ``(L, m)``."""
        e_a = np.asarray(e, dtype=np.float64)
        u0 = self.kp * e_a + self.integral
        slope = self.ki * e_a
        out = slope[:, None] * self._taus
        out += u0[:, None]
        return out

    def update(self, k: int, e: ArrayLike) -> None:
        """``I_{k+1} = I_k + (Ki e_k) h``."""
        self.integral = self.integral + (self.ki * np.asarray(e, dtype=np.float64)) * self.h


class DiscretePI:
    """Sampled PI: period ``ts = N h``, forward-Euler integral, zero-order-held output.

    Samples at ticks ``k`` with ``k % N == phase``.  Before the first sample the held output is
    ``initial_output`` (0).  ``ts / h`` must be a whole number (rel. tol 1e-9).
    """

    def __init__(
        self,
        kp: ArrayLike,
        ki: ArrayLike,
        h: float = 0.01,
        ts: float = 0.1,
        phase: int = 0,
        fractions: ArrayLike | None = None,
        initial_output: float = 0.0,
    ) -> None:
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"base step h must be finite and > 0, got {h!r}")
        ratio = ts / h
        n = int(round(ratio))
        if n < 1 or abs(ratio - n) > DEAD_TIME_REL_TOL * max(1.0, ratio):
            raise ValueError(
                f"sample period ts={ts!r} s is not a positive whole number of base steps "
                f"h={h!r} s (ts/h = {ratio!r})"
            )
        self.kp, self.ki = _gains(kp, ki)
        self.h = float(h)
        self.ts = float(ts)
        self.period_ticks = n
        self.phase = int(phase) % n
        self.fractions = _fractions(fractions)
        self._initial_output = float(initial_output)
        self.integral = np.zeros(self.lanes)
        self.held = np.full(self.lanes, self._initial_output)

    @property
    def lanes(self) -> int:
        return int(self.kp.shape[0])

    def is_sample_tick(self, k: int) -> bool:
        return k % self.period_ticks == self.phase

    def reset(self, integral0: ArrayLike = 0.0) -> None:
        self.integral = np.zeros(self.lanes)
        self.integral[...] = np.asarray(integral0, dtype=np.float64)
        self.held = np.full(self.lanes, self._initial_output)

    def output(self, k: int, e: ArrayLike) -> FloatArray:
        """New sample ``Kp e + I`` on sample ticks, otherwise the held value."""
        if self.is_sample_tick(k):
            return self.kp * np.asarray(e, dtype=np.float64) + self.integral
        return self.held.copy()

    def dense_output(self, k: int, e: ArrayLike) -> FloatArray:
        """The (held) output repeated at every dense point, shape ``(L, m)``."""
        u = self.output(k, e)
        return np.repeat(u[:, None], self.fractions.size, axis=1)

    def update(self, k: int, e: ArrayLike) -> None:
        """On sample ticks: latch the output and integrate ``I += (Ki e) Ts``."""
        if self.is_sample_tick(k):
            e_a = np.asarray(e, dtype=np.float64)
            self.held = self.kp * e_a + self.integral
            self.integral = self.integral + (self.ki * e_a) * self.ts


def make_pi(
    kp: ArrayLike,
    ki: ArrayLike,
    h: float = 0.01,
    discrete: bool = False,
    ts: float = 0.1,
    fractions: ArrayLike | None = None,
) -> ContinuousPI | DiscretePI:
    """Continuous PI (default, the paper's) or, with ``discrete=True``, the sampled variant."""
    if discrete:
        return DiscretePI(kp, ki, h=h, ts=ts, fractions=fractions)
    return ContinuousPI(kp, ki, h=h, fractions=fractions)
