"""The serial protocol between the main computer and the controller board (docs/protocol.md).

Frame, all multi-byte fields little-endian:

    sync 0xA5 0x5A | length u16 | type u8 | seq u8 | payload | crc u16

``length`` counts type, seq and payload; the CRC is CRC-16/CCITT-FALSE (``binascii.crc_hqx``
with initial value 0xFFFF) over length, type, seq and payload. The decoder never raises on
bad bytes: it skips garbage to the next sync, rejects bad lengths and CRCs (then resumes one
byte after the rejected sync), counts every kind of error and recovers at the next good frame.
"""

from __future__ import annotations

import binascii
import functools
import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass, field, fields

from hardware.joints import ActuatorFlag, BoardFlag, JointCommand, JointStatus

SYNC = b"\xa5\x5a"
TYPE_COMMAND = 0x01
TYPE_STATUS = 0x81
MAX_PAYLOAD = 1024
HEADER = 6  # sync, length, type, seq
OVERHEAD = HEADER + 2  # plus the CRC

POSITION_UNIT_RAD = 1e-4  # int16 position = round(rad / 1e-4): +-3.2767 rad
COMPLIANCE_STEPS = 255  # u8 compliance = round(c * 255), c in [0, 1]
COMMAND_FLAG_RELAX = 0x01
_UNCLAMPED_RAD = 3.2  # positions within +-this round to within the i16 range unclamped

_CMD_ITEM = struct.Struct("<hB")
_STATUS_ITEM = struct.Struct("<hBBb")
_CRC = struct.Struct("<H")
# the flags a status can carry, by their bits (decoded per actuator every cycle)
_ACTUATOR_FLAGS = tuple(ActuatorFlag(bits) for bits in range(0x20))
_BOARD_FLAGS = tuple(BoardFlag(bits) for bits in range(0x04))


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``data``."""
    return binascii.crc_hqx(data, 0xFFFF)


def encode_frame(frame_type: int, seq: int, payload: bytes) -> bytes:
    """One frame around ``payload``."""
    _check_payload(len(payload))
    return _frame(struct.pack("<HBB", len(payload) + 2, frame_type, seq & 0xFF) + payload)


def _check_payload(size: int) -> None:
    if size > MAX_PAYLOAD:
        raise ValueError(f"payload of {size} bytes exceeds {MAX_PAYLOAD}")


def frame_size(payload_len: int) -> int:
    return OVERHEAD + payload_len


def _position(rad: float) -> int:
    if not math.isfinite(rad):
        raise ValueError("positions sent to the board must be finite")
    return max(-32768, min(32767, round(rad / POSITION_UNIT_RAD)))


def _positions(rads: Sequence[float]) -> list[int]:
    """``_position`` of each of ``rads`` in one pass (the 12 ms loop encodes every cycle)."""
    if not all(map(math.isfinite, rads)):
        raise ValueError("positions sent to the board must be finite")
    unit = POSITION_UNIT_RAD
    if rads and min(rads) >= -_UNCLAMPED_RAD and max(rads) <= _UNCLAMPED_RAD:
        return [round(rad / unit) for rad in rads]  # all well inside the i16 range
    return [max(-32768, min(32767, round(rad / unit))) for rad in rads]


def _clamped_rounds(values: Sequence[float], scale: float, lo: int, hi: int) -> list[int]:
    """``max(lo, min(hi, round(v * scale)))`` of each value (no clamping needed when all lie
    within [lo, hi] / scale, the usual case)."""
    if values and lo <= min(values) * scale and max(values) * scale <= hi:
        return [round(v * scale) for v in values]
    return [max(lo, min(hi, round(v * scale))) for v in values]


@functools.lru_cache(maxsize=16)
def _record(head: str, item: str, n: int) -> struct.Struct:
    """The struct of a whole frame body or payload: ``head`` then ``n`` times ``item``."""
    return struct.Struct("<" + head + item * n)


def _frame(body: bytes) -> bytes:
    """The frame of ``body`` (length, type, seq and payload): sync, body, its CRC."""
    return SYNC + body + _CRC.pack(crc16(body))


def encode_command(seq: int, cmd: JointCommand) -> bytes:
    """A command frame: flags u8, count u8, then per actuator target i16 and compliance u8."""
    n = len(cmd.targets_rad)
    if len(cmd.compliance) != n or n > 255:
        raise ValueError("one compliance per target, at most 255 actuators")
    steps = COMPLIANCE_STEPS
    items: list[int] = [0] * (2 * n)
    items[0::2] = _positions(cmd.targets_rad)
    # one level per distinct compliance (usually one for all actuators)
    level = {comp: round(min(max(comp, 0.0), 1.0) * steps) for comp in set(cmd.compliance)}
    items[1::2] = [level[comp] for comp in cmd.compliance]
    body = _record("HBBBB", "hB", n).pack(command_payload_size(n) + 2, TYPE_COMMAND, seq & 0xFF,
                                          COMMAND_FLAG_RELAX if cmd.relax else 0, n, *items)
    return _frame(body)


def command_payload_size(n: int) -> int:
    return 2 + _CMD_ITEM.size * n


def decode_command(payload: bytes) -> JointCommand | None:
    """The command in a payload, or None if the payload is malformed."""
    if len(payload) < 2:
        return None
    flags, n = payload[0], payload[1]
    if len(payload) != command_payload_size(n):
        return None
    targets, comps = [], []
    for pos, level in _CMD_ITEM.iter_unpack(payload[2:]):
        targets.append(pos * POSITION_UNIT_RAD)
        comps.append(level / COMPLIANCE_STEPS)
    return JointCommand(tuple(targets), tuple(comps), bool(flags & COMMAND_FLAG_RELAX))


def encode_status(
    seq: int,
    echo_seq: int,
    board_flags: int,
    positions_rad: Sequence[float],
    flags: Sequence[int],
    temperature_c: Sequence[float],
    load: Sequence[float],
) -> bytes:
    """A status frame: board flags u8, echoed command seq u8, count u8, then per actuator
    position i16, flags u8, temperature u8 (deg C) and load i8 (percent of maximum torque)."""
    n = len(positions_rad)
    k = min(n, len(flags), len(temperature_c), len(load))
    if k < n:  # a series shorter than the positions: as many items as the shortest has
        positions_rad, flags, temperature_c, load = (
            v[:k] for v in (positions_rad, flags, temperature_c, load))
    items: list[int] = [0] * (4 * k)
    items[0::4] = _positions(positions_rad)
    items[1::4] = [int(flag) & 0xFF for flag in flags]
    items[2::4] = _clamped_rounds(temperature_c, 1.0, 0, 255)
    items[3::4] = _clamped_rounds(load, 100.0, -100, 100)
    size = status_payload_size(k)
    _check_payload(size)
    body = _record("HBBBBB", "hBBb", k).pack(size + 2, TYPE_STATUS, seq & 0xFF,
                                             board_flags & 0xFF, echo_seq & 0xFF, n, *items)
    return _frame(body)


def status_payload_size(n: int) -> int:
    return 3 + _STATUS_ITEM.size * n


def decode_status(payload: bytes, seq: int, stamp_s: float) -> JointStatus | None:
    """The status in a payload, or None if the payload is malformed."""
    if len(payload) < 3:
        return None
    board_flags, echo, n = payload[0], payload[1], payload[2]
    if len(payload) != status_payload_size(n):
        return None
    values = _record("3x", "hBBb", n).unpack(payload)
    unit = POSITION_UNIT_RAD
    return JointStatus(stamp_s, seq, echo, _BOARD_FLAGS[board_flags & 0x03],
                       tuple([p * unit for p in values[0::4]]),
                       tuple([_ACTUATOR_FLAGS[f & 0x1F] for f in values[1::4]]),
                       tuple([float(t) for t in values[2::4]]),
                       tuple([ld / 100.0 for ld in values[3::4]]))


@dataclass(frozen=True)
class Frame:
    """A frame that passed the length and CRC checks."""

    frame_type: int
    seq: int
    payload: bytes


@dataclass
class DecoderCounts:
    """Everything the decoder saw, by kind."""

    frames: int = 0
    garbage_bytes: int = 0
    bad_length: int = 0
    bad_crc: int = 0
    bad_payload: int = 0
    unknown_type: int = 0

    def errors(self) -> int:
        return self.bad_length + self.bad_crc + self.bad_payload + self.unknown_type

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass
class StreamDecoder:
    """Turns a byte stream into frames; never raises on bad input.

    ``max_payload`` bounds the lengths accepted: a side that knows the size of the frames it
    expects (the host: status frames for its actuators) sets it, so a corrupted length is
    rejected at once instead of holding back the frames behind it.
    """

    max_payload: int = MAX_PAYLOAD
    counts: DecoderCounts = field(default_factory=DecoderCounts)
    _buf: bytearray = field(default_factory=bytearray)

    def feed(self, data: bytes) -> list[Frame]:
        """Frames completed by ``data``; partial frames wait for the next call."""
        buf = self._buf
        buf += data
        out: list[Frame] = []
        while True:
            start = buf.find(SYNC)
            if start < 0:
                keep = 1 if buf[-1:] == SYNC[:1] else 0  # a sync split across reads
                self.counts.garbage_bytes += len(buf) - keep
                del buf[: len(buf) - keep]
                return out
            if start:
                self.counts.garbage_bytes += start
                del buf[:start]
            if len(buf) < 4:
                return out
            length = buf[2] | (buf[3] << 8)
            if length < 2 or length > self.max_payload + 2:
                self.counts.bad_length += 1
                self._skip_sync(buf)
                continue
            total = 4 + length + 2
            if len(buf) < total:
                return out
            body = bytes(buf[2 : 4 + length])
            crc = buf[4 + length] | (buf[5 + length] << 8)
            if crc != crc16(body):
                self.counts.bad_crc += 1
                self._skip_sync(buf)
                continue
            out.append(Frame(body[2], body[3], body[4:]))
            self.counts.frames += 1
            del buf[:total]

    def _skip_sync(self, buf: bytearray) -> None:
        self.counts.garbage_bytes += 1
        del buf[:1]

    def pending(self) -> int:
        """Bytes held back waiting for the rest of a frame."""
        return len(self._buf)

    def statuses(self, data: bytes, stamp_s: float) -> list[JointStatus]:
        """Feed ``data`` and decode its status frames (host side)."""
        out = []
        for frame in self.feed(data):
            if frame.frame_type != TYPE_STATUS:
                self.counts.unknown_type += 1
                continue
            status = decode_status(frame.payload, frame.seq, stamp_s)
            if status is None:
                self.counts.bad_payload += 1
            else:
                out.append(status)
        return out

    def commands(self, data: bytes) -> list[tuple[int, JointCommand]]:
        """Feed ``data`` and decode its command frames (board side), with their seq."""
        out = []
        for frame in self.feed(data):
            if frame.frame_type != TYPE_COMMAND:
                self.counts.unknown_type += 1
                continue
            cmd = decode_command(frame.payload)
            if cmd is None:
                self.counts.bad_payload += 1
            else:
                out.append((frame.seq, cmd))
        return out
