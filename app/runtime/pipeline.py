"""The attentive robot's pipeline, free of devices: camera frames and audio blocks in,
measurements into the belief, decisions from the arbiter out. Live, replay and simulation feed
it from their own sources; it never reads a clock (every call carries its time)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from app.runtime.proc_worker import audio_analysers
from attention.arbiter import STAMP_TOLERANCE_S, Arbiter
from attention.belief import Belief, PersonEstimate
from attention.records import Decision
from attention.visibility import pose_view
from config import RobotConfig
from gaze.kinematics import GazeAngles
from perception.camera import Frame
from perception.doa import DoaEstimate
from perception.face_measurement import FacePerception
from perception.faces import Detection
from perception.joint_history import JointHistory
from perception.measurements import FaceMeasurement, FrameResult, SoundMeasurement
from perception.microphone import AudioBlock
from perception.sound_bearing import axis_turn_rad, sound_measurement
from perception.vad import VadResult

FLOOR_WATCH_S = 0.5  # after a voice onset, its first block past the confirm time within
# this long asks for a decision (later ones wait for the arbiter's period)


@dataclass
class PipelineCounts:
    frames: int = 0
    detections: int = 0
    audio_blocks: int = 0
    voiced_blocks: int = 0
    decisions: int = 0


@dataclass
class Pipeline:
    """Perception, belief and arbiter for one robot configuration."""

    cfg: RobotConfig
    history: JointHistory = field(default_factory=lambda: JointHistory(span_s=5.0))
    counts: PipelineCounts = field(default_factory=PipelineCounts)

    def __post_init__(self) -> None:
        self.cameras = {c.name: FacePerception(self.cfg, c, self.history)
                        for c in self.cfg.cameras}
        self.belief = Belief(self.cfg.attention.belief)
        self.arbiter = Arbiter(self.cfg)
        self.vad, self.doa = audio_analysers(self.cfg)
        self.decision: Decision | None = None
        self.sound: SoundMeasurement | None = None  # the last voiced block's direction
        self.new_person = False  # a track was confirmed since the last decision
        self._onsets = 0  # runs of speech the belief has started
        self._floor_due_s = math.inf  # a new speaker may take the floor from then on
        self._onset_s = -math.inf  # the last run of speech the belief started

    def joints(self, stamp_s: float, angles: GazeAngles) -> None:
        """A joint reading (the gaze chains' angles) at ``stamp_s``."""
        self.history.add(stamp_s, angles)

    def frames(self, stamp_s: float, frames: list[Frame], detections: list[list[Detection]],
               activity: list[list[float | None]] | None = None) -> list[FrameResult]:
        """Frames of the cameras taken together at about ``stamp_s``, with the faces found in
        each (one list per frame, on a DetectorPool) and, if found there too, their mouth
        scores (``activity``, one list per frame)."""
        measurements: list[FaceMeasurement] = []
        results = []
        views = []
        scores = activity if activity is not None else [None] * len(frames)
        for frame, dets, act in zip(frames, detections, scores, strict=True):
            fp = self.cameras[frame.camera]
            ms = fp.measurements(frame, dets, act)
            results.append(FrameResult(frame, tuple(dets), tuple(ms)))
            measurements.extend(ms)
            views.append(pose_view(self.cfg, fp.camera, fp.pose,  # type: ignore[arg-type]
                                   frame.stamp_s))  # the pose ``measurements`` found
            self.counts.frames += 1
            self.counts.detections += len(dets)
        confirmed = self.belief.counts["confirmed"]
        self.belief.update_faces(stamp_s, measurements, views)
        if self.belief.counts["confirmed"] > confirmed:
            self.new_person = True  # someone new: decide now rather than at the next period
        return results

    def audio(self, block: AudioBlock,
              analysed: tuple[VadResult, DoaEstimate] | None = None) -> bool:
        """One stereo block; returns whether it was voiced. ``analysed``: its voice activity
        and direction found elsewhere (a replay's worker process, by ``audio_analysers``),
        instead of by this pipeline's own."""
        self.counts.audio_blocks += 1
        if analysed is None:
            vad = self.vad.step(block.samples)
            est = self.doa.step(block.samples, voiced=vad.voiced)
        else:
            vad, est = analysed
        if vad.voiced:
            self.counts.voiced_blocks += 1
            angles = self.history.at(block.centre_s)
            # the tracker averages over its memory: a head turn in that time blurs it
            turn = axis_turn_rad(self.cfg, self.history.at(block.centre_s - self.doa.memory_s),
                                 angles)
            self.sound = sound_measurement(
                self.cfg, block.centre_s, est.cone_angle_rad, math.hypot(est.sigma_rad, turn),
                est.confidence, True, angles, block.duration_s, est.new_talker)
            self.belief.update_sound(self.sound)
            onsets = self.belief.counts["voice_onsets"]
            confirm = self.cfg.attention.arbiter.speaker_confirm_s
            start_s = block.centre_s - 0.5 * block.duration_s
            end_s = block.centre_s + 0.5 * block.duration_s
            if onsets > self._onsets:  # someone began to speak: the floor may change soon
                self._onsets = onsets
                self._onset_s = start_s
            if confirm <= end_s - self._onset_s + STAMP_TOLERANCE_S <= FLOOR_WATCH_S:
                # the new speech has lasted ``confirm`` with this block (after any gaps):
                # it may take the floor now, so this block asks for a decision, once
                self._floor_due_s = min(self._floor_due_s, end_s)
                self._onset_s = -math.inf
        return vad.voiced

    def urgent(self, t_s: float) -> bool:
        """Whether to decide now rather than at the next period: someone new was confirmed,
        or a new speaker's speech has lasted long enough to take the floor."""
        return self.new_person or t_s >= self._floor_due_s

    def decide(self, t_s: float) -> Decision:
        """The arbiter's decision for ``t_s``."""
        self.decision = self.arbiter.step(t_s, self.belief.persons(t_s))
        self.new_person = False
        if t_s >= self._floor_due_s:
            self._floor_due_s = math.inf
        self.counts.decisions += 1
        return self.decision

    def persons(self, t_s: float) -> list[PersonEstimate]:
        return self.belief.persons(t_s)
