"""Compiled helpers the generated code calls (numba ``@njit``, cached on disk).

The counter-based random stream (:mod:`ncs_fsm.engine.random`) in uint64 arithmetic, the
64-bit integer operations of the action language with their overflow checks
(:mod:`ncs_fsm.chart.lang.int64`), conversions of doubles to ints, and the draws of the random
built-ins. Any run-time error of a chart (overflow, index out of range, a bad draw argument)
raises :class:`LaneFault`; the engine then re-runs the chunk with the batch engine, which
reports the error in the words, tick and lane every engine uses (see :mod:`.run`).

The overflow checks compare before they compute (LLVM may assume that signed arithmetic does
not wrap); ``tests/test_engine_jit.py`` checks them at the bounds.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

__all__ = ["JIT", "LaneFault", "check_index", "check_step", "draw", "every", "f_ceil", "f_exp",
           "f_floor", "f_log", "f_round", "f_sqrt", "f_trunc", "fault_int", "fdiv", "ffloordiv",
           "fmax", "fmin", "fmod", "fpow", "frames", "iabs", "iadd", "ifloordiv", "imax", "imin",
           "imod", "imul", "ineg", "isub", "need_d", "need_i", "np_floordiv", "np_remainder",
           "pairwise_sum", "r_exponential", "r_normal", "r_randint", "r_uniform", "sec_ticks",
           "u01"]

JIT: dict[str, Any] = {"cache": True, "nogil": True, "error_model": "numpy"}

GAMMA = np.uint64(0x9E3779B97F4A7C15)
M1 = np.uint64(0xBF58476D1CE4E5B9)
M2 = np.uint64(0x94D049BB133111EB)
SCALE = 2.0 ** -53
MAX_SITES = np.uint64(4096)
MAX_OCC = np.uint64(2048)
INT64_MIN = -(1 << 63)
INT64_MAX = (1 << 63) - 1
TWO63 = 2.0 ** 63


class LaneFault(Exception):
    """A chart's run-time error inside compiled code (the batch engine names it)."""


@njit(**JIT)
def mix64(z: np.uint64) -> np.uint64:
    z = (z ^ (z >> np.uint64(30))) * M1
    z = (z ^ (z >> np.uint64(27))) * M2
    return z ^ (z >> np.uint64(31))


@njit(**JIT)
def u01(key: np.uint64, tick: int, site: int, occ: int, sub: int) -> float:
    c = ((np.uint64(tick) * MAX_SITES + np.uint64(site)) * MAX_OCC + np.uint64(occ)) \
        * np.uint64(2) + np.uint64(sub)
    z = mix64(key + (c + np.uint64(1)) * GAMMA)
    return float(z >> np.uint64(11)) * SCALE


@njit(**JIT)
def draw(ints: np.ndarray, at: int, key: np.uint64, site: int, sub: int) -> float:
    """The next draw of ``site`` at this chart tick (``ints[0]``); the per-site table of
    (last tick, occurrences) starts at ``ints[at]``."""
    k = ints[0]
    i = at + 2 * site
    if ints[i] != k:
        ints[i] = k
        ints[i + 1] = 0
    occ = ints[i + 1]
    if sub == 0:
        ints[i + 1] = occ + 1
    else:
        occ -= 1
    return u01(key, k, site, occ, sub)


@njit(**JIT)
def r_uniform(ints: np.ndarray, at: int, key: np.uint64, site: int, a: float,
              b: float) -> float:
    if not a <= b:
        raise LaneFault("uniform bounds")
    return a + (b - a) * draw(ints, at, key, site, 0)


@njit(**JIT)
def r_exponential(ints: np.ndarray, at: int, key: np.uint64, site: int, mean: float) -> float:
    if not mean >= 0:
        raise LaneFault("exponential mean")
    return -mean * np.log1p(-draw(ints, at, key, site, 0))


@njit(**JIT)
def r_randint(ints: np.ndarray, at: int, key: np.uint64, site: int, lo: int, hi: int) -> int:
    if not hi > lo:
        raise LaneFault("randint range")
    if lo < 0 and hi > INT64_MAX + lo:
        raise LaneFault("randint range")
    return lo + int(math.floor(draw(ints, at, key, site, 0) * float(hi - lo)))


# ------------------------------------------------------------------ 64-bit integers
@njit(**JIT)
def iadd(a: int, b: int) -> int:
    if (b > 0 and a > INT64_MAX - b) or (b < 0 and a < INT64_MIN - b):
        raise LaneFault("integer overflow")
    return a + b


@njit(**JIT)
def isub(a: int, b: int) -> int:
    if (b < 0 and a > INT64_MAX + b) or (b > 0 and a < INT64_MIN + b):
        raise LaneFault("integer overflow")
    return a - b


@njit(**JIT)
def _mag(a: int) -> np.uint64:
    return np.uint64(a) if a >= 0 else np.uint64(-(a + 1)) + np.uint64(1)


@njit(**JIT)
def imul(a: int, b: int) -> int:
    if a == 0 or b == 0:
        return 0
    lim = np.uint64(INT64_MAX) + np.uint64(1 if (a < 0) != (b < 0) else 0)
    if _mag(a) > lim // _mag(b):
        raise LaneFault("integer overflow")
    return a * b


@njit(**JIT)
def ifloordiv(a: int, b: int) -> int:
    if b == 0:
        raise LaneFault("integer division by zero")
    if b == -1:
        if a == INT64_MIN:
            raise LaneFault("integer overflow")
        return -a
    return a // b


@njit(**JIT)
def imod(a: int, b: int) -> int:
    if b == 0:
        raise LaneFault("modulo by zero")
    if b == -1:
        return 0
    return a % b


@njit(**JIT)
def ineg(a: int) -> int:
    if a == INT64_MIN:
        raise LaneFault("integer overflow")
    return -a


@njit(**JIT)
def iabs(a: int) -> int:
    if a == INT64_MIN:
        raise LaneFault("integer overflow")
    return a if a >= 0 else -a


@njit(**JIT)
def fdiv(a: float, b: float) -> float:
    return a / b


@njit(**JIT)
def ffloordiv(a: float, b: float) -> float:
    if b == 0.0:
        raise LaneFault("division by zero")
    return a // b


@njit(**JIT)
def fmod(a: float, b: float) -> float:
    if b == 0.0:
        raise LaneFault("modulo by zero")
    return a % b


@njit(**JIT)
def fpow(a: float, b: float) -> float:
    return np.power(a, b)


@njit(**JIT)
def whole(r: float) -> int:
    """A double already rounded to a whole number, as an int (nan, inf, out of range: fault)."""
    if not (r >= -TWO63 and r < TWO63):
        raise LaneFault("cannot convert to an integer")
    return int(r)


@njit(**JIT)
def f_floor(x: float) -> int:
    return whole(np.floor(x))


@njit(**JIT)
def f_ceil(x: float) -> int:
    return whole(np.ceil(x))


@njit(**JIT)
def f_round(x: float) -> int:
    return whole(np.rint(x))


@njit(**JIT)
def f_trunc(x: float) -> int:
    return whole(np.trunc(x))


@njit(**JIT)
def fmin(a: float, b: float) -> float:
    return a if (a <= b or a != a) else b


@njit(**JIT)
def fmax(a: float, b: float) -> float:
    return a if (a >= b or a != a) else b


@njit(**JIT)
def imin(a: int, b: int) -> int:
    return a if a <= b else b


@njit(**JIT)
def imax(a: int, b: int) -> int:
    return a if a >= b else b


@njit(**JIT)
def check_index(j: int, n: int) -> int:
    if not 0 <= j < n:
        raise LaneFault("index out of range")
    return j


@njit(**JIT)
def f_sqrt(x: float) -> float:
    return np.sqrt(x)


@njit(**JIT)
def f_exp(x: float) -> float:
    return np.exp(x)


@njit(**JIT)
def f_log(x: float) -> float:
    return np.log(x)


@njit(**JIT)
def check_step(step: int) -> int:
    if step == 0:
        raise LaneFault("range() step is zero")
    return step


@njit(**JIT)
def every(count: int, n: int) -> bool:
    return n > 0 and count > 0 and count % n == 0


@njit(**JIT)
def fault_int() -> int:
    raise LaneFault("not a whole number of chart steps")


@njit(**JIT)
def sec_ticks(n: float, ts: float, exact: bool) -> int:
    """``n`` seconds in chart steps of ``ts`` (whole within 1e-9, else a fault when ``exact``,
    else rounded up), as the interpreted engine's temporal logic counts them."""
    x = n / ts
    r = np.rint(x)
    if abs(x - r) <= 1e-9 * max(1.0, abs(x)):
        return whole(r)
    if exact:
        raise LaneFault("not a whole number of chart steps")
    return whole(np.ceil(x))


@njit(**JIT)
def r_normal(ints: np.ndarray, at: int, key: np.uint64, site: int, mu: float,
             sd: float) -> float:
    """``normal(mu, sd)``: the two uniforms of this occurrence (sub-draws 0 and 1), then Box and
    Muller's cosine branch, as :mod:`ncs_fsm.engine.interp_draws` and the batch engine compute
    it (the same operations in the same order; sqrt is exact, log1p and cos are the C
    library's). The arguments are evaluated before the draws here and after them there: no
    argument can reach this site's draw table (a site is one call in the text, recursion is
    refused), so the order changes nothing but which of two errors a lane reports, and any
    error re-runs the lanes on the batch engine."""
    u1 = draw(ints, at, key, site, 0)
    u2 = draw(ints, at, key, site, 1)
    r = np.sqrt(-2.0 * np.log1p(-u1))
    if not sd >= 0:
        raise LaneFault("normal sigma")
    return mu + sd * (r * np.cos(2.0 * math.pi * u2))


@njit(**JIT)
def need_d(x: float, valid: int) -> float:
    """A read of a message's data: ``x`` when the message is valid, else a fault."""
    if valid == 0:
        raise LaneFault("message not valid")
    return x


@njit(**JIT)
def need_i(x: int, valid: int) -> int:
    if valid == 0:
        raise LaneFault("message not valid")
    return x


@njit(**JIT)
def _npy_divmod(a: float, b: float) -> tuple[float, float]:
    """numpy's ``npy_divmod`` of doubles (npymath), step for step: floor_divide and remainder
    of double arrays give numpy's bits (b != 0)."""
    mod = np.fmod(a, b)
    div = (a - mod) / b
    if mod != 0.0:
        if (b < 0.0) != (mod < 0.0):
            mod += b
            div -= 1.0
    else:
        mod = math.copysign(0.0, b)
    if div != 0.0:
        fl = np.floor(div)
        if div - fl > 0.5:
            fl += 1.0
    else:
        fl = math.copysign(0.0, a / b)
    return fl, mod


@njit(**JIT)
def np_floordiv(a: float, b: float) -> float:
    """``np.floor_divide`` of two doubles (an element of an array ``//``; no error at 0)."""
    if b == 0.0:
        return a / b
    return _npy_divmod(a, b)[0]


@njit(**JIT)
def np_remainder(a: float, b: float) -> float:
    """``np.remainder`` of two doubles (an element of an array ``%``; no error at 0)."""
    if b == 0.0:
        return np.fmod(a, b)
    return _npy_divmod(a, b)[1]


@njit(**JIT)
def _pairwise_leaf(a: np.ndarray, lo: int, n: int) -> float:
    """numpy's pairwise_sum of ``n`` <= 128 elements from ``lo``."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    top = n - n % 8
    while i < top:
        b = lo + i
        r0 += a[b]
        r1 += a[b + 1]
        r2 += a[b + 2]
        r3 += a[b + 3]
        r4 += a[b + 4]
        r5 += a[b + 5]
        r6 += a[b + 6]
        r7 += a[b + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(**JIT)
def pairwise_sum(a: np.ndarray) -> float:
    """``sum()`` of a double array as numpy's ``add.reduce`` computes it (its pairwise
    summation: blocks of 128 halved, eight partial sums in a block; a contiguous row), so that
    the bits are numpy's. numpy recurses, splitting a range longer than 128 at half its length
    rounded down to a multiple of 8; here the same tree is walked with a stack (numba's cache
    cannot hold a recursive function)."""
    n = a.shape[0]
    if n <= 128:
        return _pairwise_leaf(a, 0, n)
    los = np.empty(128, np.int64)
    ns = np.empty(128, np.int64)
    st = np.zeros(128, np.int64)  # 0: new, 1: left summed, 2: both summed
    vals = np.empty(128)
    top, nv = 0, 0
    los[0], ns[0], st[0] = 0, n, 0
    while top >= 0:
        lo, m = los[top], ns[top]
        if m <= 128:
            vals[nv] = _pairwise_leaf(a, lo, m)
            nv += 1
            top -= 1
            continue
        half = m // 2
        half -= half % 8
        if st[top] == 0:
            st[top] = 1
            top += 1
            los[top], ns[top], st[top] = lo, half, 0
        elif st[top] == 1:
            st[top] = 2
            top += 1
            los[top], ns[top], st[top] = lo + half, m - half, 0
        else:
            vals[nv - 2] = vals[nv - 2] + vals[nv - 1]
            nv -= 1
            top -= 1
    return vals[0]


# ------------------------------------------------------------------ a stack of frames
@intrinsic
def frames(typingctx: Any, rows: Any, cols: Any) -> Any:
    """``frames(R, C)`` (constant sizes): an uninitialised ``(R, C)`` int64 array in the calling
    function's own stack frame, neither allocated on the heap nor reference counted (the
    pending dispatches of a chart's broadcast helper, :mod:`.codegen_broadcast`). It lives as
    long as the call of that function; nothing may return it."""
    if not isinstance(rows, types.IntegerLiteral) or not isinstance(cols, types.IntegerLiteral):
        return None
    r, c = int(rows.literal_value), int(cols.literal_value)
    if r < 1 or c < 1:
        return None
    arr = types.Array(types.int64, 2, "C")

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        from llvmlite import ir as llvm
        from numba.core import cgutils
        from numba.np.arrayobj import make_array, populate_array

        i64 = llvm.IntType(64)
        buf = cgutils.alloca_once(builder, llvm.ArrayType(i64, r * c))
        intp = context.get_constant
        out = make_array(arr)(context, builder)
        populate_array(out, data=builder.bitcast(buf, i64.as_pointer()),
                       shape=[intp(types.intp, r), intp(types.intp, c)],
                       strides=[intp(types.intp, 8 * c), intp(types.intp, 8)],
                       itemsize=intp(types.intp, 8), meminfo=None)
        return out._getvalue()

    return arr(rows, cols), codegen
