"""Time-domain step-response metrics: overshoot, 10-90 % rise time, settling time.

The response is normalised with the step's start and target values,
``z(t) = (y(t) - y0) / (r - y0)`` (so this works for negative steps too), and linear
interpolation between samples is used for the threshold crossing times.

* ``overshoot_pct = 100 * max(0, max z - 1)`` (0 if the response never exceeds the target).
* ``rise_time``: time from the first crossing of ``z = rise_low`` to the first crossing of
  ``z = rise_high`` (default 10 %-90 %).  NaN if ``rise_high`` is never reached.
* ``settling_time``: time from ``step_time`` after which ``|z - 1| <= band`` for every
  remaining sample (default 2 % band), interpolated at the last entry into the band.
  NaN if the last sample is outside the band (never settles within the record).  Settling is
  judged on the record only: a response leaving the band after the last sample is not seen.
* ``peak``/``peak_time``: largest ``z`` (reported in ``y`` units) and its first time.

The target is the reference ``r``, not the final sample (use ``r=y[-1]`` for the
"final value" convention of some toolboxes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

__all__ = ["StepMetrics", "step_metrics", "step_metrics_lanes"]


@dataclass(frozen=True)
class StepMetrics:
    """Step-response metrics of one response (times relative to ``step_time``)."""

    overshoot_pct: float
    rise_time: float
    settling_time: float
    peak: float
    peak_time: float
    final_value: float
    steady_state_error: float  # r - y[-1]


def _first_crossing(t: FloatArray, z: FloatArray, level: float) -> float:
    """First time with ``z >= level`` (linear interpolation); NaN if never."""
    hit = np.flatnonzero(z >= level)
    if hit.size == 0:
        return math.nan
    i = int(hit[0])
    if i == 0:
        return float(t[0])
    z0, z1 = float(z[i - 1]), float(z[i])
    frac = (level - z0) / (z1 - z0)
    return float(t[i - 1] + frac * (t[i] - t[i - 1]))


def step_metrics(
    t: ArrayLike,
    y: ArrayLike,
    r: float = 1.0,
    y0: float | None = None,
    band: float = 0.02,
    rise_low: float = 0.1,
    rise_high: float = 0.9,
    step_time: float = 0.0,
) -> StepMetrics:
    """Metrics of the sampled step response ``y(t)`` (1-D, ``t`` increasing).

    ``y0`` defaults to ``y[0]``; ``band`` is relative to the step size ``|r - y0|``.
    """
    t_a = np.asarray(t, dtype=np.float64)
    y_a = np.asarray(y, dtype=np.float64)
    if t_a.ndim != 1 or y_a.shape != t_a.shape or t_a.size < 2:
        raise ValueError("t and y must be 1-D arrays of the same length >= 2")
    if np.any(np.diff(t_a) <= 0.0):
        raise ValueError("t must be strictly increasing")
    if not (0.0 <= rise_low < rise_high <= 1.0):
        raise ValueError("need 0 <= rise_low < rise_high <= 1")
    if not band > 0.0:
        raise ValueError("band must be > 0")
    start = float(y_a[0]) if y0 is None else float(y0)
    amp = float(r) - start
    if amp == 0.0:
        raise ValueError("zero step size (r == y0): metrics undefined")
    z = (y_a - start) / amp

    i_peak = int(np.argmax(z))
    overshoot = 100.0 * max(0.0, float(z[i_peak]) - 1.0)

    t_high = _first_crossing(t_a, z, rise_high)
    rise = t_high - _first_crossing(t_a, z, rise_low) if math.isfinite(t_high) else math.nan

    dev = np.abs(z - 1.0)
    outside = np.flatnonzero(dev > band)
    if outside.size == 0:
        settling = max(0.0, float(t_a[0]) - step_time)
    elif int(outside[-1]) == z.size - 1:
        settling = math.nan
    else:
        i = int(outside[-1])
        bound = 1.0 + band if z[i] > 1.0 else 1.0 - band
        z0, z1 = float(z[i]), float(z[i + 1])
        frac = (z0 - bound) / (z0 - z1)
        settling = float(t_a[i] + frac * (t_a[i + 1] - t_a[i])) - step_time

    return StepMetrics(
        overshoot_pct=overshoot,
        rise_time=rise,
        settling_time=settling,
        peak=float(y_a[i_peak]),
        peak_time=float(t_a[i_peak]) - step_time,
        final_value=float(y_a[-1]),
        steady_state_error=float(r) - float(y_a[-1]),
    )


def step_metrics_lanes(
    t: ArrayLike,
    y: ArrayLike,
    r: float = 1.0,
    y0: float | None = None,
    band: float = 0.02,
    rise_low: float = 0.1,
    rise_high: float = 0.9,
    step_time: float = 0.0,
) -> list[StepMetrics]:
    """:func:`step_metrics` for every lane of ``y`` with shape ``(L, N)``."""
    y_a = np.asarray(y, dtype=np.float64)
    if y_a.ndim != 2:
        raise ValueError("y must have shape (L, N)")
    return [
        step_metrics(t, y_a[i], r, y0, band, rise_low, rise_high, step_time)
        for i in range(y_a.shape[0])
    ]
