"""The 12 ms control loop: absolute deadlines, newest status in, limited targets out.

Each cycle it wakes at its deadline (a late cycle is run once and the deadlines it overran are
skipped, never made up in a burst), polls the statuses that arrived, calls the registered
controller with the joint state, passes the request through the safety layer and sends it,
then waits a little for the board's answer to measure the round trip (every wait goes
through the injected clock, so on a virtual clock the loop runs in lockstep with an emulator:
virtual time moves only at the deadlines, or by a delay of the board). The loop's thread is
the only one that touches the link. A lost link is reopened with exponential backoff; meanwhile
nothing is sent and the board's watchdog holds the robot. After (re)connecting, the loop sends
nothing until a status tells it where the joints are. On exit (also Ctrl-C) the robot walks to
its neutral posture within its speed limits and is then relaxed.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from hardware.clock import Clock
from hardware.joints import ActuatorTable, JointCommand, JointStatus
from hardware.link import BoardLink, LinkError
from hardware.safety import SafetyLayer


@dataclass(frozen=True)
class LoopState:
    """What the controller sees each cycle."""

    cycle: int
    stamp_s: float
    status: JointStatus | None
    last_sent: JointCommand
    link_up: bool


Controller = Callable[[LoopState], "JointCommand | None"]


STATS_WINDOW = 1 << 15  # timing samples kept per series: the latest 6.5 min at 12 ms


def _window() -> deque[float]:
    """A timing series holding the latest STATS_WINDOW samples, so a long run stays bounded."""
    return deque(maxlen=STATS_WINDOW)


def _ms_stats(samples: Sequence[float]) -> dict[str, float]:
    if not samples:
        return {"p50_ms": math.nan, "p99_ms": math.nan, "max_ms": math.nan}
    arr = np.asarray(samples) * 1e3
    return {"p50_ms": float(np.percentile(arr, 50)), "p99_ms": float(np.percentile(arr, 99)),
            "max_ms": float(arr.max())}


@dataclass
class LoopStats:
    """Timing and health of a run; ``summary()`` is what the app prints and stores."""

    cycles: int = 0
    missed: int = 0
    controller_errors: int = 0
    reconnects: int = 0
    link_down_cycles: int = 0
    # per-cycle timings for the percentiles: the latest STATS_WINDOW of each
    lateness_s: deque[float] = field(default_factory=_window)
    work_s: deque[float] = field(default_factory=_window)
    round_trip_s: deque[float] = field(default_factory=_window)
    bytes_sent: int = 0
    link_counts: dict[str, int] = field(default_factory=dict)
    safety_counts: dict[str, int] = field(default_factory=dict)
    last_error: str = ""

    def summary(self) -> dict:
        return {
            "cycles": self.cycles,
            "missed": self.missed,
            "lateness": _ms_stats(self.lateness_s),
            "work": _ms_stats(self.work_s),
            "round_trip": _ms_stats(self.round_trip_s),
            "bytes_per_cycle": self.bytes_sent / self.cycles if self.cycles else 0.0,
            "controller_errors": self.controller_errors,
            "reconnects": self.reconnects,
            "link_down_cycles": self.link_down_cycles,
            "link": dict(self.link_counts),
            "safety": dict(self.safety_counts),
        }

    def line(self) -> str:
        s = self.summary()
        lat, rtt = s["lateness"], s["round_trip"]
        return (f"loop: {self.cycles} cycles, {self.missed} missed, lateness p50 "
                f"{lat['p50_ms']:.2f} ms p99 {lat['p99_ms']:.2f} ms, round trip p50 "
                f"{rtt['p50_ms']:.2f} ms, decoder errors {self.link_counts.get('bad_crc', 0)} "
                f"crc / {self.link_counts.get('bad_length', 0)} length, "
                f"{self.reconnects} reconnects")


class ControlLoop:
    """Runs ``controller`` every ``period_s`` against ``link`` through a SafetyLayer."""

    def __init__(self, link: BoardLink, table: ActuatorTable, clock: Clock,
                 period_s: float = 0.012, controller: Controller | None = None,
                 compliance: float = 0.0, reply_wait_s: float | None = None,
                 reconnect_min_s: float = 0.1, reconnect_max_s: float = 2.0,
                 first_status_wait_s: float = 0.0) -> None:
        self.link = link
        self.table = table
        self.clock = clock
        self.period_s = period_s
        self.controller = controller
        self.safety = SafetyLayer(table, period_s, compliance)
        self.reply_wait_s = period_s / 4 if reply_wait_s is None else reply_wait_s
        self.reconnect_min_s = reconnect_min_s
        self.reconnect_max_s = reconnect_max_s
        self.first_status_wait_s = first_status_wait_s  # >0: after connecting, wait for it
        self.stats = LoopStats()
        self.status: JointStatus | None = None
        self._stop = threading.Event()
        self._seq = 1  # the board echoes 0 before its first command: never mistake that for a reply
        self._sent_at: dict[int, float] = {}
        self._need_sync = True
        self._backoff = reconnect_min_s
        self._retry_at = -math.inf
        self.on_cycle: Callable[[LoopState, JointCommand], None] | None = None

    # --- public ---------------------------------------------------------------------------

    def stop(self) -> None:
        """Ask the loop to finish (from any thread); it then walks the robot to neutral."""
        self._stop.set()

    def run(self, cycles: int | None = None, shutdown: bool = True) -> LoopStats:
        """Run until ``cycles`` have passed or ``stop()``; then go to neutral and relax."""
        try:
            self._connect(self.clock.now())
            deadline = self.clock.now()
            n = 0
            while not self._stop.is_set() and (cycles is None or n < cycles):
                deadline = self._wait(deadline)
                self._cycle(n)
                deadline += self.period_s
                n += 1
        except KeyboardInterrupt:
            pass
        finally:
            if shutdown:
                self.shutdown()
            self._collect()
        return self.stats

    def shutdown(self, timeout_s: float = 10.0) -> bool:
        """Walk to the neutral posture within the speed limits, then relax; True if done."""
        if not self.link.is_open:
            return False
        deadline = self.clock.now()
        end = deadline + timeout_s
        done = False
        try:
            while not (done and self._at_neutral()) and deadline < end:
                deadline = self._wait(deadline)
                self._poll()
                cmd, done = self.safety.toward_neutral()
                self._send(cmd)
                deadline += self.period_s
            for _ in range(3):
                deadline = self._wait(deadline)
                self._send(self.safety.relax())
                deadline += self.period_s
        except (LinkError, KeyboardInterrupt):
            return False
        return done

    def _at_neutral(self, tolerance_rad: float = 0.01) -> bool:
        """Whether the newest status shows every joint at its neutral position."""
        if self.status is None:
            return True  # nothing to wait for: no readings from this board
        return all(abs(p - n) <= tolerance_rad
                   for p, n in zip(self.status.positions_rad, self.table.neutral_rad))

    # --- the cycle ------------------------------------------------------------------------

    def _wait(self, deadline: float) -> float:
        """Sleep to ``deadline``; if woken past later deadlines, skip them (count missed)."""
        self.clock.sleep_until(deadline)
        wake = self.clock.now()
        late = wake - deadline
        if late >= self.period_s:
            skipped = int(late // self.period_s)
            self.stats.missed += skipped
            deadline += skipped * self.period_s
            late = wake - deadline
        self.stats.lateness_s.append(late)
        self._wake = wake
        return deadline

    def _cycle(self, n: int) -> None:
        wake = self._wake
        self.stats.cycles += 1
        if not self.link.is_open:
            self.stats.link_down_cycles += 1
            self._connect(wake)
        if self.link.is_open:
            self._poll()
        if self._need_sync and self.status is not None and self.link.is_open:
            self.safety.reset(self.status.positions_rad)  # start from where the joints are
            self._need_sync = False
        state = LoopState(n, wake, self.status, self.safety.last, self.link.is_open)
        request: JointCommand | None = None
        if self.controller is not None:
            try:
                request = self.controller(state)
            except Exception as exc:  # a faulty controller must not move the robot
                self.stats.controller_errors += 1
                self.stats.last_error = f"controller: {exc.__class__.__name__}: {exc}"
                request = None
        if self._need_sync or not self.link.is_open:
            return  # where the joints are is not known yet, or no link: send nothing
        sent = self.safety.filter(request)
        if self.on_cycle is not None:
            self.on_cycle(state, sent)
        seq = self._send(sent)
        if seq is not None:
            self.stats.work_s.append(self.clock.now() - wake)
            self._await_reply(seq)

    def _send(self, cmd: JointCommand) -> int | None:
        seq = self._seq
        self._seq = (self._seq + 1) & 0xFF
        start = self.clock.now()
        try:
            self.stats.bytes_sent += self.link.send(seq, cmd)
        except LinkError as exc:
            self._link_lost(exc)
            return None
        self._sent_at[seq] = start
        return seq

    def _poll(self) -> list[JointStatus]:
        try:
            statuses = self.link.poll(self.clock.now())
        except LinkError as exc:
            self._link_lost(exc)
            return []
        for status in statuses:
            sent = self._sent_at.pop(status.echo_seq, None)
            if sent is not None:
                self.stats.round_trip_s.append(status.stamp_s - sent)
        if statuses:
            self.status = statuses[-1]
        return statuses

    def _await_reply(self, seq: int) -> None:
        """Wait up to ``reply_wait_s`` on the clock for the answer to ``seq`` (links whose
        ``poll`` reads synchronously answer there: no wait)."""
        if not self.link.waitable:
            return
        end = self.clock.now() + self.reply_wait_s
        while self.link.is_open and self.clock.wait_io(self.link.wait_readable, end):
            if any(s.echo_seq == seq for s in self._poll()):
                return

    # --- link health ----------------------------------------------------------------------

    def _connect(self, now: float) -> None:
        if self.link.is_open or now < self._retry_at:
            return
        try:
            self.link.open()
        except LinkError as exc:
            self.stats.last_error = str(exc)
            self._retry_at = now + self._backoff
            self._backoff = min(self._backoff * 2.0, self.reconnect_max_s)
            return
        self._backoff = self.reconnect_min_s
        self._need_sync = True
        self.status = None
        self._sent_at.clear()
        if self.first_status_wait_s <= 0:
            return
        if not self.link.waitable:  # its poll reads the joints itself
            self._poll()
            return
        end = self.clock.now() + self.first_status_wait_s
        while self.status is None and self.link.is_open and self.clock.now() < end:
            self.clock.wait_io(self.link.wait_readable, end)
            self._poll()

    def _link_lost(self, exc: LinkError) -> None:
        self.stats.last_error = str(exc)
        self.stats.reconnects += 1
        self.link.close()
        self._retry_at = self.clock.now() + self._backoff

    def _collect(self) -> None:
        self.stats.link_counts = self.link.counts()
        self.stats.safety_counts = self.safety.counts.as_dict()
