"""The drive's per-cycle constants, made once, are what it used to compute every cycle, and
the readings of a status are made once per status."""

from __future__ import annotations

from app.runtime.attention_drive import AttentionDrive
from attention.pointing import rest_targets
from config import load_config
from hardware.joints import BoardFlag, JointStatus


def status(positions: tuple[float, ...]) -> JointStatus:
    n = len(positions)
    return JointStatus(0.0, 1, 1, BoardFlag.NONE, positions, (0,) * n, (35.0,) * n, (0.0,) * n)


def test_arm_and_face_constants_are_the_per_cycle_values() -> None:
    cfg = load_config()
    drive = AttentionDrive(cfg, loudness=lambda text: None)  # type: ignore[arg-type,return-value]
    table = drive.table
    for arm in cfg.arms:
        assert drive._rest[arm.side] == rest_targets(cfg, arm)
        for name in arm.actuators:
            k = table.index(name)
            assert drive._arm_steps[name] == (k, table.max_speed_rad_s[k]
                                              * cfg.control_period_s)
    if drive.face is not None:
        assert drive._face_index == {n: table.index(n) for n in drive.face.actuators}


def test_readings_are_made_once_per_status() -> None:
    cfg = load_config()
    drive = AttentionDrive(cfg, loudness=lambda text: None)  # type: ignore[arg-type,return-value]
    names = drive.table.names
    first = status(tuple(0.01 * k for k in range(len(names))))
    readings = drive.readings_of(first)
    assert readings == dict(zip(names, first.positions_rad))
    assert drive.readings_of(first) is readings
    second = status(tuple(-0.02 * k for k in range(len(names))))
    assert drive.readings_of(second) == dict(zip(names, second.positions_rad))
