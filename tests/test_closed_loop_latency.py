"""The gaze controller closed over the board emulator in lockstep, at reading latencies of
0-3 cycles: the joints do not buzz, the gaze reaches its target, and a servo held back is
believed."""

from __future__ import annotations

from dataclasses import replace

import pytest

from app.runtime.gaze_drive import GazeDrive
from config import load_config
from gaze.controller import estimate_positions
from gaze.kinematics import camera_tracking_error
from gaze.smoothness import GAZE_ACTUATORS, smoothness
from hardware.clock import VirtualClock
from hardware.emulators.board import BoardEmulator
from hardware.joints import ActuatorTable
from hardware.loop import ControlLoop
from hardware.serial_link import SerialLink

CFG = load_config()
TABLE = ActuatorTable.from_config(CFG)
PERIOD = CFG.control_period_s
NOISE_RAD = 1e-4
FIRST = (1.2, 0.9, 1.1)  # a face up left, then one down right
SECOND = (1.5, -0.4, 0.9)
SWITCH_S = 2.1


def target_at(t_s: float):
    return FIRST if t_s < SWITCH_S else SECOND


def run(latency: int, cycles: int = 420, table: ActuatorTable = TABLE):
    """The loop for ``cycles`` against an emulator with ``latency``; per cycle (stamp,
    readings, command sent) and the drive."""
    clock = VirtualClock(0.0)
    drive = GazeDrive(CFG, target_at)
    rows: list = []
    with BoardEmulator(table, PERIOD, clock=clock, noise_rad=NOISE_RAD,
                       reading_latency_cycles=latency) as emu:
        link = SerialLink(TABLE, replace(CFG.board, port=emu.port))
        loop = ControlLoop(link, TABLE, clock, PERIOD, drive, reply_wait_s=0.05,
                           first_status_wait_s=1.0)
        loop.on_cycle = lambda state, sent: rows.append(
            (state.stamp_s, state.status.positions_rad, sent.targets_rad))
        clock.advance(0.1)
        loop.run(cycles=cycles, shutdown=False)
        link.close()
    return rows, drive


def gaze_error(drive: GazeDrive, positions) -> float:
    readings = dict(zip(TABLE.names, positions))
    err = camera_tracking_error(CFG.kinematics, drive.gaze.camera,
                                drive.gaze.angles_of(readings), target_at(1e9))
    return max(abs(err.yaw_rad), abs(err.pitch_rad))


@pytest.fixture(scope="module")
def ideal():
    return run(0)


@pytest.mark.parametrize("latency", [0, 1, 2, 3])
def test_smooth_and_on_target_at_each_reading_latency(latency: int, ideal) -> None:
    rows, drive = ideal if latency == 0 else run(latency)
    stamps = [r[0] for r in rows]
    # while the target is still (the second fixation, after its saccade), every gaze joint:
    still = smoothness(stamps, TABLE.names, [r[1] for r in rows], [r[2] for r in rows],
                       start_s=SWITCH_S + 1.5)
    assert set(still["joints"]) == set(GAZE_ACTUATORS) and still["cycles"] > 80
    for name, s in still["joints"].items():
        limit = 5.0 if name.startswith("eye") else 3.0  # times the sensor noise
        assert s["period2_rms_mrad"] < limit * NOISE_RAD * 1e3, (name, s)
        assert s["reversals_per_s"] <= 5.0, (name, s)
    # over the whole run, saccades included: no buzz (before the fix: 60-83 reversals/s)
    whole = smoothness(stamps, TABLE.names, [r[1] for r in rows], [r[2] for r in rows],
                       reversal_min_rad=0.0)
    assert all(s["reversals_per_s"] < 2.0 for s in whole["joints"].values()), whole
    # the gaze reaches its target as with an ideal servo (latency 0)
    final = gaze_error(drive, rows[-1][1])
    assert final < 0.05
    assert final == pytest.approx(gaze_error(ideal[1], ideal[0][-1][1]), abs=2e-3)
    assert drive.gaze.yaw.trusted_readings <= 2 and drive.gaze.pitch.trusted_readings <= 2


def test_a_servo_held_back_is_believed() -> None:
    """The neck yaw servo stops at 0.05 rad (a collision; its limit on the board): its readings
    fall outside the targets once these run more than the tolerance ahead, so the controller
    steps from them again: the neck's command stays within the tolerance of where the servo
    is, the eyes and the spine make up the rest and the gaze still reaches the target."""
    k = TABLE.index("neck_yaw")
    blocked = replace(TABLE, max_rad=TABLE.max_rad[:k] + (0.05,) + TABLE.max_rad[k + 1:])
    rows, drive = run(2, table=blocked)
    assert drive.gaze.yaw.trusted_readings > 5
    n = TABLE.index("neck_yaw")
    late = [r for r in rows if r[0] > 1.0]
    assert all(r[2][n] < 0.05 + 2 * CFG.gaze.reading_tolerance_rad for r in late)
    assert gaze_error(drive, rows[-1][1]) < 0.05


def test_estimate_positions() -> None:
    recent = [(0.10, 0.0), (0.12, 0.0), (0.14, 0.0)]
    # late readings of targets on their way: the last target
    assert estimate_positions((0.10, 0.0), recent, 0.02) == [0.14, 0.0]
    assert estimate_positions((0.155, 0.001), recent, 0.02) == [0.14, 0.0]
    # held back: the reading
    assert estimate_positions((0.05, 0.0), recent, 0.02) == [0.05, 0.0]
    assert estimate_positions((0.14, -0.3), recent, 0.02) == [0.14, -0.3]
    # a longer target's extra entries are not read; a shorter one is an error
    assert estimate_positions((0.10, 0.0), [(*t, 9.0) for t in recent], 0.02) == [0.14, 0.0]
    with pytest.raises(IndexError):
        estimate_positions((0.10, 0.0, 0.0), recent, 0.02)
    assert estimate_positions((0.3, 0.2), [], 0.02) == [0.3, 0.2]


def test_the_window_covers_the_board_s_reading_lag() -> None:
    from gaze.gaze_controller import reading_lag_cycles

    assert reading_lag_cycles(CFG) == 4
    dxl = replace(CFG, board=replace(CFG.board, type="dynamixel"))
    assert reading_lag_cycles(dxl) == 14  # 25 body servos read two a cycle, plus one
    fixed = replace(CFG, gaze=replace(CFG.gaze, reading_lag_cycles=7))
    assert reading_lag_cycles(fixed) == 7
