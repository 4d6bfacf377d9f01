"""The emulator's servo motion, computed a list at a time with the top speeds kept until the
compliances change, is exactly the servo-by-servo motion it replaced."""

from __future__ import annotations

import random

import pytest

from config import load_config
from hardware.clock import VirtualClock
from hardware.emulators.board import BoardEmulator
from hardware.joints import ActuatorTable, JointCommand

TABLE = ActuatorTable.from_config(load_config())


def step_by_servo(emu: BoardEmulator, positions: list[float], dt: float) -> list[float]:
    out = list(positions)
    for k in range(TABLE.size):
        speed = TABLE.max_speed_rad_s[k] * (1.0 - 0.7 * emu.compliance[k])
        step = speed * dt
        err = emu.targets[k] - out[k]
        out[k] += max(-step, min(step, err))
    return out


@pytest.mark.parametrize("latency", [0, 1, 2])
def test_motion_and_readings_match_the_servo_by_servo_code(latency: int) -> None:
    clock = VirtualClock(0.0)
    emu = BoardEmulator(TABLE, clock=clock, reading_latency_cycles=latency)
    rng = random.Random(3)
    try:
        now = 0.0
        for n in range(60):
            if n % 7 == 0:  # new targets, and now and then new compliances
                comp = [rng.choice([0.0, 0.25, 1.0]) for _ in range(TABLE.size)]
                targets = [rng.uniform(lo, hi) for lo, hi in zip(TABLE.min_rad, TABLE.max_rad)]
                emu._apply(n, JointCommand(tuple(targets), tuple(comp)), now)
            if latency == 0:
                assert emu._reported_positions() == step_by_servo(emu, emu.positions,
                                                                  emu.period_s)
            before, now = now, now + rng.choice([0.0, 0.012, 0.003])
            want = step_by_servo(emu, emu.positions, max(0.0, now - before))
            emu._simulate(now)
            assert emu.positions == want
    finally:
        emu.stop()
