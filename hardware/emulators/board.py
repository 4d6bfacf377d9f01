"""A real implementation of the controller board, on one end of a pseudo-terminal pair.

It parses command frames with the same decoder as the host, moves every emulated servo
towards its target at its top speed (slower the more compliant it is), adds sensor noise, and
answers each command with a status frame. Watchdog: no valid command for more than 5 periods
-> hold the targets and flag it; for more than 1 s -> relax. Faults for tests can be switched
at run time: drop frames, corrupt bytes, delay answers, stop answering, vanish. Servo motion,
the watchdog and the delay go by the injected clock, so on a ``VirtualClock`` the board runs in
lockstep with the loop (which waits for each answer) and a delay shows in virtual time.

Reading latency. The loop uses the answer to the command of cycle n in cycle n+1. With
``reading_latency_cycles`` L the answer reports the servos as they are (or, for L = 0, will be)
at ``now + (1 - L)`` periods, so the controller's reading in cycle n is the result of its
command of cycle n-1-L: L = 0 is the ideal servo of the paper's experiments (the previous
target, reached within the period, read back at once); L = 1, the default and the emulator's
behaviour before it was configurable, reports the positions at the moment the command
arrives (each reading the command of two cycles before); L = 2 and 3 are slower buses.
"""

from __future__ import annotations

import contextlib
import os
import random
import select
import threading
import tty
from collections import deque
from dataclasses import dataclass

from hardware.clock import Clock, IoTimeout, MonotonicClock
from hardware.joints import ActuatorFlag, ActuatorTable, BoardFlag, JointCommand
from hardware.protocol import StreamDecoder, command_payload_size, encode_status

WATCHDOG_HOLD_PERIODS = 5
WATCHDOG_RELAX_S = 1.0
OUT_QUEUE_BYTES = 8192  # status frames waiting for a host that does not read
MAX_READING_LATENCY = 3  # cycles


@dataclass
class Faults:
    """Run-time switchable faults (read by the emulator thread each time it acts)."""

    drop_rate: float = 0.0  # share of incoming command frames ignored
    corrupt_rate: float = 0.0  # share of outgoing status frames with one byte flipped
    delay_s: float = 0.0  # added before each answer
    mute: bool = False  # parse and obey commands but send nothing back


class BoardEmulator:
    """The board behind a pty: ``port`` is the device path the host opens."""

    def __init__(self, table: ActuatorTable, period_s: float = 0.012, seed: int = 0,
                 noise_rad: float = 2e-4, clock: Clock | None = None,
                 reading_latency_cycles: int = 1) -> None:
        if not 0 <= reading_latency_cycles <= MAX_READING_LATENCY:
            raise ValueError(f"reading latency must be 0-{MAX_READING_LATENCY} cycles, "
                             f"got {reading_latency_cycles}")
        self.table = table
        self.reading_latency_cycles = reading_latency_cycles
        self.period_s = period_s
        self.clock = clock or MonotonicClock()
        self.faults = Faults()
        self.noise_rad = noise_rad
        self._rng = random.Random(seed)
        self._seed = seed
        self.decoder = StreamDecoder(max_payload=command_payload_size(table.size))
        self.positions = list(table.neutral_rad)
        self.targets = list(table.neutral_rad)
        self.compliance = [0.0] * table.size
        self._speeds_of: list[float] | None = None  # the compliances _speed_list is for
        self._speed_list: list[float] = []
        self.relaxed = False
        self.commands_applied = 0
        self.statuses_sent = 0
        self.statuses_dropped = 0
        self._out = bytearray()
        self.last_seq = 0
        self.board_flags = BoardFlag.NONE
        self._seq = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        tty.setraw(self._master)
        os.set_blocking(self._master, False)  # a host that stops reading never blocks us
        self.port = os.ttyname(self._slave)
        self._thread: threading.Thread | None = None
        self._last_command_s = self.clock.now()
        self._last_update_s = self._last_command_s
        # (time, positions) after each motion update, for readings older than now
        self._history: deque[tuple[float, list[float]]] = deque(
            [(self._last_update_s, list(self.positions))], maxlen=64)
        self._vanished = False

    # --- life cycle -----------------------------------------------------------------------

    def start(self) -> BoardEmulator:
        self._thread = threading.Thread(target=self._run, name="board-emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._close_fds()

    def vanish(self) -> None:
        """The board disappears: its end of the pty closes, the device name goes away."""
        self._vanished = True
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self._close_fds()

    def _close_fds(self) -> None:
        for name in ("_master", "_slave"):
            fd = getattr(self, name)
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
                setattr(self, name, None)

    def __enter__(self) -> BoardEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # --- the board ------------------------------------------------------------------------

    def snapshot(self) -> tuple[list[float], list[float], bool, BoardFlag]:
        """Present positions, targets, relaxed state and flags (for tests and tools)."""
        with self._lock:
            return list(self.positions), list(self.targets), self.relaxed, self.board_flags

    def _run(self) -> None:
        while not self._stop.is_set():
            fd = self._master
            if fd is None:
                return
            try:
                ready, _, _ = select.select([fd], [], [], self.period_s)
            except (OSError, ValueError):
                return
            now = self.clock.now()
            self._flush()
            self._simulate(now)
            if ready:
                try:
                    data = os.read(fd, 4096)
                except BlockingIOError:
                    continue
                except OSError:  # the host closed its end: wait for it to come back
                    IoTimeout(self.period_s).wait()
                    continue
                for seq, cmd in self.decoder.commands(data):
                    if self.faults.drop_rate and self._rng.random() < self.faults.drop_rate:
                        continue
                    self._apply(seq, cmd, now)
                    self._answer()
            elif now - self._last_command_s > WATCHDOG_HOLD_PERIODS * self.period_s:
                self._answer()  # keep reporting while the host is silent

    def _apply(self, seq: int, cmd: JointCommand, now: float) -> None:
        n = min(len(cmd.targets_rad), self.table.size)
        with self._lock:
            for k in range(n):
                lo, hi = self.table.min_rad[k], self.table.max_rad[k]
                self.targets[k] = min(max(cmd.targets_rad[k], lo), hi)
                self.compliance[k] = cmd.compliance[k]
            self.relaxed = cmd.relax
            self.last_seq = seq
            self.commands_applied += 1
            self._last_command_s = now

    def _simulate(self, now: float) -> None:
        dt = max(0.0, now - self._last_update_s)
        self._last_update_s = now
        silent = now - self._last_command_s
        with self._lock:
            flags = BoardFlag.NONE
            if silent > WATCHDOG_RELAX_S:
                flags = BoardFlag.WATCHDOG_RELAX
                self.relaxed = True
            elif silent > WATCHDOG_HOLD_PERIODS * self.period_s:
                flags = BoardFlag.WATCHDOG_HOLD  # targets stay as they were: hold
            self.board_flags = flags
            if self.relaxed:
                return
            steps = [speed * dt for speed in self._speeds()]
            self.positions[:] = [p + max(-step, min(step, t - p)) for p, t, step
                                 in zip(self.positions, self.targets, steps)]
            if dt > 0.0 or not self._history:
                self._history.append((now, list(self.positions)))
            else:  # no time passed: the newest entry is now
                self._history[-1] = (now, list(self.positions))

    def _speeds(self) -> list[float]:
        """Each servo's top speed at its compliance (the compliant ones are slower), made again
        only when a command changed the compliances."""
        if self.compliance != self._speeds_of:
            self._speeds_of = list(self.compliance)
            self._speed_list = [top * (1.0 - 0.7 * c) for top, c
                                in zip(self.table.max_speed_rad_s, self.compliance)]
        return self._speed_list

    def _reported_positions(self) -> list[float]:
        """The positions an answer reports (before noise), by the reading latency: one period
        ahead towards the targets (L = 0), now (L = 1), or L - 1 periods ago."""
        latency = self.reading_latency_cycles
        if latency == 0:
            if self.relaxed:
                return list(self.positions)
            period = self.period_s
            return [p + max(-step, min(step, t - p)) for p, t, step
                    in zip(self.positions, self.targets, (s * period for s in self._speeds()))]
        if latency == 1:
            return list(self.positions)
        when = self._last_update_s - (latency - 1) * self.period_s + 1e-9
        for stamp, positions in reversed(self._history):
            if stamp <= when:
                return list(positions)
        return list(self._history[0][1])

    def _answer(self) -> None:
        if self.faults.mute or self._master is None:
            return
        if self.faults.delay_s:  # on the clock: a virtual clock moves on by the delay
            self.clock.sleep_until(self.clock.now() + self.faults.delay_s)
        with self._lock:
            # noise drawn per applied command, so a lockstep run is the same every time
            rng = random.Random(self._seed * 1_000_003 + self.commands_applied)
            noisy = [p + rng.gauss(0.0, self.noise_rad) for p in self._reported_positions()]
            flags = [ActuatorFlag.RELAXED if self.relaxed else ActuatorFlag.NONE] * len(noisy)
            temps = [35.0 + 5.0 * abs(t - p) for t, p in zip(self.targets, self.positions)]
            load = [max(-1.0, min(1.0, 3.0 * (t - p))) for t, p in zip(self.targets,
                                                                        self.positions)]
            frame = bytearray(encode_status(self._seq, self.last_seq, self.board_flags, noisy,
                                            flags, temps, load))
            self._seq = (self._seq + 1) & 0xFF
        if self.faults.corrupt_rate and self._rng.random() < self.faults.corrupt_rate:
            i = self._rng.randrange(len(frame))
            frame[i] ^= 1 << self._rng.randrange(8)
        if len(self._out) + len(frame) > OUT_QUEUE_BYTES:
            self.statuses_dropped += 1  # the host is not reading: whole frames are dropped
        else:
            self._out += frame
            self.statuses_sent += 1
        self._flush()

    def _flush(self) -> None:
        """Write what the pty takes; the rest waits, so a frame is never cut (a UART FIFO)."""
        if not self._out or self._master is None:
            return
        try:
            written = os.write(self._master, bytes(self._out))
        except BlockingIOError:
            return
        except OSError:
            self._out.clear()
            return
        del self._out[:written]
