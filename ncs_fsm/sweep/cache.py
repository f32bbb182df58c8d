"""The cache of finished sweep points, keyed by content.

A point's key is the SHA-256 of everything its result depends on: the diagram (its whole
specification), the charts it runs (their models), the fixed overrides, the point's parameters,
the run seeds, the engine, the options of the run, the ncs_fsm version and the digest of its
source code (:func:`code_digest`: the version is not raised for every change of an engine, and a
result computed by other engine code is not the same result). The entry is the point's row as
JSON, written atomically (a temporary file renamed), so a sweep that is stopped leaves whole
entries or none. An entry that cannot be read back (missing, not a regular file, over
:data:`MAX_CACHE_ENTRY_BYTES`, not the JSON of an entry) is a miss: the point is computed again
and its entry rewritten. The default directory is ``$XDG_CACHE_HOME/ncs_fsm/sweep``
(``~/.cache/ncs_fsm/sweep``).
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from ..errors import LoadError
from ..userfile import read_bytes

__all__ = ["MAX_CACHE_ENTRY_BYTES", "PointCache", "code_digest", "content_key",
           "default_cache_dir"]

# limit max_cache_entry_bytes: a cache entry larger than this is computed again (a point's row
# is a few kB)
MAX_CACHE_ENTRY_BYTES = 16 * 1024 * 1024


@functools.cache
def code_digest() -> str:
    """The SHA-256 of this ncs_fsm's Python sources (every ``*.py`` of the package, by path),
    read once per process: any edit of the code, an engine's above all, is another key."""
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode() + b"\0")
        h.update(path.read_bytes() + b"\0")
    return h.hexdigest()


def default_cache_dir() -> str:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "ncs_fsm", "sweep")


def content_key(fields: dict[str, Any]) -> str:
    text = json.dumps(fields, sort_keys=True, default=repr, allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


class PointCache:
    """Rows of finished points in ``directory`` (None: no cache)."""

    def __init__(self, directory: str | None):
        self.directory = directory

    def _path(self, key: str) -> str:
        assert self.directory is not None
        return os.path.join(self.directory, key[:2], key + ".json")

    def get(self, key: str) -> dict[str, Any] | None:
        if self.directory is None:
            return None
        try:  # read as a user's file (the directory is the user's): no FIFO hangs it
            entry = json.loads(read_bytes(self._path(key), MAX_CACHE_ENTRY_BYTES,
                                          "max_cache_entry_bytes", regular=True))
        except (LoadError, ValueError, RecursionError):
            return None  # absent, unreadable, too large, not JSON, nested too deep: computed again
        row = entry.get("row") if isinstance(entry, dict) else None
        return row if isinstance(row, dict) and entry.get("key") == key else None

    def put(self, key: str, row: dict[str, Any]) -> None:
        if self.directory is None:
            return
        path = self._path(key)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=os.path.dirname(path))
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                json.dump({"key": key, "row": row}, f, allow_nan=True)
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.remove(tmp)
            raise
