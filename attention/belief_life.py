"""The belief's track life cycle after each face batch: hits and misses, confirmation
(fewer hits for an isolated track), loss, deletion, and a newly confirmed track merged into
the older one whose person it found again (``attention.belief``, whose ``Belief`` takes these
as a mixin: they read and change its tracks and counts)."""

from __future__ import annotations

import math

import numpy as np

from attention.association import Gates
from attention.belief_voice import VoiceSteps
from attention.track import Track


def _position_d2(a: Track, b: Track) -> float | None:
    """Squared Mahalanobis distance of two tracks' positions under both their covariances
    (3 dof); None if that sum is singular."""
    fit = _position_fit(a, b)
    return None if fit is None else fit[0]


def _position_fit(a: Track, b: Track) -> tuple[float, float] | None:
    """(squared Mahalanobis distance, cost) of two tracks' positions under both their
    covariances S = Pa + Pb: the cost d^2 + ln det S is the negative log likelihood up to a
    constant, so a very uncertain track does not win by its spread alone; None if S is
    singular."""
    d = a.kf.x[:3] - b.kf.x[:3]
    s = a.kf.P[:3, :3] + b.kf.P[:3, :3]
    sign, logdet = np.linalg.slogdet(s)
    if sign <= 0:
        return None
    try:
        d2 = float(d @ np.linalg.solve(s, d))
    except np.linalg.LinAlgError:
        return None
    return d2, d2 + float(logdet)


def _likelier_than_newcomer(old: Track, new: Track, area_m2: float) -> bool:
    """Whether ``new``'s position is likelier under ``old``'s (both covariances, on the floor)
    than a newcomer's anywhere on ``area_m2``: an old track spread wide by seconds out of
    view agrees with a face far off, but a person standing still there is then likelier."""
    d = new.kf.x[:2] - old.kf.x[:2]
    s = old.kf.P[:2, :2] + new.kf.P[:2, :2]
    det = float(s[0, 0] * s[1, 1] - s[0, 1] * s[1, 0])
    if not det > 0.0:
        return False
    d2 = float(s[1, 1] * d[0] * d[0] - 2.0 * s[0, 1] * d[0] * d[1] + s[0, 0] * d[1] * d[1]) / det
    return math.exp(-0.5 * d2) / (2.0 * math.pi * math.sqrt(det)) > 1.0 / area_m2


class LifeCycleSteps(VoiceSteps):
    """The life-cycle methods of ``attention.belief.Belief`` (state kept by ``Belief``; an
    unseen speaker's merge and mirror are ``VoiceSteps``')."""

    gates: Gates

    def _promote(self, tr: Track, score: float = 0.0) -> bool:
        """Confirm a tentative track with M hits in its window (fewer when it is far from
        every other track: then it cannot be one of them; one when its first face, of
        ``score``, is that sure besides); True if it was."""
        if tr.status != "tentative":
            return False
        need = self.settings.confirm_hits
        if self._isolated(tr):
            need = min(need, self.settings.confirm_hits_isolated)
            if score >= self.settings.confirm_score_first:
                need = 1
        if sum(tr.chances) >= need:
            tr.status = "confirmed"
            self.counts["confirmed"] += 1
            return True
        return False

    def _isolated(self, tr: Track) -> bool:
        """Whether every other track is farther than ``isolation_m`` from ``tr`` and outside
        the face gate of both uncertainties (a lost track's grown one covers more ground)."""
        gap2 = self.settings.isolation_m ** 2
        pos = tr.kf.x[:3]
        for other in self._tracks:
            if other is tr:
                continue
            d = other.kf.x[:3] - pos
            if float(d @ d) <= gap2:
                return False
            d2 = _position_d2(other, tr)
            if d2 is None or d2 <= self.gates.face:
                return False
        return True

    def _reacquire(self, new: Track, stamp_s: float, hit: set[int]) -> Track | None:
        """A newly confirmed track that agrees (Mahalanobis, 3 dof) with an older confirmed
        or lost one not seen in this batch is that person found again: the old track takes
        its state and keeps its id. Of several, the most likely (``_position_fit``'s cost),
        not the nearest by d^2, which an old track's spread alone would win; and only where
        that is likelier than a newcomer (``newcomer_area_m2``). Returns the old track, if
        any (``new`` is then to go)."""
        best, best_cost = None, math.inf
        for old in self._tracks:
            if old is new or old.id in hit or old.status == "tentative" or old.unseen_speaker:
                continue
            fit = _position_fit(old, new)
            if fit is not None and fit[0] <= self.gates.face and fit[1] < best_cost \
                    and _likelier_than_newcomer(old, new, self.settings.newcomer_area_m2):
                best, best_cost = old, fit[1]
        if best is None:
            return None
        best.kf.x, best.kf.P = new.kf.x.copy(), new.kf.P.copy()
        best.chances, best.misses, best.hit_batch = new.chances, 0, new.hit_batch
        best.last_seen_s = stamp_s
        self._carry_voice(new, best)
        if best.status == "lost":
            self.counts["found_again"] += 1
        best.status = "confirmed"
        self.counts["reacquired"] += 1
        return best

    def _hit(self, tr: Track, stamp_s: float, batch: int, hit: set[int], dead: set[int],
             done: set[int]) -> None:
        """``tr`` seen in face batch ``batch``: a hit in its window, and its status moved on
        (a lost track found again, a tentative one promoted)."""
        tr.hit_batch = batch
        tr.chances.append(True)
        tr.misses = 0
        tr.last_seen_s = stamp_s
        if tr.status == "lost":
            tr.status = "confirmed"
            self.counts["found_again"] += 1
        if tr.status == "tentative" and self._promote(tr):
            # an older track's person: merged into it (this one dead, the older one done)
            found = self._reacquire(tr, stamp_s, hit)
            if found is not None:
                dead.add(tr.id)
                done.add(found.id)
                self.counts["deleted"] -= 1  # merged, not lost

    def _life_cycle(self, stamp_s: float, tracks: list[Track], hit: set[int],
                    seen: list[bool] | None) -> None:
        """Hits and misses of the tracks that existed before this batch; ``seen`` says
        which of them were predicted inside a view (None: every one of them was hit)."""
        s = self.settings
        dead: set[int] = set()
        done: set[int] = set()  # found again by a merge in this batch: no miss
        batch = self.counts["face_batches"]
        if seen is None:  # the usual case: the hits alone
            for tr in tracks:
                if not ((dead or done) and (tr.id in dead or tr.id in done)):
                    self._hit(tr, stamp_s, batch, hit, dead, done)
        else:
            for tr, in_view in zip(tracks, seen):
                if (dead or done) and (tr.id in dead or tr.id in done):
                    continue
                if tr.id in hit:
                    self._hit(tr, stamp_s, batch, hit, dead, done)
                elif in_view and tr.status != "lost":
                    tr.chances.append(False)
                    tr.misses += 1
                    if tr.status == "tentative":
                        if tr.chances.count(False) > s.confirm_window - s.confirm_hits:
                            face = self._face_on_cone(tr, stamp_s) if tr.unseen_speaker else None
                            if face is not None:  # a face in view explains the voice
                                self._merge_voice(tr, face)
                                if tr.id in hit:  # the face, hit, took the hypothesis's id
                                    hit.add(face.id)
                                dead.add(tr.id)
                                self.counts["deleted"] -= 1  # merged, not lost
                            elif tr.unseen_speaker and not tr.flipped and tr.mic is not None:
                                tr.reflect(*tr.mic)
                                tr.flipped = True
                                tr.chances.clear()
                                tr.misses = 0
                                self.counts["flipped"] += 1
                            else:
                                dead.add(tr.id)
                    elif tr.status == "confirmed" and tr.misses >= s.lost_misses:
                        tr.status = "lost"  # not where we thought: somewhere about, for a while
                        tr.widen(s.lost_spread_m)
                        self.counts["lost"] += 1
                    if tr.misses >= s.delete_misses:
                        dead.add(tr.id)
                elif self._too_uncertain(tr.kf.P) or (
                        tr.status == "lost" and stamp_s - tr.last_seen_s > s.lost_keep_s):
                    dead.add(tr.id)
        if dead:
            self._tracks = [tr for tr in self._tracks if tr.id not in dead]
            self.counts["deleted"] += len(dead)

    def _too_uncertain(self, p: np.ndarray) -> bool:
        """Whether the position sd (largest eigenvalue) passes ``delete_sigma_m``."""
        return too_uncertain(p, self.settings.delete_sigma_m**2)


def too_uncertain(p: np.ndarray, limit_m2: float) -> bool:
    """Whether the largest eigenvalue of ``p``'s position block (by ``eigvalsh``, which
    reads its lower triangle) exceeds ``limit_m2``. A symmetric matrix's eigenvalues are
    at most its Frobenius norm in size, so a track well inside the limit (every one the
    robot keeps, at each decision) is told so without the eigenvalues; near it, or for
    non-finite entries, by ``eigvalsh`` itself (the same answer either way)."""
    (a00, _, _, *_), (a10, a11, _, *_), (a20, a21, a22, *_) = p[:3].tolist()
    if a00 * a00 + a11 * a11 + a22 * a22 + 2.0 * (a10 * a10 + a20 * a20 + a21 * a21) \
            < NORM_MARGIN * limit_m2 * limit_m2:
        return False
    return float(np.linalg.eigvalsh(p[:3, :3])[-1]) > limit_m2


# the Frobenius bound is trusted this far inside the limit (its square): far beyond the
# rounding of the norm's sum and of eigvalsh (a few 1e-16 of the matrix's norm)
NORM_MARGIN = 1.0 - 1e-6
