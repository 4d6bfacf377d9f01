"""The robot's behaviour settings as frozen, typed records: the belief of the people around it,
the arbiter choosing what to look at, and the face's expressions (``config.schema`` holds the
body, sensors and board, and the whole ``RobotConfig``)."""

from __future__ import annotations

from dataclasses import dataclass

from config.validate import ConfigError, field, join, unique


@dataclass(frozen=True)
class Belief:
    """The multi-person belief: motion noise, gating, track life cycle, speakers."""

    accel_sigma_m_s2: float = field(0.8, gt=0)  # white-acceleration noise of walking people
    initial_speed_sigma_m_s: float = field(0.7, gt=0)
    gate_probability: float = field(0.99, gt=0, lt=1)  # chi-square gate of the association
    confirm_hits: int = field(3, ge=1)  # M of N: hits needed ...
    confirm_window: int = field(5, ge=1)  # ... among the last N chances to be seen
    confirm_hits_isolated: int = field(2, ge=1)  # hits enough far from every other track
    isolation_m: float = field(1.0, gt=0)  # ... that is, farther than this from them
    confirm_score_first: float = field(0.9, gt=0)  # an isolated face this sure: its first hit
    lost_misses: int = field(5, ge=1)  # misses in view before a confirmed track is lost
    delete_misses: int = field(15, ge=1)  # misses in view before a track is deleted
    lost_spread_m: float = field(0.5, ge=0)  # a lost person may have moved this far (sd)
    lost_keep_s: float = field(20.0, gt=0)  # a lost track is kept this long after its face
    newcomer_area_m2: float = field(30.0, gt=0)  # a new face may be a newcomer anywhere here
    delete_sigma_m: float = field(2.5, gt=0)  # out of view: deleted when this uncertain
    speaking_hold_s: float = field(1.5, gt=0)  # a speaker stays "speaking" this long
    run_gap_s: float = field(0.7, gt=0)  # back after this pause, to a new talker: a new run
    unseen_speaker_distance_m: float = field(2.0, gt=0)
    unseen_speaker_range_sigma_m: float = field(1.5, gt=0)
    max_view_range_m: float = field(8.0, gt=0)  # beyond this a face is not expected to be seen
    view_margin_m: float = field(0.15, ge=0)  # ... nor nearer a view's side than this
    occlusion_radius_m: float = field(0.2, ge=0)  # ... nor this near behind a nearer person
    person_height_m: float = field(1.6, gt=0)  # assumed mouth/face height of an unseen speaker
    voice_switch_probability: float = field(0.05, gt=0, lt=1)  # per voiced block
    voice_credit_probability: float = field(0.5, gt=0, lt=1)  # a voice goes to a track this sure
    unseen_speaker_blocks: int = field(5, ge=1)  # blocks no track explains: an unseen speaker
    mouth_weight: float = field(1.0, ge=0)  # weight of the mouth's motion against the voice
    mirror_clearance_rad: float = field(0.15, ge=0)  # no face this near the cone: try behind

    def validate(self, path: str) -> None:
        if self.confirm_hits > self.confirm_window:
            raise ConfigError(join(path, "confirm_hits"), "must be <= confirm_window")
        if self.delete_misses < self.lost_misses:
            raise ConfigError(join(path, "delete_misses"), "must be >= lost_misses")


@dataclass(frozen=True)
class Arbiter:
    """Whom or what to look at: importance weights, dwell, glances, engagement, exhibits."""

    period_s: float = field(0.08, gt=0, le=1)
    mode: str = field("semi", choices=("engaged", "semi", "unengaged"))
    weight_speaking: float = field(3.0, ge=0)
    weight_proximity: float = field(1.0, ge=0)
    weight_neglect: float = field(0.3, ge=0)  # per second since last attended, capped
    weight_new: float = field(1.0, ge=0)
    weight_in_view: float = field(0.3, ge=0)
    hysteresis: float = field(0.5, ge=0)
    min_dwell_s: float = field(1.5, ge=0)
    glance_after_s: float = field(5.0, gt=0)
    glance_s: float = field(0.7, gt=0)
    glance_during_speech: bool = False  # true: glances while someone speaks too
    speaker_confirm_s: float = field(0.1, ge=0)  # speech this long takes the floor
    # ... and this long if only a moving mouth says so (no voice from that direction yet)
    mouth_confirm_s: float = field(0.5, ge=0)
    explain_every_s: float = field(45.0, ge=0)  # 0: only when asked
    explain_s: float = field(3.0, gt=0)
    predict_max_s: float = field(0.25, ge=0)  # the gaze target predicted at most this far


@dataclass(frozen=True)
class Attention:
    """The belief and the arbiter."""

    belief: Belief = Belief()
    arbiter: Arbiter = Arbiter()


@dataclass(frozen=True)
class Face:
    """The head's face (``gaze/face.py``): upper lids that follow the eyes' pitch and blink, a
    jaw and mouth corners that move with the robot's own speech, brows raised to greet.
    ``enabled`` false: the drive leaves these actuators where they are.

    Angles are in each actuator's own sense: ``lid_*`` positive lowers the upper lids (the
    sense of the eyes' pitch, positive down), ``jaw_open_rad`` opens the jaw,
    ``brow_raise_rad`` raises the brows. Every target is clamped to its actuator's limits and
    moved at most ``speed_fraction`` of its top speed per cycle, so the safety layer has
    nothing to change."""

    enabled: bool = True
    lids: tuple[str, ...] = ("upper_eyelids",)
    jaw: tuple[str, ...] = ("jaw_left", "jaw_right")
    mouth_vertical: tuple[str, ...] = ("mouth_left_vertical", "mouth_right_vertical")
    mouth_horizontal: tuple[str, ...] = ("mouth_left_horizontal", "mouth_right_horizontal")
    brows: tuple[str, ...] = ("brow_left_inner", "brow_left_outer", "brow_right_inner",
                              "brow_right_outer")
    lid_open_rad: float = field(-0.05, ge=-1.0, le=1.0)  # the lids at eye pitch 0
    lid_follow: float = field(0.8, ge=0, le=1.5)  # lid angle per radian of eye pitch
    lid_closed_rad: float = field(0.6, ge=-1.0, le=1.0)  # where a blink takes them
    blink_mean_interval_s: float = field(4.0, gt=0)  # spontaneous blinks, on average
    blink_min_interval_s: float = field(1.0, ge=0)  # ... never closer than this
    blink_closed_s: float = field(0.04, ge=0)  # held shut this long
    blink_shift_rad: float = field(0.52, gt=0)  # a gaze shift this large blinks (30 deg)
    blink_shift_window_s: float = field(0.25, gt=0)  # ... made within this time
    jaw_open_rad: float = field(0.3, ge=0)  # at the loudest of the speech
    mouth_vertical_rad: float = field(0.12)  # the corners, at the loudest
    mouth_horizontal_rad: float = field(-0.1)
    brow_raise_rad: float = field(0.35)
    brow_raise_s: float = field(0.8, gt=0)  # the greeting's eyebrow flash
    speed_fraction: float = field(0.9, gt=0, le=1)

    @property
    def actuators(self) -> tuple[str, ...]:
        return (*self.lids, *self.jaw, *self.mouth_vertical, *self.mouth_horizontal,
                *self.brows)

    def validate(self, path: str) -> None:
        if self.blink_min_interval_s >= self.blink_mean_interval_s:
            raise ConfigError(join(path, "blink_min_interval_s"),
                              "must be < blink_mean_interval_s")
        unique(list(self.actuators), path, "face actuator")
