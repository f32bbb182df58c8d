"""Output paths, checked before any work starts.

``check_out_dir`` creates an output directory (with its parents) and proves that files can be
written in it by creating and removing a probe file; ``open_out_file`` opens one output file.
Both turn every failure (an existing file where a directory is wanted, a parent that is a
file, a missing permission, a read-only file system, ...) into a one-line :class:`UsageError`
naming the option and the path, so a command exits with code 2 before it computes anything.

``write_failure`` is the message for the rare late failure (the disk fills up while writing):
the command prints its result first, then this line, and exits with code 1.
"""

from __future__ import annotations

import errno
import os
import sys
import tempfile
from collections.abc import Callable
from typing import TextIO

from ..errors import printable
from .common import EXIT_FAIL, EXIT_OK, UsageError

__all__ = ["check_not_input", "check_out_dir", "check_out_file", "open_out_file",
           "write_failure", "reason", "written"]

_REASONS = {
    errno.EROFS: "read-only file system",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.ENOTDIR: "a part of the path is a file, not a directory",
    errno.EISDIR: "is a directory",
    errno.ENOSPC: "no space left on the device",
    errno.EDQUOT: "disk quota exceeded",
    errno.ENAMETOOLONG: "file name too long",
    errno.ENOENT: "no such directory",
    errno.ENXIO: "a FIFO that no process reads",
}


def reason(exc: OSError) -> str:
    """A short, plain reason for an OSError (no Python class names)."""
    if exc.errno in _REASONS:
        return _REASONS[exc.errno]
    return (exc.strerror or str(exc)).lower()


def _check_path(path: str, option: str) -> None:
    """Not empty (it would silently mean none), and a name the system can take: no NUL and no
    lone surrogate (both only from the API's main([...]); a command line holds neither)."""
    if not path:
        raise UsageError(f"{option}: empty path")
    if "\0" in path:
        raise UsageError(f"{option} {path}: a path cannot hold a NUL character")
    try:
        os.fsencode(path)
    except UnicodeEncodeError as exc:
        raise UsageError(f"{option} {path}: not a file name: {exc.reason} (character "
                         f"{exc.object[exc.start]!r})") from None


def check_out_dir(path: str, option: str = "--out") -> str:
    """Create ``path`` (and its parents) if needed and check that files can be written there.

    Returns ``path``. Raises :class:`UsageError` ``"{option} {path}: {reason}"`` otherwise.
    """
    _check_path(path, option)
    if os.path.exists(path) and not os.path.isdir(path):
        raise UsageError(f"{option} {path}: exists and is not a directory")
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"{option} {path}: cannot create the directory: {reason(exc)}") \
            from None
    try:
        fd, probe = tempfile.mkstemp(prefix=".ncs-fsm-write-check-", dir=path)
    except OSError as exc:
        raise UsageError(f"{option} {path}: cannot write files there: {reason(exc)}") \
            from None
    os.close(fd)
    try:
        os.remove(probe)
    except OSError as exc:
        raise UsageError(f"{option} {path}: cannot remove a file written there: "
                         f"{reason(exc)}") from None
    return path


def check_out_file(path: str, option: str = "--out") -> str:
    """Check, without creating it, that the file ``path`` can be written when the work is done:
    not a directory, in an existing directory where files can be made (or an existing file that
    can be written). Returns ``path``; raises the one-line UsageError of :func:`open_out_file`."""
    _check_path(path, option)
    if os.path.isdir(path):
        raise UsageError(f"{option} {path}: is a directory; give a file name")
    if not os.path.exists(path) and _stat_errno(path) == errno.ELOOP:
        err = errno.ELOOP  # a loop of symbolic links
    else:  # a link to no file yet is opened as the file it names: that one is checked
        err = _unwritable(os.path.realpath(path))
    if err:
        why = _REASONS.get(err) or os.strerror(err).lower()
        raise UsageError(f"{option} {path}: cannot write the file: {why}")
    return path


def _unwritable(path: str) -> int:
    """0 if the file ``path`` (no link to nowhere) can be opened for writing, else why not."""
    parent = os.path.dirname(path) or "."
    if os.path.exists(path):
        return 0 if os.access(path, os.W_OK) else _denied(path)
    if not os.path.isdir(parent):
        return errno.ENOTDIR if os.path.exists(parent) else errno.ENOENT
    if len(os.fsencode(os.path.basename(path))) > os.pathconf(parent, "PC_NAME_MAX"):
        return errno.ENAMETOOLONG
    return 0 if os.access(parent, os.W_OK | os.X_OK) else _denied(path)


def _denied(path: str) -> int:
    return errno.EROFS if _read_only(path) else errno.EACCES


def _stat_errno(path: str) -> int:
    try:
        os.stat(path)
    except OSError as exc:
        return exc.errno or errno.ENOENT
    return errno.ENOENT


def _read_only(path: str) -> bool:
    try:
        st = os.statvfs(os.path.dirname(os.path.abspath(path)))
    except OSError:
        return False
    return bool(st.f_flag & os.ST_RDONLY)


def open_out_file(path: str, option: str = "--out") -> TextIO:
    """Open ``path`` for writing text (UTF-8, newline=''), or raise a one-line UsageError."""
    _check_path(path, option)
    if os.path.isdir(path):
        raise UsageError(f"{option} {path}: is a directory; give a file name")
    from ..userfile import open_text_for_writing

    try:
        return open_text_for_writing(path)
    except OSError as exc:
        raise UsageError(f"{option} {path}: cannot write the file: {reason(exc)}") from None


def check_not_input(path: str, option: str, inputs: dict[str, str | None]) -> None:
    """An output file must not be one of the command's inputs (``{"--input": path, ...}``):
    opening it for writing would empty the input before it is read."""
    for name, given in inputs.items():
        try:
            same = bool(given) and os.path.samefile(path, str(given))
        except (OSError, ValueError):  # one of them does not exist (yet): not the same file
            same = False
        if same:
            raise UsageError(f"{option} {path}: is also the input {name}; give another file")


def write_failure(option: str, path: str, exc: OSError) -> str:
    """The line printed when writing outputs fails after the result has been printed."""
    where = getattr(exc, "filename", None) or path
    return printable(f"error: {option} {path}: writing {where} failed: {reason(exc)} (the "
                     "result above is complete; only the files are missing)")


def written(out: str, write: Callable[[], object], what: str, quiet: bool = False) -> int:
    """Write ``--out`` (after the result was printed): exit code 1 and the one line of
    :func:`write_failure` on failure; else ``what written to OUT`` (unless ``quiet``: --json)."""
    try:
        write()
    except OSError as exc:
        print(write_failure("--out", out, exc), file=sys.stderr)
        return EXIT_FAIL
    if not quiet:
        print(f"{what} written to {out}")
    return EXIT_OK
