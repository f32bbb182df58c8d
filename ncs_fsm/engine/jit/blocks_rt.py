"""Compiled per-lane numerics of the diagram blocks the kernel calls (numba ``@njit``).

Each is the scalar form of the lane-vectorised numpy code it mirrors, with the same operations
in the same order, so that lane ``i`` gives the same bits: the cost's root-splitting quadrature
(:meth:`ncs_fsm.analysis.cost.QuadratureGrid.abs_moments` and its safeguarded Newton
``_bracket_roots``), called by the cost's lines (:func:`.blocks._cost_lines`) at a step where
the error changes sign. The per-tick work of the blocks is written into the lane function
itself (:mod:`.blocks`): a call of a compiled function counts references to each array it
passes, which cost more than the work of a probe or a cost step.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .runtime import JIT

EPS = float(np.finfo(np.float64).eps)


@njit(**JIT)
def _sign(x: float) -> float:
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return x  # 0.0, -0.0 or nan, as np.sign


@njit(**JIT)
def _maximum(a: float, b: float) -> float:
    return a if (a >= b or a != a) else b


@njit(**JIT)
def _minimum(a: float, b: float) -> float:
    return a if (a <= b or a != a) else b


@njit(**JIT)
def _matvec(v: np.ndarray, mat: np.ndarray) -> np.ndarray:
    out = np.empty(mat.shape[0])
    for i in range(mat.shape[0]):
        out[i] = v[0] * mat[i, 0]
    for j in range(1, v.shape[0]):
        for i in range(mat.shape[0]):
            out[i] += v[j] * mat[i, j]
    return out


@njit(**JIT)
def _horner(coef: np.ndarray, x: float) -> float:
    deg = coef.shape[0] - 1
    r = coef[deg]
    for k in range(deg - 1, -1, -1):
        r = r * x + coef[k]
    return r


@njit(**JIT)
def _bracket_root(coef: np.ndarray, lo: float, hi: float, flo: float, fhi: float) -> float:
    x = lo - flo * (hi - lo) / (fhi - flo)
    x = _minimum(_maximum(x, lo), hi)
    sgn_lo = _sign(flo)
    deg = coef.shape[0] - 1
    tol = 4.0 * EPS
    for _ in range(100):
        p = coef[deg]
        dp = 0.0
        for k in range(deg - 1, -1, -1):
            dp = dp * x + p
            p = p * x + coef[k]
        same = _sign(p) == sgn_lo
        if same:
            lo = x
        elif p != 0.0:
            hi = x
        xn = x - p / dp
        inside = np.isfinite(xn) and xn > lo and xn < hi
        conv = (p == 0.0) or (inside and abs(xn - x) <= tol)
        narrow = (hi - lo) <= tol
        x_next = xn if inside else 0.5 * (lo + hi)
        if p == 0.0:
            x_next = x
        if narrow and not conv:
            x_next = 0.5 * (lo + hi)
        x = x_next
        if conv or narrow:
            break
    return x


@njit(**JIT)
def abs_moments(v: np.ndarray, theta_end: float, s_nodes: np.ndarray, interp: np.ndarray,
                prim: np.ndarray, prim_t: np.ndarray) -> tuple[float, float]:
    """``int_0^theta_end |p|`` and ``int_0^theta_end theta |p|`` of one lane's interpolant."""
    m = v.shape[0]
    roots = s_nodes[1:].copy()
    crossing = False
    for c in range(m - 1):
        if v[c] * v[c + 1] < 0.0:
            crossing = True
    if crossing:
        coef = _matvec(v, interp)
        for c in range(m - 1):
            if v[c] * v[c + 1] < 0.0:
                roots[c] = _bracket_root(coef, s_nodes[c], s_nodes[c + 1], v[c], v[c + 1])
    top = 2.0 * theta_end - 1.0
    bp = np.empty(2 * m - 1)
    for i in range(m):
        bp[2 * i] = _minimum(s_nodes[i], top)
    for i in range(m - 1):
        bp[2 * i + 1] = _minimum(roots[i], top)
    cp = _matvec(v, prim)
    cq = _matvec(v, prim_t)
    i_abs = 0.0
    i_th = 0.0
    for i in range(2 * m - 2):
        c = i // 2
        if i % 2 == 0:
            s = _sign(v[c]) if v[c] != 0.0 else _sign(v[c + 1])
        else:
            s = _sign(v[c + 1]) if v[c + 1] != 0.0 else _sign(v[c])
        dp = _horner(cp, bp[i + 1]) - _horner(cp, bp[i])
        dq = _horner(cq, bp[i + 1]) - _horner(cq, bp[i])
        if i == 0:
            i_abs = s * dp
            i_th = s * dq
        else:
            i_abs = i_abs + s * dp
            i_th = i_th + s * dq
    return i_abs, i_th
