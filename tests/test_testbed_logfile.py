"""Node logs read back (ncs_fsm/testbed/logfile.py ``read_log``): rows end at a line break
only, so a form feed or a Unicode line separator inside a row does not cut it in two; a torn
last line (a node still writing) is left out."""

from __future__ import annotations

import numpy as np
import pytest

from ncs_fsm.errors import LoadError
from ncs_fsm.testbed.logfile import read_log


def _log(tmp_path, text: str) -> str:
    path = tmp_path / "node.csv"
    path.write_bytes(text.encode("utf-8"))
    return str(path)


@pytest.mark.parametrize("sep", ["\x0c", "\x0b", "\u2028", "\x85"])
def test_a_separator_that_is_no_line_break_stays_in_its_row(tmp_path, sep):
    """str.splitlines cut ``1,{sep}2`` into ``1,`` (y read as NaN) and ``2`` (dropped)."""
    got = read_log(_log(tmp_path, f"k,y\n0,5\n1,{sep}2\n2,7\n"))
    assert got["k"].tolist() == [0.0, 1.0, 2.0]
    assert got["y"].tolist() == [5.0, 2.0, 7.0]  # float() takes the separator as white space


def test_line_ends_and_a_torn_last_line(tmp_path):
    got = read_log(_log(tmp_path, "k,y\r\n0,1.5\r\n1,\r\n2,2.5"))  # the last row not ended
    assert got["k"].tolist() == [0.0, 1.0]
    assert got["y"][0] == 1.5 and np.isnan(got["y"][1])
    assert read_log(_log(tmp_path, "")) == {}


def test_a_cell_that_is_not_a_number_is_located(tmp_path):
    with pytest.raises(LoadError, match=r"node\.csv:3: y: not a number: 'abc'"):
        read_log(_log(tmp_path, "k,y\n0,1\n1,abc\n"))
    with pytest.raises(LoadError, match=r"node\.csv:2: y: not a number"):  # was cut, then NaN
        read_log(_log(tmp_path, "k,y\n1,\x1c2\n"))
