"""The serial link and the loop against the board emulator over a real pseudo-terminal."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest

from app.runtime.gaze_drive import GazeDrive
from config import RobotConfig, load_config
from hardware.clock import MonotonicClock, VirtualClock
from hardware.emulators.board import BoardEmulator
from hardware.joints import ActuatorFlag, ActuatorTable, BoardFlag, JointCommand
from hardware.link import LinkError
from hardware.loop import ControlLoop, LoopState
from hardware.serial_link import SerialLink
from tests.terminal import as_from_a_terminal

pytestmark = pytest.mark.realtime  # wall-clock timing: scripts/test.sh runs these alone

CFG = load_config()
TABLE = ActuatorTable.from_config(CFG)
PERIOD = CFG.control_period_s
NECK = TABLE.index("neck_yaw")


def link_to(port: str) -> SerialLink:
    return SerialLink(TABLE, replace(CFG.board, port=port))


def neck_to(value: float, hook=None):
    def controller(state: LoopState) -> JointCommand:
        if hook is not None:
            hook(state)
        targets = list(state.last_sent.targets_rad)
        targets[NECK] = value
        return JointCommand(tuple(targets), (0.0,) * TABLE.size)

    return controller


def wait_for(predicate, timeout_s: float = 5.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.005)
    return False


def test_round_trip_over_the_pty() -> None:
    with BoardEmulator(TABLE, PERIOD) as emu:
        link = link_to(emu.port)
        with link:
            targets = list(TABLE.neutral_rad)
            targets[NECK] = 0.05
            got = []
            for seq in range(20):
                link.send(seq, JointCommand(tuple(targets), (0.0,) * TABLE.size))
                link.wait_readable(0.05)
                got += link.poll(time.monotonic())
                time.sleep(PERIOD)

            def answered() -> bool:
                got.extend(link.poll(time.monotonic()))
                return bool(got) and got[-1].echo_seq == 19

            assert wait_for(answered, 3.0)
            assert got[-1].positions_rad[NECK] == pytest.approx(0.05, abs=2e-3)
            assert link.counts()["bad_crc"] == 0 and emu.commands_applied == 20


def test_missing_port_is_one_line_naming_it() -> None:
    with pytest.raises(LinkError) as info:
        link_to("/dev/ttyNOPE9").open()
    assert str(info.value) == "serial port /dev/ttyNOPE9: cannot open: no such device"


def test_watchdog_holds_then_relaxes() -> None:
    with BoardEmulator(TABLE, PERIOD) as emu, link_to(emu.port) as link:
        link.send(0, TABLE.neutral_command())
        start = time.monotonic()
        seen: list = []

        def flagged(flag: BoardFlag) -> bool:
            seen.extend(link.poll(time.monotonic()))
            return any(s.board_flags == flag for s in seen)

        assert wait_for(lambda: flagged(BoardFlag.WATCHDOG_HOLD), 3.0)
        if time.monotonic() - start < 0.9:  # not yet a second without commands
            assert not emu.snapshot()[2]  # holding, not relaxed
        assert wait_for(lambda: flagged(BoardFlag.WATCHDOG_RELAX), 5.0)
        assert time.monotonic() - start > 1.0
        last = [s for s in seen if s.board_flags == BoardFlag.WATCHDOG_RELAX][-1]
        assert all(f & ActuatorFlag.RELAXED for f in last.flags)
        assert emu.snapshot()[2]
        link.send(1, TABLE.neutral_command())  # a valid command brings it back
        assert wait_for(lambda: not emu.snapshot()[2], 2.0)


def run_loop(emu: BoardEmulator, cycles: int, controller, port: str | None = None):
    loop = ControlLoop(link_to(port or emu.port), TABLE, MonotonicClock(), PERIOD,
                       controller=controller, reconnect_min_s=0.02, reconnect_max_s=0.2)
    return loop, loop.run(cycles=cycles)


def test_dropped_and_corrupted_frames_are_survived() -> None:
    with BoardEmulator(TABLE, PERIOD, seed=3) as emu:
        emu.faults.drop_rate = 0.3
        emu.faults.corrupt_rate = 0.3
        loop = ControlLoop(link_to(emu.port), TABLE, MonotonicClock(), PERIOD,
                           controller=neck_to(0.2))
        stats = loop.run(cycles=150, shutdown=False)
        counts = loop.link.counts()
        assert counts["bad_crc"] + counts["bad_length"] > 0
        assert emu.commands_applied < stats.cycles
        assert stats.reconnects == 0
        assert emu.snapshot()[0][NECK] == pytest.approx(0.2, abs=0.02)  # it got there anyway
        emu.faults.drop_rate = emu.faults.corrupt_rate = 0.0
        assert loop.shutdown()
        assert wait_for(lambda: emu.snapshot()[2], 2.0)  # relaxed ...
        assert emu.snapshot()[0][NECK] == pytest.approx(0.0, abs=2e-3)  # ... at neutral


def test_delay_shows_in_the_round_trip() -> None:
    with BoardEmulator(TABLE, PERIOD) as emu:
        emu.faults.delay_s = 0.002
        _, stats = run_loop(emu, 60, neck_to(0.1))
        assert stats.summary()["round_trip"]["p50_ms"] >= 2.0


def test_a_mute_board_does_not_stop_the_loop() -> None:
    with BoardEmulator(TABLE, PERIOD) as emu:
        def hook(state: LoopState) -> None:
            emu.faults.mute = state.cycle >= 20

        loop = ControlLoop(link_to(emu.port), TABLE, MonotonicClock(), PERIOD,
                           controller=neck_to(0.1, hook), reconnect_min_s=0.02,
                           reconnect_max_s=0.2)
        stats = loop.run(cycles=60, shutdown=False)
        assert stats.cycles == 60
        assert len(stats.round_trip_s) <= 25
        # the shutdown: no status ever confirms neutral, so it walks there until its timeout
        # (10 s by default; a shorter one here), then relaxes the board, which still obeys
        start = time.monotonic()
        loop.shutdown(timeout_s=0.5)
        assert 0.5 <= time.monotonic() - start < 5.0
        assert wait_for(lambda: emu.snapshot()[2], 2.0)  # relaxed ...
        assert emu.snapshot()[0][NECK] == pytest.approx(0.0, abs=2e-3)  # ... at neutral
        assert emu.commands_applied >= 50
        loop.link.close()


def test_vanished_board_is_reconnected(tmp_path: Path) -> None:
    port = tmp_path / "board"
    emus = [BoardEmulator(TABLE, PERIOD).start()]
    port.symlink_to(emus[0].port)

    def hook(state: LoopState) -> None:
        if state.cycle == 40:
            emus[0].vanish()
        if state.cycle == 70:
            emus.append(BoardEmulator(TABLE, PERIOD).start())
            port.unlink()
            port.symlink_to(emus[1].port)

    try:
        _, stats = run_loop(emus[0], 200, neck_to(0.25, hook), port=str(port))
        assert stats.reconnects >= 1 and stats.link_down_cycles > 0
        assert "lost" in stats.last_error or "cannot open" in stats.last_error
        assert emus[1].commands_applied > 50
        # the new board got the shutdown too (its thread may still be applying the last frame)
        assert wait_for(lambda: emus[1].snapshot()[2], 2.0)
    finally:
        for emu in emus:
            emu.stop()


def test_gaze_controller_drives_the_emulator_at_12_ms(cfg: RobotConfig) -> None:
    target = (1.2, 0.9, 1.1)
    drive = GazeDrive(cfg, lambda t: target)
    with BoardEmulator(TABLE, PERIOD) as emu:
        loop = ControlLoop(link_to(emu.port), TABLE, MonotonicClock(), PERIOD, controller=drive)
        # 3 s of 12 ms cycles: the chain has turned and settles (the gaze error 0.05 rad
        # here, against 0.03 after 4.8 s; the bound is 0.1)
        stats = loop.run(cycles=250, shutdown=False)
        positions, targets, relaxed, _ = emu.snapshot()
    assert stats.cycles == 250 and not relaxed
    for name in ("eye_yaw_left", "neck_yaw", "spine_yaw"):
        k = TABLE.index(name)
        assert positions[k] > 0.05  # every level of the yaw chain turned left
        assert positions[k] == pytest.approx(targets[k], abs=0.05)  # and follows its target
    assert abs(drive.last.error.yaw_rad) < 0.1
    assert stats.summary()["round_trip"]["p50_ms"] < PERIOD * 1e3


def test_emulate_board_command(tmp_path: Path) -> None:
    port = tmp_path / "robot-board"
    proc = subprocess.Popen([sys.executable, "-m", "app", "emulate-board", "--port-link",
                             str(port)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=as_from_a_terminal)
    try:
        assert wait_for(port.is_symlink, 30.0), proc.stderr.read() if proc.poll() else ""
        with link_to(str(port)) as link:
            link.send(0, TABLE.neutral_command())
            assert wait_for(lambda: bool(link.poll(0.0)), 2.0)
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    assert "board emulator for 40 actuators" in out and "commands applied" in out
    assert not os.path.lexists(port)


def lockstep_run(delay_s: float, cycles: int = 40):
    """The loop against the emulator, both on one virtual clock (as ``simulate`` runs them)."""
    clock = VirtualClock(0.0)
    with BoardEmulator(TABLE, PERIOD, clock=clock) as emu:
        emu.faults.delay_s = delay_s
        link = link_to(emu.port)
        loop = ControlLoop(link, TABLE, clock, PERIOD, neck_to(0.1), reply_wait_s=0.05,
                           first_status_wait_s=1.0)
        clock.advance(0.1)  # a silent host: the board starts reporting by itself
        start = clock.now()
        stats = loop.run(cycles=cycles, shutdown=False)
        link.close()
    return stats, clock.now() - start


def test_a_delay_shows_in_virtual_time() -> None:
    stats, _ = lockstep_run(0.0)
    assert stats.round_trip_s and max(stats.round_trip_s) == 0.0  # lockstep: answers at once
    assert stats.missed == 0
    stats, _ = lockstep_run(0.005)
    assert stats.cycles == 40 and stats.missed == 0
    assert stats.round_trip_s and all(r == pytest.approx(0.005) for r in stats.round_trip_s)
    stats, elapsed = lockstep_run(0.02)  # longer than the period: deadlines are overrun
    assert all(r == pytest.approx(0.02) for r in stats.round_trip_s)
    assert stats.missed > 0 and max(stats.lateness_s) > 0.005
    assert elapsed >= 40 * 0.02


@pytest.mark.parametrize("latency", [0, 1, 2, 3])
def test_reading_latency_in_cycles(latency: int) -> None:
    """With reading latency L, the reading the controller gets in cycle n is its command of
    cycle n-1-L (a ramp well within the servo's speed)."""
    clock = VirtualClock(0.0)
    sent: list[float] = []
    read: list[float] = []

    def ramp(state: LoopState) -> JointCommand:
        read.append(state.status.positions_rad[NECK])
        sent.append(0.002 * state.cycle)
        targets = list(state.last_sent.targets_rad)
        targets[NECK] = sent[-1]
        return JointCommand(tuple(targets), (0.0,) * TABLE.size)

    with BoardEmulator(TABLE, PERIOD, clock=clock, noise_rad=0.0,
                       reading_latency_cycles=latency) as emu:
        link = link_to(emu.port)
        loop = ControlLoop(link, TABLE, clock, PERIOD, ramp, reply_wait_s=0.05,
                           first_status_wait_s=1.0)
        clock.advance(0.1)
        loop.run(cycles=30, shutdown=False)
        link.close()
    for n in range(10, 30):
        assert read[n] == pytest.approx(sent[n - 1 - latency], abs=1e-9), n


def test_reading_latency_out_of_range() -> None:
    with pytest.raises(ValueError, match="0-3"):
        BoardEmulator(TABLE, PERIOD, reading_latency_cycles=4)
