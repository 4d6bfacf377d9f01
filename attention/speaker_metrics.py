"""How well the gaze follows the one who speaks: the share of speech time on the speaker, the
time from a new speaker's voice onset to the gaze, and the turns away from a speaker.

Pure functions of a run-length focus log ((stamp, who) each time the gaze moves to another
person; None: nobody or an exhibit) and the true speech turns ((who, start_s, end_s)),
evaluated on a fine time grid. Overlapping turns count the gaze on any of their speakers.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Sequence
from dataclasses import dataclass

import numpy as np

Turn = tuple[Hashable, float, float]  # (speaker, start_s, end_s)


@dataclass(frozen=True)
class SpeakerAttention:
    """``share``: of the speech time (each turn after its first ``skip_s``), the share with
    the gaze on a speaker; ``latencies_s``: per turn that began with the gaze elsewhere, voice
    onset to the gaze first on that speaker (inf: never within the turn); ``away_s``: the
    runs, within turns after their first ``skip_s``, in which the gaze was on none of the
    speakers."""

    speech_s: float
    share: float
    latencies_s: tuple[float, ...]
    away_s: tuple[float, ...]

    @property
    def latency_median_s(self) -> float:
        return float(np.median(self.latencies_s)) if self.latencies_s else math.nan

    def turns_away(self, longer_than_s: float) -> int:
        return sum(1 for a in self.away_s if a > longer_than_s)


def _focus_on_grid(focus_log: Sequence[tuple[float, Hashable | None]], times: np.ndarray
                   ) -> list[Hashable | None]:
    """Who had the gaze at each time (None before the log's first entry)."""
    log = sorted(focus_log, key=lambda e: e[0])
    stamps = np.array([t for t, _ in log])
    idx = np.searchsorted(stamps, times, side="right") - 1
    return [log[i][1] if i >= 0 else None for i in idx]


def speaker_attention(focus_log: Sequence[tuple[float, Hashable | None]],
                      turns: Sequence[Turn], end_s: float, skip_s: float = 0.5,
                      step_s: float = 0.01) -> SpeakerAttention:
    """The speaker-attention figures of a run ending at ``end_s`` (see ``SpeakerAttention``)."""
    turns = [(who, s, min(e, end_s)) for who, s, e in turns if s < end_s and e > s]
    if not turns or not focus_log:
        return SpeakerAttention(0.0, math.nan, (), ())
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
    away = []
    run = 0
    for i in range(times.size):
        if counted[i] and not on[i]:
            run += 1
        elif run:
            away.append(run * step_s)
            run = 0
    if run:
        away.append(run * step_s)
    return SpeakerAttention(speech_s, share, tuple(float(x) for x in latencies), tuple(away))
