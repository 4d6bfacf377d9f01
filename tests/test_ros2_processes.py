"""Two processes, one robot, over loopback DDS: ``perceive --ros2`` (video file and WAV,
publishing decisions) and ``run --decisions-from ros2`` (the 12 ms loop against the board
emulator behind a pty); the loop follows the decisions, then, when they stop, holds and
walks to neutral."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("cyclonedds")
pytest.importorskip("rosbags")
pytest.importorskip("skimage")

from config import load_config  # noqa: E402
from hardware.emulators.board import BoardEmulator  # noqa: E402
from hardware.joints import ActuatorTable  # noqa: E402
from tests.test_replay import media  # noqa: E402, F401 - the fixture
from tests.test_ros2 import test_domain  # noqa: E402

pytestmark = [pytest.mark.slow, pytest.mark.realtime]  # end to end, in real time

ROOT = Path(__file__).resolve().parents[1]


def test_perceive_and_run_in_two_processes(media, tmp_path: Path) -> None:  # noqa: F811
    cfg = load_config()
    table = ActuatorTable.from_config(cfg)
    gaze = [table.index(a) for a in ("neck_yaw", "neck_pitch")]
    dds = ["--ros2", "--ros2-loopback", "--ros2-domain", str(test_domain() + 1)]
    follow = tmp_path / "follow.yaml"  # the loop goes to neutral 1 s after the last decision
    follow.write_text("ros2:\n  hold_s: 0.3\n  neutral_after_s: 1.0\n")

    def off_neutral(emu: BoardEmulator) -> float:
        positions = emu.snapshot()[0]
        return max(abs(positions[k] - table.neutral_rad[k]) for k in gaze)

    with BoardEmulator(table, cfg.control_period_s) as emu:
        # the loop runs until SIGTERM (--duration only bounds it), ended once perceive is gone
        # and the loop has walked the head back by itself: not at a fixed time that perceive's
        # start-up on a loaded machine could overrun
        loop = subprocess.Popen([sys.executable, "-m", "app", "run", "--decisions-from", "ros2",
                                 "--port", emu.port, "--duration", "120", "--record",
                                 str(tmp_path / "loop.mcap"), "--config", str(follow), *dds],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                cwd=ROOT)
        perceive = subprocess.Popen([sys.executable, "-m", "app", "perceive", "--wide",
                                     str(media["wide"]), "--no-narrow", "--audio-file",
                                     str(media["audio"]), "--duration", "3", *dds],
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                    cwd=ROOT)
        try:
            moved = 0.0
            end = time.monotonic() + 60
            while perceive.poll() is None:
                assert time.monotonic() < end, "perceive did not end"
                assert loop.poll() is None, loop.communicate()[1]
                moved = max(moved, off_neutral(emu))
                time.sleep(0.05)
            gone = time.monotonic()  # no more decisions: the loop holds, then goes to neutral
            while time.monotonic() < gone + 1.5 or off_neutral(emu) > 0.02:
                assert time.monotonic() < gone + 20, "the loop did not go back to neutral"
                assert loop.poll() is None, loop.communicate()[1]
                time.sleep(0.05)
            loop.send_signal(signal.SIGTERM)
            p_out, p_err = perceive.communicate(timeout=30)
            l_out, l_err = loop.communicate(timeout=30)
        finally:
            for proc in (loop, perceive):
                if proc.poll() is None:
                    proc.kill()
                    proc.communicate()
        positions, _, relaxed, _ = emu.snapshot()
    assert perceive.returncode == 0, p_err
    assert loop.returncode == 0, l_err
    received = int(l_out.split("decisions: ")[1].split(" received")[0])
    assert received > 10, l_out
    assert "ended neutral" in l_out, l_out  # the decisions stopped: held, then to neutral
    joint_states = int(p_out.split(" joint states received")[0].rsplit(" ", 1)[-1])
    assert joint_states > 100, p_out  # the head pose came from the loop's process
    assert moved > 0.1  # the head turned to the face perceive saw
    assert relaxed
    for k, n in enumerate(table.neutral_rad):
        assert positions[k] == pytest.approx(n, abs=0.02)
    from app.logs.reader import LogReader

    topics = {m.topic for m in LogReader(tmp_path / "loop.mcap")}
    assert topics == {"/joints"}  # --record: the loop's joints and commands


def test_run_publishes_with_wall_clock_stamps(media, capsys) -> None:  # noqa: F811
    """``run --ros2`` in this process (what it publishes matters here), the receiver in
    another."""
    from app.cli.main import main
    from app.ros2.types import typestore

    cfg = load_config()
    table = ActuatorTable.from_config(cfg)
    domain = str(test_domain() + 3)
    topics = ["/joint_states", "/attention/decision", "/humans/persons/tracked",
              "/camera/wide/image_raw/compressed"]
    receiver = subprocess.Popen([sys.executable, "-m", "tests.ros2_receiver", domain, *topics],
                                stdout=subprocess.PIPE, text=True, cwd=ROOT)
    assert receiver.stdout is not None and receiver.stdout.readline().strip() == "ready"
    try:
        with BoardEmulator(table, cfg.control_period_s) as emu:
            status = main(["run", "--wide", str(media["wide"]), "--no-narrow", "--audio-file",
                           str(media["audio"]), "--port", emu.port, "--duration", "4",
                           "--ros2", "--ros2-loopback", "--ros2-domain", domain])
    finally:
        out, _ = receiver.communicate(timeout=30)
    assert status == 0, capsys.readouterr().err

    got = {o["topic"]: o for o in map(json.loads, out.splitlines())}
    assert all("bytes" in got[t] for t in topics), out
    joints = typestore().deserialize_cdr(bytes.fromhex(got["/joint_states"]["bytes"]),
                                         "sensor_msgs/msg/JointState")
    assert list(joints.name) == list(table.names)
    assert abs(joints.header.stamp.sec - time.time()) < 60  # ROS time: the wall clock


@pytest.mark.parametrize("command", ["simulate", "replay"])
def test_simulate_and_replay_publish(media, tmp_path: Path, capsys,  # noqa: F811
                                     command: str) -> None:
    """The command in this process (what is published matters here, not the process); the
    receiver in another."""
    from app.cli.main import main

    domain = str(test_domain() + (4 if command == "simulate" else 5))
    topics = ["/joint_states", "/attention/decision", "/tf"] if command == "simulate" else [
        "/attention/decision", "/humans/persons/tracked", "/camera/wide/image_raw/compressed"]
    receiver = subprocess.Popen([sys.executable, "-m", "tests.ros2_receiver", domain, *topics],
                                stdout=subprocess.PIPE, text=True, cwd=ROOT)
    assert receiver.stdout is not None and receiver.stdout.readline().strip() == "ready"
    args = (["simulate", "--duration", "1.5"] if command == "simulate" else
            ["replay", "--wide", str(media["wide"]), "--audio", str(media["audio"])])
    try:
        status = main([*args, "--no-video", "--out", str(tmp_path / "out"), "--ros2",
                       "--ros2-loopback", "--ros2-domain", domain])
    finally:
        out, _ = receiver.communicate(timeout=30)
    assert status == 0, capsys.readouterr().err
    got = {o["topic"]: o for o in map(json.loads, out.splitlines())}
    assert all("bytes" in got[t] for t in topics), out
