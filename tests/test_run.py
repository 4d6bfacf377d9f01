"""``robotinho run`` on this machine: video files as cameras, a WAV as the microphone and
the board emulator behind a real pty."""

from __future__ import annotations

import contextlib
import io
import subprocess
import sys
from pathlib import Path

import pytest

from config import load_config
from hardware.emulators.board import BoardEmulator
from hardware.joints import ActuatorTable
from tests.test_replay import media  # noqa: F401 - the fixture

ROOT = Path(__file__).resolve().parents[1]
pytest.importorskip("skimage")


def robotinho(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "app", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


def in_this_process(*args: str) -> subprocess.CompletedProcess:
    """``robotinho ARGS`` run by ``main`` in this process, its output captured as a child's
    would be: what the robot does matters here, not the process, and this one has already
    imported what a child would spend a second or two importing before its first cycle."""
    from app.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(list(args))
    return subprocess.CompletedProcess(["robotinho", *args], status, out.getvalue(),
                                       err.getvalue())


@pytest.fixture(scope="module")
def live_run(media, tmp_path_factory) -> dict:  # noqa: F811
    """One ``run --record LOG --config FILE`` of 3 s on the files and the emulator (in this
    process), checked by the tests below: its output, the emulator at the end and the log."""
    d = tmp_path_factory.mktemp("live")
    user = d / "mine.yaml"
    user.write_text("attention:\n  arbiter:\n    explain_every_s: 1.0\n")
    cfg = load_config(user)
    table = ActuatorTable.from_config(cfg)
    log = d / "live.mcap"
    with BoardEmulator(table, cfg.control_period_s) as emu:
        proc = in_this_process("run", "--wide", str(media["wide"]), "--no-narrow",
                               "--audio-file", str(media["audio"]), "--port", emu.port,
                               "--duration", "3", "--record", str(log), "--config", str(user))
        positions, _, relaxed, _ = emu.snapshot()
        applied = emu.commands_applied
    return {"proc": proc, "cfg": cfg, "table": table, "log": log, "positions": positions,
            "relaxed": relaxed, "applied": applied}


@pytest.mark.slow
@pytest.mark.realtime  # wall-clock timing: scripts/test.sh runs these alone
def test_run_on_files_and_the_emulator(live_run) -> None:
    proc, table = live_run["proc"], live_run["table"]
    assert proc.returncode == 0, proc.stderr
    assert "loop:" in proc.stdout and "perception:" in proc.stdout
    assert live_run["applied"] > 150  # about 250 cycles in 3 s, and the walk to neutral
    assert live_run["relaxed"]  # at the end: walked to neutral, then relaxed
    for k, n in enumerate(table.neutral_rad):
        assert live_run["positions"][k] == pytest.approx(n, abs=0.02)
    detections = int(proc.stdout.split(" detections")[0].rsplit(" ", 1)[-1])
    assert detections > 20


# not timed: the errors come before any device runs, so these run with the rest, in parallel
@pytest.mark.parametrize("args, expect", [
    (["--wide", "/nope.avi", "--no-narrow"], "error: camera wide: cannot open '/nope.avi'"),
    (["--no-narrow", "--port", "/dev/ttyNOPE7"], "error: serial port /dev/ttyNOPE7: cannot open"),
])
def test_missing_devices_are_named_before_anything_moves(media, args, expect) -> None:  # noqa: F811
    full = ["run", "--wide", str(media["wide"]), "--audio-file", str(media["audio"]), *args]
    proc = robotinho(*full)
    assert proc.returncode == 2
    assert proc.stderr.startswith(expect), proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.slow
@pytest.mark.realtime  # wall-clock timing: scripts/test.sh runs these alone
def test_record_then_replay(media, tmp_path: Path, capsys) -> None:  # noqa: F811
    cfg = load_config()
    table = ActuatorTable.from_config(cfg)
    log = tmp_path / "live.mcap"
    with BoardEmulator(table, cfg.control_period_s) as emu:
        proc = in_this_process("record", "--wide", str(media["wide"]), "--no-narrow",
                               "--audio-file", str(media["audio"]), "--port", emu.port,
                               "--duration", "2.5", "--out", str(log))
        positions, _, _, _ = emu.snapshot()
    assert proc.returncode == 0, proc.stderr
    assert f"recorded to {log}" in proc.stdout
    for k, n in enumerate(table.neutral_rad):  # the robot held still
        assert positions[k] == pytest.approx(n, abs=0.02)
    from app.logs.reader import LogReader

    reader = LogReader(log)
    topics = {m.topic for m in reader}
    assert {"/camera/wide/image", "/audio", "/joints", "/decision", "/tracks"} <= topics
    assert reader.damage is None
    import json

    from app.cli.main import main

    capsys.readouterr()
    # the replay of the log is offline, not about a process: in this one
    status = main(["replay", str(log), "--no-video", "--out", str(tmp_path / "rep"), "--json"])
    out, err = capsys.readouterr()
    assert status == 0, err
    data = json.loads(out)
    assert data["frames"] > 30 and data["detections"] > 20 and data["voiced_blocks"] > 10


@pytest.mark.slow
@pytest.mark.realtime  # wall-clock timing: scripts/test.sh runs these alone
def test_run_records_every_cycle_and_the_merged_config(live_run) -> None:
    """``run --record --config FILE``: the log holds the robot that ran (the merged config),
    every cycle's readings and commands, and the decisions with their pointing."""
    from app.logs.messages import DecisionMsg, JointsMsg
    from app.logs.reader import LogReader

    proc, cfg = live_run["proc"], live_run["cfg"]
    assert proc.returncode == 0, proc.stderr
    reader = LogReader(live_run["log"])
    assert "explain_every_s: 1.0" in reader.config_yaml
    messages = list(reader.messages(decode_images=False))
    joints = [m.payload for m in messages if isinstance(m.payload, JointsMsg)]
    assert len(joints) > 0.8 * 3 / cfg.control_period_s  # every cycle, give or take a late one
    assert all(j.commands_rad is not None for j in joints)
    decisions = [m.payload for m in messages if isinstance(m.payload, DecisionMsg)]
    assert any(d.pointing is not None and d.utterance for d in decisions)
