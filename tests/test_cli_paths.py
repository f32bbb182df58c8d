"""A glob pattern the shell passed unexpanded (``ncs-fsm validate charts/*.yaml`` run where no
``charts/`` directory is): matched against the shipped charts, as a ``charts/NAME`` path is
(ncs_fsm/cli/common.py, CHART_PATHS); a pattern that matches nothing is one line, exit 2."""

from __future__ import annotations

import glob
import os
from pathlib import Path

import pytest

from ncs_fsm.cli import main
from ncs_fsm.resources import CHARTS_DIR

SHIPPED = sorted(glob.glob(os.path.join(glob.escape(CHARTS_DIR), "*.yaml")))


def test_validate_a_pattern_from_another_directory(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)  # no charts/ here: the shell would pass the pattern as it is
    assert len(SHIPPED) >= 4
    assert main(["validate", "charts/*.yaml"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert [line.split(": ok")[0] for line in out] == SHIPPED


def test_a_pattern_that_matches_nothing_is_one_line(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    for pattern in ("charts/*.yml", "elsewhere/*.yaml", "*.yaml"):
        assert main(["validate", pattern]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [f"error: no file matches '{pattern}' (here, nor among the shipped charts "
                       f"in {CHARTS_DIR})"], err


def test_a_pattern_matches_here_first(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "charts").mkdir()
    mine = tmp_path / "charts" / "mine.yaml"
    mine.write_text(Path(CHARTS_DIR, "packet_drop.yaml").read_text(encoding="utf-8"),
                    encoding="utf-8")
    # a program (not a shell) passing the pattern: it matches the local file only
    assert main(["validate", "charts/*.yaml", "charts/m?ne.yaml"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out == ["charts/mine.yaml: ok (chart 'packet_drop', 1 state(s), 2 function(s))"] * 2


def test_one_file_commands_take_a_pattern_of_one_file(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["chart", "show", "charts/packet_d*.yaml"]) == 0
    assert capsys.readouterr().out.startswith("chart packet_drop (")
    assert main(["chart", "show", "charts/*.yaml"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"error: 'charts/*.yaml' matches {len(SHIPPED)} files; give one"]
