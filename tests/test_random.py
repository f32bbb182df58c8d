"""Counter-based random streams: scalar and numpy twins agree bit for bit, values are uniform
on [0, 1), keys and derived seeds are deterministic."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from ncs_fsm.engine.random import (
    MAX_OCC,
    MAX_SITES,
    counter,
    derive_seeds,
    mix64,
    mix64_np,
    stream_key,
    u01,
    u01_np,
)

u64 = st.integers(0, 2**64 - 1)
ticks = st.integers(0, 2**50)  # past 2**40 the packed counter wraps modulo 2**64
sites = st.integers(0, MAX_SITES - 1)
occs = st.integers(0, MAX_OCC - 1)


def _bits(x: float | np.ndarray) -> bytes:
    return np.asarray(x, dtype=np.float64).tobytes()


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(u64, occs), min_size=1, max_size=20), ticks, sites,
       st.sampled_from([0, 1]))
def test_u01_np_matches_u01_bit_for_bit(lanes: list[tuple[int, int]], tick: int, site: int,
                                        sub: int) -> None:
    keys = np.array([k for k, _ in lanes], dtype=np.uint64)
    occ = np.array([o for _, o in lanes], dtype=np.int64)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow warnings: uint64 wraps on purpose
        vec = u01_np(keys, tick, site, occ, sub)
    scalar = [u01(k, tick, site, o, sub) for k, o in lanes]
    assert _bits(vec) == _bits(np.array(scalar))


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(u64, ticks, occs), min_size=1, max_size=20), sites)
def test_u01_np_with_per_lane_ticks(lanes: list[tuple[int, int, int]], site: int) -> None:
    keys = np.array([k for k, _, _ in lanes], dtype=np.uint64)
    tk = np.array([t for _, t, _ in lanes], dtype=np.int64)
    occ = np.array([o for _, _, o in lanes], dtype=np.int64)
    vec = u01_np(keys, tk, site, occ)
    assert _bits(vec) == _bits(np.array([u01(k, t, site, o) for k, t, o in lanes]))


@pytest.mark.filterwarnings("error")
def test_u01_np_matches_over_a_grid() -> None:
    keys = np.array([stream_key(s, name) for s in range(4) for name in ("a", "b")],
                    dtype=np.uint64)
    for tick in (0, 1, 2, 999, 10**6, 2**40 + 3, 10**15):
        for site in (0, 1, 7, MAX_SITES - 1):
            for occ_value in (0, 1, MAX_OCC - 1):
                occ = np.full(keys.shape, occ_value)
                vec = u01_np(keys, tick, site, occ)
                ref = [u01(int(k), tick, site, occ_value) for k in keys]
                assert _bits(vec) == _bits(np.array(ref)), (tick, site, occ_value)


@settings(max_examples=50, deadline=None)
@given(u64)
def test_mix64_np_matches_mix64(z: int) -> None:
    assert int(mix64_np(np.array([z], dtype=np.uint64))[0]) == mix64(z)


def _sample(n: int, seed: int = 1) -> np.ndarray:
    key = np.full(n, stream_key(seed, "uniformity"), dtype=np.uint64)
    return u01_np(key, np.arange(n), 3, np.zeros(n, dtype=np.int64))


def test_values_in_unit_interval() -> None:
    x = _sample(200_000)
    assert x.min() >= 0.0 and x.max() < 1.0
    assert np.unique(x).size > 199_990  # 53 random bits: practically no repeats


def test_rough_uniformity() -> None:
    x = _sample(100_000)
    counts = np.histogram(x, bins=50, range=(0.0, 1.0))[0]
    assert stats.chisquare(counts).pvalue > 1e-4
    assert stats.kstest(x, "uniform").pvalue > 1e-4
    assert abs(x.mean() - 0.5) < 0.005 and abs(x.var() - 1 / 12) < 0.002
    # neighbouring ticks, sites and occurrences are not correlated
    key = np.full(100_000, stream_key(1, "uniformity"), dtype=np.uint64)
    zeros = np.zeros(100_000, dtype=np.int64)
    other_site = u01_np(key, np.arange(100_000), 4, zeros)
    other_occ = u01_np(key, np.arange(100_000), 3, zeros + 1)
    for y in (x[1:], other_site, other_occ):
        r = np.corrcoef(x[: y.size], y)[0, 1]
        assert abs(r) < 0.02


def test_scalar_draws_are_uniform_too() -> None:
    key = stream_key(9, "s")
    x = np.array([u01(key, k, 0, occ) for k in range(2000) for occ in range(5)])
    assert x.min() >= 0.0 and x.max() < 1.0
    assert stats.kstest(x, "uniform").pvalue > 1e-4


@settings(max_examples=50, deadline=None)
@given(st.tuples(ticks, sites, occs, st.sampled_from([0, 1])),
       st.tuples(ticks, sites, occs, st.sampled_from([0, 1])))
def test_counter_packs_uniquely(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> None:
    assert (counter(*a) == counter(*b)) == (a == b)


def test_stream_keys() -> None:
    assert stream_key(1, "plant") == stream_key(1, "plant")
    keys = {stream_key(s, n) for s in range(50) for n in ("a", "b", "c")}
    assert len(keys) == 150
    assert all(0 <= k < 2**64 for k in keys)
    assert stream_key(12, "a") != stream_key(1, "2a")  # the separator keeps fields apart


def test_derive_seeds() -> None:
    seeds = derive_seeds(42, 100)
    assert seeds == derive_seeds(42, 100)
    assert derive_seeds(42, 10) == seeds[:10]  # realisation i does not depend on n
    assert len(set(seeds)) == 100
    assert all(0 <= s < 2**63 for s in seeds)
    assert set(seeds).isdisjoint(derive_seeds(43, 100))
    assert derive_seeds(0, 0) == []
