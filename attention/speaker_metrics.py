"""How well the gaze follows the one who speaks: the share of speech time on the speaker, the
time from a new speaker's voice onset to the gaze, and the turns away from a speaker.

Pure functions of a run-length focus log ((stamp, who) each time the gaze moves to another
person; None: nobody or an exhibit) and the true speech turns ((who, start_s, end_s)),
evaluated on a fine time grid. Overlapping turns count the gaze on any of their speakers.
A run-length log of who was in a camera's view tells the turns away from a speaker the robot
could see from a late arrival at one it could not (that is the onset-to-gaze time).
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

Turn = tuple[Hashable, float, float]  # (speaker, start_s, end_s)
T = TypeVar("T")


@dataclass(frozen=True)
class SpeakerAttention:
    """``share``: of the speech time (each turn after its first ``skip_s``), the share with
    the gaze on a speaker; ``latencies_s``: per turn that began with the gaze elsewhere, voice
    onset to the gaze first on that speaker (inf: never within the turn); ``away_s``: the
    runs, within turns after their first ``skip_s``, in which the gaze was on none of the
    speakers; ``away_visible_s``: those runs' parts in which some speaker was in a camera's
    view (the turns away from a visible speaker; all of them without a view log)."""

    speech_s: float
    share: float
    latencies_s: tuple[float, ...]
    away_s: tuple[float, ...]
    away_visible_s: tuple[float, ...] = ()

    @property
    def latency_median_s(self) -> float:
        return float(np.median(self.latencies_s)) if self.latencies_s else math.nan

    def turns_away(self, longer_than_s: float) -> int:
        return sum(1 for a in self.away_s if a > longer_than_s)

    def turns_away_from_visible(self, longer_than_s: float) -> int:
        return sum(1 for a in self.away_visible_s if a > longer_than_s)


def _focus_on_grid(focus_log: Sequence[tuple[float, T | None]], times: np.ndarray,
                   before: T | None = None) -> list[T | None]:
    """The log's value at each time (``before`` ahead of its first entry)."""
    log = sorted(focus_log, key=lambda e: e[0])
    stamps = np.array([t for t, _ in log])
    idx = np.searchsorted(stamps, times, side="right") - 1
    return [log[i][1] if i >= 0 else before for i in idx]


def _runs(mask: np.ndarray, step_s: float) -> tuple[float, ...]:
    """The lengths (s) of the runs of True in ``mask``, a time grid of ``step_s``."""
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(np.int8), [0]))))
    return tuple(float(n) * step_s for n in edges[1::2] - edges[::2])


def speaker_attention(focus_log: Sequence[tuple[float, Hashable | None]],
                      turns: Sequence[Turn], end_s: float, skip_s: float = 0.5,
                      step_s: float = 0.01,
                      view_log: Sequence[tuple[float, frozenset]] | None = None
                      ) -> SpeakerAttention:
    """The speaker-attention figures of a run ending at ``end_s`` (see ``SpeakerAttention``);
    ``view_log``: (stamp, who is in a camera's view) each time that changed (None: every
    speaker counts as visible)."""
    turns = [(who, s, min(e, end_s)) for who, s, e in turns if s < end_s and e > s]
    if not turns or not focus_log:
        return SpeakerAttention(0.0, math.nan, (), (), ())
    times = np.arange(0.0, end_s, step_s)
    focus = _focus_on_grid(focus_log, times)
    speaking = [set() for _ in times]  # who speaks at each time
    counted = np.zeros(times.size, dtype=bool)  # some turn is past its first skip_s
    for who, s, e in turns:
        inside = np.flatnonzero((times >= s) & (times < e))
        for i in inside:
            speaking[i].add(who)
        counted[inside[times[inside] >= s + skip_s]] = True
    on = np.array([f is not None and f in sp for f, sp in zip(focus, speaking)])
    speech_s = float(counted.sum()) * step_s
    share = float(on[counted].mean()) if counted.any() else math.nan
    latencies = []
    for who, s, e in turns:
        inside = np.flatnonzero((times >= s) & (times < e))
        if inside.size == 0 or focus[inside[0]] == who:
            continue  # the gaze was already on them: no change of speaker to follow
        reached = [i for i in inside if focus[i] == who]
        latencies.append(times[reached[0]] - s if reached else math.inf)
    off = counted & ~on
    if view_log is None:
        seen = off
    else:
        in_view = _focus_on_grid(view_log, times, frozenset())
        seen = off & np.array([bool(sp & v) for sp, v in zip(speaking, in_view)])
    return SpeakerAttention(speech_s, share, tuple(float(x) for x in latencies),
                            _runs(off, step_s), _runs(seen, step_s))
