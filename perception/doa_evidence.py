"""The direction tracker's accumulated evidence, and a second talker's track beside it.

``Evidence`` is what ``perception.doa.DoaTracker`` accumulates over voiced frames: their
weighted, PHAT-normalised cross-spectra, forgotten with the tracker's memory, and the
statistics its sigma needs (frames, coherence, direct share, the spread of the frames' own
GCC peaks).

``SecondTalker`` finds a new talker while the reported one still talks (an overlap) or
while the reported one's voice still lingers in the evidence. The frames whose own GCC peak
lies away from the reported delay are accumulated on their own, with a shorter memory; the
peak of that second cross-spectrum is the second talker's delay. It takes over the report
(``DoaTracker`` then continues from the second evidence, not from nothing) once, over the
last ``window_s``, frames that agree with the second delay weigh as much as those that agree
with the reported one, enough of them agree, and most of the weight of the recent frames
away from the reported delay agrees with the second one (``SECOND_CONCENTRATION``: one
source; a room's echoes of the reported talker scatter, and a talker's frames gather at
their delay even while some echoes scatter beside them). The talker it took over from takes it back
within ``SECOND_RETURN_S`` only if their frames weigh clearly more (``SECOND_RETURN_RATIO``):
in a long overlap of two voices of one level the report does not flip at every syllable.
Frames are weighed as they are accumulated: by their share of new power (the precedence
effect: onsets carry the direct sound, the old talker's reverberant tail hardly counts) and
by their coherence.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np

_EPS = 1e-20
SECOND_LAG_SAMPLES = 3.0  # a frame this far from the reported delay is another talker's
SECOND_AGREE_SAMPLES = 1.5  # a frame this close to the second delay agrees with it
SECOND_KEEP_SAMPLES = 1.5  # ... this close to the reported delay, with the reported talker
SECOND_COHERENCE = 0.3  # frames less coherent than this are counted by no one
SECOND_MIN_FRAMES = 5  # agreeing coherent frames (age-weighted) before the second takes over
SECOND_RATIO = 0.5  # their weight over that of the frames agreeing with the reported delay
SECOND_CONCENTRATION = 0.8  # of the recent frames' weight away from the reported delay, the
# share that must agree with the second delay (pyroomacoustics rooms, docs/audio.md)
SECOND_MEMORY_S = 0.2  # forgetting time of the second evidence and of the frame counts
SECOND_RETURN_S = 1.0  # for this long after a takeover, the talker taken over from ...
SECOND_RETURN_RATIO = 2.0  # ... takes the report back only with this ratio (no ping-pong)


_total = np.add.reduce  # ndarray.sum without its Python layers: the same sums


@functools.lru_cache(maxsize=64)
def age_factors(forget: float, frames: int) -> np.ndarray:
    """The age factors of a block's ``frames`` frames, oldest first: forget^(frames-1) ... 1
    (read only, shared: blocks bring the same few counts of frames again and again)."""
    ages = forget ** np.arange(frames - 1, -1, -1)
    ages.flags.writeable = False
    return ages


class Evidence:
    """Weighted cross-spectra of voiced frames and their statistics, forgotten by ``decay``."""

    def __init__(self, bins: int) -> None:
        self.acc = np.zeros(bins, dtype=complex)
        self.abs = 0.0  # total weighted magnitude: the largest GCC value the sum can reach
        self.n = 0.0  # frames, age-weighted
        self.coh = 0.0  # sum of the frames' coherence
        self.share = 0.0  # sum of the frames' mean direct share
        self.lag_w = 0.0  # sums of frame weight, weight x lag, weight x lag^2, weight^2
        self.lag_m1 = 0.0
        self.lag_m2 = 0.0
        self.lag_w2 = 0.0

    def decay(self, factor: float) -> None:
        """Age everything by ``factor`` (the forgetting over the frames just analysed)."""
        self.acc *= factor
        self.abs *= factor
        self.n *= factor
        self.coh *= factor
        self.share *= factor
        self.lag_w *= factor
        self.lag_m1 *= factor
        self.lag_m2 *= factor
        self.lag_w2 *= factor * factor

    def add(self, weighted: np.ndarray, ages: np.ndarray, lags_s: np.ndarray,
            coherence: np.ndarray, share: np.ndarray) -> None:
        """Accumulate frames: ``weighted`` (frames, bins) cross-spectra, each frame's age
        factor, own GCC peak lag, coherence and mean direct share."""
        self.acc += ages @ weighted
        mass = _total(np.abs(weighted), axis=1)
        self.abs += float(ages @ mass)
        w = ages * mass
        self.lag_w += float(_total(w))
        self.lag_m1 += float(w @ lags_s)
        self.lag_m2 += float(w @ lags_s ** 2)
        self.lag_w2 += float(w @ w)
        self.n += float(_total(ages))
        self.coh += float(ages @ coherence)
        self.share += float(ages @ share)

    def lag_spread_s(self) -> float:
        """The weighted spread of the frames' own GCC peaks about their mean."""
        w = max(self.lag_w, _EPS)
        mean = self.lag_m1 / w
        return math.sqrt(max(0.0, self.lag_m2 / w - mean * mean))

    def frames_eff(self) -> float:
        """The effective number of frames behind it: (sum w)^2 / sum w^2."""
        return self.lag_w ** 2 / max(self.lag_w2, _EPS)


class SecondTalker:
    """A second talker's delay beside the reported one (see the module text).

    ``step`` per analysed block with the block's voiced frames (empty arrays for an unvoiced
    block) and the delay reported before it; returns True when the second talker takes over,
    and ``evidence`` is then theirs to continue from.
    """

    def __init__(self, bins: int, fs: float, hop_s: float,
                 memory_s: float = SECOND_MEMORY_S) -> None:
        self.bins = bins
        self.fs = float(fs)
        self._forget = math.exp(-hop_s / memory_s)
        self._keep = max(1, int(math.ceil(4.0 * memory_s / hop_s)))  # frames worth keeping
        self._hop_s = hop_s
        self.reset()

    def reset(self, taken_from_s: float | None = None) -> None:
        """Forget the second evidence and the recent frames; ``taken_from_s``: the delay
        reported until a takeover (its talker takes the report back less readily), None:
        start over entirely."""
        self.taken_from_s = taken_from_s
        self._return_left_s = SECOND_RETURN_S if taken_from_s is not None else 0.0
        self.evidence = Evidence(self.bins)
        self.tau_s: float | None = None  # the second delay, once there is evidence
        # the last ``_keep`` voiced frames, oldest first, a row each: (own peak lag s,
        # coherence, weight, age factor), the last two aged as they go
        self._frames = np.zeros((self._keep, 4))
        self._held = 0

    def step(self, frames: int, weighted: np.ndarray, lags_s: np.ndarray,
             coherence: np.ndarray, share: np.ndarray, reported_tau_s: float | None,
             search) -> bool:
        """Age by ``frames`` hops, take this block's voiced frames (``weighted`` cross-spectra,
        their own peak lags, coherence and mean direct share; ``search`` the tracker's
        ``perception.doa_lag.LagSearch``) and say whether the second talker takes over."""
        decay = self._forget ** frames
        self._return_left_s = max(0.0, self._return_left_s - frames * self._hop_s)
        self.evidence.decay(decay)
        self._frames[:self._held, 2:] *= decay
        if reported_tau_s is None or lags_s.size == 0:
            return False
        k = lags_s.size
        ages = age_factors(self._forget, k)
        mass = _total(np.abs(weighted), axis=1)
        self._hold(lags_s, coherence, ages * mass, ages)
        away = np.abs(lags_s - reported_tau_s) * self.fs > SECOND_LAG_SAMPLES
        if away.any():
            self.evidence.add(weighted[away], ages[away], lags_s[away], coherence[away],
                              share[away])
        if self.evidence.abs <= 0.0:
            return False
        corr = search.correlation(self.evidence.acc)
        near = np.abs(search.lags_s - reported_tau_s) * self.fs <= SECOND_LAG_SAMPLES
        if near.all():
            return False
        corr[near] = -np.inf  # the second talker's peak, away from the reported one's
        tau = float(search.lags_s[int(corr.argmax())])
        self.tau_s = tau
        if not concentrated(self._frames[:self._held], tau, reported_tau_s, self.fs):
            return False  # scattered frames: echoes rather than a talker
        back = (self._return_left_s > 0.0 and self.taken_from_s is not None
                and abs(tau - self.taken_from_s) * self.fs <= SECOND_AGREE_SAMPLES)
        return takes_over(self._frames[:self._held], tau, reported_tau_s, self.fs,
                          ratio=SECOND_RETURN_RATIO if back else SECOND_RATIO)

    def _hold(self, *columns: np.ndarray) -> None:
        """Append frames (their lags, coherence, weights, age factors) to the recent ones,
        dropping the oldest past ``_keep``."""
        k = min(columns[0].size, self._keep)
        drop = max(0, self._held + k - self._keep)
        if drop:
            self._frames[:self._held - drop] = self._frames[drop:self._held]
            self._held -= drop
        rows = self._frames[self._held:self._held + k]
        for j, column in enumerate(columns):
            rows[:, j] = column[-k:]
        self._held += k


def _in_order_sum(x: np.ndarray) -> float:
    """0 plus each value in turn, oldest first (as a running total would)."""
    return float(np.add.accumulate(x)[-1]) if x.size else 0.0


def concentrated(frames: np.ndarray, second_tau_s: float, reported_tau_s: float, fs: float,
                 share: float = SECOND_CONCENTRATION) -> bool:
    """Whether, of the coherent recent frames ((own peak lag s, coherence, weight, age
    factor) rows, the weight aged) that peak away from the reported delay, at least
    ``share`` of the weight agrees with the second delay: one talker there, not echoes."""
    lag, w = frames[:, 0], frames[:, 2]
    counted = ~(frames[:, 1] < SECOND_COHERENCE)
    away = counted & (np.abs(lag - reported_tau_s) * fs > SECOND_LAG_SAMPLES)
    total = _in_order_sum(w[away])
    agree = _in_order_sum(w[away & (np.abs(lag - second_tau_s) * fs <= SECOND_AGREE_SAMPLES)])
    return total > 0.0 and agree >= share * total


def takes_over(frames: Sequence[tuple[float, float, float, float]] | np.ndarray,
               second_tau_s: float, reported_tau_s: float, fs: float,
               min_frames: float = SECOND_MIN_FRAMES, ratio: float = SECOND_RATIO) -> bool:
    """Whether recent frames ((own peak lag s, coherence, weight, age factor) each, or an
    array of such rows; the weight already aged) favour the second delay: at least
    ``min_frames`` coherent frames (each counted by its age factor, the newest 1) agree with
    it, and they weigh at least ``ratio`` times the frames that agree with the reported
    delay."""
    f = np.asarray(frames, dtype=float).reshape(-1, 4)
    lag, w = f[:, 0], f[:, 2]
    counted = ~(f[:, 1] < SECOND_COHERENCE)
    new = counted & (np.abs(lag - second_tau_s) * fs <= SECOND_AGREE_SAMPLES)
    old = counted & ~new & (np.abs(lag - reported_tau_s) * fs <= SECOND_KEEP_SAMPLES)
    new_w, new_n = _in_order_sum(w[new]), _in_order_sum(f[new, 3])
    old_w = _in_order_sum(w[old])
    return new_n >= min_frames and new_w > 0.0 and new_w >= ratio * old_w
