"""Linear time-invariant plant: transfer function value object and exact ZOH discretisation.

The plant of the paper (eq. 1) is ``P(s) = 5 e^{-s} / (1.5 s + 1)``; it is the default
(:data:`PAPER_PLANT`).

:class:`DiscretePlant` discretises the rational part exactly for a piecewise-constant input
held over each base step ``h`` (zero-order hold, ``expm`` of the augmented matrix) and realises
the dead time as an integer delay line of ``n = dead_time / h`` base steps of the *input*.

Conventions (tick ``k`` is the interval ``[t_k, t_k + h)``, ``t_k = k h``):

* ``a_k`` is the value presented to the plant input at tick ``k`` (the held actuator value).
* ``u_k = a_{k-n}`` is the input actually applied during ``[t_k, t_k + h)`` (``a_j`` for
  ``j < 0`` is the initial input, 0 by default).
* ``y_k = C x_k + D u_k`` and ``x_{k+1} = Ad x_k + Bd u_k``.

Which methods need the *current* input ``a_k`` (argument ``u_now``):

* :meth:`DiscretePlant.step` always (it is pushed into the delay line).
* :meth:`DiscretePlant.output`, :meth:`DiscretePlant.dense_output` and
  :meth:`DiscretePlant.applied_input` only when the delay line is empty (``delay_steps == 0``);
  then ``u_k = a_k``.  ``output`` can still be evaluated without it if ``D == 0``.
  With ``delay_steps >= 1`` they depend on the state only and ``u_now`` is ignored.

Everything is lane-vectorised: a :class:`PlantState` carries ``L`` independent realisations.
All arithmetic is element-wise with a fixed operation order (no BLAS calls, no reductions across
lanes), so lane ``i`` of an ``L``-lane run is bit-identical to an ``L = 1`` run on its data.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace

import numpy as np
from numpy.polynomial import legendre as npleg
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm

FloatArray = NDArray[np.float64]

#: Relative tolerance when checking that ``dead_time / h`` is a whole number.
DEAD_TIME_REL_TOL = 1e-9

__all__ = [
    "DEAD_TIME_REL_TOL",
    "DEFAULT_FRACTIONS",
    "PAPER_PLANT",
    "DiscretePlant",
    "PlantState",
    "TransferFunction",
    "delay_steps",
    "lobatto_fractions",
]


def _coeffs(name: str, values: object) -> tuple[float, ...]:
    arr = np.atleast_1d(np.asarray(values, dtype=np.float64))
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D sequence of coefficients")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} coefficients must be finite, got {arr.tolist()}")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class TransferFunction:
    """Rational transfer function with input dead time: ``num(s)/den(s) * exp(-dead_time s)``.

    Coefficients are in descending powers of ``s`` (any sequence; stored as tuples of float).
    Leading zeros of ``num`` are stripped.  Validation: ``den[0] != 0``, proper
    (``deg num <= deg den``), finite coefficients, ``dead_time >= 0`` and finite.
    """

    num: tuple[float, ...]
    den: tuple[float, ...]
    dead_time: float = 0.0

    def __post_init__(self) -> None:
        num = _coeffs("num", self.num)
        den = _coeffs("den", self.den)
        if den[0] == 0.0:
            raise ValueError(f"leading denominator coefficient must be non-zero, got den={den}")
        first = 0
        while first < len(num) - 1 and num[first] == 0.0:
            first += 1
        num = num[first:]
        if len(num) > len(den):
            raise ValueError(
                f"transfer function is improper: deg num = {len(num) - 1} > "
                f"deg den = {len(den) - 1}"
            )
        dead = float(self.dead_time)
        if not math.isfinite(dead) or dead < 0.0:
            raise ValueError(f"dead_time must be finite and >= 0, got {self.dead_time!r}")
        object.__setattr__(self, "num", num)
        object.__setattr__(self, "den", den)
        object.__setattr__(self, "dead_time", dead)

    @property
    def order(self) -> int:
        """Degree of the denominator."""
        return len(self.den) - 1

    @property
    def strictly_proper(self) -> bool:
        """True if the direct feed-through ``D`` is zero."""
        return len(self.num) < len(self.den) or all(c == 0.0 for c in self.num)

    @property
    def dc_gain(self) -> float:
        """``num(0)/den(0)`` (``inf``/``nan`` if ``den(0) == 0``)."""
        if self.den[-1] == 0.0:
            return math.copysign(math.inf, self.num[-1]) if self.num[-1] != 0.0 else math.nan
        return self.num[-1] / self.den[-1]

    def with_dead_time(self, dead_time: float) -> TransferFunction:
        """Copy with another dead time."""
        return replace(self, dead_time=dead_time)


#: The paper's plant, eq. (1): ``5 e^{-s} / (1.5 s + 1)``.
PAPER_PLANT = TransferFunction(num=(5.0,), den=(1.5, 1.0), dead_time=1.0)


def lobatto_fractions(m: int = 5) -> FloatArray:
    """The ``m`` Gauss-Lobatto(-Legendre) nodes mapped to ``[0, 1]`` (both ends included).

    Symmetric (``f[j] + f[m-1-j] == 1`` up to rounding, exact ends, exact 0.5 for odd ``m``).
    """
    if m < 2:
        raise ValueError(f"need at least 2 Lobatto nodes, got m={m}")
    if m == 2:
        x = np.array([-1.0, 1.0])
    else:
        coef = np.zeros(m)
        coef[-1] = 1.0  # P_{m-1}
        interior = np.sort(np.real(npleg.legroots(npleg.legder(coef))))
        x = np.concatenate(([-1.0], interior, [1.0]))
    theta = 0.5 * (x + 1.0)
    theta = 0.5 * (theta + (1.0 - theta[::-1]))
    theta[0], theta[-1] = 0.0, 1.0
    if m % 2 == 1:
        theta[m // 2] = 0.5
    return np.ascontiguousarray(theta, dtype=np.float64)


#: Default dense-output points: 5 Gauss-Lobatto nodes on ``[0, 1]`` (fractions of ``h``).
DEFAULT_FRACTIONS: FloatArray = lobatto_fractions(5)
DEFAULT_FRACTIONS.setflags(write=False)


def delay_steps(dead_time: float, h: float, allow_rounding: bool = False) -> int:
    """Number of base steps ``dead_time / h``; ``ValueError`` unless whole (rel. tol 1e-9)."""
    if not (math.isfinite(h) and h > 0.0):
        raise ValueError(f"base step h must be finite and > 0, got {h!r}")
    ratio = dead_time / h
    n = int(round(ratio))
    if abs(ratio - n) > DEAD_TIME_REL_TOL * max(1.0, abs(ratio)) and not allow_rounding:
        raise ValueError(
            f"dead time {dead_time!r} s is not a whole number of base steps h={h!r} s "
            f"(dead_time/h = {ratio!r}); choose h dividing the dead time or pass "
            f"allow_rounding=True to use {n} steps = {n * h!r} s"
        )
    return n


_ZOH: dict[tuple[bytes, tuple[int, ...], bytes, float], tuple[FloatArray, FloatArray]] = {}
ZOH_KEPT = 64  # discretisations kept per process (every build of a sweep asks the same ones)


def _zoh(a: FloatArray, b: FloatArray, tau: float) -> tuple[FloatArray, FloatArray]:
    """``(Phi(tau), Gamma(tau))`` with ``Phi = e^{A tau}``, ``Gamma = int_0^tau e^{As} ds B``
    (a copy of the one computed before for the same matrices and step)."""
    n = a.shape[0]
    if tau == 0.0:
        return np.eye(n), np.zeros(n)
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    key = (a.tobytes(), a.shape, b.tobytes(), float(tau))
    got = _ZOH.get(key)
    if got is None:
        aug = np.zeros((n + 1, n + 1))
        aug[:n, :n] = a * tau
        aug[:n, n] = b * tau
        ex = expm(aug)
        got = (np.ascontiguousarray(ex[:n, :n]), np.ascontiguousarray(ex[:n, n]))
        if len(_ZOH) >= ZOH_KEPT:
            _ZOH.clear()
        _ZOH[key] = got
    return got[0].copy(), got[1].copy()


class PlantState:
    """Mutable lane-vectorised plant state.

    ``x``: continuous state at the current tick, shape ``(L, n)``.
    ``buffer``: delay line of past inputs, shape ``(delay_steps, L)``; ``buffer[head]`` holds
    the input applied during the current tick (ring buffer, ``head`` shared by all lanes).
    ``tick``: number of :meth:`DiscretePlant.step` calls since reset.
    """

    __slots__ = ("buffer", "head", "tick", "x")

    def __init__(self, x: FloatArray, buffer: FloatArray, head: int = 0, tick: int = 0) -> None:
        self.x = x
        self.buffer = buffer
        self.head = head
        self.tick = tick

    @property
    def lanes(self) -> int:
        return int(self.x.shape[0])

    def copy(self) -> PlantState:
        return PlantState(self.x.copy(), self.buffer.copy(), self.head, self.tick)


class BadCoefficients(UserWarning):
    """A numerator whose leading coefficients vanish next to the denominator's (as scipy's)."""


def tf2ss(num: ArrayLike, den: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``scipy.signal.tf2ss`` for one input and one output (``den[0] != 0``): the controllable
    canonical form, with the operations scipy performs in the same order, so the same bits
    (``tests/test_lti_tf2ss.py`` compares them). Local because importing ``scipy.signal`` takes
    more than a second, in every test-bed node and every command that builds a plant."""
    n_ = np.asarray(num, dtype=np.float64).reshape(-1)
    d_ = np.asarray(den, dtype=np.float64).reshape(-1)
    n_, d_ = n_ / d_[0], d_ / d_[0]
    lead = 0
    while lead < n_.size and abs(n_[lead]) <= 1e-14:  # scipy's normalize() trims these
        lead += 1
    if lead:  # and warns, in these words (diagram/build.py makes a warning a located error)
        warnings.warn(BadCoefficients("Badly conditioned filter coefficients (numerator): the "
                                      "results may be meaningless"), stacklevel=2)
        n_ = n_[min(lead, n_.size - 1):]
    k, m = d_.size, n_.size
    if m > k:
        raise ValueError("improper transfer function: num is longer than den")
    n_ = np.concatenate((np.zeros(k - m), n_))
    d = np.array([[n_[0]]])
    if k == 1:
        return np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), d
    a = np.r_[-np.array([d_[1:]]), np.eye(k - 2, k - 1)]
    b = np.eye(k - 1, 1)
    c = n_[None, 1:] - np.outer(n_[:1], d_[1:])
    return a, b, c, d


class DiscretePlant:
    """Exact ZOH discretisation of a :class:`TransferFunction` at base step ``h``.

    Parameters
    ----------
    tf: plant (default :data:`PAPER_PLANT`).
    h: base step in seconds.
    fractions: points ``tau_j = fractions[j] * h`` of :meth:`dense_output` (values in
        ``[0, 1]``); default :data:`DEFAULT_FRACTIONS` (5 Lobatto nodes incl. both ends).
    allow_rounding: round ``dead_time / h`` to the nearest integer instead of raising.
    initial_input: value of the pre-history ``a_j, j < 0`` filling the delay line.
    """

    def __init__(
        self,
        tf: TransferFunction = PAPER_PLANT,
        h: float = 0.01,
        fractions: ArrayLike | None = None,
        allow_rounding: bool = False,
        initial_input: float = 0.0,
    ) -> None:
        self.tf = tf
        self.h = float(h)
        self.delay_steps = delay_steps(tf.dead_time, self.h, allow_rounding)
        self.initial_input = float(initial_input)
        a, b, c, d = tf2ss(np.asarray(tf.num), np.asarray(tf.den))
        self.a: FloatArray = np.asarray(a, dtype=np.float64).reshape(-1, a.shape[-1])
        n = self.a.shape[0]
        self.b: FloatArray = np.asarray(b, dtype=np.float64).reshape(n)
        self.c: FloatArray = np.asarray(c, dtype=np.float64).reshape(n)
        self.d = float(np.asarray(d, dtype=np.float64).reshape(-1)[0])
        self.n_states = n

        ad, bd = _zoh(self.a, self.b, self.h)
        self.ad, self.bd = ad, bd
        # column j of Ad as row j: x_{k+1} = (sum_j x[:, j] * ad_cols[j]) + u * bd
        self._ad_cols = np.ascontiguousarray(ad.T)

        frac = DEFAULT_FRACTIONS if fractions is None else np.asarray(fractions, dtype=float)
        if frac.ndim != 1 or frac.size == 0 or np.any(frac < 0.0) or np.any(frac > 1.0):
            raise ValueError("fractions must be a non-empty 1-D array with values in [0, 1]")
        self.fractions: FloatArray = np.array(frac, dtype=np.float64)
        self.fractions.setflags(write=False)
        m = frac.size
        # y(t_k + tau_j) = sum_i x_i * cphi[i, j] + u * cgam[j]
        cphi = np.empty((n, m))
        cgam = np.empty(m)
        for j, f in enumerate(self.fractions):
            tau = float(f) * self.h
            if f == 1.0:
                phi, gam = ad, bd
            else:
                phi, gam = _zoh(self.a, self.b, tau)
            cphi[:, j] = self.c @ phi
            cgam[j] = float(self.c @ gam) + self.d
        self._cphi = cphi
        self._cgam = cgam
        # n == 1 fast paths (same arithmetic as the general loops)
        self._cphi0 = cphi[0:1] if n == 1 else cphi
        self._ad11 = ad.reshape(n, n)[:1, :1].copy()

    # ------------------------------------------------------------------ properties
    @property
    def effective_dead_time(self) -> float:
        """Dead time actually realised: ``delay_steps * h``."""
        return self.delay_steps * self.h

    @property
    def n_dense(self) -> int:
        return int(self.fractions.size)

    # ------------------------------------------------------------------ state
    def reset(
        self,
        lanes: int = 1,
        x0: ArrayLike | None = None,
        initial_input: ArrayLike | None = None,
    ) -> PlantState:
        """Fresh state for ``lanes`` lanes: ``x = x0`` (default 0; coordinates of
        ``scipy.signal.tf2ss``, shape ``(n,)`` or ``(L, n)``), delay line filled with the
        initial input (scalar or per-lane)."""
        if lanes < 1:
            raise ValueError(f"lanes must be >= 1, got {lanes}")
        n = self.n_states
        x = np.zeros((lanes, n))
        if x0 is not None:
            x[...] = np.asarray(x0, dtype=np.float64)
        u0 = self.initial_input if initial_input is None else initial_input
        buf = np.empty((self.delay_steps, lanes))
        buf[...] = np.asarray(u0, dtype=np.float64)
        return PlantState(x, buf, 0, 0)

    # ------------------------------------------------------------------ evaluation
    def _lane_vector(self, state: PlantState, u_now: ArrayLike) -> FloatArray:
        u = np.asarray(u_now, dtype=np.float64)
        if u.shape != (state.x.shape[0],):
            u = np.broadcast_to(u, (state.x.shape[0],))
        return u

    def applied_input(self, state: PlantState, u_now: ArrayLike | None = None) -> FloatArray:
        """Input ``u_k`` applied during the current tick (copy), shape ``(L,)``."""
        if self.delay_steps:
            return state.buffer[state.head].copy()
        if u_now is None:
            raise ValueError("plant without dead time: the current input u_now is required")
        return np.array(self._lane_vector(state, u_now))

    def _applied_view(self, state: PlantState, u_now: ArrayLike | None) -> FloatArray:
        if self.delay_steps:
            return state.buffer[state.head]
        if u_now is None:
            raise ValueError("plant without dead time: the current input u_now is required")
        return self._lane_vector(state, u_now)

    def output(self, state: PlantState, u_now: ArrayLike | None = None) -> FloatArray:
        """``y_k = C x_k + D u_k``, shape ``(L,)``.

        ``u_now`` is needed only if ``delay_steps == 0`` and ``D != 0``.
        """
        x = state.x
        y = x[:, 0] * self.c[0]
        for i in range(1, self.n_states):
            y = y + x[:, i] * self.c[i]
        if self.d != 0.0:
            y = y + self._applied_view(state, u_now) * self.d
        return y

    def dense_output(self, state: PlantState, u_now: ArrayLike | None = None) -> FloatArray:
        """``y(t_k + fractions[j] h)`` for the coming step, shape ``(L, m)``; exact for the
        input held over the step.  ``u_now`` is needed only if ``delay_steps == 0``."""
        u = state.buffer[state.head] if self.delay_steps else self._applied_view(state, u_now)
        x = state.x
        if self.n_states == 1:
            y = x * self._cphi0
        else:
            cphi = self._cphi
            y = x[:, 0, None] * cphi[0]
            for i in range(1, self.n_states):
                y += x[:, i, None] * cphi[i]
        y += u[:, None] * self._cgam
        return y

    def step(self, state: PlantState, u_now: ArrayLike) -> None:
        """Advance one base step in place: ``x <- Ad x + Bd u_k``; push ``u_now`` (= ``a_k``)
        into the delay line."""
        u_new = np.asarray(u_now, dtype=np.float64)
        x = state.x
        if u_new.shape != (x.shape[0],):
            u_new = np.broadcast_to(u_new, (x.shape[0],))
        nd = self.delay_steps
        if nd:
            head = state.head
            buf = state.buffer
            u = buf[head]
        else:
            u = u_new
        if self.n_states == 1:
            xn = x * self._ad11
        else:
            cols = self._ad_cols
            xn = x[:, 0, None] * cols[0]
            for j in range(1, self.n_states):
                xn += x[:, j, None] * cols[j]
        xn += u[:, None] * self.bd
        state.x = xn
        if nd:
            buf[head] = u_new
            head += 1
            state.head = 0 if head == nd else head
        state.tick += 1
