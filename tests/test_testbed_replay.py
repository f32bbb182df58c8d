"""``ncs-fsm testbed replay``: a finished real-time run re-simulated from its files.

One real run of both nodes over loopback, with a reply time-out of 1 us: the master's reply
deadline passes in every step before the controller can answer, so every actuator packet is
applied one step (or, on a loaded machine, more) late -- forced late replies, whatever the
timing.  The replay must give the real-time J to 1e-9 (it gives it to the bit) and every
logged signal of both logs, however late each packet was; the ideal run it compares with is
the offline simulation of the same seed, bit for bit.  The other tests spoil copies of the run
directory: each bad directory is one located line and exit 2, a log that the replay does not
reproduce is exit 1.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from ncs_fsm.cli import main
from ncs_fsm.simulate import simulate

ROOT = Path(__file__).resolve().parent.parent
SEED, HORIZON = 3, 2.5  # the 1 s dead time, then 1.5 s of response (25 packets per link)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    out = tmp_path_factory.mktemp("rt")
    env = dict(os.environ, PYTHONPATH=str(ROOT), NCS_FSM_PROGRESS="0")
    proc = subprocess.run([sys.executable, "-m", "ncs_fsm.cli", "testbed", "run", "--seed",
                           str(SEED), "--horizon", str(HORIZON), "--reply-timeout", "0.000001",
                           "--peer-timeout", "5", "--out", str(out), "--json"],
                          capture_output=True, text=True, env=env, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    return out, json.loads(proc.stdout)


def _replay(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(["testbed", "replay", *argv])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def test_replay_reproduces_a_run_with_late_replies(run_dir: tuple[Path, dict[str, Any]],
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    out, real = run_dir
    assert real["late_replies"] > 0 and real["udp"]["actuator.out"]["late"] > 0
    code, text, err = _replay(capsys, str(out), "--json")
    assert code == 0, err
    got = json.loads(text)
    assert abs(got["J_mean"] - real["J_mean"]) <= 1e-9
    assert got["J_mean"] == got["J_real"] == real["J_mean"]  # in fact to the bit
    assert got["exact"] and got["mismatch"] is None
    assert got["late_replies"] == real["late_replies"]
    assert got["overruns"] == real["overruns"]
    act = got["links"]["actuator.out"]
    assert act["late"] == real["udp"]["actuator.out"]["late"] > 0 and act["max_lag"] >= 1
    assert got["links"]["sensor.out"]["applied"] == real["udp"]["sensor.out"]["received"]
    off = simulate(seed=SEED, horizon=HORIZON)
    assert got["J_ideal"] == float(off.per_run["J"][0])  # the ideal run is the offline one
    assert got["parted_at"] is not None and got["J_gap"] == got["J_real"] - got["J_ideal"] != 0
    code, text, _ = _replay(capsys, str(out))
    assert code == 0
    assert "reproduced (difference 0)" in text and "actuator.out (controller -> plant)" in text
    assert f"ideal offline run of seed {SEED}" in text and "the runs part at step" in text


def _copy(run_dir: tuple[Path, dict[str, Any]], tmp_path: Path) -> Path:
    dst = tmp_path / "copy"
    shutil.copytree(run_dir[0], dst)
    return dst


def _edit_log(path: Path, column: str, row: int, value: str) -> None:
    rows = list(csv.reader(path.read_text(encoding="utf-8").splitlines()))
    rows[row + 1][rows[0].index(column)] = value
    path.write_text("\n".join(",".join(r) for r in rows) + "\n", encoding="utf-8")


def test_missing_and_foreign_directories(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = _replay(capsys, str(tmp_path / "nope"))
    assert code == 2 and err == f"error: {tmp_path / 'nope'}: no such directory\n"
    code, _, err = _replay(capsys, str(tmp_path))
    assert code == 2 and "not a test-bed run directory (no plant.status.json)" in err
    assert len(err.splitlines()) == 1
    (tmp_path / "file").write_text("x", encoding="utf-8")
    code, _, err = _replay(capsys, str(tmp_path / "file"))
    assert code == 2 and err == f"error: {tmp_path / 'file'}: not a directory\n"


def test_truncated_log(run_dir: tuple[Path, dict[str, Any]], tmp_path: Path,
                       capsys: pytest.CaptureFixture[str]) -> None:
    d = _copy(run_dir, tmp_path)
    log = d / "controller.csv"
    lines = log.read_text(encoding="utf-8").splitlines(keepends=True)
    log.write_text("".join(lines[:-5]) + lines[-5][:7], encoding="utf-8")  # killed mid-write
    code, _, err = _replay(capsys, str(d))
    n = len(lines) - 6  # rows read back: the torn line is dropped
    assert code == 2
    assert err == (f"error: {log}:{n + 2}: truncated: {n} steps logged, the status file says "
                   f"{n + 5}\n")


def test_status_without_scenario(run_dir: tuple[Path, dict[str, Any]], tmp_path: Path,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    d = _copy(run_dir, tmp_path)
    path = d / "plant.status.json"
    st = json.loads(path.read_text(encoding="utf-8"))
    del st["scenario"]
    path.write_text(json.dumps(st), encoding="utf-8")
    code, _, err = _replay(capsys, str(d))
    assert code == 2 and err.startswith(f"error: {path}: no 'scenario' recorded")
    path.write_text("{", encoding="utf-8")
    code, _, err = _replay(capsys, str(d))
    assert code == 2 and err.startswith(f"error: {path}:1: not a status file")


def test_tampered_scenario_does_not_match_its_digest(run_dir: tuple[Path, dict[str, Any]],
                                                     tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    d = _copy(run_dir, tmp_path)
    path = d / "plant.status.json"
    st = json.loads(path.read_text(encoding="utf-8"))
    st["scenario"]["seed"] = int(st["scenario"]["seed"]) + 1
    path.write_text(json.dumps(st), encoding="utf-8")
    code, _, err = _replay(capsys, str(d))
    assert code == 2 and err.startswith(f"error: {path}: scenario: does not match its digest (")


def test_a_log_the_replay_does_not_reproduce(run_dir: tuple[Path, dict[str, Any]],
                                            tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    d = _copy(run_dir, tmp_path)
    _edit_log(d / "plant.csv", "y", 150, "0.125")
    code, text, err = _replay(capsys, str(d))
    assert code == 1 and "NOT reproduced" in text
    assert "plant.csv:152: y = 0.125 in the run" in err
    d2 = _copy(run_dir, tmp_path / "b")
    _edit_log(d2 / "plant.csv", "step.actuator.out", 5, "3")  # no actuator packet in step 3
    code, _, err = _replay(capsys, str(d2))
    assert code == 2 and f"{d2 / 'plant.csv'}:7: step.actuator.out = 3, but" in err


@pytest.mark.parametrize(("damage", "want"), [
    ("fifo", "plant.status.json: cannot read file: not a regular file"),
    ("deep", "plant.status.json: not a status file: lists or objects nested too deep"),
    ("latin1", "plant.status.json:1: not UTF-8 text (byte 0xe9 at column 8)"),
    ("steps", "plant.status.json: steps: expected a whole number of steps, got 'nan'"),
    ("cell", "plant.csv:3: y: not a number: 'abc'"),
    ("binary", "plant.csv:1: not UTF-8 text"),
])
def test_a_damaged_run_directory_is_one_line(run_dir: tuple[Path, dict[str, Any]],
                                             tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                             damage: str, want: str) -> None:
    """The audit: a FIFO or /dev/zero as a status file or log hung; a deeply nested status file,
    a cell that is not a number, a binary log ended in a traceback."""
    d = _copy(run_dir, tmp_path)
    status, log = d / "plant.status.json", d / "plant.csv"
    if damage == "fifo":
        status.unlink()
        os.mkfifo(status)
    elif damage == "deep":
        status.write_text("[" * 100_000 + "]" * 100_000, encoding="utf-8")
    elif damage == "latin1":
        status.write_bytes(b'{"a": "\xe9"}')
    elif damage == "steps":
        st = json.loads(status.read_text(encoding="utf-8"))
        status.write_text(json.dumps({**st, "steps": float("nan")}), encoding="utf-8")
    elif damage == "cell":
        _edit_log(log, "y", 1, "abc")
    else:
        shutil.copy("/bin/ls", log)
    code, _, err = _replay(capsys, str(d))
    assert code == 2 and len(err.splitlines()) == 1 and want in err, err


@pytest.mark.parametrize(("module", "limit", "file"), [
    ("ncs_fsm.testbed.replay", "MAX_STATUS_BYTES", "plant.status.json"),
    ("ncs_fsm.testbed.logfile", "MAX_LOG_BYTES", "plant.csv")])
def test_the_size_limits_of_a_run_directory_are_reported_by_name(
        run_dir: tuple[Path, dict[str, Any]], tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch, module: str, limit: str, file: str) -> None:
    """The re-read: max_status_bytes and max_log_bytes are in the docs' limit table; a file over
    one is one line naming it (the limits lowered here: the real ones are 16 MiB and 1 GiB)."""
    import importlib

    monkeypatch.setattr(importlib.import_module(module), limit, 100)
    d = _copy(run_dir, tmp_path)
    code, _, err = _replay(capsys, str(d))
    assert code == 2 and err.splitlines() == [
        f"{d / file}: limit {limit.lower()} (100) exceeded: the "
        f"{'status file' if 'status' in file else 'log'} is larger"], err
