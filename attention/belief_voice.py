"""The belief's steps for voiced sound blocks once their speaker is credited: the cone-angle
update, marking a track speaking, handing a heard speaker's voice over to a face, and
starting an "unseen speaker" hypothesis (``attention.belief``, whose ``Belief`` takes these
as a mixin: they read and change its tracks and counts)."""

from __future__ import annotations

import math

import numpy as np

from attention.measurement_models import cone_angle
from attention.track import MIN_COS_CONE, UNSEEN_HEIGHT_SIGMA_M, MotionModel, Track
from attention.voice import MOUTH_LAG_S, VoiceAttribution, fresh_mouth, mouth_odds, visible
from config.behaviour import Belief as BeliefSettings
from perception.measurements import SoundMeasurement


def side_of(x: np.ndarray, m: SoundMeasurement) -> float:
    """In front of the microphone pair (> 0) or behind it (< 0)."""
    o, f = m.origin_m, m.forward_m
    return (x[0] - o[0]) * f[0] + (x[1] - o[1]) * f[1]


def front_bearing(m: SoundMeasurement, distance_m: float, height_m: float) -> float:
    """The azimuth, near the front reading ``m.azimuth_rad``, at which a mouth
    ``distance_m`` away (horizontally) at ``height_m`` lies on the measured cone. The front
    reading assumes the mouth at microphone height; above it the same cone angle needs a
    bearing further from the pair's broadside. A few Newton steps; the front reading if the
    cone does not reach that height (beyond endfire)."""
    az = m.azimuth_rad
    ox, oy, _ = m.origin_m

    def cone(a: float) -> float:
        x = np.array([ox + distance_m * math.cos(a), oy + distance_m * math.sin(a), height_m])
        return cone_angle(x, m.origin_m, m.axis_m)

    for _ in range(8):
        err = cone(az) - m.cone_angle_rad
        if abs(err) < 1e-6:
            return az
        slope = (cone(az + 1e-4) - cone(az - 1e-4)) / 2e-4
        if abs(slope) < 1e-3:
            break
        az -= max(-0.3, min(0.3, err / slope))
    return az if abs(cone(az) - m.cone_angle_rad) < 0.01 else m.azimuth_rad


class VoiceSteps:
    """The sound-side methods of ``attention.belief.Belief`` (state kept by ``Belief``)."""

    settings: BeliefSettings
    model: MotionModel
    voices: VoiceAttribution
    counts: dict[str, int]
    _tracks: list[Track]
    _next_id: int
    _talker_change_s: float  # the direction tracker last turned to another talker then

    def _cone_update(self, tr: Track, m: SoundMeasurement) -> None:
        """Update a track with the block's cone angle; a hypothesis keeps its assumed range
        and height, on its side of the microphones."""
        s = self.settings
        side = side_of(tr.kf.x, m)
        if not tr.update_cone(m.cone_angle_rad, m.sigma_rad, m.origin_m, m.axis_m):
            self.counts["refused_updates"] += 1
            return
        if tr.unseen_speaker:
            tr.anchor(m.origin_m, s.unseen_speaker_distance_m, s.person_height_m)
            if side * side_of(tr.kf.x, m) < 0.0:  # stepped past endfire: stay on its side
                tr.reflect(m.origin_m, m.axis_m)
        tr.cap_range_sigma(m.origin_m, s.unseen_speaker_range_sigma_m)

    def _turned_from(self, tr: Track, stamp_s: float) -> bool:
        """``tr``'s run of speech, still held at ``stamp_s``, was on the voice's direction
        for a mouth score's window (``MOUTH_LAG_S``) or longer, then the direction tracker
        turned to another talker: its mouth still scoring as talking may be that window's
        lag after the face stopped, so it is no second voice. The mouth of a run just begun
        (the direction flips between two talkers as one starts) still counts, and a mouth
        after the hold starts a run of its own."""
        return (stamp_s <= tr.speaking_until_s and not tr.mouth_only
                and tr.last_cone_s - tr.voice_onset_s >= MOUTH_LAG_S
                and self._talker_change_s >= tr.last_cone_s)

    def _credit(self, tr: Track, m: SoundMeasurement, cone: bool = True) -> None:
        """Mark ``tr`` speaking from this block on (a new run of speech if it was quiet);
        ``cone``: the block's direction is this track's. The run spans its blocks whole,
        from the first one's start to the last one's end: five 20 ms blocks are 100 ms of
        speech."""
        half = 0.5 * m.duration_s
        # back after a pause, as the direction turned to a new talker: a new run
        paused = (cone and m.stamp_s - half - tr.last_voice_s > self.settings.run_gap_s
                  and self._talker_change_s > tr.last_voice_s)
        if m.stamp_s > tr.speaking_until_s or paused:
            tr.voice_onset_s = m.stamp_s - half
            self.counts["voice_onsets"] += 1
            tr.mouth_only = not cone
        elif cone:
            tr.mouth_only = False
        tr.last_voice_s = m.stamp_s + half
        tr.speaking_until_s = m.stamp_s + self.settings.speaking_hold_s
        if cone:
            tr.mic = (tuple(m.origin_m), tuple(m.axis_m))
            tr.voice_cones.append(m.cone_angle_rad)

    def _merge_voice(self, hypothesis: Track, face: Track) -> None:
        """An unseen speaker's voice belongs to ``face``: its speech goes over to the face's
        track (the caller removes the hypothesis). The person keeps the older of the two
        ids, as a reacquired track does: a hypothesis heard before the face was tracked
        gives the face its id, so the one person is not given a new one."""
        if hypothesis.first_seen_s < face.first_seen_s:
            hypothesis.id, face.id = face.id, hypothesis.id
            face.first_seen_s = hypothesis.first_seen_s
        self._carry_voice(hypothesis, face)
        self.counts["merged"] += 1

    def _carry_voice(self, gone: Track, into: Track) -> None:
        """``gone``'s speech goes over to ``into``, one person's two tracks: its run of speech
        (a run of ``into`` still going on when ``gone``'s began is the same run) and its share
        of the voice attribution. Without it the person would be speaking with no onset."""
        if gone.last_voice_s > -math.inf:  # heard
            joined = into.speaking_until_s >= gone.voice_onset_s
            into.voice_onset_s = min(into.voice_onset_s, gone.voice_onset_s) \
                if joined else gone.voice_onset_s
            # the run is a mouth's alone only if no part of it was the voice's direction's
            into.mouth_only = gone.mouth_only and (into.mouth_only or not joined)
            into.last_voice_s = max(into.last_voice_s, gone.last_voice_s)
            into.last_cone_s = max(into.last_cone_s, gone.last_cone_s)
            into.speaking_until_s = max(into.speaking_until_s, gone.speaking_until_s)
        self.voices.merge(gone.id, into.id)

    def _face_on_cone(self, hypothesis: Track, t_s: float) -> Track | None:
        """Of the visible face tracks within ``mirror_clearance_rad`` of the hypothesis'
        recent voice cones, the one that best explains the voice: near the cones (a Gaussian
        of half the clearance) and, as the voice attribution weighs it, with a mouth seen
        moving. Two faces on nearly one cone go by their mouths. None if no face is near."""
        if hypothesis.mic is None or not hypothesis.voice_cones:
            return None
        origin, axis = hypothesis.mic
        clearance = self.settings.mirror_clearance_rad
        best, best_fit = None, 0.0
        for tr in self._tracks:
            if tr is hypothesis or not visible(tr, t_s):
                continue
            cone = cone_angle(tr.kf.x, origin, axis)
            gap = min(abs(cone - c) for c in hypothesis.voice_cones)
            if gap > clearance:
                continue
            fit = math.exp(-2.0 * (gap / clearance) ** 2)
            score = fresh_mouth(tr, t_s)
            if score is not None:
                fit *= mouth_odds(score, self.voices.settings.mouth_weight)
            if fit > best_fit:
                best, best_fit = tr, fit
        return best

    def _unseen_speaker(self, m: SoundMeasurement) -> Track:
        """A speaker heard but not seen: on the front bearing at the usual distance and
        height, uncertain mostly along the bearing."""
        s = self.settings
        d = s.unseen_speaker_distance_m
        az = front_bearing(m, d, s.person_height_m)
        ca, sa = math.cos(az), math.sin(az)
        pos = np.array([m.origin_m[0] + d * ca, m.origin_m[1] + d * sa, s.person_height_m])
        sigma_bearing = m.sigma_rad / max(math.cos(m.cone_angle_rad), MIN_COS_CONE)
        rot = np.array([[ca, -sa, 0.0], [sa, ca, 0.0], [0.0, 0.0, 1.0]])
        local = np.diag([s.unseen_speaker_range_sigma_m**2, (d * sigma_bearing) ** 2,
                         UNSEEN_HEIGHT_SIGMA_M**2])
        tr = Track(self._next_id, m.stamp_s, pos, rot @ local @ rot.T,
                   self.model.initial_velocity_cov, s.confirm_window)
        tr.chances.clear()  # heard, not seen: no hit yet
        tr.unseen_speaker = True
        self._next_id += 1
        self._tracks.append(tr)
        self.counts["created"] += 1
        self.counts["unseen_speakers"] += 1
        return tr
