"""The robot's configuration as frozen, typed records (SI units, names carry the unit)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeVar

from config.behaviour import Attention, Face
from config.validate import ConfigError, field, join, unique

Vec3 = tuple[float, float, float]
T = TypeVar("T")

GAZE_LEVELS = ("eye", "neck", "spine", "legs")


def _named(items: tuple[T, ...], name: str) -> T:
    """The entry of ``items`` called ``name``; KeyError if there is none."""
    for item in items:
        if getattr(item, "name", None) == name:
            return item
    raise KeyError(name)


@dataclass(frozen=True)
class Actuator:
    """One servo: its bus id, position limits, top speed and neutral posture."""

    name: str
    id: int = field(ge=0, le=253)
    group: str = field(choices=("body", "head"))
    min_rad: float = field()
    max_rad: float = field()
    max_speed_rad_s: float = field(gt=0)
    neutral_rad: float = 0.0

    def validate(self, path: str) -> None:
        if not self.min_rad < self.max_rad:
            raise ConfigError(join(path, "max_rad"), "must be > min_rad")
        if not self.min_rad <= self.neutral_rad <= self.max_rad:
            raise ConfigError(join(path, "neutral_rad"), "must lie within [min_rad, max_rad]")


@dataclass(frozen=True)
class Body:
    """A rigid part for the inertia model: eyes and head as spheres, trunk as a cylinder."""

    name: str
    shape: str = field(choices=("sphere", "cylinder"))
    mass_kg: float = field(gt=0)
    radius_m: float = field(gt=0)
    length_m: float = field(0.0, ge=0)


@dataclass(frozen=True)
class MovedBody:
    """A body turned by a gaze joint, ``axis_distance_m`` from its axis (parallel-axis term)."""

    body: str
    count: int = field(1, ge=1)
    axis_distance_m: float = field(0.0, ge=0)


@dataclass(frozen=True)
class GazeJoint:
    """One level of a gaze chain; ``limit_rad`` null means no hard limit (the legs)."""

    name: str = field(choices=GAZE_LEVELS)
    actuators: tuple[str, ...]
    limit_rad: float | None = field(gt=0)
    max_speed_rad_s: float = field(gt=0)
    moves: tuple[MovedBody, ...] = field(min_len=1)
    enabled: bool = True


@dataclass(frozen=True)
class Chain:
    """The joints of one direction (yaw or pitch), from the eye down to the floor."""

    joints: tuple[GazeJoint, ...] = field(min_len=1)

    def validate(self, path: str) -> None:
        names = [j.name for j in self.joints]
        order = [GAZE_LEVELS.index(n) for n in names]
        if order != sorted(set(order)):
            raise ConfigError(
                join(path, "joints"), "joints must run eye -> neck -> spine -> legs, each once"
            )
        for i, joint in enumerate(self.joints):
            jp = join(join(path, "joints"), i)
            if joint.name == "legs":
                if joint.limit_rad is not None:
                    raise ConfigError(join(jp, "limit_rad"), "the legs have no hard limit: null")
            else:
                if joint.limit_rad is None:
                    raise ConfigError(join(jp, "limit_rad"), "missing")
                if not joint.actuators:
                    raise ConfigError(join(jp, "actuators"), "must name at least one actuator")
        if not self.joints[0].enabled:
            raise ConfigError(join(join(path, "joints"), 0), "the first joint must be enabled")


@dataclass(frozen=True)
class Gaze:
    """Parameters of the paper's controller (Section V) and its two chains."""

    a: float = field(gt=0)
    eta: float = field(gt=0)
    inertia_exponent: float = field(gt=0, le=1)
    camera: str = field()
    yaw: Chain = field()
    pitch: Chain = field()
    stability_bound: float = field(1.0, gt=0, lt=2)
    linearise_at: float | None = field(None, gt=0, lt=1)
    # Eq. 5 steps from the last targets; a reading further than this outside the recent
    # targets (a servo held back) is trusted instead
    reading_tolerance_rad: float = field(0.02, gt=0)
    # how many cycles old a reading may be (the targets kept to judge it by); null: from the
    # board, 4 on the serial board (a reading latency of up to 3 cycles), the round-robin
    # read period plus one on a Dynamixel bus
    reading_lag_cycles: int | None = field(None, ge=1, le=256)
    # the robot's loop (not the paper's experiments) changes a joint's speed by at most this
    max_acceleration_rad_s2: float | None = field(None, gt=0)
    vergence: bool = True  # each eye turns to the target from its own position
    max_vergence_rad: float = field(0.35, ge=0, lt=1.5)

    def validate(self, path: str) -> None:
        if any(j.name == "legs" for j in self.pitch.joints):
            raise ConfigError(join(path, "pitch.joints"), "the legs turn only in yaw")


@dataclass(frozen=True)
class Kinematics:
    """Link offsets of the chain floor -> spine -> neck -> eye (metres, in the parent frame)."""

    spine_offset_m: Vec3
    neck_offset_m: Vec3
    left_eye_offset_m: Vec3
    right_eye_offset_m: Vec3


@dataclass(frozen=True)
class FaceDetection:
    """Face detector settings of one camera (its lens decides the face sizes it sees)."""

    min_face_px: int = field(24, ge=8)
    score_threshold: float = field(0.7, gt=0, lt=1)
    nms_threshold: float = field(0.3, gt=0, lt=1)


@dataclass(frozen=True)
class Camera:
    """A camera in one eye: resolution, horizontal field of view, mount on the eye.

    ``pixel_aspect`` is fy / fx (PAL frames digitised at 765 px wide have non-square pixels);
    ``calibration_file`` an OpenCV calibration (camera matrix, distortion), relative to the
    config file, which then replaces the field-of-view model; ``device`` the live source: a
    device index, a path or a URL for ``cv2.VideoCapture``; ``latency_s`` the time from a
    picture's exposure to its grab by the host (the camera's transfer), taken off the grab
    stamp so that a live frame is stamped when it was taken and read with the head pose of
    that moment.
    """

    name: str
    eye: str = field(choices=("left", "right"))
    resolution_px: tuple[int, int] = field(each_gt=0)
    hfov_rad: float = field(gt=0, lt=3.1)
    mount_offset_m: Vec3 = (0.0, 0.0, 0.0)
    mount_rpy_rad: Vec3 = (0.0, 0.0, 0.0)
    pixel_aspect: float = field(1.0, gt=0.5, lt=2.0)
    calibration_file: str | None = None
    device: str | None = None
    latency_s: float = field(0.0, ge=0, lt=1.0)
    detection: FaceDetection = FaceDetection()


@dataclass(frozen=True)
class Faces:
    """Face detection and ranging: which detector, and the face size that gives range."""

    detector: str = field("yunet", choices=("yunet", "haar"))
    backend: str = field("onnxruntime", choices=("onnxruntime", "opencv"))  # runs YuNet
    model_path: str | None = None
    face_width_m: float = field(0.15, gt=0)
    face_width_sigma_m: float = field(0.015, gt=0)
    box_sigma_fraction: float = field(0.08, gt=0, lt=1)
    box_aspect: float = field(1.25, gt=0.5, lt=2.5)  # height / width of a whole face's box
    # replay and simulation: the whole frame every n-th frame, around the faces between
    full_frame_every: int = field(1, ge=1)


@dataclass(frozen=True)
class Microphones:
    """The stereo microphone pair: spacing along the mount's y axis, mount on a chain link."""

    spacing_m: float = field(gt=0)
    link: str = field(choices=("floor", "spine", "neck"))
    mount_offset_m: Vec3 = (0.0, 0.0, 0.0)
    sample_rate_hz: int = field(16000, gt=0)


@dataclass(frozen=True)
class DynamixelServo:
    """Mounting of one Dynamixel servo: zero offset and turning direction of its actuator.

    The servo's angle from its centre is ``direction * joint angle + offset_rad``."""

    name: str
    offset_rad: float = 0.0
    direction: int = field(1, choices=(1, -1))


@dataclass(frozen=True)
class Dynamixel:
    """Settings of the Dynamixel Protocol 1.0 backend (DX-117 servos on one bus).

    ``reads_per_cycle`` servos are read back per poll, round-robin; a read that fails is tried
    ``retries`` more times, each waiting up to ``read_timeout_s`` for the status packet."""

    reads_per_cycle: int = field(2, ge=1)
    retries: int = field(2, ge=0)
    read_timeout_s: float = field(0.004, gt=0, le=1)
    servos: tuple[DynamixelServo, ...] = ()


@dataclass(frozen=True)
class Board:
    """How the main computer reaches the actuators: the controller board over serial, or a
    Dynamixel bus. ``port`` is a device path or a pyserial URL (``loop://``, ``socket://``)."""

    type: str = field("serial", choices=("serial", "dynamixel"))
    port: str = "/dev/ttyUSB0"
    baud: int = field(1_000_000, gt=0)
    write_timeout_s: float = field(0.005, gt=0)
    reconnect_min_s: float = field(0.1, gt=0)
    reconnect_max_s: float = field(2.0, gt=0)
    compliance: float = field(0.0, ge=0, le=1)
    dynamixel: Dynamixel = Dynamixel()

    def validate(self, path: str) -> None:
        if self.reconnect_max_s < self.reconnect_min_s:
            raise ConfigError(join(path, "reconnect_max_s"), "must be >= reconnect_min_s")


@dataclass(frozen=True)
class Arm:
    """One arm for pointing: its four actuators and the shoulder's place on the trunk.

    ``shoulder_offset_m`` is in the spine link's frame (after the spine's yaw and pitch). With
    all four joints at zero the straight arm hangs down; positive shoulder pitch raises it
    forward, positive shoulder roll lifts it outwards (to the robot's side of that arm).
    """

    side: str = field(choices=("left", "right"))
    shoulder_offset_m: Vec3 = field()
    shoulder_pitch: str = field()
    shoulder_roll: str = field()
    shoulder_yaw: str = field()
    elbow_pitch: str = field()

    @property
    def actuators(self) -> tuple[str, str, str, str]:
        return (self.shoulder_pitch, self.shoulder_roll, self.shoulder_yaw, self.elbow_pitch)


@dataclass(frozen=True)
class Exhibit:
    """An object the robot can point at and name, fixed in the global frame."""

    name: str
    position_m: Vec3


@dataclass(frozen=True)
class Ros2:
    """ROS 2 topics over DDS (docs/ros2.md), off unless ``enabled`` (or ``--ros2``).
    ``loopback_only``: the loopback interface and no multicast (one machine).
    ``look_at_hold_s``: how long a /attention/look_at point overrides the arbiter.
    ``hold_s`` and ``neutral_after_s``: ``run --decisions-from ros2`` keeps the last decision
    for ``hold_s`` after it came, then holds still, and after ``neutral_after_s`` without one
    walks to neutral."""

    enabled: bool = False
    domain_id: int = field(0, ge=0, le=232)
    loopback_only: bool = False
    images: bool = True
    look_at_hold_s: float = field(3.0, gt=0)
    hold_s: float = field(0.5, gt=0)
    neutral_after_s: float = field(2.0, gt=0)

    def validate(self, path: str) -> None:
        if self.neutral_after_s < self.hold_s:
            raise ConfigError(join(path, "neutral_after_s"), "must be >= hold_s")


@dataclass(frozen=True)
class RobotConfig:
    """The whole robot: actuators, gaze controller, kinematics, sensors, exhibits."""

    name: str
    control_period_s: float = field(gt=0, le=1)
    actuators: tuple[Actuator, ...] = field(min_len=1)
    bodies: tuple[Body, ...] = field(min_len=1)
    gaze: Gaze = field()
    kinematics: Kinematics = field()
    cameras: tuple[Camera, ...] = field(min_len=1)
    microphones: Microphones = field()
    board: Board = Board()
    faces: Faces = Faces()
    attention: Attention = Attention()
    arms: tuple[Arm, ...] = ()
    exhibits: tuple[Exhibit, ...] = ()
    face: Face = Face()
    ros2: Ros2 = Ros2()

    def actuator(self, name: str) -> Actuator:
        return _named(self.actuators, name)

    def body(self, name: str) -> Body:
        return _named(self.bodies, name)

    def camera(self, name: str) -> Camera:
        return _named(self.cameras, name)

    def validate(self, path: str) -> None:
        unique([a.name for a in self.actuators], "actuators", "actuator name")
        ids = [a.id for a in self.actuators]
        for i, ident in enumerate(ids):
            if ident in ids[:i]:
                raise ConfigError(f"actuators[{i}].id", f"duplicate actuator id {ident}")
        unique([b.name for b in self.bodies], "bodies", "body name")
        unique([c.name for c in self.cameras], "cameras", "camera name")
        unique([e.name for e in self.exhibits], "exhibits", "exhibit name")
        actuators = {a.name: a for a in self.actuators}
        bodies = {b.name for b in self.bodies}
        for chain_name in ("yaw", "pitch"):
            chain: Chain = getattr(self.gaze, chain_name)
            for i, joint in enumerate(chain.joints):
                jp = f"gaze.{chain_name}.joints[{i}]"
                for k, act_name in enumerate(joint.actuators):
                    act = actuators.get(act_name)
                    if act is None:
                        raise ConfigError(f"{jp}.actuators[{k}]", f"no actuator {act_name!r}")
                    if joint.limit_rad is not None and (
                        joint.limit_rad > -act.min_rad or joint.limit_rad > act.max_rad
                    ):
                        raise ConfigError(
                            f"{jp}.limit_rad",
                            f"exceeds the position limits of actuator {act_name!r}",
                        )
                    if joint.max_speed_rad_s > act.max_speed_rad_s:
                        raise ConfigError(
                            f"{jp}.max_speed_rad_s",
                            f"exceeds the top speed of actuator {act_name!r}",
                        )
                for k, moved in enumerate(joint.moves):
                    if moved.body not in bodies:
                        raise ConfigError(f"{jp}.moves[{k}].body", f"no body {moved.body!r}")
        for i, servo in enumerate(self.board.dynamixel.servos):
            if servo.name not in actuators:
                raise ConfigError(f"board.dynamixel.servos[{i}].name",
                                  f"no actuator {servo.name!r}")
        for i, arm in enumerate(self.arms):
            for key, name in zip(("shoulder_pitch", "shoulder_roll", "shoulder_yaw",
                                  "elbow_pitch"), arm.actuators):
                if name not in actuators:
                    raise ConfigError(f"arms[{i}].{key}", f"no actuator {name!r}")
        if self.face.enabled:
            for key in ("lids", "jaw", "mouth_vertical", "mouth_horizontal", "brows"):
                for k, name in enumerate(getattr(self.face, key)):
                    if name not in actuators:
                        raise ConfigError(f"face.{key}[{k}]", f"no actuator {name!r}")
            gaze_acts = {a for c in (self.gaze.yaw, self.gaze.pitch) for j in c.joints
                         for a in j.actuators}
            arm_acts = {a for arm in self.arms for a in arm.actuators}
            for name in self.face.actuators:
                if name in gaze_acts or name in arm_acts:
                    raise ConfigError("face", f"actuator {name!r} is a gaze or arm joint")
        if self.gaze.camera not in {c.name for c in self.cameras}:
            raise ConfigError("gaze.camera", f"no camera {self.gaze.camera!r}")
