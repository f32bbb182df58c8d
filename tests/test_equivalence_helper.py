"""The engines' equivalence helper (tests/equivalence.py) itself: it must see a dtype
difference (issue #11: the old helper cast int and bool to float, so an engine returning 1.0
where the other returned 1 passed), and compare doubles by their bits."""

from __future__ import annotations

import numpy as np
from equivalence import same


def test_dtypes_must_match() -> None:
    assert same(np.array([1, 2], dtype=np.int64), np.array([1, 2], dtype=np.int64))
    assert not same(np.array([1, 2], dtype=np.int64), np.array([1.0, 2.0]))
    assert not same(np.array([True]), np.array([1]))
    assert not same(np.array([True]), np.array([1.0]))
    assert not same(1, 1.0) and not same(True, 1) and same(3, np.int64(3))


def test_doubles_are_compared_by_their_bits() -> None:
    assert same(np.array([np.nan, 1.0]), np.array([np.nan, 1.0]))
    assert not same(np.array([0.0]), np.array([-0.0]))
    assert not same(np.array([1.0]), np.array([np.nextafter(1.0, 2.0)]))
    assert not same(np.zeros(2), np.zeros(3))
