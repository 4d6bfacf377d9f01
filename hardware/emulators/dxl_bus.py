"""A Dynamixel Protocol 1.0 bus of DX-117 servos behind a real pseudo-terminal, for tests.

The ROBOTIS SDK opens ``.port`` (the pty's slave end) as it would a USB adapter; a thread on
the master end parses instruction packets (FF FF id len instr params checksum, checksum =
~sum & 0xFF), keeps a control table per servo, moves each present position towards its goal
at the moving speed, and answers status packets (none for the broadcast id or Sync Write).
Hooks inject faults: error bits, dropped replies, a corrupted checksum, heat and load.

Servos move by the injected clock. On a ``VirtualClock`` the bus runs in lockstep with its
master: before each jump the clock settles the bus (a marker packet goes down the pty behind
what the master sent, and the clock waits until the bus has handled it), so a Sync Write,
which gets no answer, moves the servos from the time it was sent, the same on every run.
"""

from __future__ import annotations

import contextlib
import os
import select
import threading
import tty
from collections import Counter, deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from hardware.clock import Clock, IoTimeout, MonotonicClock
from hardware.dynamixel import (
    ADDR_GOAL_POSITION,
    ADDR_PRESENT_POSITION,
    ADDR_TORQUE_ENABLE,
    ERRBIT_CHECKSUM,
    ERRBIT_INSTRUCTION,
    ERRBIT_RANGE,
)
from hardware.emulators.dx117 import (
    ADDR_PRESENT_LOAD,
    ADDR_PRESENT_TEMPERATURE,
    ADDR_STATUS_RETURN_LEVEL,
    BROADCAST_ID,
    INST_PING,
    INST_READ,
    INST_SYNC_WRITE,
    INST_WRITE,
    SETTLE_ID,
    SETTLE_PACKET,
    TABLE_SIZE,
    Dx117,
    checksum,
    status_packet,
)


@dataclass(frozen=True)
class Packet:
    """One instruction packet the emulator received with a good checksum."""

    ident: int
    instruction: int
    params: bytes
    raw: bytes


class DxlBusEmulator:
    """Servos with the given ids on one bus; ``port`` is the device path for PortHandler.

    Use as a context manager (or ``start()`` / ``stop()``). All hooks are thread-safe."""

    def __init__(self, ids: Iterable[int], *, model_number: int = 117,
                 temperature_c: int = 35, clock: Clock | None = None,
                 settle_timeout_s: float = 2.0) -> None:
        self._servos = {i: Dx117(i, model_number, temperature_c) for i in ids}
        if SETTLE_ID in self._servos:
            raise ValueError(f"dxl bus emulator: id {SETTLE_ID} is its settle marker's")
        self.clock = clock or MonotonicClock()
        self.settle_timeout_s = settle_timeout_s
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # bytes pass unaltered: no echo, no CR/LF mapping
        os.set_blocking(self._master, False)
        self.port = os.ttyname(self._slave)
        self._wake_r, self._wake_w = os.pipe()
        self._lock = threading.Lock()
        self._settled = threading.Condition(self._lock)
        self._settle_write = threading.Lock()  # markers go out in the order of their tickets
        self._settles_asked = self._settles_seen = 0
        self._thread = threading.Thread(target=self._run, name="dxl-bus-emulator", daemon=True)
        self._buf = bytearray()
        self._last_step = self.clock.now()
        self._partial = IoTimeout(0.0)  # of a packet begun: its bytes arrive in real time
        self._log: deque[Packet] = deque(maxlen=4096)
        self._corrupt: list[int | None] = []
        self._closed = False
        self.packets_received: Counter[int] = Counter()  # good packets by instruction
        self.bad_checksums = 0
        self.replies_sent = 0
        self.replies_dropped = 0
        self.replies_corrupted = 0

    # --- life cycle -----------------------------------------------------------------------

    def start(self) -> DxlBusEmulator:
        self._thread.start()
        self.clock.attach(self.settle)
        return self

    def stop(self) -> None:
        """Stop the thread and close the pty: the SDK's port then fails as if unplugged."""
        if self._closed:
            return
        self._closed = True
        self.clock.detach(self.settle)
        with self._settled:
            self._settled.notify_all()
        os.write(self._wake_w, b"x")
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
        for fd in (self._master, self._slave, self._wake_r, self._wake_w):
            with contextlib.suppress(OSError):
                os.close(fd)

    def __enter__(self) -> DxlBusEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # --- test hooks -----------------------------------------------------------------------

    def set_error(self, ident: int, bits: int) -> None:
        """Report ``bits`` in every status of servo ``ident`` from now on (0 clears)."""
        with self._lock:
            self._servos[ident].injected_error = bits & 0x7F

    def drop_replies(self, ident: int, drop: bool = True) -> None:
        """Servo ``ident`` still obeys but sends no status packets (the master times out)."""
        with self._lock:
            self._servos[ident].drop = drop

    def corrupt_next_reply(self, ident: int | None = None) -> None:
        """The next status packet (of ``ident``, or of any servo) gets a wrong checksum."""
        with self._lock:
            self._corrupt.append(ident)

    def set_temperature(self, ident: int, celsius: int) -> None:
        with self._lock:
            self._servos[ident].table[ADDR_PRESENT_TEMPERATURE] = max(0, min(255, celsius))

    def set_load(self, ident: int, fraction: float) -> None:
        """Present load as a signed fraction of the maximum torque (negative: CW)."""
        raw = min(1023, round(abs(fraction) * 1023)) | (0x400 if fraction < 0 else 0)
        with self._lock:
            self._servos[ident].table[ADDR_PRESENT_LOAD:42] = raw.to_bytes(2, "little")

    def set_position(self, ident: int, units: float) -> None:
        """Put servo ``ident`` at ``units`` (as if turned by hand)."""
        with self._lock:
            servo = self._servos[ident]
            servo.position = float(units)
            servo.step(0.0)

    def read(self, ident: int, address: int, length: int = 2) -> int:
        """A control table value of servo ``ident`` (little-endian)."""
        with self._lock:
            return int.from_bytes(self._servos[ident].table[address:address + length], "little")

    def position(self, ident: int) -> int:
        return self.read(ident, ADDR_PRESENT_POSITION)

    def goal(self, ident: int) -> int:
        return self.read(ident, ADDR_GOAL_POSITION)

    def torque(self, ident: int) -> bool:
        return bool(self.read(ident, ADDR_TORQUE_ENABLE, 1))

    def packets(self, instruction: int | None = None) -> list[Packet]:
        """The good packets received so far (the last 4096), optionally of one instruction."""
        with self._lock:
            log = list(self._log)
        return [p for p in log if instruction is None or p.instruction == instruction]

    def wait_for(self, predicate: Callable[[], bool], timeout_s: float = 5.0) -> bool:
        """Poll ``predicate`` until it holds or ``timeout_s`` passes (real seconds, the time
        the bus's thread takes to handle what it was sent); whether it held."""
        timeout = IoTimeout(timeout_s)
        while not predicate():
            if timeout.left() < 0:
                return False
            IoTimeout(0.002).wait()
        return True

    def settle(self) -> None:
        """Return once every packet written to the bus before this call has been handled
        (the clock calls it before each jump; no-op from the bus's own thread or once stopped).
        Gives up after ``settle_timeout_s`` real seconds."""
        if self._closed or threading.current_thread() is self._thread:
            return
        with self._settle_write:
            with self._settled:
                self._settles_asked += 1
                ticket = self._settles_asked
            try:
                os.write(self._slave, SETTLE_PACKET)  # behind all the master wrote: a FIFO
            except OSError:
                return
        with self._settled:
            self._settled.wait_for(lambda: self._settles_seen >= ticket or self._closed,
                                   self.settle_timeout_s)

    # --- the bus --------------------------------------------------------------------------

    def _run(self) -> None:
        while True:
            try:
                ready, _, _ = select.select([self._master, self._wake_r], [], [], 0.002)
            except (OSError, ValueError):
                return
            if self._wake_r in ready:
                return
            data = b""
            if self._master in ready:
                try:
                    data = os.read(self._master, 4096)
                except BlockingIOError:
                    pass
                except OSError:  # EIO while no one holds the slave open
                    IoTimeout(0.001).wait()
            with self._lock:
                now = self.clock.now()
                for servo in self._servos.values():
                    servo.step(now - self._last_step)
                self._last_step = now
                if data:
                    self._buf += data
                    self._partial = IoTimeout(0.05)
                    self._parse()
                elif self._buf and self._partial.left() < 0:
                    self._buf.clear()  # a partial packet that never completed

    def _parse(self) -> None:
        buf = self._buf
        while True:
            start = buf.find(b"\xff\xff")
            if start < 0:
                del buf[: len(buf) - (1 if buf.endswith(b"\xff") else 0)]
                return
            del buf[:start]
            if len(buf) < 4:
                return
            if buf[2] == 0xFF:  # FF FF FF: the header starts one byte later
                del buf[:1]
                continue
            if buf[3] < 2:
                del buf[:2]
                continue
            total = buf[3] + 4
            if len(buf) < total:
                return
            raw = bytes(buf[:total])
            del buf[:total]
            self._handle(raw)

    def _handle(self, raw: bytes) -> None:
        if raw == SETTLE_PACKET:  # all the master sent before it is handled
            self._settles_seen += 1
            self._settled.notify_all()
            return
        ident, instruction, params = raw[2], raw[4], raw[5:-1]
        if checksum(raw[2:-1]) != raw[-1]:
            self.bad_checksums += 1
            if ident in self._servos:
                self._reply(self._servos[ident], ERRBIT_CHECKSUM)
            return
        self.packets_received[instruction] += 1
        self._log.append(Packet(ident, instruction, params, raw))
        if instruction == INST_SYNC_WRITE:
            if ident == BROADCAST_ID and len(params) >= 2:
                self._sync_write(params)
            return
        if ident == BROADCAST_ID:
            targets = list(self._servos.values())
        elif ident in self._servos:
            targets = [self._servos[ident]]
        else:
            return
        for servo in targets:
            self._execute(servo, instruction, params, reply=ident != BROADCAST_ID)

    def _execute(self, servo: Dx117, instruction: int, params: bytes, reply: bool) -> None:
        error, data = 0, b""
        if instruction == INST_PING:
            pass
        elif instruction == INST_READ and len(params) == 2:
            address, length = params
            if address + length > TABLE_SIZE:
                error = ERRBIT_RANGE
            else:
                data = bytes(servo.table[address:address + length])
        elif instruction == INST_WRITE and len(params) >= 2:
            if params[0] + len(params) - 1 > TABLE_SIZE:
                error = ERRBIT_RANGE
            else:
                servo.write(params[0], params[1:])
        else:
            error = ERRBIT_INSTRUCTION
        level = servo.table[ADDR_STATUS_RETURN_LEVEL]
        answers = level >= 2 or instruction == INST_PING or (level == 1 and
                                                             instruction == INST_READ)
        if reply and answers:
            self._reply(servo, error, data)

    def _sync_write(self, params: bytes) -> None:
        address, length = params[0], params[1]
        body = params[2:]
        for k in range(0, len(body) - length, length + 1):
            servo = self._servos.get(body[k])
            if servo is not None and address + length <= TABLE_SIZE:
                servo.write(address, body[k + 1:k + 1 + length])

    def _reply(self, servo: Dx117, error: int, data: bytes = b"") -> None:
        if servo.drop:
            self.replies_dropped += 1
            return
        packet = bytearray(status_packet(servo.ident, error | servo.error(), data))
        for k, target in enumerate(self._corrupt):
            if target is None or target == servo.ident:
                packet[-1] ^= 0xFF
                del self._corrupt[k]
                self.replies_corrupted += 1
                break
        try:
            os.write(self._master, bytes(packet))
            self.replies_sent += 1
        except OSError:  # the slave's input queue is full or gone
            self.replies_dropped += 1
