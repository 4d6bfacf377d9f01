"""One emulated DX-117 servo of ``hardware.emulators.dxl_bus``: its control table (the
addresses of Protocol 1.0), the error bits it reports and its motion towards the goal at the
moving speed; and the packet framing (FF FF id len instr params checksum) both ends use."""

from __future__ import annotations

from hardware.dynamixel import (
    ADDR_CW_COMPLIANCE_SLOPE,
    ADDR_GOAL_POSITION,
    ADDR_MODEL_NUMBER,
    ADDR_MOVING_SPEED,
    ADDR_PRESENT_POSITION,
    ADDR_TORQUE_ENABLE,
    ERRBIT_ANGLE,
    ERRBIT_OVERHEAT,
    ERRBIT_VOLTAGE,
    POSITION_CENTRE,
    POSITION_MAX,
    SPEED_MAX,
)

BROADCAST_ID = 0xFE
INST_PING = 0x01
INST_READ = 0x02
INST_WRITE = 0x03
INST_SYNC_WRITE = 0x83

TABLE_SIZE = 50
ADDR_ID = 3
ADDR_RETURN_DELAY = 5
ADDR_CW_ANGLE_LIMIT = 6
ADDR_CCW_ANGLE_LIMIT = 8
ADDR_TEMPERATURE_LIMIT = 11
ADDR_VOLTAGE_LOW = 12
ADDR_VOLTAGE_HIGH = 13
ADDR_STATUS_RETURN_LEVEL = 16
ADDR_PRESENT_SPEED = 38
ADDR_PRESENT_LOAD = 40
ADDR_PRESENT_VOLTAGE = 42
ADDR_PRESENT_TEMPERATURE = 43
ADDR_MOVING = 46
SETTLE_ID = 0xFD  # the settle marker's id: no servo of an emulated bus may have it
_READ_ONLY = range(ADDR_PRESENT_POSITION, ADDR_MOVING + 1)  # present values: the servo's own

# moving speed unit (70 rpm / 1023) in position units (300 deg / 1023) per second
UNITS_PER_S_PER_SPEED_UNIT = 70.0 * 360.0 / 60.0 / 300.0


def checksum(body: bytes) -> int:
    """Protocol 1.0 checksum of id, length, instruction/error and parameters."""
    return ~sum(body) & 0xFF


def instruction_packet(ident: int, instruction: int, params: bytes = b"") -> bytes:
    """An instruction packet, as a master sends it."""
    body = bytes((ident, len(params) + 2, instruction)) + params
    return b"\xff\xff" + body + bytes((checksum(body),))


SETTLE_PACKET = instruction_packet(SETTLE_ID, 0x00)  # no instruction: never on a real bus


def status_packet(ident: int, error: int, params: bytes = b"") -> bytes:
    """A status packet, as a servo answers."""
    return instruction_packet(ident, error, params)


class Dx117:
    """One DX-117: its control table and the exact (float) position behind it."""

    def __init__(self, ident: int, model_number: int, temperature_c: int) -> None:
        t = bytearray(TABLE_SIZE)
        t[ADDR_MODEL_NUMBER:2] = model_number.to_bytes(2, "little")
        t[2], t[ADDR_ID], t[4], t[ADDR_RETURN_DELAY] = 0x1C, ident, 1, 250
        t[ADDR_CCW_ANGLE_LIMIT:10] = POSITION_MAX.to_bytes(2, "little")
        t[ADDR_TEMPERATURE_LIMIT], t[ADDR_VOLTAGE_LOW], t[ADDR_VOLTAGE_HIGH] = 80, 60, 190
        t[14:16] = (1023).to_bytes(2, "little")  # max torque
        t[ADDR_STATUS_RETURN_LEVEL], t[17], t[18] = 2, 4, 4
        t[26], t[27] = 0, 1  # compliance margins
        t[ADDR_CW_COMPLIANCE_SLOPE], t[ADDR_CW_COMPLIANCE_SLOPE + 1] = 32, 32
        t[ADDR_GOAL_POSITION:32] = POSITION_CENTRE.to_bytes(2, "little")
        t[34:36] = (1023).to_bytes(2, "little")  # torque limit
        t[ADDR_PRESENT_VOLTAGE], t[ADDR_PRESENT_TEMPERATURE] = 120, temperature_c
        t[48:50] = (32).to_bytes(2, "little")  # punch
        self.ident = ident
        self.table = t
        self.position = float(POSITION_CENTRE)
        self.injected_error = 0
        self.angle_error = False
        self.drop = False
        self._publish(0.0)

    def word(self, address: int) -> int:
        return self.table[address] | (self.table[address + 1] << 8)

    def error(self) -> int:
        t = self.table
        bits = self.injected_error | (ERRBIT_ANGLE if self.angle_error else 0)
        if t[ADDR_PRESENT_TEMPERATURE] > t[ADDR_TEMPERATURE_LIMIT]:
            bits |= ERRBIT_OVERHEAT
        if not t[ADDR_VOLTAGE_LOW] <= t[ADDR_PRESENT_VOLTAGE] <= t[ADDR_VOLTAGE_HIGH]:
            bits |= ERRBIT_VOLTAGE
        return bits

    def write(self, address: int, data: bytes) -> None:
        for k, value in enumerate(data):
            if address + k not in _READ_ONLY:
                self.table[address + k] = value
        if address <= ADDR_GOAL_POSITION + 1 and address + len(data) > ADDR_GOAL_POSITION:
            goal = self.word(ADDR_GOAL_POSITION)
            cw, ccw = self.word(ADDR_CW_ANGLE_LIMIT), self.word(ADDR_CCW_ANGLE_LIMIT)
            self.angle_error = not cw <= goal <= ccw
            if self.angle_error:  # out of the angle limits: flag it, go to the limit
                goal = min(max(goal, cw), ccw)
                self.table[ADDR_GOAL_POSITION:32] = goal.to_bytes(2, "little")

    def step(self, dt: float) -> None:
        """Move towards the goal at the moving speed (0 means top speed) if torque is on."""
        velocity = 0.0
        if self.table[ADDR_TORQUE_ENABLE]:
            speed = self.word(ADDR_MOVING_SPEED) & 0x3FF or SPEED_MAX
            gap = self.word(ADDR_GOAL_POSITION) - self.position
            reach = speed * UNITS_PER_S_PER_SPEED_UNIT * dt
            move = max(-reach, min(reach, gap))
            self.position += move
            velocity = speed if abs(gap) > reach else 0.0
            velocity = -velocity if gap < 0 else velocity
        self._publish(velocity)

    def _publish(self, velocity: float) -> None:
        t = self.table
        t[ADDR_PRESENT_POSITION:38] = round(self.position).to_bytes(2, "little")
        raw_speed = min(SPEED_MAX, round(abs(velocity))) | (0x400 if velocity < 0 else 0)
        t[ADDR_PRESENT_SPEED:40] = raw_speed.to_bytes(2, "little")
        t[ADDR_MOVING] = 1 if velocity else 0
