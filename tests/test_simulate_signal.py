"""SIGTERM or Ctrl-C (SIGINT) during ``robotinho simulate``: the robot walks to neutral, the
log is closed intact, and the outputs and statistics of the simulated part are written."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from app.logs.reader import LogReader
from config import load_config
from hardware.joints import ActuatorTable
from tests.terminal import as_from_a_terminal

pytestmark = [pytest.mark.slow, pytest.mark.realtime]  # end to end, in real time

ROOT = Path(__file__).resolve().parents[1]
WORLD_S = 60.0  # far longer than the test lets it run: only the signal ends it

WORLD = f"""\
name: signal
duration_s: {WORLD_S}
seed: 3
noise_level_db: -50.0
room: {{width_m: 6.0, depth_m: 5.0}}
people:
  - name: anna
    path:
      - [0.0, 2.0, 0.6, 1.55]
      - [{WORLD_S}, 2.0, -0.6, 1.55]
    speaking: [[0.5, {WORLD_S}]]
    skin: [150, 180, 225]
    voice_seed: 11
"""


@pytest.mark.parametrize("sig, status", [(signal.SIGTERM, 0), (signal.SIGINT, 130)],
                         ids=["SIGTERM", "SIGINT"])
def test_signal_stops_simulate_cleanly(tmp_path: Path, sig: signal.Signals, status: int
                                       ) -> None:
    world = tmp_path / "world.yaml"
    world.write_text(WORLD)
    log, out = tmp_path / "run.mcap", tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "app", "simulate", "--scenario", str(world),
                             "--no-video", "--record", str(log), "--out", str(out), "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                            preexec_fn=as_from_a_terminal)
    try:
        # a simulated second of images in the log (2 MB): anna speaks from 0.5 s and the
        # head has left neutral within 0.2 s, so the signal stops a robot that moved
        deadline = time.monotonic() + 25.0
        while (not log.exists() or log.stat().st_size < 2_000_000) and proc.poll() is None:
            assert time.monotonic() < deadline, "the log did not grow"
            time.sleep(0.05)
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == status, stderr
    assert f"simulate: stopped by {sig.name} after" in stderr and "loop:" in stderr
    data = json.loads(stdout)
    assert json.loads((out / "summary.json").read_text()) == data
    assert data["frames"] > 0 and 0 < data["duration_s"] < WORLD_S
    assert data["loop"]["cycles"] == round(data["duration_s"] / 0.012)
    for name in ("top_view.png", "joints.png"):
        assert (out / name).stat().st_size > 1000, name

    reader = LogReader(log)
    joints, last_stamp = [], 0.0
    for m in reader:
        last_stamp = max(last_stamp, m.stamp_s)
        if m.topic == "/joints":
            joints.append(m)
    assert reader.damage is None  # closed intact
    assert len(joints) > 10
    final = joints[-1]
    assert final.stamp_s == last_stamp  # the posture the robot was left in, after the rest
    table = ActuatorTable.from_config(load_config())
    readings = dict(zip(final.payload.names, final.payload.positions_rad))
    for name, neutral in zip(table.names, table.neutral_rad):
        assert readings[name] == pytest.approx(neutral, abs=0.02), name
    moved = [m for m in joints[:-1] if any(  # and it had been away from neutral before
        abs(p - n) > 0.05 for p, n in zip(m.payload.positions_rad, table.neutral_rad))]
    assert moved
