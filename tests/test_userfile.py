"""The bounded reader of every file a user names (ncs_fsm/userfile.py): a FIFO does not hang,
/dev/zero stops at the limit, a directory, a missing file and bytes that are not UTF-8 are one
located line each, a byte-order mark is dropped."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from ncs_fsm.errors import LoadError
from ncs_fsm.userfile import read_bytes, read_text


def _message(call: object) -> str:
    with pytest.raises(LoadError) as info:
        call()  # type: ignore[operator]
    assert len(info.value.diagnostics) == 1
    return str(info.value)


def test_a_fifo_without_a_writer_is_read_at_once(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    t0 = time.monotonic()
    assert read_bytes(str(fifo), 100, "max_x") == b""
    assert time.monotonic() - t0 < 1.0


def test_a_fifo_is_refused_where_a_regular_file_is_wanted(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    assert _message(lambda: read_bytes(str(fifo), 100, "max_x", regular=True)) == \
        f"{fifo}: cannot read file: not a regular file"


def test_dev_zero_stops_at_the_limit() -> None:
    assert _message(lambda: read_bytes("/dev/zero", 1000, "max_x", "too long")) == \
        "/dev/zero: limit max_x (1000) exceeded: too long"
    assert len(read_bytes(__file__, 10 ** 6, "max_x")) == os.path.getsize(__file__)


def test_a_directory_a_missing_file_and_a_nul_are_one_line(tmp_path: Path) -> None:
    assert _message(lambda: read_bytes(str(tmp_path), 100, "max_x")) == \
        f"{tmp_path}: cannot read file: Is a directory"
    assert _message(lambda: read_bytes(str(tmp_path / "no"), 100, "max_x")) == \
        f"{tmp_path / 'no'}: cannot read file: No such file or directory"
    assert "embedded null byte" in _message(lambda: read_bytes("a\0b", 100, "max_x"))


def test_text_is_utf8_without_its_byte_order_mark(tmp_path: Path) -> None:
    p = tmp_path / "t.csv"
    p.write_bytes(b"\xef\xbb\xbfa,b\n1,2\n")
    assert read_text(str(p), 100, "max_x") == "a,b\n1,2\n"
    p.write_bytes(b"a,b\n1,\xe9\n")
    assert _message(lambda: read_text(str(p), 100, "max_x")) == \
        f"{p}:2: not UTF-8 text (byte 0xe9 at column 3)"


def test_an_output_fifo_without_a_reader_is_refused_at_once(tmp_path: Path) -> None:
    import errno

    from ncs_fsm.userfile import open_text_for_writing

    fifo = tmp_path / "out"
    os.mkfifo(fifo)
    t0 = time.monotonic()
    with pytest.raises(OSError) as info:
        open_text_for_writing(str(fifo))
    assert info.value.errno == errno.ENXIO and time.monotonic() - t0 < 1.0
    with open_text_for_writing(str(tmp_path / "f.csv")) as fh:
        fh.write("a\r\nb\n")
    assert (tmp_path / "f.csv").read_bytes() == b"a\r\nb\n"


def test_a_pipe_silent_before_it_ends_is_refused_naming_the_limit(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The re-read: a pipe whose writer paused for PIPE_WAIT_SECONDS was taken as ended, so a
    slow ``producer | ncs-fsm chart from-trace /dev/stdin`` read part of its input (or none:
    'expected the header') as if it were the whole file."""
    from ncs_fsm import userfile

    monkeypatch.setattr(userfile, "PIPE_WAIT_SECONDS", 0.05)
    r, w = os.pipe()
    try:
        os.write(w, b"seq,lost,delay_s\n0,0,0.01\n")  # the writer is still open: not ended
        path = f"/dev/fd/{r}"
        assert _message(lambda: read_bytes(path, 100, "max_x")) == (
            f"{path}: limit pipe_wait_seconds (0.05) exceeded: the pipe or terminal sent nothing "
            "for 0.05 s after 26 bytes, and did not end (a slow writer: write to a file first)")
        os.write(w, b"1,1,\n")  # more, then the end: what was not read yet, and no error
        os.close(w)
        w = -1
        assert read_bytes(path, 100, "max_x") == b"1,1,\n"
    finally:
        os.close(r)
        if w >= 0:
            os.close(w)
