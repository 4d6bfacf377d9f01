"""The loop controller of the attentive robot: the gaze controller towards the arbiter's gaze
target, the pointing arm towards its pointing target (arms at rest otherwise), and the face
(``gaze.face``: lids with the eyes' pitch, blinks, the jaw with the robot's own speech, brows
greeting someone new) unless ``face.enabled`` is false. All of it is one command a cycle,
which the loop passes through the safety layer."""

from __future__ import annotations

import threading
from collections.abc import Callable

from app.runtime.gaze_drive import GazeDrive
from attention.pointing import pointing_targets, rest_targets
from attention.records import Decision
from config import RobotConfig
from gaze.face import FaceController, Loudness
from hardware.joints import JointCommand
from hardware.loop import LoopState


class AttentionDrive(GazeDrive):
    """GazeDrive whose target and arm poses come from the latest arbiter Decision, handed
    over from the attention thread through a "latest value" slot. ``seed`` seeds the face's
    blinks; ``loudness`` gives an utterance's loudness envelope (default: espeak-ng's speech
    of it, ``app.runtime.speech``), made on the attention thread when the utterance begins."""

    def __init__(self, cfg: RobotConfig, compliance: float | None = None, seed: int = 0,
                 loudness: Callable[[str], Loudness] | None = None) -> None:
        super().__init__(cfg, self._target, compliance)
        self._lock = threading.Lock()
        self._decision: Decision | None = None
        self._arms = {arm.side: arm for arm in cfg.arms}
        self._horizon_s = cfg.attention.arbiter.predict_max_s
        self.face = FaceController(cfg, seed) if cfg.face.enabled else None
        if loudness is None:
            from app.runtime.speech import loudness_envelope

            loudness = loudness_envelope
        self._loudness = loudness
        self._speech: tuple[float, Loudness] | None = None  # begun, not yet given to the face
        eye_pitch = cfg.gaze.pitch.joints[0].actuators
        self._eye_pitch = [self.table.index(a) for a in eye_pitch]
        # per cycle constants: each arm's rest pose and, per arm actuator, its bus index and
        # the most it may move in a period
        self._rest = {side: rest_targets(cfg, arm) for side, arm in self._arms.items()}
        self._arm_steps = {
            name: (self.table.index(name),
                   self.table.max_speed_rad_s[self.table.index(name)] * cfg.control_period_s)
            for arm in self._arms.values() for name in arm.actuators}
        self._face_index = ({} if self.face is None else
                            {name: self.table.index(name) for name in self.face.actuators})
        k = cfg.kinematics
        self._head_m = (0.0, 0.0, k.spine_offset_m[2] + k.neck_offset_m[2]
                        + k.left_eye_offset_m[2])  # as the arbiter's

    def set_decision(self, decision: Decision) -> None:
        speech = None
        if decision.utterance is not None and self.face is not None:
            speech = (decision.utterance.stamp_s, self._loudness(decision.utterance.text))
        with self._lock:
            self._decision = decision
            if speech is not None:
                self._speech = speech

    @property
    def decision(self) -> Decision | None:
        with self._lock:
            return self._decision

    def _target(self, t_s: float) -> tuple[float, float, float] | None:
        """The decision's gaze point predicted to the cycle's stamp by the belief's motion
        model, not frozen at the decision's time."""
        decision = self.decision
        return None if decision is None else decision.gaze.position_at(t_s, self._horizon_s)

    def __call__(self, state: LoopState) -> JointCommand | None:
        cmd = super().__call__(state)
        if cmd is None or state.status is None or (not self._arms and self.face is None):
            return cmd
        decision = self.decision
        pointing = decision.pointing if decision is not None else None
        readings = self.readings_of(state.status)
        angles = self.gaze.angles_of(readings)
        targets = list(cmd.targets_rad)
        last = state.last_sent.targets_rad
        steps = self._arm_steps
        for side, arm in self._arms.items():
            if pointing is not None and pointing.arm == side:
                wanted = pointing_targets(self.cfg, arm,
                                          pointing.position_at(state.stamp_s, self._horizon_s),
                                          angles)
            else:
                wanted = self._rest[side]
            for name, value in wanted.items():
                k, step = steps[name]  # at most the top speed: nothing for safety to cut
                targets[k] = min(max(value, last[k] - step), last[k] + step)
        if self.face is not None:
            self._face(state, decision, targets)
        return JointCommand(tuple(targets), cmd.compliance, cmd.relax)

    def _face(self, state: LoopState, decision: Decision | None, targets: list[float]) -> None:
        """The face's targets into ``targets``, from the cycle's eye pitch and gaze target."""
        face = self.face
        assert face is not None
        with self._lock:
            speech, self._speech = self._speech, None
        if speech is not None:
            face.speak(*speech)
        pitch = sum(targets[k] for k in self._eye_pitch) / max(len(self._eye_pitch), 1)
        point = self._target(state.stamp_s)
        direction = None if point is None else tuple(a - b for a, b in zip(point, self._head_m))
        attended = None
        if (decision is not None and decision.gaze.kind == "person"
                and decision.gaze.reason != "unseen speaker"):
            attended = decision.gaze.track_id
        last = state.last_sent.targets_rad
        index = self._face_index
        current = {name: last[k] for name, k in index.items()}
        for name, value in face.step(state.stamp_s, current, pitch, direction,
                                     attended).items():
            targets[index[name]] = value
