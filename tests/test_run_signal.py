"""Ctrl-C (SIGINT) or SIGTERM during ``robotinho run``: the robot walks to neutral and is
relaxed, the ``--record`` log is closed intact, and the statistics are printed."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from app.logs.reader import LogReader
from config import load_config
from hardware.emulators.board import BoardEmulator
from hardware.joints import ActuatorTable
from tests.terminal import as_from_a_terminal
from tests.test_replay import media  # noqa: F401 - the fixture

pytestmark = [pytest.mark.slow, pytest.mark.realtime]  # end to end, in real time

ROOT = Path(__file__).resolve().parents[1]
pytest.importorskip("skimage")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_walks_the_robot_to_neutral_and_closes_the_log(media, tmp_path: Path,  # noqa: F811
                                                              sig: signal.Signals) -> None:
    cfg = load_config()
    table = ActuatorTable.from_config(cfg)
    log = tmp_path / "live.mcap"
    with BoardEmulator(table, cfg.control_period_s) as emu:
        proc = subprocess.Popen(
            [sys.executable, "-m", "app", "run", "--wide", str(media["wide"]), "--no-narrow",
             "--audio-file", str(media["audio"]), "--port", emu.port, "--record", str(log)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
            preexec_fn=as_from_a_terminal)
        try:
            deadline = time.monotonic() + 60.0
            moved = False
            while not moved:  # running, and the gaze has left neutral (it found the face)
                assert proc.poll() is None, proc.communicate()[1]
                assert time.monotonic() < deadline, "the robot never moved"
                positions, _, _, _ = emu.snapshot()
                moved = any(abs(p - n) > 0.02 for p, n in zip(positions, table.neutral_rad))
                time.sleep(0.05)
            proc.send_signal(sig)
            stdout, stderr = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
        positions, _, relaxed, _ = emu.snapshot()
    assert proc.returncode == 0, stderr
    assert "loop:" in stdout and "perception:" in stdout and f"recorded to {log}" in stdout
    assert relaxed  # walked to neutral, then relaxed
    for k, n in enumerate(table.neutral_rad):
        assert positions[k] == pytest.approx(n, abs=0.02)
    reader = LogReader(log)
    topics = {m.topic for m in reader}
    assert reader.damage is None  # closed intact
    assert {"/camera/wide/image", "/audio", "/joints"} <= topics
