"""Output paths are checked before any work (one line, exit code 2), a late write failure still
prints the result (exit code 1), and progress goes to stderr as plain lines off a terminal.

The tests run as root, whom permission bits do not stop: the "no write permission" case runs
the command in a subprocess with CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH and CAP_FOWNER dropped
(``setpriv``), so the mode 0555 of the directory applies as for any user; the read-only file
system is a tmpfs mounted read-only in a private mount namespace (``unshare --mount``). Each is
skipped where the machine does not allow it.
"""

from __future__ import annotations

import importlib
import io
import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from ncs_fsm.cli import main
from ncs_fsm.cli.common import UsageError
from ncs_fsm.cli.outputs import check_out_dir, open_out_file
from ncs_fsm.cli.progress import ProgressBar

ROOT = Path(__file__).resolve().parent.parent
CHART = str(ROOT / "charts" / "packet_drop.yaml")
simulate_module = importlib.import_module("ncs_fsm.simulate")  # the module, not the function


@pytest.fixture(autouse=True)
def quiet(monkeypatch: pytest.MonkeyPatch) -> None:
    """No progress lines in the stderr these tests compare (the progress tests turn it on)."""
    monkeypatch.setenv("NCS_FSM_PROGRESS", "0")


def run_cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, list[str]]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err.splitlines()


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if a simulation starts."""
    def fail(*args: object, **kwargs: object) -> None:
        raise AssertionError("the simulation started before --out was checked")

    monkeypatch.setattr(simulate_module, "simulate", fail)


@pytest.fixture
def afile(tmp_path: Path) -> Path:
    p = tmp_path / "afile"
    p.write_text("keep me\n")
    return p


# ------------------------------------------------------------------ checked before the work
@pytest.mark.parametrize("where", ["file", "under_file"])
def test_simulate_out_bad_path_is_one_line_before_work(
        capsys: pytest.CaptureFixture[str], afile: Path, no_work: None, where: str) -> None:
    target = afile if where == "file" else afile / "sub"
    code, out, err = run_cli(capsys, "simulate", "--out", str(target))
    assert code == 2 and out == ""
    assert len(err) == 1, err
    why = "exists and is not a directory" if where == "file" else \
        "a part of the path is a file, not a directory"
    assert err[0] == f"error: --out {target}: " + (
        why if where == "file" else f"cannot create the directory: {why}")
    assert afile.read_text() == "keep me\n"


def test_check_out_dir_creates_parents_and_leaves_no_probe(tmp_path: Path) -> None:
    target = tmp_path / "a" / "b"
    assert check_out_dir(str(target)) == str(target)
    assert target.is_dir() and list(target.iterdir()) == []
    with pytest.raises(UsageError, match="empty path"):
        check_out_dir("")


def test_chart_run_out_directory_or_bad_path(capsys: pytest.CaptureFixture[str],
                                             tmp_path: Path, afile: Path) -> None:
    code, out, err = run_cli(capsys, "chart", "run", CHART, "--out", str(tmp_path))
    assert code == 2 and out == "" and err == [
        f"error: --out {tmp_path}: is a directory; give a file name"]
    code, out, err = run_cli(capsys, "chart", "run", CHART, "--out", str(afile / "x.csv"))
    assert code == 2 and len(err) == 1 and err[0].startswith(f"error: --out {afile}/x.csv: ")
    good = tmp_path / "ok.csv"
    code, out, err = run_cli(capsys, "chart", "run", CHART, "--ticks", "3", "--out", str(good))
    assert code == 0 and len(good.read_text().splitlines()) == 4


def test_open_out_file_names_the_reason(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match=r"--csv .*: cannot write the file: no such directory"):
        open_out_file(str(tmp_path / "missing" / "x.csv"), "--csv")


DROP = "-dac_override,-dac_read_search,-fowner"  # what lets root ignore permission bits


def _without_override() -> list[str] | None:
    """A command prefix that runs a child obeying permission bits (None: not possible)."""
    if not hasattr(os, "geteuid") or os.geteuid() != 0:
        return []  # not root: permission bits apply already
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        return None
    prefix = [setpriv, "--bounding-set", DROP, "--inh-caps", DROP]
    r = subprocess.run([*prefix, "true"], capture_output=True, timeout=30)
    return prefix if r.returncode == 0 else None


@pytest.fixture
def read_only_dir(tmp_path: Path) -> Iterator[Path]:
    """A directory this user owns with mode 0555 (no write permission for anyone)."""
    d = tmp_path / "locked"
    d.mkdir()
    d.chmod(0o555)
    yield d
    d.chmod(0o755)


def test_simulate_out_without_write_permission(read_only_dir: Path) -> None:
    # as root: the child runs with CAP_DAC_OVERRIDE (and the two like it) dropped, so the
    # mode bits stop it as they stop any other user
    prefix = _without_override()
    if prefix is None:
        pytest.skip("root, and no setpriv to drop CAP_DAC_OVERRIDE")
    argv = [*prefix, sys.executable, "-m", "ncs_fsm.cli", "simulate", "--horizon", "1",
            "--out"]
    target = read_only_dir / "sub"
    r = subprocess.run([*argv, str(target)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.splitlines() == [
        f"error: --out {target}: cannot create the directory: permission denied"]
    # the directory itself exists but nothing can be written in it: the probe file fails
    r = subprocess.run([*argv, str(read_only_dir)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2 and r.stderr.splitlines() == [
        f"error: --out {read_only_dir}: cannot write files there: permission denied"]


def test_simulate_out_on_a_read_only_file_system(tmp_path: Path) -> None:
    mnt = tmp_path / "ro"
    mnt.mkdir()
    unshare = shutil.which("unshare")
    if unshare is None:
        pytest.skip("no unshare command")
    probe = subprocess.run([unshare, "--mount", "sh", "-c",
                            f"mount -t tmpfs -o ro,size=64k tmpfs {mnt}"],
                           capture_output=True, timeout=30)
    if probe.returncode != 0:
        pytest.skip(f"cannot mount a read-only tmpfs: {probe.stderr.decode()[-200:]}")
    script = (f"mount -t tmpfs -o ro,size=64k tmpfs {mnt} && exec {sys.executable} -m "
              f"ncs_fsm.cli simulate --horizon 1 --out {mnt}/run")
    r = subprocess.run([unshare, "--mount", "sh", "-c", script], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.splitlines() == [
        f"error: --out {mnt}/run: cannot create the directory: read-only file system"]


# --------------------------------------------------------------- a late failure loses nothing
@pytest.mark.parametrize("json_out", [False, True])
def test_late_write_failure_still_prints_the_result(capsys: pytest.CaptureFixture[str],
                                                    tmp_path: Path, json_out: bool) -> None:
    (tmp_path / "signals.csv").mkdir()  # writable directory, but this one file cannot be made
    argv = ["simulate", "--horizon", "2", "--out", str(tmp_path)] + (["--json"] if json_out
                                                                     else [])
    code, out, err = run_cli(capsys, *argv)
    assert code == 1
    if json_out:
        assert json.loads(out)["runs"] == 1
    else:
        assert out.startswith("paper_loop: 1 run(s)") and "J = " in out
        assert "written to" not in out
    assert err == [f"error: --out {tmp_path}: writing {tmp_path}/signals.csv failed: is a "
                   "directory (the result above is complete; only the files are missing)"]


# ----------------------------------------------------------------------------------- progress
class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_off_a_terminal_is_plain_lines_with_an_eta() -> None:
    s = io.StringIO()
    with ProgressBar("simulate", 20, "runs", file=s, interval=0.0, enabled=True) as bar:
        for done in (5, 10, 15, 20):
            bar.callback(done * 300, 20 * 300)  # a library callback in run-steps
    text = s.getvalue()
    assert "\r" not in text and text.endswith("\n")
    lines = text.splitlines()
    assert len(lines) >= 4
    assert lines[-1].startswith("simulate: 100 % (20/20 runs), ") and "ETA" in lines[-1]
    assert any(line.startswith("simulate:  50 % (10/20 runs), ") for line in lines)


def test_progress_is_quiet_for_short_work_and_when_turned_off(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("NCS_FSM_PROGRESS", "1")
    s = io.StringIO()
    with ProgressBar("quick", 3, "runs", file=s, interval=5.0, enabled=True) as bar:
        bar.update_to(3)
    assert s.getvalue() == ""  # done before the first line was due
    monkeypatch.setenv("NCS_FSM_PROGRESS", "0")
    with ProgressBar("off", 3, file=s, interval=0.0) as bar:
        bar.update_to(3)
    assert s.getvalue() == ""


def test_progress_on_a_terminal_redraws_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    import ncs_fsm.cli.progress as progress

    monkeypatch.setattr(progress, "TTY_DELAY", 0.0)
    monkeypatch.setattr(progress, "TTY_REFRESH", 0.0)
    t = _Tty()
    with ProgressBar("tune", 4, "generations", file=t, enabled=True) as bar:
        bar.update_to(2)
        bar.update_to(4)
    text = t.getvalue()
    assert text.count("\r") >= 2 and text.count("\n") == 1
    assert "4/4 generations" in text


def test_simulate_json_stays_clean_with_progress_on_stderr(
        capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("NCS_FSM_PROGRESS", "1")
    monkeypatch.setenv("NCS_FSM_PROGRESS_INTERVAL", "0")  # a line at every update
    code, out, err = run_cli(capsys, "simulate", "--runs", "3", "--horizon", "2", "--json")
    assert code == 0
    assert len(out.splitlines()) == 1 and json.loads(out)["runs"] == 3
    progress = [line for line in err if line.startswith("simulate: ")]
    assert progress and progress[-1].startswith("simulate: 100 % (3/3 runs)")
    assert all("ETA" in line for line in progress)


def test_tune_progress_covers_search_and_validation(
        capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
        tmp_path: Path) -> None:
    monkeypatch.setenv("NCS_FSM_PROGRESS", "1")
    monkeypatch.setenv("NCS_FSM_PROGRESS_INTERVAL", "0")
    code, out, err = run_cli(capsys, "tune", "--pop", "3", "--generations", "2", "--runs", "1",
                             "--validation-runs", "2", "--horizon", "2", "--landscape", "2",
                             "--landscape-runs", "1", "--out", str(tmp_path), "--json")
    assert code == 0 and len(out.splitlines()) == 1
    phases = {line.split(":")[0] + (":" + line.split(":")[1] if line.startswith("tune:")
                                    else "") for line in err if line.startswith("tune")}
    assert phases == {"tune (ga)", "tune: validation", "tune: landscape",
                      "tune: validation runs for the files"}
    assert any(line.startswith("tune (ga): 100 % (2/2 generations)") for line in err)


def test_no_eta_from_the_first_sliver_of_work() -> None:
    # A start-up (imports, compiling the charts) reported as 0.1 % done gave "ETA 10:33:50".
    import io
    import time

    from ncs_fsm.cli.progress import ProgressBar

    f = io.StringIO()
    bar = ProgressBar("simulate", total=100, unit="runs", file=f, interval=0, enabled=True)
    bar.update_to(0.1)
    time.sleep(0.02)
    bar.update_to(1.0)
    time.sleep(0.02)
    bar.update_to(50)
    bar.close()
    lines = f.getvalue().splitlines()
    early = [ln for ln in lines if "(0/100" in ln or "(1/100" in ln]
    assert early and all(ln.endswith("ETA ?") for ln in early), lines
    assert any("(50/100 runs)" in ln and "ETA 00:0" in ln for ln in lines), lines


def test_late_sweep_write_failure_is_the_same_one_line(capsys: pytest.CaptureFixture[str],
                                                       tmp_path: Path) -> None:
    """sweep writes its outputs through the same helper as simulate and tune (cli/outputs)."""
    (tmp_path / "sweep.csv").mkdir()
    code, out, err = run_cli(capsys, "sweep", "--grid", "p_drop=0,0.1", "--runs", "2",
                             "--horizon", "1", "--engine", "batch", "--no-cache", "--out",
                             str(tmp_path))
    assert code == 1 and "p_drop" in out and "written to" not in out
    assert err == [f"error: --out {tmp_path}: writing {tmp_path}/sweep.csv failed: is a "
                   "directory (the result above is complete; only the files are missing)"]


def test_check_out_file_creates_nothing_and_names_the_reason(tmp_path: Path) -> None:
    from ncs_fsm.cli.outputs import check_out_file

    new = tmp_path / "new.csv"
    assert check_out_file(str(new), "OUT") == str(new) and not new.exists()
    (tmp_path / "f").write_text("x", encoding="utf-8")
    (tmp_path / "loop").symlink_to(tmp_path / "loop")
    for path, why in ((tmp_path, "is a directory; give a file name"),
                      (tmp_path / "no" / "x.csv", "cannot write the file: no such directory"),
                      (tmp_path / "f" / "x.csv", "cannot write the file: a part of the path is "
                                                 "a file, not a directory"),
                      (tmp_path / ("a" * 300), "cannot write the file: file name too long"),
                      (tmp_path / "loop", "cannot write the file: too many levels of symbolic "
                                          "links")):
        with pytest.raises(UsageError) as info:
            check_out_file(str(path), "OUT")
        assert str(info.value) == f"OUT {path}: {why}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f", "loop"]


def test_check_not_input_compares_files_not_names(tmp_path: Path) -> None:
    from ncs_fsm.cli.outputs import check_not_input

    data = tmp_path / "in.csv"
    data.write_text("x\n", encoding="utf-8")
    (tmp_path / "link.csv").symlink_to(data)
    check_not_input(str(tmp_path / "other.csv"), "--out", {"--input": str(data)})
    check_not_input(str(data), "--out", {"--input": None})
    with pytest.raises(UsageError) as info:
        check_not_input(str(tmp_path / "link.csv"), "--out", {"--input": str(data)})
    assert str(info.value) == f"--out {tmp_path / 'link.csv'}: is also the input --input; give " \
                              "another file"


def test_an_output_fifo_that_nobody_reads_is_one_line(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    """The audit: ``chart from-trace ... FIFO`` (or ``chart run --out FIFO``) waited for ever."""
    fifo = tmp_path / "out.csv"
    os.mkfifo(fifo)
    trace = tmp_path / "t.csv"
    trace.write_text("seq,lost,delay_s\n0,0,0.01\n", encoding="utf-8")
    for argv, option in ((["chart", "from-trace", str(trace), str(fifo)], "OUT"),
                         (["chart", "run", "charts/packet_drop.yaml", "--out", str(fifo)],
                          "--out")):
        assert main(argv) == 2
        assert capsys.readouterr().err.splitlines() == [
            f"error: {option} {fifo}: cannot write the file: a FIFO that no process reads"]


def test_a_nul_in_an_output_path_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    """The audit, through the API (a command line cannot hold a NUL): ``main(["simulate",
    "--out", "a\\0b"])`` raised ValueError from os.makedirs."""
    from ncs_fsm.cli.outputs import check_out_file

    for check in (check_out_dir, open_out_file, check_out_file):
        with pytest.raises(UsageError, match="a path cannot hold a NUL character"):
            check("a\0b", "--out")  # type: ignore[operator]
    for argv in (["simulate", "--out", "a\0b"], ["testbed", "linktest", "--trace", "a\0b"],
                 ["chart", "from-trace", "t.csv", "a\0b"]):
        assert main(argv) == 2
        err = capsys.readouterr().err.splitlines()
        assert len(err) == 2 and "a path cannot hold a NUL character, got 'a\\x00b'" in err[1]


def test_a_lone_surrogate_in_an_output_path_is_one_line(capsys: pytest.CaptureFixture[str]
                                                        ) -> None:
    """The re-read, through the API as the NUL above: ``chart from-trace t.csv '\\ud800.yaml'``
    was a UnicodeEncodeError traceback from check_out_file."""
    for argv, option in ((["chart", "from-trace", "t.csv", "\ud800.yaml"], "OUT"),
                         (["chart", "run", "charts/packet_drop.yaml", "--out", "\ud800.csv"],
                          "--out"),
                         (["simulate", "--out", "\ud800"], "--out")):
        assert main(argv) == 2
        line, = capsys.readouterr().err.splitlines()
        assert line.startswith(f"error: {option} \\ud800") and line.endswith(
            ": not a file name: surrogates not allowed (character '\\ud800')"), line


def test_a_link_to_a_file_not_made_yet_is_written_through(tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]
                                                          ) -> None:
    """The re-read: check_out_file refused a symbolic link to a file not made yet ('no such
    directory'), which open() writes through (chart from-trace made it before the audit)."""
    from ncs_fsm.cli.outputs import check_out_file

    link, target = tmp_path / "link.yaml", tmp_path / "made.yaml"
    link.symlink_to(target)
    assert check_out_file(str(link), "OUT") == str(link)
    (tmp_path / "nowhere.yaml").symlink_to(tmp_path / "no" / "x.yaml")
    with pytest.raises(UsageError, match="cannot write the file: no such directory"):
        check_out_file(str(tmp_path / "nowhere.yaml"), "OUT")
    trace = tmp_path / "t.csv"
    trace.write_text("seq,lost,delay_s\n0,0,0.01\n", encoding="utf-8")
    assert main(["chart", "from-trace", str(trace), str(link)]) == 0
    capsys.readouterr()
    assert target.read_text(encoding="utf-8").startswith("# Generated by ncs-fsm chart")
