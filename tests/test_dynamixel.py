"""The Dynamixel backend against our Protocol 1.0 bus emulator over a real pty, through the
real ROBOTIS SDK (no mocks): packets, conversions, motion, round-robin reads, faults."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Iterator

import pytest

from config import ConfigError, RobotConfig, load_config
from config.schema import Board, Dynamixel, DynamixelServo
from hardware.clock import VirtualClock
from hardware.dynamixel import (
    ERRBIT_ANGLE,
    ERRBIT_CHECKSUM,
    ERRBIT_OVERLOAD,
    ERRBIT_RANGE,
    ERRBIT_VOLTAGE,
    MISSING_SDK,
    POSITION_CENTRE,
    DynamixelLink,
    body_actuators,
    compliance_to_slope,
    error_flags,
    load_fraction,
    rad_to_units,
    read_round_trip_bytes,
    speed_units,
    sync_write_bytes,
    transfer_time_s,
    units_to_rad,
)
from hardware.emulators.dx117 import (
    INST_READ,
    INST_SYNC_WRITE,
    UNITS_PER_S_PER_SPEED_UNIT,
    checksum,
    instruction_packet,
)
from hardware.emulators.dxl_bus import DxlBusEmulator
from hardware.joints import ActuatorFlag, ActuatorTable, JointCommand, JointStatus
from hardware.link import LinkError
from hardware.loop import ControlLoop, LoopState

pytestmark = pytest.mark.realtime  # wall-clock timing: scripts/test.sh runs these alone

sdk = pytest.importorskip("dynamixel_sdk")

# seven body servos: the yaw and pitch chains' spine and neck, and the two hip yaws
NAMES = ("spine_yaw", "spine_pitch", "spine_roll", "neck_yaw", "neck_pitch",
         "left_hip_yaw", "right_hip_yaw")
MOUNTS = (DynamixelServo("neck_yaw", offset_rad=0.1, direction=-1),
          DynamixelServo("spine_pitch", offset_rad=-0.05, direction=1))
PERIOD = 0.012
TIMEOUT_S = 0.25  # generous: a loaded 2-core machine may be slow to schedule the emulator


def make_board(port: str, reads: int = 2, retries: int = 2, timeout_s: float = TIMEOUT_S,
               baud: int = 1_000_000) -> Board:
    return Board(type="dynamixel", port=port, baud=baud, dynamixel=Dynamixel(
        reads_per_cycle=reads, retries=retries, read_timeout_s=timeout_s, servos=MOUNTS))


def command(table: ActuatorTable, compliance: float = 0.0, relax: bool = False,
            **targets: float) -> JointCommand:
    values = list(table.neutral_rad)
    for name, rad in targets.items():
        values[table.index(name)] = rad
    comps = [compliance] * table.size
    return JointCommand(tuple(values), tuple(comps), relax)


def sync_writes(emu: DxlBusEmulator, address: int) -> list:
    return [p for p in emu.packets(INST_SYNC_WRITE) if p.params[0] == address]


def poll_cycle(link: DynamixelLink, polls: int) -> JointStatus:
    statuses = []
    for i in range(polls):
        out = link.poll(float(i))
        assert len(out) == 1
        statuses.append(out[0])
    return statuses[-1]


@pytest.fixture
def table(cfg: RobotConfig) -> ActuatorTable:
    return ActuatorTable.from_config(cfg)


@pytest.fixture
def ids(table: ActuatorTable) -> dict[str, int]:
    return {n: table.ids[table.index(n)] for n in NAMES}


@pytest.fixture
def emu(ids: dict[str, int]) -> Iterator[DxlBusEmulator]:
    with DxlBusEmulator(ids.values()) as bus:
        yield bus


@pytest.fixture
def link(table: ActuatorTable, emu: DxlBusEmulator) -> Iterator[DynamixelLink]:
    dxl = DynamixelLink(table, make_board(emu.port), NAMES)
    dxl.open()
    yield dxl
    dxl.close()


# --- pure functions -----------------------------------------------------------------------

def test_bus_arithmetic_at_57600_and_1m_baud() -> None:
    sw = sync_write_bytes(7, 4)  # goal position + moving speed to 7 servos
    assert sw == 43
    assert transfer_time_s(sw, 57600) == pytest.approx(7.465e-3, abs=1e-6)  # the "7.5 ms"
    # ... but that is the sync write alone; one 2-byte read round trip adds 16 bytes
    assert read_round_trip_bytes(2) == 16
    assert transfer_time_s(sw + read_round_trip_bytes(2), 57600) == pytest.approx(10.24e-3,
                                                                                  abs=1e-5)
    # this backend reads 8 bytes (position .. temperature): 22 bytes a read
    assert transfer_time_s(sw + read_round_trip_bytes(8), 57600) == pytest.approx(11.28e-3,
                                                                                  abs=1e-5)
    assert transfer_time_s(sw + 2 * read_round_trip_bytes(8), 57600) > 0.012  # over budget
    assert transfer_time_s(sw + read_round_trip_bytes(2), 1_000_000) == pytest.approx(0.59e-3)
    assert transfer_time_s(sw + 2 * read_round_trip_bytes(8), 1_000_000) < 1e-3
    # the whole body (25 servos) with two reads still fits well inside 12 ms at 1 Mbps
    assert transfer_time_s(sync_write_bytes(25, 4) + 2 * read_round_trip_bytes(8),
                           1_000_000) == pytest.approx(1.77e-3)


def test_unit_conversions() -> None:
    assert rad_to_units(0.0) == 512
    assert rad_to_units(math.radians(150.0)) == 1023  # clamped
    assert rad_to_units(-10.0) == 0 and rad_to_units(10.0) == 1023
    assert rad_to_units(0.3, offset_rad=0.1, direction=-1) == 473  # servo at -0.2 rad
    assert rad_to_units(-0.3, direction=-1) == rad_to_units(0.3)
    unit = math.radians(300.0) / 1023
    for rad in (-1.2, -0.31, 0.0, 0.42, 1.1):
        for off, direction in ((0.0, 1), (0.1, -1), (-0.05, 1)):
            back = units_to_rad(rad_to_units(rad, off, direction), off, direction)
            assert abs(back - rad) <= unit / 2 + 1e-12
    assert speed_units(5.0) == 698 and speed_units(3.0) == 419  # 0x3FF = 70 rpm
    assert speed_units(0.0) == 1 and speed_units(100.0) == 1023  # never 0 = "uncontrolled"


def test_compliance_mapping_is_geometric_over_the_slope_levels() -> None:
    assert compliance_to_slope(0.0) == 32 and compliance_to_slope(1.0) == 254
    assert compliance_to_slope(-1.0) == 32 and compliance_to_slope(math.nan) == 32
    slopes = [compliance_to_slope(k / 30) for k in range(31)]
    assert slopes == sorted(slopes)
    # the servo uses the slope's highest bit: 32..63, 64..127, 128..254, a third of c each
    levels = {c: compliance_to_slope(c).bit_length() for c in (0.0, 0.3, 0.34, 0.66, 0.7)}
    assert levels == {0.0: 6, 0.3: 6, 0.34: 7, 0.66: 7, 0.7: 8}


def test_error_bits_and_load() -> None:
    assert error_flags(0) == ActuatorFlag.NONE
    assert error_flags(ERRBIT_ANGLE) == ActuatorFlag.POSITION_LIMIT
    assert error_flags(4 | ERRBIT_OVERLOAD) == ActuatorFlag.OVERHEAT | ActuatorFlag.OVERLOAD
    assert error_flags(ERRBIT_VOLTAGE | ERRBIT_RANGE | ERRBIT_CHECKSUM | 64) == 0
    assert load_fraction(1023) == pytest.approx(1.0)
    assert load_fraction(0x400 | 512) == pytest.approx(-0.5, abs=1e-3)
    assert load_fraction(0x400 | 512, direction=-1) == pytest.approx(0.5, abs=1e-3)


def test_default_drives_the_body_group(cfg: RobotConfig, table: ActuatorTable) -> None:
    dxl = DynamixelLink.from_config(cfg)
    assert dxl.driven_names == body_actuators(cfg)
    assert len(dxl.driven_names) == 25 and "eye_yaw_left" not in dxl.driven_names
    assert not dxl.is_open
    with pytest.raises(ValueError, match="no actuator"):
        DynamixelLink(table, make_board("/dev/null"), ["no_such_joint"])


def test_board_config_from_yaml(tmp_path) -> None:
    path = tmp_path / "robot.yaml"
    path.write_text(
        "board:\n"
        "  type: dynamixel\n"
        "  port: /dev/ttyUSB0\n"
        "  baud: 1000000\n"
        "  dynamixel:\n"
        "    reads_per_cycle: 3\n"
        "    read_timeout_s: 0.003\n"
        "    servos:\n"
        "      - {name: neck_yaw, offset_rad: 0.1, direction: -1}\n", encoding="utf-8")
    cfg = load_config(path)
    assert cfg.board.type == "dynamixel" and cfg.board.dynamixel.reads_per_cycle == 3
    assert cfg.board.dynamixel.servos == (DynamixelServo("neck_yaw", 0.1, -1),)
    dxl = DynamixelLink.from_config(cfg, ["neck_yaw", "neck_pitch"])
    assert dxl.driven_ids == (24, 25) and dxl.name == "dynamixel bus /dev/ttyUSB0"
    path.write_text("board: {dynamixel: {servos: [{name: nope}]}}\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="no actuator 'nope'"):
        load_config(path)


# --- the emulator, through the SDK directly -------------------------------------------------

def test_emulator_answers_the_sdk(emu: DxlBusEmulator, ids: dict[str, int]) -> None:
    port = sdk.PortHandler(emu.port)
    assert port.openPort() and port.setBaudRate(57600)
    ph = sdk.PacketHandler(1.0)
    try:
        ident = ids["neck_yaw"]
        for _ in range(3):  # the SDK waits only 34 ms; a loaded machine can miss one window
            model, result, error = ph.ping(port, ident)
            if result == sdk.COMM_SUCCESS:
                break
        assert (model, result, error) == (117, sdk.COMM_SUCCESS, 0)
        _, result, _ = ph.ping(port, 99)  # nobody there
        assert result == sdk.COMM_RX_TIMEOUT
        assert ph.write2ByteTxRx(port, ident, 8, 600) == (sdk.COMM_SUCCESS, 0)  # CCW limit
        result, error = ph.write2ByteTxRx(port, ident, 30, 700)  # beyond it
        assert result == sdk.COMM_SUCCESS and error & ERRBIT_ANGLE
        assert emu.goal(ident) == 600
        _, result, error = ph.readTxRx(port, ident, 45, 10)
        assert result == sdk.COMM_SUCCESS and error & ERRBIT_RANGE
        bad = bytearray(instruction_packet(ident, 1))
        bad[-1] ^= 0x55
        port.writePort(bytes(bad))
        port.setPacketTimeoutMillis(1000)
        reply, result = ph.rxPacket(port)
        assert result == sdk.COMM_SUCCESS and reply[4] & ERRBIT_CHECKSUM
        assert emu.bad_checksums == 1
    finally:
        port.closePort()


# --- the link -------------------------------------------------------------------------------

def test_sync_write_packets_carry_converted_goals_and_speeds(
        link: DynamixelLink, emu: DxlBusEmulator, table: ActuatorTable,
        ids: dict[str, int]) -> None:
    targets = {"spine_yaw": 0.5, "spine_pitch": 0.2, "neck_yaw": 0.3, "neck_pitch": -0.4,
               "spine_roll": 5.0}  # beyond its 0.3 rad limit: clamped
    written = link.send(7, command(table, **targets))
    # first command: slopes (29 bytes), goals and speeds (43), then torque on (22)
    assert written == sync_write_bytes(7, 2) + sync_write_bytes(7, 4) + sync_write_bytes(7, 1)
    assert emu.wait_for(lambda: len(sync_writes(emu, 24)) == 1)
    (goal_packet,) = sync_writes(emu, 30)
    raw = goal_packet.raw
    assert len(raw) == 43 and raw[:2] == b"\xff\xff" and raw[2] == 0xFE and raw[4] == 0x83
    assert raw[-1] == checksum(raw[2:-1]) and raw[3] == len(raw) - 4
    params = goal_packet.params
    assert params[:2] == bytes((30, 4))
    entries = {params[k]: params[k + 1:k + 5] for k in range(2, len(params), 5)}
    assert list(entries) == [ids[n] for n in NAMES]
    goal = {i: e[0] | e[1] << 8 for i, e in entries.items()}
    speed = {i: e[2] | e[3] << 8 for i, e in entries.items()}
    assert goal[ids["neck_yaw"]] == 473  # direction -1, offset 0.1 rad: servo at -0.2 rad
    assert goal[ids["spine_pitch"]] == rad_to_units(0.2 - 0.05)
    assert goal[ids["spine_yaw"]] == 512 + round(0.5 / (math.radians(300) / 1023))
    assert goal[ids["spine_roll"]] == rad_to_units(0.3)
    assert goal[ids["left_hip_yaw"]] == 512
    assert speed[ids["spine_yaw"]] == 419 and speed[ids["left_hip_yaw"]] == 698  # 3, 5 rad/s
    assert speed[ids["neck_yaw"]] == 837  # 6 rad/s
    for name in NAMES:
        assert emu.goal(ids[name]) == goal[ids[name]] and emu.torque(ids[name])
    # later commands with the same compliance: one sync write of 43 bytes each
    assert link.send(8, command(table, neck_yaw=0.1)) == 43
    assert emu.wait_for(lambda: len(sync_writes(emu, 30)) == 2)
    assert len(sync_writes(emu, 28)) == 1 and len(sync_writes(emu, 24)) == 1
    assert link.poll(0.0)[0].echo_seq == 8


def test_compliance_change_sends_slopes(link: DynamixelLink, emu: DxlBusEmulator,
                                        table: ActuatorTable, ids: dict[str, int]) -> None:
    link.send(0, command(table, compliance=0.0))
    assert emu.wait_for(lambda: len(sync_writes(emu, 28)) == 1)
    assert emu.read(ids["neck_yaw"], 28, 1) == 32
    link.send(1, command(table, compliance=1.0))
    assert emu.wait_for(lambda: len(sync_writes(emu, 28)) == 2)
    (_, soft) = sync_writes(emu, 28)
    assert soft.params[:2] == bytes((28, 2)) and soft.params[3:5] == bytes((254, 254))
    assert emu.wait_for(lambda: emu.read(ids["neck_yaw"], 28, 2) == 254 | 254 << 8)
    link.send(2, command(table, compliance=1.0))
    link.send(3, command(table, compliance=1.0))
    assert emu.wait_for(lambda: len(sync_writes(emu, 30)) == 4)
    assert len(sync_writes(emu, 28)) == 2


def test_servos_move_towards_goals_and_reads_go_round_robin(
        link: DynamixelLink, emu: DxlBusEmulator, table: ActuatorTable,
        ids: dict[str, int]) -> None:
    warm_up = [p.ident for p in emu.packets(INST_READ)]
    assert warm_up == [ids[n] for n in NAMES]  # open() reads every servo once
    targets = {"spine_yaw": 1.0, "neck_yaw": -0.5, "neck_pitch": 0.6, "left_hip_yaw": -0.7}
    cmd = command(table, **targets)
    link.send(0, cmd)
    first = link.poll(0.0)[0]
    assert len(first.positions_rad) == table.size
    reads = [p.ident for p in emu.packets(INST_READ)][len(warm_up):]
    assert reads == [ids["spine_yaw"], ids["spine_pitch"]]  # two reads a poll
    spine_yaw = [first.positions_rad[table.index("spine_yaw")]]
    status = first
    for seq in range(1, 2000):
        status = link.poll(float(seq))[0]
        link.send(seq, cmd)
        spine_yaw.append(status.positions_rad[table.index("spine_yaw")])
        if all(abs(status.positions_rad[table.index(n)] - rad) < 0.01
               for n, rad in targets.items()):
            break
        time.sleep(0.002)
    for name, rad in targets.items():
        assert status.positions_rad[table.index(name)] == pytest.approx(rad, abs=0.01)
        assert status.flags[table.index(name)] == ActuatorFlag.NONE
    assert spine_yaw == sorted(spine_yaw)  # moving towards the goal, never past it
    reads = [p.ident for p in emu.packets(INST_READ)][len(warm_up):]
    order = [ids[n] for n in NAMES]
    assert reads[:21] == order * 3  # round-robin over the driven servos
    assert link.counts()["retries"] == 0 and link.counts()["no_response"] == 0


def test_error_bits_map_to_flags(link: DynamixelLink, emu: DxlBusEmulator,
                                 table: ActuatorTable, ids: dict[str, int]) -> None:
    emu.set_error(ids["spine_yaw"], ERRBIT_OVERLOAD | ERRBIT_ANGLE)
    emu.set_temperature(ids["neck_pitch"], 90)  # above its 80 C limit: overheat bit
    emu.set_error(ids["spine_roll"], ERRBIT_VOLTAGE)
    emu.set_load(ids["neck_yaw"], -0.5)  # CW load on a servo mounted reversed
    status = poll_cycle(link, 4)  # 8 reads: every servo at least once
    flags = {n: status.flags[table.index(n)] for n in NAMES}
    assert flags["spine_yaw"] == ActuatorFlag.OVERLOAD | ActuatorFlag.POSITION_LIMIT | \
        ActuatorFlag.RELAXED  # no command yet: torque off
    assert flags["neck_pitch"] == ActuatorFlag.OVERHEAT | ActuatorFlag.RELAXED
    assert flags["spine_roll"] == flags["left_hip_yaw"] == ActuatorFlag.RELAXED
    assert status.temperature_c[table.index("neck_pitch")] == 90.0
    assert status.temperature_c[table.index("spine_yaw")] == 35.0
    assert status.load[table.index("neck_yaw")] == pytest.approx(0.5, abs=1e-3)
    counts = link.counts()
    assert counts["error_voltage"] >= 1 and counts["status_errors"] >= 3
    emu.set_error(ids["spine_yaw"], 0)
    link.send(1, command(table))
    status = poll_cycle(link, 4)
    assert status.flags[table.index("spine_yaw")] == ActuatorFlag.NONE


def test_dropped_replies_retry_then_flag_no_response(
        table: ActuatorTable, emu: DxlBusEmulator, ids: dict[str, int]) -> None:
    dxl = DynamixelLink(table, make_board(emu.port, reads=1, retries=2, timeout_s=0.1), NAMES)
    dxl.open()
    try:
        known = dxl.poll(0.0)[0]  # reads spine_yaw
        emu.drop_replies(ids["spine_pitch"])
        before = dxl.counts()
        status = dxl.poll(1.0)[0]  # reads spine_pitch: three tries, then NO_RESPONSE
        after = dxl.counts()
        assert after["rx_timeout"] - before["rx_timeout"] == 3
        assert after["retries"] - before["retries"] == 2
        assert after["no_response"] - before["no_response"] == 1
        k = table.index("spine_pitch")
        assert status.flags[k] & ActuatorFlag.NO_RESPONSE
        assert status.positions_rad[k] == known.positions_rad[k]  # the last good reading
        for name in NAMES:
            if name != "spine_pitch":
                assert not status.flags[table.index(name)] & ActuatorFlag.NO_RESPONSE
        before = dxl.counts()
        poll_cycle(dxl, len(NAMES))  # a silent servo gets one try a turn, not three
        assert dxl.counts()["rx_timeout"] - before["rx_timeout"] == 1
        emu.drop_replies(ids["spine_pitch"], False)
        status = poll_cycle(dxl, len(NAMES))
        assert not status.flags[k] & ActuatorFlag.NO_RESPONSE
    finally:
        dxl.close()


def test_servo_that_never_answers(table: ActuatorTable, ids: dict[str, int]) -> None:
    with DxlBusEmulator([ids[n] for n in NAMES if n != "neck_pitch"]) as bus:
        dxl = DynamixelLink(table, make_board(bus.port, retries=0, timeout_s=0.05), NAMES)
        dxl.open()
        try:
            cmd = command(table, neck_pitch=0.2)
            dxl.send(0, cmd)
            status = poll_cycle(dxl, 4)
            k = table.index("neck_pitch")
            assert status.flags[k] == ActuatorFlag.NO_RESPONSE
            assert status.positions_rad[k] == 0.2  # the last target stands in
            assert math.isnan(status.temperature_c[k])
        finally:
            dxl.close()


def test_corrupted_reply_is_counted_and_retried(link: DynamixelLink, emu: DxlBusEmulator,
                                                table: ActuatorTable,
                                                ids: dict[str, int]) -> None:
    emu.corrupt_next_reply(ids["spine_yaw"])
    status = link.poll(0.0)[0]  # reads spine_yaw first
    counts = link.counts()
    assert counts["rx_corrupt"] == 1 and counts["retries"] == 1
    assert emu.replies_corrupted == 1
    assert not status.flags[table.index("spine_yaw")] & ActuatorFlag.NO_RESPONSE


def test_relax_turns_torque_off_and_back_on(link: DynamixelLink, emu: DxlBusEmulator,
                                            table: ActuatorTable, ids: dict[str, int]) -> None:
    link.send(0, command(table, neck_yaw=0.2))
    assert emu.wait_for(lambda: all(emu.torque(i) for i in ids.values()))
    goal_writes = len(sync_writes(emu, 30))
    written = link.send(1, command(table, relax=True))
    assert written == sync_write_bytes(7, 1)
    assert emu.wait_for(lambda: not any(emu.torque(i) for i in ids.values()))
    assert len(sync_writes(emu, 30)) == goal_writes  # relaxing sends no goals
    status = link.poll(1.0)[0]
    assert all(status.flags[table.index(n)] & ActuatorFlag.RELAXED for n in NAMES)
    link.send(2, command(table, neck_yaw=0.2))
    assert emu.wait_for(lambda: all(emu.torque(i) for i in ids.values()))
    last_goal = sync_writes(emu, 30)[-1]
    last_torque = sync_writes(emu, 24)[-1]
    log = emu.packets(INST_SYNC_WRITE)
    assert log.index(last_goal) < log.index(last_torque)  # goals first: no jump to old ones
    status = link.poll(2.0)[0]
    assert not any(status.flags[table.index(n)] & ActuatorFlag.RELAXED for n in NAMES)


def test_undriven_actuators_report_their_targets(link: DynamixelLink,
                                                 table: ActuatorTable) -> None:
    status = link.poll(0.0)[0]
    knee = table.index("left_knee_pitch")
    assert status.positions_rad[knee] == table.neutral_rad[knee]
    assert status.flags[knee] == ActuatorFlag.NO_RESPONSE
    link.send(0, command(table, left_knee_pitch=1.0, eye_yaw_left=9.0))
    status = link.poll(1.0)[0]
    assert status.positions_rad[knee] == 1.0
    eye = table.index("eye_yaw_left")
    assert status.positions_rad[eye] == table.max_rad[eye]  # clamped to its limit
    assert status.flags[eye] == ActuatorFlag.NO_RESPONSE
    assert math.isnan(status.load[eye])


def test_missing_port_names_the_port(table: ActuatorTable) -> None:
    dxl = DynamixelLink(table, make_board("/dev/ttyDXL-missing-7"), NAMES)
    with pytest.raises(LinkError, match="/dev/ttyDXL-missing-7") as err:
        dxl.open()
    assert "\n" not in str(err.value) and not dxl.is_open
    with pytest.raises(LinkError, match="not open"):
        dxl.poll(0.0)
    with pytest.raises(LinkError, match="baud"):
        DynamixelLink(table, make_board("/dev/ttyDXL-missing-7", baud=12345), NAMES).open()


def test_vanished_port_raises_link_error(table: ActuatorTable, ids: dict[str, int]) -> None:
    bus = DxlBusEmulator(ids.values()).start()
    dxl = DynamixelLink(table, make_board(bus.port), NAMES)
    try:
        dxl.open()
        dxl.send(0, command(table))
        bus.stop()  # the adapter is unplugged
        with pytest.raises(LinkError, match=bus.port):
            for seq in range(1, 50):  # the first write may still land in the tty buffer
                dxl.send(seq, command(table))
                dxl.poll(float(seq))
        assert not dxl.is_open
    finally:
        dxl.close()
        bus.stop()


def test_missing_sdk_is_a_link_error(table: ActuatorTable,
                                     monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "dynamixel_sdk", None)  # makes the import fail
    with pytest.raises(LinkError) as err:
        DynamixelLink(table, make_board("/dev/ttyUSB0"), NAMES).open()
    assert str(err.value) == MISSING_SDK


# --- lockstep on a virtual clock ----------------------------------------------------------

def test_servo_motion_follows_virtual_time(table: ActuatorTable, ids: dict[str, int]) -> None:
    clock = VirtualClock(0.0)
    with DxlBusEmulator(ids.values(), clock=clock) as bus:
        dxl = DynamixelLink(table, make_board(bus.port, reads=len(NAMES)), NAMES)
        with dxl:
            dxl.send(0, command(table, spine_yaw=1.0))
            still = [dxl.poll(clock.now())[0] for _ in range(5)]  # real time, no virtual
            k = table.index("spine_yaw")
            assert all(s.positions_rad[k] == 0.0 for s in still)
            clock.advance(0.1)
            moved = dxl.poll(clock.now())[0].positions_rad[k]
            clock.advance(1.0)
            there = dxl.poll(clock.now())[0].positions_rad[k]
    per_s = speed_units(table.max_speed_rad_s[k]) * UNITS_PER_S_PER_SPEED_UNIT
    assert moved == units_to_rad(round(POSITION_CENTRE + per_s * 0.1))  # 0.1 s at its speed
    assert there == units_to_rad(rad_to_units(1.0))  # then at the goal


def lockstep_loop(table: ActuatorTable, ids: dict[str, int], cycles: int = 120):
    """The control loop drives the backend against the bus emulator, both on one virtual
    clock; what the controller reads each cycle, and the link's counts."""
    clock = VirtualClock(0.0)
    seen: list[tuple[float, tuple[float, ...]]] = []
    targets = {"spine_yaw": 1.0, "neck_yaw": -0.5, "neck_pitch": 0.6, "left_hip_yaw": -0.7}

    def controller(state: LoopState) -> JointCommand:
        if state.status is not None:
            seen.append((state.stamp_s, state.status.positions_rad))
        return command(table, **targets)

    with DxlBusEmulator(ids.values(), clock=clock) as bus:
        # the SDK waits in real time: up to 1 s, so that a machine busy with other work (a
        # bus thread not scheduled for a quarter second) retries no read of this lockstep
        dxl = DynamixelLink(table, make_board(bus.port, timeout_s=1.0), NAMES)
        loop = ControlLoop(dxl, table, clock, PERIOD, controller)
        stats = loop.run(cycles=cycles)  # then back to neutral, on the same clock
        end = (bus.position(ids["spine_yaw"]), clock.now())
    return seen, dxl.counts(), stats, end


def test_loop_and_bus_run_in_lockstep_on_a_virtual_clock(table: ActuatorTable,
                                                         ids: dict[str, int]) -> None:
    first = lockstep_loop(table, ids)
    second = lockstep_loop(table, ids)
    seen, counts, stats, end = first
    assert seen == second[0] and end == second[3]  # the same readings, cycle by cycle
    assert counts["retries"] == 0 and counts["no_response"] == 0
    assert stats.cycles == 120 and stats.missed == 0
    assert [t for t, _ in seen] == pytest.approx([k * PERIOD for k in range(120)])
    k = table.index("spine_yaw")
    trail = [p[k] for _, p in seen]
    assert trail == sorted(trail) and trail[-1] == pytest.approx(1.0, abs=0.01)
    per_s = table.max_speed_rad_s[k]  # reached no faster than its top speed allows
    reached = next(t for t, p in seen if abs(p[k] - 1.0) < 0.01)
    assert reached >= 1.0 / per_s - PERIOD
    assert end[0] == POSITION_CENTRE  # walked back to neutral
