"""``ncs-fsm testbed run`` as a user meets it: the output path checked before the nodes start,
authentication on by default with the key out of sight, the rejected datagrams and the
authentication in the text output, and progress lines off a terminal."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ncs_fsm.cli import main
from ncs_fsm.testbed.node import NodeScenario
from ncs_fsm.testbed.run import KEY_ENV, TestbedConfig, run_key

ROOT = Path(__file__).resolve().parent.parent


def _one_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


@pytest.mark.parametrize("where", ["file", "below-a-file", "proc"])
def test_out_is_checked_before_the_nodes_start(tmp_path: Path, where: str,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    existing = tmp_path / "result.txt"
    existing.write_text("keep me\n", encoding="utf-8")
    out = {"file": existing, "below-a-file": existing / "rt",
           "proc": Path("/proc/ncs-fsm-no-such-dir/rt")}[where]  # unwritable, even for root
    t0 = time.monotonic()
    assert main(["testbed", "run", "--horizon", "1", "--out", str(out)]) == 2
    line = _one_error_line(capsys)
    assert line.startswith(f"error: --out {out}:"), line
    assert time.monotonic() - t0 < 20.0  # no node started (each would take seconds)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.txt"]  # nothing written
    assert existing.read_text(encoding="utf-8") == "keep me\n"


def test_node_out_is_checked_too(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "f"
    f.write_text("", encoding="utf-8")
    assert main(["testbed", "plant", "--horizon", "1", "--out", str(f)]) == 2
    assert _one_error_line(capsys).startswith(f"error: --out {f}:")


def test_no_auth_with_a_key_is_a_usage_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    key = tmp_path / "key"
    key.write_text(os.urandom(32).hex(), encoding="utf-8")
    monkeypatch.delenv(KEY_ENV, raising=False)
    assert main(["testbed", "run", "--no-auth", "--key-file", str(key)]) == 2
    assert _one_error_line(capsys) == "error: --no-auth: cannot be combined with --key-file"
    monkeypatch.setenv(KEY_ENV, os.urandom(32).hex())
    assert main(["testbed", "run", "--no-auth"]) == 2
    assert "NCS_FSM_KEY" in _one_error_line(capsys)


def test_a_run_makes_a_fresh_key_unless_told_otherwise() -> None:
    sc = NodeScenario.make(horizon=1.0)
    a, b = run_key(TestbedConfig(sc)), run_key(TestbedConfig(sc))
    assert a is not None and b is not None and len(a) == len(b) == 32 and a != b
    given = os.urandom(20)
    assert run_key(TestbedConfig(sc, key=given)) == given
    assert run_key(TestbedConfig(sc, auth=False)) is None
    with pytest.raises(ValueError, match="without authentication"):
        run_key(TestbedConfig(sc, auth=False, key=given))


def _status_of(out: Path) -> dict[str, dict[str, object]]:
    return {n: json.loads((out / f"{n}.status.json").read_text()) for n in ("plant", "controller")}


def _rejected_of(status: dict[str, dict[str, object]]) -> str:
    counts = {n: st["rejected"]["total"] for n, st in status.items()}  # type: ignore[index]
    return f"datagrams rejected: plant {counts['plant']}, controller {counts['controller']}"


def test_keyless_text_output_says_so_and_shows_rejections(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(KEY_ENV, raising=False)
    out = tmp_path / "rt"
    assert main(["testbed", "run", "--horizon", "0.5", "--clock", "simulated", "--out",
                 str(out), "--no-auth"]) == 0
    lines = capsys.readouterr().out.splitlines()
    status = _status_of(out)
    assert _rejected_of(status) in lines, lines
    assert [ln for ln in lines if ln.startswith("authentication:")] == [
        "authentication: none (--no-auth): forged datagrams are only bounded, not detected"]
    assert {st["auth"] for st in status.values()} == {"none"}


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(x) for x in text.split()]


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_the_key_is_out_of_sight_and_progress_goes_to_stderr(tmp_path: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(ROOT), NCS_FSM_PROGRESS_INTERVAL="0.5")
    env.pop(KEY_ENV, None)
    env.pop("NCS_FSM_PROGRESS", None)
    proc = subprocess.Popen([sys.executable, "-m", "ncs_fsm.cli", "testbed", "run", "--horizon",
                             "3", "--reply-timeout", "10", "--peer-timeout", "20", "--out",
                             str(tmp_path)],  # timeouts far above any stall of a loaded machine
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    seen: dict[int, tuple[bytes, bytes]] = {}
    try:
        deadline = time.monotonic() + 90.0
        while len(seen) < 2 and time.monotonic() < deadline and proc.poll() is None:
            for pid in _children(proc.pid):
                if pid not in seen:
                    try:
                        cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
                        envb = Path(f"/proc/{pid}/environ").read_bytes()
                    except OSError:
                        continue
                    if re.search(rb"\0testbed\0(plant|controller)\0", cmd):  # exec'd
                        seen[pid] = (cmd, envb)
            time.sleep(0.01)
        stdout, stderr = proc.communicate(timeout=90)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, stderr.decode()
    assert len(seen) == 2
    hexkey = re.compile(rb"[0-9a-fA-F]{32,}")
    for cmd, envb in seen.values():
        args = cmd.split(b"\0")
        assert b"--key-fd" in args and b"--key-file" not in args
        assert not hexkey.search(cmd)
        assert not any(v.startswith(KEY_ENV.encode() + b"=") for v in envb.split(b"\0"))
    # The text output: the authentication, and the rejections (none: the keys were the same).
    text = stdout.decode().splitlines()
    assert "authentication: HMAC-SHA256 tag on every datagram, a key made for this run" in text
    status = _status_of(tmp_path)
    assert {st["auth"] for st in status.values()} == {"hmac-sha256"}
    assert _rejected_of(status) == "datagrams rejected: plant 0, controller 0"
    assert _rejected_of(status) in text
    lines = [ln for ln in stderr.decode().splitlines() if ln.startswith("testbed run:")]
    assert len(lines) >= 2, stderr.decode()  # a line every 0.5 s off a terminal
    assert all("steps" in ln and "ETA" in ln for ln in lines)
    assert "300/300 steps" in lines[-1]


def test_nodes_must_be_named_plant_and_controller(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    # `testbed run` starts `testbed plant` and `testbed controller`: other names cannot run.
    for chart in (ROOT / "charts").glob("*.yaml"):
        (tmp_path / chart.name).write_text(chart.read_text(encoding="utf-8"), encoding="utf-8")
    loop = tmp_path / "paper_loop.yaml"
    text = loop.read_text(encoding="utf-8")
    assert "\n  controller: [" in text
    loop.write_text(text.replace("\n  controller: [", "\n  ctrl: ["), encoding="utf-8")
    line = text[:text.index("\n  controller: [")].count("\n") + 2
    assert main(["testbed", "run", str(loop), "--horizon", "1"]) == 2
    err = _one_error_line(capsys)
    assert err.startswith(f"{loop}:{line}: nodes.ctrl: the test-bed runs its nodes as"), err


def test_a_key_file_is_read_bounded(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # Read at most what the longest key (4096 bytes, in hex) takes: /dev/zero is refused too.
    big = tmp_path / "big.key"
    big.write_bytes(b"ab" * (1 << 19))  # 1 MiB of hex
    for path in (str(big), "/dev/zero"):
        t0 = time.monotonic()
        assert main(["testbed", "run", "--key-file", path, "--horizon", "1"]) == 2
        line = _one_error_line(capsys)
        assert line == (f"error: --key-file: {path}: limit max_key_bytes (8194) exceeded: longer "
                        "than a key of 4096 bytes (in hex)")
        assert time.monotonic() - t0 < 20.0


# ------------------------------------------------------------ the audit of hostile inputs
@pytest.mark.parametrize(("text", "want"), [
    ("peer_timeout: abc\n", ":1: peer_timeout: expected a number, got 'abc'"),
    ("peer-timeout: 1.0e+18\n", ":1: peer-timeout: limit max_option_seconds (86400) exceeded"),
    ("flush_every: 0\n", ":1: flush_every: must be at least 1, got 0"),
    ("clock: sundial\n", ":1: clock: expected one of wall, simulated, got 'sundial'"),
    ("data: nowhere\n", ":1: data: expected HOST:PORT (an IPv4 address or a host name, a port "
                        "from 0 to 65535), got 'nowhere'"),
    ("spin: [1, 2]\n", ":1: spin: expected one value"),
    ("peer_timout: 1\n", ":1: peer_timout: not an option of a node config file; did you mean "
                         "'peer_timeout'?"),
    ("- 1\n", ":1: expected a mapping of option: value"),
    ("a: !!python/object/apply:os.system [echo]\n", "the tag '!!python/object/apply:os.system'"),
    ("a: &a [1, *a]\n", "recursive alias"),
])
def test_a_config_file_is_read_bounded_and_checked_as_the_options(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, want: str) -> None:
    """The audit: --config was read with yaml.safe_load (an alias bomb, a FIFO, a binary file)
    and its values used unchecked (a traceback at the first use of ``peer_timeout: abc``)."""
    conf = tmp_path / "plant.yaml"
    conf.write_text(text, encoding="utf-8")
    assert main(["testbed", "plant", "--config", str(conf), "--out", str(tmp_path / "o")]) == 2
    line = _one_error_line(capsys)
    assert line.startswith(str(conf)) and want in line, line
    assert not (tmp_path / "o").exists()


def test_a_config_fifo_does_not_hang(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    fifo = tmp_path / "plant.yaml"
    os.mkfifo(fifo)
    t0 = time.monotonic()
    assert main(["testbed", "plant", "--config", str(fifo)]) == 2
    assert _one_error_line(capsys) == f"{fifo}:1: the file is empty"
    assert time.monotonic() - t0 < 10


def test_config_values_are_used_as_the_options_give_them(tmp_path: Path) -> None:
    from ncs_fsm.cli import build_parser
    from ncs_fsm.cli.testbed import load_config

    conf = tmp_path / "plant.json"
    conf.write_text('{"peer-timeout": 2, "data": "127.0.0.1:5000", "clock": "simulated", '
                    '"flush_every": 3}', encoding="utf-8")
    args = build_parser().parse_args(["testbed", "plant"])
    assert load_config(str(conf), args.config_types) == {
        "peer_timeout": 2.0, "data": ("127.0.0.1", 5000), "clock": "simulated",
        "flush_every": 3}


@pytest.mark.parametrize("argv", [
    ["testbed", "linktest", "--duration", "1e18"],
    ["testbed", "linktest", "--rate", "1e18"],
    ["testbed", "stallcheck", "--duration", "1e9"],
    ["testbed", "plant", "--start-timeout", "1e18"],
    ["testbed", "run", "--peer-timeout", "1e18"],
    ["testbed", "run", "--spin", "1e18"],
])
def test_times_and_rates_of_the_testbed_are_bounded(argv: list[str],
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    """The audit: 1e18 s overflowed select()'s time_t (a traceback, in a node: a crashed node),
    1e18 Hz a period under 1 ns, 1e9 s a stallcheck that never ends."""
    t0 = time.monotonic()
    assert main(argv) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and f"argument {argv[2]}: limit max_option_" in err[1], err
    assert time.monotonic() - t0 < 5


def test_linktest_trace_is_checked_before_the_packets(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    bad = "/proc/ncs-fsm-no-such-dir/link.csv"  # unwritable, even for root
    t0 = time.monotonic()
    assert main(["testbed", "linktest", "--duration", "30", "--trace", bad]) == 2
    assert _one_error_line(capsys) == f"error: --trace {bad}: cannot write the file: no such " \
                                      "directory"
    assert time.monotonic() - t0 < 5


@pytest.mark.parametrize("argv", [
    ["testbed", "plant", "--data", "[::1]:80"],
    ["testbed", "plant", "--peer-sync", "\udcff:80"],
    ["testbed", "controller", "--sync", "127.0.0.1:\uff11\uff12"],
    ["testbed", "plant", "--data", "127.0.0.1\n:47999"],  # '$' matched before the line break
    ["testbed", "run", "--key-file", ""],
    ["testbed", "plant", "--config", ""],
    ["testbed", "linktest", "--trace", ""],
    ["chart", "run", "charts/packet_drop.yaml", "--input", ""],
    ["sweep", "--grid", "p_drop=0", "--study", ""],
])
def test_addresses_and_paths_are_checked_as_options(argv: list[str],
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    """The audit: a host that is not ASCII was a traceback in bind(); an empty --key-file,
    --config, --input, --study or --trace silently meant none."""
    assert main(argv) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and f"argument {argv[-2]}: expected " in err[1], err


def test_a_full_disk_after_the_run_keeps_the_printed_result(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The audit: ``testbed run --out`` on a full file system ended in a traceback from the
    figures and printed nothing of the run it had made."""
    import errno

    import ncs_fsm.testbed.run as tb_run

    def full(*args: object, **kwargs: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "rt" / "y.png"))

    monkeypatch.setattr(tb_run, "write_results", full)
    out = tmp_path / "rt"
    code = main(["testbed", "run", "--clock", "simulated", "--horizon", "0.3", "--out", str(out)])
    cap = capsys.readouterr()
    assert code == 1
    assert cap.out.startswith("J = ") and "written to" not in cap.out
    assert cap.err.strip().splitlines() == [
        f"error: --out {out}: writing {out / 'y.png'} failed: no space left on the device (the "
        "result above is complete; only the files are missing)"]
