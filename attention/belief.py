"""The multi-person belief: one extended Kalman filter per person in the global frame, fed
by faces (bearing and range from either camera) and voiced sound blocks (a cone angle).

Faces are associated per camera by Mahalanobis gating and a global assignment; the cameras
of one batch are taken in turn, so a person seen by both updates one track twice instead of
starting a second one (``attention.association``). A track lives tentative -> confirmed
(``confirm_hits`` of the last ``confirm_window`` chances) -> lost (``lost_misses`` misses in a
row: the person moved unseen, so the position spreads by ``lost_spread_m`` and misses no
longer count) -> deleted (``lost_keep_s`` after its last face, or once its position sd passes
``delete_sigma_m``; a tentative track after ``delete_misses`` misses in a row). A chance is
a batch whose views contain the track's predicted position (``view_margin_m`` inside the
image's sides), not hidden behind a nearer confirmed person
(``occlusion_radius_m``), so people out of view or behind others are never penalised; a
tentative track is deleted once it can no longer make M of N. A track that coasted out of
view until too uncertain to take faces directly (``REACQUIRE_SIGMA_M``) is found again by
merging: the new track that its person's faces start is folded into it on confirmation,
and the old id stays.

Voiced sound blocks are credited to the person who best explains the voice over a short
window (``attention.voice``: cone angles against each track, and the faces' mouth motion),
which is marked speaking and, where the cone angle gates, updated. Only when no track
explains the voice over several blocks does it start an "unseen speaker" hypothesis on the
front bearing (at ``person_height_m`` on the measured cone), which a face found there takes
over. A hypothesis whose cone a visible face explains is merged into that face's track.
Since the microphone pair cannot tell front from back, a hypothesis looked at and not found
is moved once to the mirror position behind the pair, but only if no face in view lies
within ``mirror_clearance_rad`` of its voice's cone (else it is merged into that face).

Every method takes the time of its data: the belief never reads a clock.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from operator import attrgetter

import numpy as np

from attention.association import Gates, associate_faces, face_position, valid_sound
from attention.belief_life import LifeCycleSteps
from attention.face_batch import valid_faces
from attention.face_geometry import shared_origin, track_geometry
from attention.stacked import (
    Rows,
    apply_face,
    camera_updates,
    predict_all,
    stack,
    write_states,
)
from attention.track import MotionModel, Track, healthy
from attention.visibility import CameraView, hidden_behind
from attention.voice import VoiceAttribution, VoiceSettings
from config.behaviour import Belief as BeliefSettings
from perception.measurements import FaceMeasurement, SoundMeasurement

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]
STATUSES = ("tentative", "confirmed", "lost")
# of every track (or face) at once, at C speed
_ID, _CAMERA, _MOUTH = attrgetter("id"), attrgetter("camera"), attrgetter("mouth_activity")


@dataclass(frozen=True)
class PersonEstimate:
    """A person as the belief holds them at ``stamp_s``: position, velocity and position
    covariance (3x3) in the global frame, track status ('tentative', 'confirmed', 'lost')
    and whether they are speaking (heard within ``speaking_hold_s``). ``first_seen_s`` is
    when the track began (seen or heard), ``last_seen_s`` its last face (its start, for a
    speaker not seen yet). ``unseen_speaker``: only heard so far, its range a guess (see
    ``covariance``); such a hypothesis stays 'tentative' until a face takes it over.
    ``voice_onset_s``: when its current (or last) run of speech began (its first block's
    start), ``last_voice_s`` the end of its last voiced block credited to it (-inf: never
    heard); ``mouth_only``: that run is credited so far only for a mouth seen moving while
    another's voice was heard, never by the voice's direction."""

    track_id: int
    stamp_s: float
    position_m: Vec3
    velocity_m_s: Vec3
    covariance: Mat3
    status: str
    speaking: bool
    first_seen_s: float
    last_seen_s: float
    unseen_speaker: bool
    voice_onset_s: float = -math.inf
    last_voice_s: float = -math.inf
    mouth_only: bool = False

    @property
    def sigma_m(self) -> float:
        """Square root of the largest eigenvalue of the position covariance."""
        return math.sqrt(max(float(np.linalg.eigvalsh(np.asarray(self.covariance))[-1]), 0.0))


SOUND_LATE_S = 0.03  # a sound block this much older than the belief is applied at its time


class Belief(LifeCycleSteps):
    """Where the people around the robot are, in the global frame, and who is speaking.

    ``reorder_window_s`` > 0 holds measurements back that long (by their stamps) and applies
    them in stamp order (``flush`` applies the rest); with 0 (the default) each is applied
    at once. Either way a measurement older than the belief's time ``t_s`` is dropped and
    counted, except a sound block at most ``SOUND_LATE_S`` older (a block ends after its
    centre, so frames often overtake it), which is applied at ``t_s``.
    ``counts``: face_batches, faces, sounds, unvoiced, stale, rejected (malformed or
    non-finite), refused_updates (an update that would have spoilt a filter, undone),
    range_outliers (faces used for their bearing only), duplicates, created, confirmed,
    lost, found_again, reacquired, deleted, unseen_speakers, takeovers, flipped.
    """

    def __init__(self, settings: BeliefSettings, reorder_window_s: float = 0.0) -> None:
        self.settings = settings
        self.reorder_window_s = reorder_window_s
        self.model = MotionModel(settings.accel_sigma_m_s2, settings.initial_speed_sigma_m_s)
        self.gates = Gates.at(settings.gate_probability)
        self.voices = VoiceAttribution(VoiceSettings(
            switch_probability=settings.voice_switch_probability,
            credit_probability=settings.voice_credit_probability,
            unseen_blocks=settings.unseen_speaker_blocks,
            mouth_weight=settings.mouth_weight, gate=self.gates.sound))
        self.counts: dict[str, int] = dict.fromkeys(
            ("face_batches", "faces", "sounds", "unvoiced", "stale", "rejected",
             "refused_updates", "range_outliers", "duplicates", "created", "confirmed", "lost",
             "found_again", "reacquired", "deleted", "unseen_speakers", "takeovers",
             "flipped", "merged", "voice_onsets"), 0)
        self.t_s = -math.inf  # the time the belief has been brought to
        self._tracks: list[Track] = []
        self._next_id = 1
        self._talker_change_s = -math.inf  # the direction last turned to another talker
        self._queue: list[tuple[float, int, str, tuple]] = []
        self._seq = 0
        self._newest_s = -math.inf
        self._rows: Rows | None = None  # the last stacked face update of every track

    # --- input, in stamp order -------------------------------------------------------

    def update_faces(self, stamp_s: float, measurements: Sequence[FaceMeasurement],
                     views: Sequence[CameraView]) -> None:
        """The faces detected in the frames of ``views`` (all taken at about ``stamp_s``)."""
        self._submit(stamp_s, "faces", (tuple(measurements), tuple(views)))

    def update_sound(self, m: SoundMeasurement) -> None:
        """One sound block; only voiced blocks carry information about people."""
        self._submit(m.stamp_s, "sound", (m,))

    def flush(self, t_s: float = math.inf) -> None:
        """Apply the held-back measurements stamped up to ``t_s`` (default: all)."""
        while self._queue and self._queue[0][0] <= t_s:
            stamp, _, kind, args = heapq.heappop(self._queue)
            self._apply(stamp, kind, args)

    def _submit(self, stamp_s: float, kind: str, args: tuple) -> None:
        if not isinstance(stamp_s, (int, float)) or not math.isfinite(stamp_s):
            self.counts["rejected"] += 1
            return
        if self.reorder_window_s <= 0.0:
            self._apply(stamp_s, kind, args)
            return
        self._seq += 1
        heapq.heappush(self._queue, (stamp_s, self._seq, kind, args))
        self._newest_s = max(self._newest_s, stamp_s)
        self.flush(self._newest_s - self.reorder_window_s)

    def _apply(self, stamp_s: float, kind: str, args: tuple) -> None:
        if stamp_s < self.t_s:
            if kind == "sound" and self.t_s - stamp_s <= SOUND_LATE_S:
                # a block centred just before the newest frame: its bearing still holds
                args = (replace(args[0], stamp_s=self.t_s),)
            else:
                self.counts["stale"] += 1
                return
        if kind == "faces":
            self._faces(stamp_s, *args)
        else:
            self._sound(*args)

    def _advance(self, t_s: float, write: bool = True) -> tuple[np.ndarray, np.ndarray] | None:
        """Predict every track to ``t_s``; their states and covariances stacked, if
        ``predict_all`` gives them (then, with ``write`` False, not yet the tracks')."""
        self.t_s = t_s
        return predict_all(self._tracks, t_s, self.model, self._rows, write)

    # --- faces -------------------------------------------------------------------------

    def _faces(self, stamp_s: float, measurements: tuple[FaceMeasurement, ...],
               views: tuple[CameraView, ...]) -> None:
        self.counts["face_batches"] += 1
        valid, face_rows = valid_faces(measurements)
        self.counts["rejected"] += len(measurements) - len(valid)
        self.counts["faces"] += len(valid)
        # the prediction stays in x_all and p_all until a face update replaces it, or it is
        # written to the tracks (unwritten) before anything reads them
        stacked = self._advance(stamp_s, write=False)
        old = list(self._tracks)
        x_all, p_all = stacked if stacked is not None else stack(old)
        unwritten = stacked is not None
        pos = predicted = np.ascontiguousarray(x_all[:, :3])
        hit: set[int] = set()
        by_camera: dict[str, list[int]] = {}
        cameras = list(map(_CAMERA, valid))
        if cameras and cameras.count(cameras[0]) == len(cameras):  # the usual case: one
            by_camera[cameras[0]] = list(range(len(cameras)))
        else:
            for j, camera in enumerate(cameras):
                by_camera.setdefault(camera, []).append(j)
        for g, at in enumerate(by_camera.values()):
            if g > 0:  # the tracks as the previous camera's faces left them
                x_all, p_all = stack(self._tracks)
                pos = np.ascontiguousarray(x_all[:, :3])
            if len(at) == len(valid):
                group, rows = valid, face_rows
            else:
                group, rows = [valid[j] for j in at], face_rows[at]
            origin = shared_origin(rows) if len(x_all) else None
            geometry = None if origin is None \
                else track_geometry(x_all, p_all, origin, rows[:, 0])
            pairs = associate_faces(self._tracks, group, self.gates,
                                    self.counts["face_batches"], pos, p_all[:, :3, :3], rows,
                                    geometry)
            rows_out: list = []
            updates = camera_updates(self._tracks, pairs, x_all, p_all, rows, rows_out,
                                     geometry)
            self._rows = tuple(rows_out) if rows_out else None  # type: ignore[assignment]
            if rows_out and len(pairs) == len(rows_out[2]):  # every pair stacked, and taken
                write_states(self._tracks, rows_out[2], rows_out[3])  # (in order)
                unwritten = False
                hit.update(map(_ID, self._tracks))
                mouths = list(map(_MOUTH, group))  # (the pairs' faces, in order)
                if mouths.count(None) < len(mouths):
                    for (tr, _, _, _), mouth in zip(pairs, mouths):
                        if mouth is not None:
                            tr.mouth_activity, tr.mouth_stamp_s = mouth, stamp_s
                continue
            if unwritten:  # (the first camera's: no track made yet)
                write_states(self._tracks, x_all, p_all)
                unwritten = False
            for k, (tr, m, kind, r) in enumerate(pairs):
                if tr is None:
                    if kind != "new":
                        self.counts["duplicates"] += 1
                        continue
                    if (tr := self._new_track(stamp_s, m)) is None:
                        continue
                    self._tracks.append(tr)
                elif tr.unseen_speaker:
                    if not tr.reset_position(*face_position(m), self.model.initial_velocity_cov):
                        self.counts["refused_updates"] += 1
                        continue
                    tr.unseen_speaker = False
                    self.counts["takeovers"] += 1
                    hit.add(tr.id)
                elif type(done := updates.get(k, "iterate")) is tuple:  # stacked, and taken
                    tr.kf.x, tr.kf.P = done
                    hit.add(tr.id)
                elif apply_face(tr, m, kind, r, done):
                    hit.add(tr.id)
                    if kind == "bearing":
                        self.counts["range_outliers"] += 1
                else:
                    self.counts["refused_updates"] += 1
                    continue
                if m.mouth_activity is not None:
                    tr.mouth_activity, tr.mouth_stamp_s = m.mouth_activity, stamp_s
        if unwritten:  # no faces
            write_states(old, x_all, p_all)
        # a chance for the tracks not hit: predicted inside a view, not hidden (when every
        # track was hit, nobody needs it; the life cycle reads it of the others alone, so a
        # view that none of them is inside needs no occlusion test)
        seen = None
        if not hit.issuperset(map(_ID, old)):
            fronts = np.fromiter((tr.status == "confirmed" for tr in old), bool, len(old))
            missed = np.fromiter((tr.id not in hit for tr in old), bool, len(old))
            in_view = np.zeros(len(old), dtype=bool)
            for v in views:
                inside = v.sees_many(predicted) & missed
                if True in inside.tolist():
                    in_view = in_view | (inside & ~hidden_behind(
                        predicted, v.origin_m, fronts, self.settings.occlusion_radius_m))
            seen = in_view.tolist()
        self._life_cycle(stamp_s, old, hit, seen)

    def _new_track(self, stamp_s: float, m: FaceMeasurement) -> Track | None:
        pos, cov = face_position(m)
        tr = Track(self._next_id, stamp_s, pos, cov, self.model.initial_velocity_cov,
                   self.settings.confirm_window)
        if not healthy(tr.kf.x, tr.kf.P):
            self.counts["rejected"] += 1
            return None
        tr.hit_batch = self.counts["face_batches"]
        self._next_id += 1
        self.counts["created"] += 1
        self._promote(tr, m.score)
        return tr

    # --- sound -------------------------------------------------------------------------

    def _sound(self, m: SoundMeasurement) -> None:
        if not m.voiced:
            self.counts["unvoiced"] += 1
            return
        if not valid_sound(m):
            self.counts["rejected"] += 1
            return
        self.counts["sounds"] += 1
        self._advance(m.stamp_s)
        if m.new_talker:
            self._talker_change_s = m.stamp_s
        credit = self.voices.step(m, self._tracks)
        tr = credit.track
        for hypothesis, face in credit.merges:
            if hypothesis in self._tracks:
                self._merge_voice(hypothesis, face)
                self._tracks.remove(hypothesis)
                tr = face if tr is hypothesis else tr
        if credit.start_unseen:
            tr = self._unseen_speaker(m)
            self.voices.adopt(tr.id)
        elif tr is None:
            return  # not yet clear whose voice it is
        elif credit.gated:
            self._cone_update(tr, m)
        self._credit(tr, m)
        if credit.gated:
            tr.last_cone_s = tr.last_voice_s
        for other in credit.also:  # a second talker the voice's direction does not show
            if other in self._tracks and not self._turned_from(other, m.stamp_s):
                self._credit(other, m, cone=False)

    # --- output ------------------------------------------------------------------------

    def _estimate(self, tr: Track, t_s: float) -> PersonEstimate | None:
        x, p = tr.kf.x, tr.kf.P
        dt = t_s - tr.t_s
        if dt > 0.0:
            f, q = self.model.matrices(dt, tr.coasting(t_s))
            x = f @ x
            p = f @ p @ f.T + q
            if self._too_uncertain(p):
                return None
        xs = x.tolist()  # (the floats float() gives each entry)
        r0, r1, r2 = p[:3].tolist()
        return PersonEstimate(
            track_id=tr.id, stamp_s=t_s, position_m=tuple(xs[:3]),  # type: ignore[arg-type]
            velocity_m_s=tuple(xs[3:]),  # type: ignore[arg-type]
            covariance=(tuple(r0[:3]), tuple(r1[:3]), tuple(r2[:3])),  # type: ignore[arg-type]
            status=tr.status, speaking=t_s <= tr.speaking_until_s,
            first_seen_s=tr.first_seen_s, last_seen_s=tr.last_seen_s,
            unseen_speaker=tr.unseen_speaker, voice_onset_s=tr.voice_onset_s,
            last_voice_s=tr.last_voice_s, mouth_only=tr.mouth_only)

    def persons(self, t_s: float) -> list[PersonEstimate]:
        """Every live track predicted to ``t_s`` (the stored state is not changed; a track
        already newer than ``t_s`` is given as it is); tracks that would be too uncertain by
        then are left out. Ordered by track id."""
        out = []
        for tr in self._tracks:
            est = self._estimate(tr, t_s)
            if est is not None:
                out.append(est)
        return out

    def person(self, track_id: int, t_s: float) -> PersonEstimate | None:
        """One track predicted to ``t_s``, or None if it is gone."""
        for tr in self._tracks:
            if tr.id == track_id:
                return self._estimate(tr, t_s)
        return None

    def __len__(self) -> int:
        return len(self._tracks)
