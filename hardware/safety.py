"""The safety layer: whatever the controller asks, the hardware gets limited, finite targets.

Position limits and per-period speed limits from the actuator table; a non-finite target or
compliance is refused and the last safe value held; on shutdown the robot is walked to its
neutral posture within its speed limits and then relaxed. ``filter`` returns what is sent.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from hardware.joints import ActuatorTable, JointCommand


@dataclass
class SafetyCounts:
    """How often each rule changed a request."""

    position_clamped: int = 0
    speed_limited: int = 0
    refused_non_finite: int = 0
    held_no_request: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


class SafetyLayer:
    """Limits every command against the actuator table; remembers the last safe command."""

    def __init__(self, table: ActuatorTable, period_s: float, compliance: float = 0.0) -> None:
        self.table = table
        self.period_s = period_s
        self.max_step_rad = tuple(v * period_s for v in table.max_speed_rad_s)
        self.counts = SafetyCounts()
        self._last = table.neutral_command(compliance)

    @property
    def last(self) -> JointCommand:
        """The last command that was let through (what the robot was told)."""
        return self._last

    def reset(self, positions_rad: Sequence[float], compliance: float | None = None) -> None:
        """Start from measured positions (after connecting), so the first step is limited."""
        comp = self._last.compliance if compliance is None else (compliance,) * self.table.size
        held = tuple(
            x if math.isfinite(x) else last
            for x, last in zip(positions_rad, self._last.targets_rad)
        )
        clamped = tuple(min(max(x, lo), hi)
                        for x, lo, hi in zip(held, self.table.min_rad, self.table.max_rad))
        self._last = JointCommand(clamped, comp)

    def filter(self, request: JointCommand | None) -> JointCommand:
        """The command to send for ``request`` (None: hold the last one)."""
        last = self._last
        if request is None:
            self.counts.held_no_request += 1
            self._last = JointCommand(last.targets_rad, last.compliance, last.relax)
            return self._last
        n = self.table.size
        if len(request.targets_rad) != n or len(request.compliance) != n:
            raise ValueError(f"command must have {self.table.size} targets and compliances")
        targets = []
        refused = False
        clamped = limited = 0
        isfinite = math.isfinite
        for want, prev, lo, hi, step in zip(request.targets_rad, last.targets_rad,
                                            self.table.min_rad, self.table.max_rad,
                                            self.max_step_rad):
            if not isfinite(want):
                refused = True
                targets.append(prev)
                continue
            if want < lo or want > hi:
                clamped += 1
                want = min(max(want, lo), hi)
            if want > prev + step:
                want = prev + step
                limited += 1
            elif want < prev - step:
                want = prev - step
                limited += 1
            targets.append(want)
        self.counts.position_clamped += clamped
        self.counts.speed_limited += limited
        comps = []
        for want, prev in zip(request.compliance, last.compliance):
            if not math.isfinite(want):
                refused = True
                comps.append(prev)
            else:
                comps.append(min(max(want, 0.0), 1.0))
        if refused:
            self.counts.refused_non_finite += 1
        self._last = JointCommand(tuple(targets), tuple(comps), request.relax)
        return self._last

    def toward_neutral(self) -> tuple[JointCommand, bool]:
        """One period's step towards the neutral posture and whether it is reached."""
        cmd = self.filter(JointCommand(self.table.neutral_rad, self._last.compliance))
        done = all(abs(t - n) < 1e-9 for t, n in zip(cmd.targets_rad, self.table.neutral_rad))
        return cmd, done

    def relax(self) -> JointCommand:
        """Torque off, at the last targets."""
        self._last = JointCommand(self._last.targets_rad, self._last.compliance, True)
        return self._last
