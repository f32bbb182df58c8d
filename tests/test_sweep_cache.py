"""The sweep's point cache (ncs_fsm/sweep/cache.py): entries read back as written, and an entry
that cannot be (a FIFO, a directory, too large, not JSON, nested too deep, another key's) is a
miss, never a hang or a traceback: the cache directory is the user's (``--cache``)."""

from __future__ import annotations

import json
import os
import time

import pytest

from ncs_fsm.sweep import cache as cache_mod
from ncs_fsm.sweep.cache import PointCache, content_key

KEY = content_key({"point": 1})


def _entry_path(c: PointCache, key: str = KEY) -> str:
    path = c._path(key)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    return path


def test_an_entry_reads_back_as_written(tmp_path):
    c = PointCache(str(tmp_path))
    row = {"J_mean": 5.25, "J_ci95": [5.0, 5.5], "nan": float("nan")}
    assert c.get(KEY) is None
    c.put(KEY, row)
    got = c.get(KEY)
    assert got is not None and got["J_mean"] == 5.25 and got["J_ci95"] == [5.0, 5.5]
    assert got["nan"] != got["nan"]  # NaN kept
    assert PointCache(None).get(KEY) is None


def test_a_fifo_entry_is_a_miss_at_once(tmp_path):
    """A FIFO where an entry goes blocked open() for ever before."""
    c = PointCache(str(tmp_path))
    os.mkfifo(_entry_path(c))
    t0 = time.monotonic()
    assert c.get(KEY) is None
    assert time.monotonic() - t0 < 1
    c.put(KEY, {"J_mean": 1.0})  # the FIFO is replaced by the entry
    assert c.get(KEY) == {"J_mean": 1.0}


@pytest.mark.parametrize("content", [
    "[" * 100_000 + "]" * 100_000,  # a RecursionError in json before
    '{"key": "other", "row": {"J_mean": 1}}',  # another key's entry
    json.dumps({"key": KEY, "row": [1]}),  # not a row
    "not json", "\udcff", "",
])
def test_an_entry_that_is_no_entry_is_a_miss(tmp_path, content):
    c = PointCache(str(tmp_path))
    with open(_entry_path(c), "w", encoding="utf-8", errors="surrogateescape") as f:
        f.write(content)
    assert c.get(KEY) is None


def test_a_directory_or_an_oversized_entry_is_a_miss(tmp_path, monkeypatch):
    c = PointCache(str(tmp_path))
    path = _entry_path(c)
    os.mkdir(path)
    assert c.get(KEY) is None
    os.rmdir(path)
    c.put(KEY, {"J_mean": 1.0})
    size = len(json.dumps({"key": KEY, "row": {"J_mean": 1.0}}))
    monkeypatch.setattr(cache_mod, "MAX_CACHE_ENTRY_BYTES", size - 1)
    assert c.get(KEY) is None
    monkeypatch.setattr(cache_mod, "MAX_CACHE_ENTRY_BYTES", size + 100)
    assert c.get(KEY) == {"J_mean": 1.0}
