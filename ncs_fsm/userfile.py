"""Reading a file a user names, bounded: charts, diagrams, study and node config files, the CSV
inputs of ``chart run``, link traces, key files and the logs of a test-bed run.

Every such file is read the same way, so that no file can make a command hang, run long, use
much memory or end in a traceback:

- it is opened without blocking, so a FIFO or a terminal given as a file cannot make reading
  wait for ever: it is read until it ends; one that gives nothing for :data:`PIPE_WAIT_SECONDS`
  before it ends is refused naming the limit ``pipe_wait_seconds`` (what came so far may be
  only part of the file: it is not taken as the whole of it); ``regular=True``: anything but a
  regular file is refused at once;
- at most ``limit`` bytes are read (``limit + 1`` to tell that there are more): a larger file,
  ``/dev/zero`` included, is refused with the name of the limit;
- text must be UTF-8 (a byte-order mark is dropped); the first byte that is not is reported at
  its line and column;
- every problem (missing, unreadable, a directory, a symlink loop, a NUL in the path, the
  limit) is a :class:`~ncs_fsm.errors.LoadError` of one located line.

An output file is opened with :func:`open_text_for_writing`, which refuses a FIFO that no
process reads instead of waiting for one.
"""

from __future__ import annotations

import fcntl
import os
import select
import stat
from typing import TextIO

from .errors import Diagnostic, LoadError, limit_exceeded

__all__ = ["PIPE_WAIT_SECONDS", "open_text_for_writing", "read_bytes", "read_text"]

# limit pipe_wait_seconds: a pipe given as a file is silent at most this long before it ends
PIPE_WAIT_SECONDS: float = 2


def _fail(path: str, message: str, line: int = 0) -> LoadError:
    return LoadError([Diagnostic(path, line, "", message)])


def read_bytes(path: str, limit: int, limit_name: str, detail: str = "",
               regular: bool = False) -> bytes:
    """The bytes of ``path``, at most ``limit`` (else LoadError naming ``limit_name``)."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise _fail(path, f"cannot read file: {exc.strerror or exc}") from None
    except ValueError as exc:  # a path with a NUL character
        raise _fail(path, f"cannot read file: {exc}") from None
    try:
        if regular and not stat.S_ISREG(os.fstat(fd).st_mode):
            raise _fail(path, "cannot read file: not a regular file")
        parts: list[bytes] = []
        size = 0
        while size <= limit:
            try:
                chunk = os.read(fd, min(limit + 1 - size, 1 << 20))
            except BlockingIOError:  # a pipe or terminal with nothing to read yet
                if not select.select([fd], [], [], PIPE_WAIT_SECONDS)[0]:
                    raise _fail(path, limit_exceeded(
                        "pipe_wait_seconds", PIPE_WAIT_SECONDS, f"the pipe or terminal sent "
                        f"nothing for {PIPE_WAIT_SECONDS:g} s after {size} bytes, and did not "
                        "end (a slow writer: write to a file first)")) from None
                continue
            except OSError as exc:  # a directory (EISDIR), an I/O error
                raise _fail(path, f"cannot read file: {exc.strerror or exc}") from None
            if not chunk:
                break
            parts.append(chunk)
            size += len(chunk)
    finally:
        os.close(fd)
    if size > limit:
        raise _fail(path, limit_exceeded(limit_name, limit, detail or "the file is larger"))
    return b"".join(parts)


def decode(data: bytes, path: str) -> str:
    """UTF-8 text (without a byte-order mark), else LoadError at the first bad byte."""
    try:
        return data.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as exc:
        start = data.rfind(b"\n", 0, exc.start) + 1
        line = data.count(b"\n", 0, start) + 1
        col = len(data[start:exc.start].decode("utf-8", errors="replace")) + 1
        raise _fail(path, f"not UTF-8 text (byte 0x{data[exc.start]:02x} at column {col})",
                    line) from None


def read_text(path: str, limit: int, limit_name: str, detail: str = "",
              regular: bool = False) -> str:
    """The UTF-8 text of ``path``, read as :func:`read_bytes` reads it."""
    return decode(read_bytes(path, limit, limit_name, detail, regular), path)


def open_text_for_writing(path: str) -> TextIO:
    """``path`` opened for writing UTF-8 text (newline='', truncated or created). A FIFO that
    no process reads is refused at once (OSError ENXIO) instead of waiting for a reader for
    ever; one that is read (``--out >(gzip > x.gz)``) is written as a file is."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NONBLOCK, 0o666)
    try:
        flags = fcntl.fcntl(fd, fcntl.F_GETFL)
        fcntl.fcntl(fd, fcntl.F_SETFL, flags & ~os.O_NONBLOCK)
        return open(fd, "w", newline="", encoding="utf-8")  # noqa: SIM115 - the caller closes
    except BaseException:
        os.close(fd)
        raise
