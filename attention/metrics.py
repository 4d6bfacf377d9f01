"""Tracking and attention metrics: ground truth against the belief's estimates over time.

Matching follows CLEAR MOT (Bernardin and Stiefelhagen 2008): in each frame a person keeps
the track it was matched to before if that track is still within ``max_distance_m``; the rest
are matched by a global assignment on distance. An identity switch is a person matched to a
different track than at its previous match. MOTA = 1 - (misses + false positives + identity
switches) / ground-truth objects, summed over frames. All functions are pure; ``ClearMot``
counts the same frame by frame, for runs too long to keep their frames.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Frame:
    """One instant: true positions by person and estimated positions by track id."""

    t_s: float
    truth: Mapping[Hashable, Vec3]
    estimates: Mapping[int, Vec3]


@dataclass(frozen=True)
class TrackingMetrics:
    """CLEAR MOT counts and scores over a run (``rmse_m`` over matched pairs; nan if none)."""

    frames: int
    truth_objects: int
    matches: int
    misses: int
    false_positives: int
    id_switches: int
    rmse_m: float
    mota: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


@dataclass(frozen=True)
class FrameMatch:
    """The matches of one frame: (person, track id, distance in m) triples."""

    t_s: float
    pairs: tuple[tuple[Hashable, int, float], ...]
    misses: int
    false_positives: int
    id_switches: int


def _dist(a: Sequence[float], b: Sequence[float]) -> float:
    return math.dist(a, b)


class ClearMot:
    """CLEAR MOT taken one frame at a time (``add``), so a run of any length needs no list of
    its frames; ``match_frames`` and ``tracking_metrics`` are this over a sequence."""

    def __init__(self, max_distance_m: float = 1.0) -> None:
        self.max_distance_m = max_distance_m
        self._last: dict[Hashable, int] = {}  # person -> track at its latest match
        self.frames = 0
        self.truth_objects = 0
        self.matches = 0
        self.misses = 0
        self.false_positives = 0
        self.id_switches = 0
        self._sq_sum = 0.0  # squared distances of the matched pairs, summed in frame order

    def add(self, f: Frame) -> FrameMatch:
        """Match frame ``f`` (after the frames added before it) and count it."""
        max_d = self.max_distance_m
        last = self._last
        pairs: list[tuple[Hashable, int, float]] = []
        free_truth = dict(f.truth)
        free_est = dict(f.estimates)
        for person, pos in f.truth.items():  # keep last correspondences that still hold
            tid = last.get(person)
            if tid is not None and tid in free_est:
                d = _dist(pos, free_est[tid])
                if d <= max_d:
                    pairs.append((person, tid, d))
                    del free_truth[person]
                    del free_est[tid]
        if free_truth and free_est:
            people, tids = list(free_truth), list(free_est)
            cost = np.array([[_dist(free_truth[p], free_est[t]) for t in tids] for p in people])
            big = np.where(cost <= max_d, cost, 1e9)
            for i, j in zip(*linear_sum_assignment(big)):
                if cost[i, j] <= max_d:
                    pairs.append((people[i], tids[j], float(cost[i, j])))
        switches = 0
        for person, tid, d in pairs:
            if person in last and last[person] != tid:
                switches += 1
            last[person] = tid
            self._sq_sum += d * d
        match = FrameMatch(f.t_s, tuple(pairs), len(f.truth) - len(pairs),
                           len(f.estimates) - len(pairs), switches)
        self.frames += 1
        self.truth_objects += len(f.truth)
        self.matches += len(pairs)
        self.misses += match.misses
        self.false_positives += match.false_positives
        self.id_switches += switches
        return match

    def result(self) -> TrackingMetrics:
        """The counts so far with RMSE (nan without matches) and MOTA (nan without truth)."""
        rmse = math.sqrt(self._sq_sum / self.matches) if self.matches else math.nan
        errors = self.misses + self.false_positives + self.id_switches
        mota = 1.0 - errors / self.truth_objects if self.truth_objects else math.nan
        return TrackingMetrics(self.frames, self.truth_objects, self.matches, self.misses,
                               self.false_positives, self.id_switches, rmse, mota)


def match_frames(frames: Sequence[Frame], max_distance_m: float = 1.0) -> list[FrameMatch]:
    """Per-frame CLEAR MOT correspondences between persons and tracks."""
    acc = ClearMot(max_distance_m)
    return [acc.add(f) for f in frames]


def tracking_metrics(frames: Sequence[Frame], max_distance_m: float = 1.0) -> TrackingMetrics:
    """Matches, misses, false positives, identity switches, RMSE and MOTA of a run."""
    acc = ClearMot(max_distance_m)
    for f in frames:
        acc.add(f)
    return acc.result()


def id_switches(frames: Sequence[Frame], max_distance_m: float = 1.0) -> int:
    """Times a person was matched to a different track than at its previous match."""
    return tracking_metrics(frames, max_distance_m).id_switches


def position_rmse(frames: Sequence[Frame], max_distance_m: float = 1.0) -> float:
    """Root-mean-square position error (m) over matched pairs."""
    return tracking_metrics(frames, max_distance_m).rmse_m


def mota(frames: Sequence[Frame], max_distance_m: float = 1.0) -> float:
    """Multiple-object tracking accuracy, 1 - (misses + false positives + switches) / truth."""
    return tracking_metrics(frames, max_distance_m).mota


def attention_share(focus_log: Sequence[tuple[float, Hashable | None]],
                    end_s: float | None = None) -> dict[Hashable | None, float]:
    """Share of time each focus (a person, an exhibit or None) held, from the log's first
    stamp to ``end_s`` (default: the last stamp). An entry holds until the next one; the
    log is read in stamp order, so a run-length log (an entry only when the focus changes)
    gives the same shares, given ``end_s``. Shares sum to 1 (empty dict if no time passed)."""
    log = sorted(focus_log, key=lambda e: e[0])
    if not log:
        return {}
    end = log[-1][0] if end_s is None else end_s
    held: dict[Hashable | None, float] = {}
    for (t0, who), nxt in zip(log, [*log[1:], (end, None)]):
        dt = max(0.0, min(nxt[0], end) - t0)
        held[who] = held.get(who, 0.0) + dt
    total = sum(held.values())
    if total <= 0.0:
        return {}
    return {who: dt / total for who, dt in held.items() if dt > 0.0}
