"""Counter-based random streams: every draw is a pure function of (key, tick, site, occurrence).

A chart instance's key comes from the run seed and the instance's name. A draw at chart tick ``k``
from the ``site``-th random call in the chart text, its ``occ``-th use in that tick, is
``mix64(key + (c + 1) * GAMMA)`` with ``c`` packing (k, site, occ, sub): SplitMix64 read at
position ``c`` of the stream. Nothing depends on how many draws other instances, other lanes or
earlier ticks made, so the interpreted engine (Python ints) and the batch engine (numpy uint64
over lanes) produce the same bits.
"""

from __future__ import annotations

import functools
import hashlib

import numpy as np

MASK = (1 << 64) - 1
GAMMA = 0x9E3779B97F4A7C15
_M1 = 0xBF58476D1CE4E5B9
_M2 = 0x94D049BB133111EB
_SCALE = 2.0 ** -53
MAX_SITES = 4096
MAX_OCC = 2048


def mix64(z: int) -> int:
    z = ((z ^ (z >> 30)) * _M1) & MASK
    z = ((z ^ (z >> 27)) * _M2) & MASK
    return z ^ (z >> 31)


@functools.lru_cache(maxsize=1 << 15)  # repeated runs of the same seeds (tune, sweep chunks)
def stream_key(seed: int, name: str) -> int:
    """The 64-bit key of the stream of instance ``name`` in a run with ``seed`` (a pure
    function, remembered for the last 32768 pairs)."""
    digest = hashlib.blake2b(f"{int(seed)}\x00{name}".encode(), digest_size=8).digest()
    return mix64(int.from_bytes(digest, "little"))


def counter(tick: int, site: int, occ: int, sub: int = 0) -> int:
    return ((tick * MAX_SITES + site) * MAX_OCC + occ) * 2 + sub


def u01(key: int, tick: int, site: int, occ: int, sub: int = 0) -> float:
    """A uniform double in [0, 1) with 53 random bits."""
    z = mix64((key + (counter(tick, site, occ, sub) + 1) * GAMMA) & MASK)
    return (z >> 11) * _SCALE


def mix64_np(z: np.ndarray) -> np.ndarray:
    z = (z ^ (z >> np.uint64(30))) * np.uint64(_M1)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(_M2)
    return z ^ (z >> np.uint64(31))


def u01_np(keys: np.ndarray, tick: np.ndarray | int, site: int, occ: np.ndarray,
           sub: int = 0) -> np.ndarray:
    """Vectorised :func:`u01`: ``keys``, ``occ`` (and ``tick``) are per-lane arrays."""
    with np.errstate(over="ignore"):  # uint64 wraps modulo 2**64, exactly as u01 masks
        c = ((np.asarray(tick, dtype=np.uint64) * np.uint64(MAX_SITES) + np.uint64(site))
             * np.uint64(MAX_OCC) + occ.astype(np.uint64)) * np.uint64(2) + np.uint64(sub)
        z = mix64_np(keys.astype(np.uint64) + (c + np.uint64(1)) * np.uint64(GAMMA))
    return (z >> np.uint64(11)).astype(np.float64) * _SCALE


def derive_seeds(seed: int, n: int) -> list[int]:
    """``n`` run seeds derived from one user seed (realisation ``i`` gets the i-th)."""
    return [mix64((int(seed) * GAMMA + i + 1) & MASK) >> 1 for i in range(n)]
