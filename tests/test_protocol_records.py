"""The whole-record encoders and decoder of ``hardware.protocol`` give exactly the bytes and
values of the straightforward field-by-field code they replaced (docs/protocol.md)."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.joints import ActuatorFlag, BoardFlag, JointCommand, JointStatus
from hardware.protocol import (
    COMMAND_FLAG_RELAX,
    COMPLIANCE_STEPS,
    MAX_PAYLOAD,
    POSITION_UNIT_RAD,
    TYPE_COMMAND,
    TYPE_STATUS,
    decode_status,
    encode_command,
    encode_frame,
    encode_status,
    frame_size,
    status_payload_size,
)


def _position(rad: float) -> int:
    return max(-32768, min(32767, round(rad / POSITION_UNIT_RAD)))


def command_by_field(seq: int, cmd: JointCommand) -> bytes:
    parts = [struct.pack("<BB", COMMAND_FLAG_RELAX if cmd.relax else 0, len(cmd.targets_rad))]
    for target, comp in zip(cmd.targets_rad, cmd.compliance):
        level = round(min(max(comp, 0.0), 1.0) * COMPLIANCE_STEPS)
        parts.append(struct.pack("<hB", _position(target), level))
    return encode_frame(TYPE_COMMAND, seq, b"".join(parts))


def status_by_field(seq, echo, board, pos, flags, temps, load) -> bytes:
    parts = [struct.pack("<BBB", board & 0xFF, echo & 0xFF, len(pos))]
    for p, f, t, ld in zip(pos, flags, temps, load):
        parts.append(struct.pack("<hBBb", _position(p), int(f) & 0xFF, max(0, min(255, round(t))),
                                 max(-100, min(100, round(ld * 100.0)))))
    return encode_frame(TYPE_STATUS, seq, b"".join(parts))


def decode_by_field(payload: bytes, seq: int, stamp_s: float) -> JointStatus:
    board, echo = payload[0], payload[1]
    pos, flg, temp, load = [], [], [], []
    for p, f, t, ld in struct.iter_unpack("<hBBb", payload[3:]):
        pos.append(p * POSITION_UNIT_RAD)
        flg.append(ActuatorFlag(f & 0x1F))
        temp.append(float(t))
        load.append(ld / 100.0)
    return JointStatus(stamp_s, seq, echo, BoardFlag(board & 0x03), tuple(pos), tuple(flg),
                       tuple(temp), tuple(load))


angle = st.floats(-4.0, 4.0, allow_nan=False)
unit = st.floats(-0.5, 1.5, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 300), st.lists(st.tuples(angle, unit), max_size=60), st.booleans())
def test_command_is_the_field_by_field_frame(seq: int, items, relax: bool) -> None:
    cmd = JointCommand(tuple(t for t, _ in items), tuple(c for _, c in items), relax)
    assert encode_command(seq, cmd) == command_by_field(seq, cmd)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 300), st.integers(0, 300), st.integers(0, 255),
       st.lists(st.tuples(angle, st.integers(0, 255), st.floats(-20.0, 300.0),
                          st.floats(-2.0, 2.0)), max_size=60))
def test_status_is_the_field_by_field_frame_and_decodes_the_same(seq, echo, board,
                                                                 items) -> None:
    pos, flags, temps, load = ([i[k] for i in items] for k in range(4))
    frame = encode_status(seq, echo, board, pos, flags, temps, load)
    assert frame == status_by_field(seq, echo, board, pos, flags, temps, load)
    payload = frame[6:-2]
    assert len(payload) == status_payload_size(len(items))
    got, want = decode_status(payload, seq, 1.5), decode_by_field(payload, seq, 1.5)
    assert got == want
    assert [type(f) for f in got.flags] == [type(f) for f in want.flags]
    assert type(got.board_flags) is type(want.board_flags)


def test_status_of_unequal_series_keeps_the_shortest_items() -> None:
    args = (1, 2, 0, [0.1, 0.2, 0.3], [0, 16], [35.0, 36.0, 37.0], [0.1, 0.2, 0.3])
    assert encode_status(*args) == status_by_field(*args)


def test_a_status_over_the_payload_limit_is_refused_as_the_frame_was() -> None:
    n = (MAX_PAYLOAD - 3) // 5 + 1  # one actuator too many for a frame
    args = (1, 1, 0, [0.0] * n, [0] * n, [35.0] * n, [0.0] * n)
    with pytest.raises(ValueError, match="exceeds"):
        encode_status(*args)
    with pytest.raises(ValueError, match="exceeds"):
        status_by_field(*args)
    assert len(encode_status(1, 1, 0, *([x] * (n - 1) for x in (0.0, 0, 35.0, 0.0)))) \
        == frame_size(status_payload_size(n - 1))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_positions_are_still_refused(bad: float) -> None:
    with pytest.raises(ValueError):
        encode_command(1, JointCommand((0.0, bad), (0.0, 0.0)))
    with pytest.raises(ValueError):
        encode_status(1, 1, 0, [bad], [0], [35.0], [0.0])
