"""How smooth a closed loop ran: per joint, the period-2 component of its readings and how
often its command turned back. Pure functions of the per-cycle series (a ``simulate`` run or
the JointsMsg of a log), for the ``smoothness`` section of ``summary.json``.

- **Period-2 RMS** of the readings x_n: the RMS of x_n - (x_{n-1} + x_{n+1}) / 2 over the
  cycles. A joint buzzing at half the loop rate (even and odd cycles apart) shows in full;
  smooth motion hardly (its second difference is small); white sensor noise of sd s gives
  sqrt(1.5) s.
- **Command reversals per second**: how often the command changes direction, a turn counted
  once the command has gone back by more than ``reversal_min_rad`` from its last extreme
  (so motion of less than that, far below what a visitor sees, is no reversal), per second
  of the cycles (gaps between them left out).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

REVERSAL_MIN_RAD = 1e-4  # the size of the emulator's sensor noise in the simulation
GAZE_ACTUATORS = ("eye_yaw_left", "eye_yaw_right", "neck_yaw", "spine_yaw",
                  "eye_pitch_left", "eye_pitch_right", "neck_pitch", "spine_pitch")


class _Reversals:
    """The reversal count of one command series, fed a value at a time."""

    __slots__ = ("min_rad", "direction", "extreme", "count")

    def __init__(self, min_rad: float) -> None:
        self.min_rad = min_rad
        self.direction = 0  # +1 rising, -1 falling, 0 not yet known
        self.extreme = math.nan  # the highest (rising) or lowest (falling) since the last turn
        self.count = 0

    def add(self, c: float) -> None:
        if math.isnan(self.extreme):
            self.extreme = c
            return
        d, e, m = self.direction, self.extreme, self.min_rad
        if d >= 0 and c > e + (m if d == 0 else 0.0):
            self.extreme, self.direction = c, 1
        elif d <= 0 and c < e - (m if d == 0 else 0.0):
            self.extreme, self.direction = c, -1
        elif d == 1 and c < e - m:
            self.count, self.direction, self.extreme = self.count + 1, -1, c
        elif d == -1 and c > e + m:
            self.count, self.direction, self.extreme = self.count + 1, 1, c


class _Period2:
    """The period-2 RMS of one reading series, fed a value at a time."""

    __slots__ = ("a", "b", "sum_sq", "n")

    def __init__(self) -> None:
        self.a = self.b = math.nan  # the readings two cycles and one cycle before
        self.sum_sq = 0.0
        self.n = 0

    def restart(self) -> None:
        """The series goes on after a gap: no second difference across it."""
        self.a = self.b = math.nan

    def add(self, x: float) -> None:
        if not math.isnan(self.a):
            p2 = self.b - 0.5 * (self.a + x)
            self.sum_sq += p2 * p2
            self.n += 1
        self.a, self.b = self.b, x

    def rms(self) -> float:
        return math.sqrt(self.sum_sq / self.n) if self.n else math.nan


class SmoothnessMeter:
    """The ``smoothness`` section, gathered a cycle at a time in constant memory (a run of
    any length): ``add`` each cycle's readings and command (None: none sent) in stamp order;
    only cycles stamped in [start_s, end_s] count. Readings more than 1.5 ``period_s`` apart
    (missed cycles, a lost link, the posture a run ended in) are not differenced."""

    def __init__(self, joints: Sequence[str] = GAZE_ACTUATORS, start_s: float | None = None,
                 end_s: float | None = None,
                 reversal_min_rad: float = REVERSAL_MIN_RAD, period_s: float = 0.012) -> None:
        self.joints = tuple(joints)
        self.period_s = period_s
        self.start_s = start_s
        self.end_s = end_s
        self.reversal_min_rad = reversal_min_rad
        self.cycles = 0
        self.span_s = 0.0  # the time the cycles cover, gaps left out
        self.first_s = math.nan
        self.last_s = math.nan
        self._p2 = {j: _Period2() for j in self.joints}
        self._rev = {j: _Reversals(reversal_min_rad) for j in self.joints}
        self._names: tuple[str, ...] | None = None
        self._index: list[tuple[str, int]] = []
        # per joint in the readings: its period-2 and reversal meters' add, and its index
        self._meters: list[tuple[Callable[[float], None], Callable[[float], None], int]] = []

    def add(self, stamp_s: float, names: Sequence[str], positions_rad: Sequence[float],
            commands_rad: Sequence[float] | None = None) -> None:
        if self.start_s is not None and stamp_s < self.start_s - 1e-9:
            return
        if self.end_s is not None and stamp_s > self.end_s + 1e-9:
            return
        if self._names != tuple(names):
            self._names = tuple(names)
            self._index = [(j, self._names.index(j)) for j in self.joints if j in self._names]
            self._meters = [(self._p2[j].add, self._rev[j].add, k) for j, k in self._index]
        if not self.cycles:
            self.first_s = stamp_s
        elif stamp_s - self.last_s > 1.5 * self.period_s:
            for meter in self._p2.values():
                meter.restart()
        else:
            self.span_s += stamp_s - self.last_s
        self.last_s = stamp_s
        self.cycles += 1
        if commands_rad is None:
            for p2, _, k in self._meters:
                p2(float(positions_rad[k]))
        else:
            for p2, rev, k in self._meters:
                p2(float(positions_rad[k]))
                rev(float(commands_rad[k]))

    def result(self) -> dict:
        span = self.span_s
        out: dict = {"start_s": None, "span_s": 0.0, "cycles": self.cycles,
                     "reversal_min_rad": self.reversal_min_rad, "joints": {}}
        if self.cycles < 3:
            return out
        # the time the cycles cover, not the last stamp: a run's final posture is stamped
        # after its walk to neutral, which takes as long as it takes
        out["start_s"], out["span_s"] = round(self.first_s, 3), round(span, 3)
        seen = {name for name, _ in self._index}
        for name in self.joints:
            if name not in seen:
                continue
            rate = self._rev[name].count / span if span > 0 else math.nan
            out["joints"][name] = {
                "period2_rms_mrad": round(self._p2[name].rms() * 1e3, 4),
                "reversals_per_s": round(rate, 2)}
        return out


def period2_rms(x: Sequence[float] | np.ndarray) -> float:
    """RMS of x_n - (x_{n-1} + x_{n+1}) / 2; nan for fewer than three samples."""
    meter = _Period2()
    for v in np.asarray(x, dtype=float).tolist():
        meter.add(v)
    return meter.rms()


def reversals(commands: Sequence[float] | np.ndarray,
              min_rad: float = REVERSAL_MIN_RAD) -> int:
    """Direction changes of a command series, each once it has turned back by > ``min_rad``
    from its extreme since the last change (min_rad 0: every sign change of a step)."""
    meter = _Reversals(min_rad)
    for c in np.asarray(commands, dtype=float).tolist():
        meter.add(c)
    return meter.count


def smoothness(stamps_s: Sequence[float], names: Sequence[str],
               positions_rad: Sequence[Sequence[float]] | np.ndarray,
               commands_rad: Sequence[Sequence[float] | None],
               joints: Sequence[str] = GAZE_ACTUATORS,
               start_s: float | None = None, end_s: float | None = None,
               reversal_min_rad: float = REVERSAL_MIN_RAD, period_s: float = 0.012) -> dict:
    """The ``smoothness`` section of whole series: for each of ``joints`` (those in
    ``names``), the period-2 RMS of its readings (mrad) and its command reversals per second,
    over the cycles stamped in [start_s, end_s] (cycles without a command count for the
    readings only)."""
    meter = SmoothnessMeter(joints, start_s, end_s, reversal_min_rad, period_s)
    for t, x, c in zip(stamps_s, positions_rad, commands_rad):
        meter.add(float(t), names, x, c)
    return meter.result()


def line(section: dict) -> str:
    """One line for people: the largest period-2 RMS and reversal rate and their joints."""
    joints = section.get("joints") or {}
    if not joints:
        return "smoothness: no joint readings"
    p2 = max(joints, key=lambda j: joints[j]["period2_rms_mrad"])
    rev = max(joints, key=lambda j: joints[j]["reversals_per_s"])
    return (f"smoothness over {section['cycles']} cycles: period-2 RMS at most "
            f"{joints[p2]['period2_rms_mrad']:.3f} mrad ({p2}), command reversals at most "
            f"{joints[rev]['reversals_per_s']:.2f}/s ({rev})")
