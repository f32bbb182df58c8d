"""Where generated code lives: a file per content hash under the user's cache directory.

numba's ``cache=True`` needs a function's source in a real file, so a generated module is
written once to ``<cache>/ncs_fsm_jit_<hash>.py`` and imported from there; numba then keeps the
machine code beside it (``__pycache__``) and a later process loads it instead of compiling.
The hash covers the generated text, the sources of the helper modules it calls, and the numba
and Python versions, so a change of any of them makes a new file rather than stale code.

The directory is ``$NCS_FSM_CACHE_DIR``, else ``$XDG_CACHE_HOME/ncs_fsm/jit``, else
``~/.cache/ncs_fsm/jit``; when that cannot be written (a read-only home), a directory under the
system's temporary directory. numba's own cache of the helpers goes to ``$NUMBA_CACHE_DIR``,
which is set to the same directory when the caller has not set it (an installed package's
directory may be read-only).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.util
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any, TypeVar

_DIR: Path | None = None
_T = TypeVar("_T")

# The in-process memos of generated pieces (chart modules, inline chart sources, initial storage
# rows) each keep at most this many entries, the oldest dropped first.
MEMO_SIZE = 64


def remember(table: dict[Any, tuple[object, _T]], key: Any, owner: object,
             make: Callable[[], _T]) -> _T:
    """``table[key]`` made by ``make()`` once: ``key`` starts with ``id(owner)``, and an entry
    whose owner is another object (an id reused after the first was freed) is made again."""
    hit = table.get(key)
    if hit is None or hit[0] is not owner:
        hit = table[key] = (owner, make())
        while len(table) > MEMO_SIZE:
            table.pop(next(iter(table)))
    return hit[1]
_LOADED: dict[str, ModuleType] = {}


def _writable(p: Path) -> bool:
    try:
        p.mkdir(parents=True, exist_ok=True)
        probe = p / f".probe-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
        return True
    except OSError:
        return False


def cache_dir() -> Path:
    """The directory of generated modules (created on first use)."""
    global _DIR
    if _DIR is None:
        env = os.environ.get("NCS_FSM_CACHE_DIR")
        if env:
            cand = Path(env)
        else:
            base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"),
                                                                   ".cache")
            cand = Path(base) / "ncs_fsm" / "jit"
        if not _writable(cand):
            cand = Path(tempfile.gettempdir()) / f"ncs_fsm-jit-{os.getuid()}"
            cand.mkdir(parents=True, exist_ok=True)
        _DIR = cand
    return _DIR


def prepare_numba() -> None:
    """Point numba's cache at :func:`cache_dir` unless the caller chose one. numba reads
    ``$NUMBA_CACHE_DIR`` when it is imported; where a program imported numba before this
    package, its configuration is set too (numba reads it when a cached function is defined),
    so the package's own helpers are never cached into the package's directory."""
    if "NUMBA_CACHE_DIR" not in os.environ:
        os.environ["NUMBA_CACHE_DIR"] = str(cache_dir() / "numba")
        config = sys.modules.get("numba.core.config")
        if config is not None and not getattr(config, "CACHE_DIR", ""):
            config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]  # type: ignore[attr-defined]


@functools.lru_cache(maxsize=1)
def _helper_text() -> str:
    here = Path(__file__).resolve().parent
    return "".join((here / n).read_text() for n in ("runtime.py", "blocks_rt.py"))


@functools.lru_cache(maxsize=64)
def _key(source: str) -> str:
    import numba

    return hashlib.sha256("\0".join((source, _helper_text(), numba.__version__,
                                     sys.version)).encode()).hexdigest()[:24]


def module_name(source: str) -> str:
    """The name generated ``source`` is imported as (by :func:`load_module`)."""
    return f"ncs_fsm_jit_{_key(source)}"


def is_ready(source: str) -> bool:
    """Whether ``source`` has been compiled and run before (its machine code is cached)."""
    key = _key(source)
    return key in _READY or (cache_dir() / f"ncs_fsm_jit_{key}.ready").exists()


def mark_ready(source: str) -> None:
    key = _key(source)
    if key not in _READY:
        _READY.add(key)
        with contextlib.suppress(OSError):
            (cache_dir() / f"ncs_fsm_jit_{key}.ready").write_text("")


_READY: set[str] = set()


def _holds(path: Path, text: str) -> bool:
    """Whether the file at ``path`` holds exactly ``text``: a cached module is imported only
    when it is byte for byte the code this process generated, so a file edited or planted in
    the cache directory is replaced, never run."""
    try:
        return path.read_text() == text
    except (OSError, UnicodeDecodeError):
        return False


def load_module(source: str) -> ModuleType:
    """Import generated ``source`` from its file in the cache (written when new)."""
    key = _key(source)
    hit = _LOADED.get(key)
    if hit is not None:
        return hit
    name = module_name(source)
    path = cache_dir() / f"{name}.py"
    text = f"# generated by ncs_fsm.engine.jit; do not edit ({key})\n" + source
    if not _holds(path, text):  # new, or not what we generated: (re)write it before importing
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    _LOADED[key] = module
    return module
