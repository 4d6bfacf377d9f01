"""Replay at the speed of life: a pacer holds each item of recorded material back until the
clock has run as long since the first item as the material's stamps say (scaled by a rate),
so a viewer watches a log or media files as they happened. The clock is injected."""

from __future__ import annotations

from typing import Any


class Pacer:
    """Waits on ``clock`` (``now``, ``sleep_until``) until stamp ``t_s`` is due: the first
    stamp given is due at once, a later one ``(t_s - first) / rate`` seconds after it. A
    stamp earlier than one already waited for does not wait (material is never reordered)."""

    def __init__(self, clock: Any, rate: float = 1.0) -> None:
        if not rate > 0:
            raise ValueError(f"rate must be positive, got {rate}")
        self.clock = clock
        self.rate = rate
        self._origin: tuple[float, float] | None = None  # (first stamp, clock time then)
        self.waited_s = 0.0  # the clock time spent waiting, in all

    def due_s(self, t_s: float) -> float:
        """The clock time at which stamp ``t_s`` is due (the first call fixes the origin)."""
        if self._origin is None:
            self._origin = (t_s, self.clock.now())
        first, start = self._origin
        return start + (t_s - first) / self.rate

    def __call__(self, t_s: float) -> None:
        due = self.due_s(t_s)
        now = self.clock.now()
        if due > now:
            self.clock.sleep_until(due)
            self.waited_s += due - now
