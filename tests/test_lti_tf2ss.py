"""The local ``tf2ss`` (ncs_fsm/blocks/lti.py) gives scipy.signal.tf2ss's matrices bit for bit,
so that not importing scipy.signal (more than a second in every node and command) changes no
number. scipy.signal is imported here, in the test, only."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from ncs_fsm.blocks.lti import PAPER_PLANT, tf2ss

CASES = [
    (PAPER_PLANT.num, PAPER_PLANT.den),
    ((5.0,), (1.5, 1.0)),
    ((1.0, 2.0), (3.0, 0.7, 0.2)),
    ((0.3,), (1.0, 0.4, 2.5, 0.1)),
    ((2.0, 1.0, 0.5), (4.0, 1.0, 3.0)),  # as many zeros as poles: a D term
    ((1e-16, 1.0), (1.0, 2.0)),  # a leading coefficient scipy's normalize() trims
    ((1e-320,), (1.5, 1.0)),  # all of them: one is kept (tests/test_diagram_build.py)
    ((1e-15, 1e-16, 2.0), (1.0, 2.0, 3.0)),
    ((0.1, 0.2, 0.3, 0.4), (7.0, 0.6, 0.5, 0.4)),
    ((3.0,), (2.0,)),  # a pure gain
]


@pytest.mark.parametrize(("num", "den"), CASES)
def test_tf2ss_equals_scipy_bit_for_bit(num: tuple[float, ...], den: tuple[float, ...]) -> None:
    from scipy.signal import tf2ss as scipy_tf2ss

    with warnings.catch_warnings(record=True) as scipy_warned:
        warnings.simplefilter("always")  # scipy warns about a trimmed coefficient
        want = scipy_tf2ss(np.asarray(num), np.asarray(den))
    with warnings.catch_warnings(record=True) as warned:
        warnings.simplefilter("always")
        got = tf2ss(num, den)
    # the same warning, in the same words (diagram/build.py turns it into a located error)
    assert [str(w.message) for w in warned] == [str(w.message) for w in scipy_warned]
    for g, w in zip(got, want, strict=True):
        assert g.shape == np.asarray(w).shape and np.array_equal(g, w), (g, w)


def test_building_a_plant_does_not_import_scipy_signal() -> None:
    import subprocess
    import sys

    code = ("import sys; from ncs_fsm.simulate import simulate; simulate(horizon=0.5); "
            "print('scipy.signal' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120).stdout
    assert out.strip() == "False"
