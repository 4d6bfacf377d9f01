"""Whose voice it is: each voiced sound block credited to the person who best explains the
voice over a short window, not block by block.

A hidden "who is speaking" state over the live tracks and one more, ``ELSEWHERE`` (a source
that no track explains), is filtered forward block by block (the forward pass of a hidden
Markov model):

* under a track, a block's cone angle is a Gaussian about the track's predicted cone angle
  (its position uncertainty across the cone plus the block's sigma), with a small share of
  outliers (echoes, a cough); under ELSEWHERE it is uniform over the cone angles;
* a face whose mouth moves (``FaceMeasurement.mouth_activity``, seen within
  ``MOUTH_FRESH_S``) is more likely the talker, a still one less: independent evidence that
  tells apart faces on nearly the same cone;
* consecutive blocks come from a direction tracker that averages over its memory, so they
  are far from independent: each block's likelihood is tempered (raised to ``TEMPERING``);
* between blocks the speaker may change: with ``switch_probability`` per voiced block, and
  after a silence the state relaxes toward uniform (time constant ``RESET_S``).

The block is credited to the most probable track once that holds ``credit_probability``.
An unseen-speaker hypothesis is asked for only when ELSEWHERE has been the most probable for
``unseen_blocks`` voiced blocks in a row: no visible face explained the voice over that time.
A hypothesis on the same cone as a visible face that explains the voice now is merged into
that face's track (``merges``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from attention.measurement_models import cone_angle_gradient
from attention.track import Track
from perception.measurements import SoundMeasurement

ELSEWHERE = 0  # the state "a source no track explains" (track ids start at 1)
OUTLIER_SHARE = 0.05  # of a speaker's blocks, anywhere on the cone
TEMPERING = 0.5  # per-block likelihood exponent: blocks overlap in the tracker's memory
# a hypothesis goes over to a face only this near the voice's cone, however wide the block's
# sigma (a turning head widens it by the turn: any face in view would fit the gate then)
MERGE_MAX_RAD = math.radians(10.0)
RESET_S = 0.3  # after a silence this long the speaker is mostly open again
MOUTH_FRESH_S = 0.3  # a mouth seen moving (or still) this recently counts
# the mouth score's window (perception.mouth_activity.MouthSettings.window_s): a face that
# has just stopped talking still scores as talking for about this long
MOUTH_LAG_S = 0.3
VISIBLE_S = 0.5  # a face track seen this recently is visible
# Mouth scores (``perception.mouth_activity``, ``robotinho bench mouth``): talking faces
# 0.52-0.72, still ones 0.28-0.54 (a photograph's turned face highest)
MOUTH_EVEN = 0.45  # as likely talking as not
MOUTH_SLOPE = 4.0  # log odds per unit of score: a talker (0.7) against a still face (0.3): x5
MOUTH_CAP = 5.0  # the mouth alone never outweighs the voice more than this
MOUTH_STILL = 0.35  # a fresh mouth score below this: the face is seen not talking
MOUTH_TALKING = 0.65  # ... above this while a voice is heard: that face talks too
_UNIFORM = 1.0 / math.pi  # density of a cone angle anywhere in [-pi/2, pi/2]


@dataclass(frozen=True)
class VoiceSettings:
    """How readily the voice changes hands, is credited, and starts an unseen speaker."""

    switch_probability: float = 0.05  # per voiced block, that another one speaks now
    credit_probability: float = 0.5  # a track this probable gets the block
    unseen_blocks: int = 5  # voiced blocks in a row no track explains: an unseen speaker
    mouth_weight: float = 1.0  # exponent on the mouth's odds of talking
    gate: float = 6.63  # chi-square (1 dof) gate on the cone angle for a filter update


@dataclass(frozen=True)
class Credit:
    """What one voiced block says: the track it is credited to (None: undecided), whether its
    cone angle gates with that track (then it updates the filter), whether no track has
    explained the voice for long enough to start an unseen speaker, and (hypothesis, face
    track) pairs to merge."""

    track: Track | None
    gated: bool
    start_unseen: bool
    merges: tuple[tuple[Track, Track], ...]
    also: tuple[Track, ...] = ()  # visible faces talking too, by their mouths


def cone_fit(tr: Track, m: SoundMeasurement) -> tuple[float, float]:
    """(squared Mahalanobis distance, variance) of the block's cone angle under ``tr``."""
    x, p = tr.kf.x, tr.kf.P
    angle, gradient = cone_angle_gradient(x, m.origin_m, m.axis_m)
    h = np.array(gradient)  # (cone_jacobian's first three)
    var = float(h @ p[:3, :3] @ h) + m.sigma_rad**2
    y = m.cone_angle_rad - angle
    return y * y / var, var


def cone_likelihood(d2: float, var: float) -> float:
    """Density of a cone angle at squared distance ``d2`` of a Gaussian of variance ``var``,
    mixed with ``OUTLIER_SHARE`` uniform over the cone angles."""
    gauss = math.exp(-0.5 * d2) / math.sqrt(2.0 * math.pi * var)
    return (1.0 - OUTLIER_SHARE) * gauss + OUTLIER_SHARE * _UNIFORM


def mouth_odds(activity: float, weight: float) -> float:
    """The likelihood factor of a mouth score in [0, 1]: exp(``MOUTH_SLOPE`` (a - ``MOUTH_EVEN``))
    to the power ``weight``, 1 at the score between a still and a talking mouth, within
    1/``MOUTH_CAP`` .. ``MOUTH_CAP``."""
    x = weight * MOUTH_SLOPE * (min(max(activity, 0.0), 1.0) - MOUTH_EVEN)
    return math.exp(max(-math.log(MOUTH_CAP), min(math.log(MOUTH_CAP), x)))


def visible(tr: Track, t_s: float) -> bool:
    """A face track whose face was seen within ``VISIBLE_S``."""
    return not tr.unseen_speaker and t_s - tr.last_seen_s <= VISIBLE_S


def fresh_mouth(tr: Track, t_s: float) -> float | None:
    """The track's mouth score if its face was seen within ``MOUTH_FRESH_S``, else None."""
    if tr.mouth_activity is None or t_s - tr.mouth_stamp_s > MOUTH_FRESH_S:
        return None
    return tr.mouth_activity


def mouth_still(tr: Track, t_s: float) -> bool:
    """The track's mouth was seen lately, and not moving: that face is not the talker."""
    score = fresh_mouth(tr, t_s)
    return score is not None and score < MOUTH_STILL


def mouth_talking(tr: Track, t_s: float) -> bool:
    """A visible face whose mouth was seen lately, clearly moving."""
    score = fresh_mouth(tr, t_s)
    return score is not None and score >= MOUTH_TALKING and visible(tr, t_s)


class VoiceAttribution:
    """The forward filter of who is speaking (see the module text); ``step`` per voiced
    block with the belief's live tracks, already predicted to the block's time."""

    def __init__(self, settings: VoiceSettings | None = None) -> None:
        self.settings = settings or VoiceSettings()
        self.posterior: dict[int, float] = {ELSEWHERE: 1.0}
        self._last_s = -math.inf
        self._elsewhere_run = 0

    def _prior(self, ids: Sequence[int], t_s: float) -> dict[int, float]:
        """The posterior carried to ``t_s``: kept with 1 - p, spread evenly with p, where p
        grows from the switch probability toward 1 over a silence."""
        gap = max(t_s - self._last_s, 0.0)
        p = self.settings.switch_probability
        p = 1.0 - (1.0 - p) * math.exp(-gap / RESET_S) if math.isfinite(gap) else 1.0
        share = p / (len(ids) + 1)
        old = self.posterior
        kept = sum(old.get(i, 0.0) for i in (ELSEWHERE, *ids)) or 1.0
        prior = {i: (1.0 - p) * old.get(i, 0.0) / kept + share for i in ids}
        prior[ELSEWHERE] = (1.0 - p) * old.get(ELSEWHERE, 0.0) / kept + share
        return prior

    def step(self, m: SoundMeasurement, tracks: Sequence[Track]) -> Credit:
        s = self.settings
        ids = [tr.id for tr in tracks]
        prior = self._prior(ids, m.stamp_s)
        self._last_s = m.stamp_s
        post = {ELSEWHERE: prior[ELSEWHERE] * _UNIFORM**TEMPERING}
        fits: dict[int, float] = {}
        off: dict[int, float] = {}  # the cone angle's residual under each track, rad
        liks: dict[int, float] = {}
        for tr in tracks:
            d2, var = cone_fit(tr, m)
            fits[tr.id] = d2
            off[tr.id] = math.sqrt(d2 * var)
            lik = cone_likelihood(d2, var)
            score = fresh_mouth(tr, m.stamp_s)
            if score is not None:
                lik *= mouth_odds(score, s.mouth_weight)
            liks[tr.id] = lik
            post[tr.id] = prior[tr.id] * lik**TEMPERING
        total = sum(post.values())
        self.posterior = {i: v / total for i, v in post.items()} if total > 0 else prior
        best = max(tracks, key=lambda tr: self.posterior[tr.id], default=None)
        lead = self.posterior[best.id] if best is not None else 0.0
        if self.posterior[ELSEWHERE] > lead:
            self._elsewhere_run += 1
        else:
            self._elsewhere_run = 0
        start = self._elsewhere_run >= s.unseen_blocks
        if start:
            self._elsewhere_run = 0
        credited = best if best is not None and lead >= s.credit_probability else None
        faces = [tr for tr in tracks if visible(tr, m.stamp_s) and fits[tr.id] <= s.gate
                 and off[tr.id] <= MERGE_MAX_RAD and not mouth_still(tr, m.stamp_s)]
        # into the face that best explains the block, its mouth counted: of two faces on
        # nearly one cone, the one seen talking, not merely the nearer cone
        merges = tuple(
            (h, max(faces, key=lambda f: liks[f.id])) for h in tracks
            if h.unseen_speaker and faces and fits[h.id] <= s.gate)
        also = tuple(tr for tr in tracks
                     if tr is not credited and mouth_talking(tr, m.stamp_s))
        return Credit(credited, credited is not None and fits[credited.id] <= s.gate, start,
                      merges, also)

    def adopt(self, new_id: int, share: float = 0.8) -> None:
        """A hypothesis started for the voice now takes ``share`` of ELSEWHERE's mass."""
        moved = self.posterior.get(ELSEWHERE, 0.0) * share
        self.posterior[ELSEWHERE] = self.posterior.get(ELSEWHERE, 0.0) - moved
        self.posterior[new_id] = self.posterior.get(new_id, 0.0) + moved

    def merge(self, gone_id: int, into_id: int) -> None:
        """A merged track's mass goes to the track it was merged into."""
        self.posterior[into_id] = (self.posterior.get(into_id, 0.0)
                                   + self.posterior.pop(gone_id, 0.0))
