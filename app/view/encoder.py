"""The view's channels and the encoder turning the agent's records into their messages.

One table of channels (topic, schema, encodings) serves the live view and the log alike, so a
log opened in Foxglove shows the panels the live view shows: the cameras' images and their
annotations, the 3-D scene (Foxglove's protobuf schemas from the SDK), and the joints, the
decision, the tracks and the voice (JSON with the robot's JSON schemas). The encoder keeps the
state the drawings need (the head pose from the joints, the people, the decision, the sound).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import foxglove.messages as fm

from app.logs.messages import (
    DecisionMsg,
    JointsMsg,
    TracksMsg,
    encode,
)
from app.logs.schemas import SCHEMAS
from app.runtime.sinks import (
    DecisionRecord,
    FramesRecord,
    PersonsRecord,
    SoundRecord,
    VoiceRecord,
)
from app.view import draw
from app.view.geometry import field_in_image
from config import RobotConfig
from gaze.kinematics import GazeAngles, camera_pose, eye_pose, link_pose
from perception.camera_model import CameraModel

SCENE_TOPIC = "/scene"
VOICE_TOPIC = "/voice"
SOUND_SHOWN_S = 0.5  # the sound's arrow stays this long after its last voiced block


def image_topic(camera: str) -> str:
    """The topic of a camera's images (the log's, too)."""
    return f"/camera/{camera}/image"


def annotations_topic(camera: str) -> str:
    """The topic of a camera's annotations."""
    return f"/camera/{camera}/annotations"


@dataclass(frozen=True)
class ChannelSpec:
    """A channel: its topic, schema (name, encoding, data) and its messages' encoding."""

    topic: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes
    message_encoding: str


@dataclass(frozen=True)
class ViewMessage:
    """One encoded message of a channel, at ``stamp_s``."""

    topic: str
    stamp_s: float
    data: bytes


def _protobuf(topic: str, kind: Any) -> ChannelSpec:
    schema = kind.get_schema()
    return ChannelSpec(topic, schema.name, schema.encoding, bytes(schema.data), "protobuf")


def _json(topic: str, schema_name: str) -> ChannelSpec:
    return ChannelSpec(topic, schema_name, "jsonschema",
                       json.dumps(SCHEMAS[schema_name]).encode(), "json")


def channel_specs(cameras: Sequence[str], images: bool = True, log_topics: bool = True
                  ) -> dict[str, ChannelSpec]:
    """The view's channels by topic; ``images``: the cameras' images too, ``log_topics``: the
    joints, decision and tracks too (a log has them already, in the same form)."""
    specs = []
    for cam in cameras:
        if images:
            specs.append(_protobuf(image_topic(cam), fm.CompressedImage))
        specs.append(_protobuf(annotations_topic(cam), fm.ImageAnnotations))
    specs.append(_protobuf(SCENE_TOPIC, fm.SceneUpdate))
    specs.append(_json(VOICE_TOPIC, "robotinho.Voice"))
    if log_topics:
        specs += [_json("/joints", "robotinho.Joints"), _json("/decision", "robotinho.Decision"),
                  _json("/tracks", "robotinho.Tracks")]
    return {s.topic: s for s in specs}


TAKES = (JointsMsg, DecisionMsg, TracksMsg, FramesRecord, DecisionRecord, PersonsRecord,
         SoundRecord, VoiceRecord)


def _json_bytes(body: dict) -> bytes:
    return json.dumps(body, separators=(",", ":")).encode()


class ViewEncoder:
    """Turns the agent's records (``TAKES``) into messages of ``channels``. ``truth``: the
    simulated people at a time (``World.people_at``), drawn in the scene; ``exhibits``: the
    exhibits to draw (default the config's); the scene is redrawn at every decision and at
    most every ``scene_period_s`` of the joints' time between them."""

    takes = TAKES  # the records it turns into messages, for a sink that carries it

    def __init__(self, cfg: RobotConfig, images: bool = True, log_topics: bool = True,
                 truth: Callable[[float], Sequence[Any]] | None = None,
                 exhibits: Sequence[Any] | None = None, scene_period_s: float = 0.1,
                 jpeg_quality: int = 80) -> None:
        from gaze.gaze_controller import GazeController

        self.cfg = cfg
        self.channels = channel_specs([c.name for c in cfg.cameras], images, log_topics)
        self.images = images
        self.log_topics = log_topics
        self.truth = truth
        self.exhibits = tuple(cfg.exhibits if exhibits is None else exhibits)
        self.scene_period_s = scene_period_s
        self.jpeg_quality = jpeg_quality
        self._gaze = GazeController(cfg)
        self._models = {c.name: CameraModel.from_config(c) for c in cfg.cameras}
        self._cams = {c.name: c for c in cfg.cameras}
        self._wide = max(cfg.cameras, key=lambda c: c.hfov_rad).name
        self.angles = GazeAngles()
        self.persons: tuple[draw.Person, ...] = ()
        self.decision: Any = None  # attention.records.Decision
        self.sound: Any = None  # the last voiced SoundMeasurement
        self._scene_s = -math.inf

    def messages(self, record: Any, wanted: Callable[[str], bool] | None = None
                 ) -> list[ViewMessage]:
        """The messages ``record`` gives (only of topics ``wanted``, if given; the state is
        kept either way)."""
        out: list[ViewMessage] = []

        def want(topic: str) -> bool:
            return topic in self.channels and (wanted is None or wanted(topic))

        if isinstance(record, (JointsMsg, DecisionMsg, TracksMsg)):
            if isinstance(record, JointsMsg):
                self.angles = self._gaze.angles_of(dict(zip(record.names, record.positions_rad)))
            topic, _, body = encode(record)
            if self.log_topics and want(topic):
                out.append(ViewMessage(topic, record.stamp_s, _json_bytes(body)))
            if isinstance(record, JointsMsg) and record.stamp_s >= self._scene_s + \
                    self.scene_period_s:
                out += self._scene(record.stamp_s, want)
        elif isinstance(record, DecisionRecord):
            self.decision = record.decision
        elif isinstance(record, PersonsRecord):
            self.persons = tuple(draw.Person(
                p.track_id, tuple(float(v) for v in p.position_m), p.covariance, p.status,
                bool(p.speaking), bool(p.unseen_speaker)) for p in record.persons)
            out += self._scene(record.stamp_s, want)
        elif isinstance(record, FramesRecord):
            out += self._frames(record, want)
        elif isinstance(record, SoundRecord):
            self.sound = record.measurement
        elif isinstance(record, VoiceRecord) and want(VOICE_TOPIC):
            out.append(ViewMessage(VOICE_TOPIC, record.stamp_s, _json_bytes(
                self.voice(record))))
        return out

    def voice(self, record: VoiceRecord) -> dict:
        """The /voice message: the block's voice activity and the last sound direction."""
        s = self.sound
        recent = s is not None and record.stamp_s - s.stamp_s <= SOUND_SHOWN_S
        return {"stamp_s": record.stamp_s, "voiced": record.voiced,
                "sound": None if not recent else {
                    "stamp_s": s.stamp_s, "azimuth_rad": float(s.azimuth_rad),
                    "cone_angle_rad": float(s.cone_angle_rad), "sigma_rad": float(s.sigma_rad)}}

    def _pose(self, camera: str):
        return camera_pose(self.cfg.kinematics, self._cams[camera], self.angles)

    def fields(self) -> dict[str, list[tuple[float, float]]]:
        """The other cameras' fields in the wide camera's image at the current head pose, at
        the distance of the gaze target (3 m without one)."""
        wide_pose = self._pose(self._wide)
        out = {}
        for name, model in self._models.items():
            if name == self._wide:
                continue
            pose = self._pose(name)
            depth = 3.0
            if self.decision is not None:
                depth = min(10.0, max(0.5, math.dist(pose.position_m,
                                                     self.decision.gaze.position_m)))
            out[name] = field_in_image(model, pose, self._models[self._wide], wide_pose, depth)
        return out

    def _frames(self, record: FramesRecord, want: Callable[[str], bool]) -> list[ViewMessage]:
        out = []
        decision = record.decision
        focus = decision.gaze.track_id if decision is not None else None
        caption = None
        if decision is not None:
            g = decision.gaze
            caption = f"focus: {g.kind} {g.name} ({g.reason})"
        for result in record.results:
            cam = result.frame.camera
            stamp = result.frame.stamp_s
            if self.images and want(image_topic(cam)):
                ok, jpeg = cv2.imencode(".jpg", result.frame.image,
                                        [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
                if ok:
                    msg = fm.CompressedImage(timestamp=draw.timestamp(stamp), frame_id=cam,
                                             data=jpeg.tobytes(), format="jpeg")
                    out.append(ViewMessage(image_topic(cam), stamp, msg.encode()))
            if want(annotations_topic(cam)):
                boxes = draw.face_boxes(result, record.tracks, focus)
                fields = self.fields() if cam == self._wide else {}
                msg = draw.annotations(stamp, cam, boxes, fields,
                                       caption if cam == self._wide else None)
                out.append(ViewMessage(annotations_topic(cam), stamp, msg.encode()))
        return out

    def head(self) -> draw.Head:
        """The head pose for the scene, from the last joint readings."""
        kin = self.cfg.kinematics
        neck = link_pose(kin, "neck", self.angles)
        spine = link_pose(kin, "spine", self.angles)
        cam = self._pose(self._wide)
        shoulders = {a.side: tuple(float(v) for v in spine.position_m
                                   + spine.rotation @ a.shoulder_offset_m)
                     for a in self.cfg.arms}
        eyes = tuple(tuple(float(v) for v in eye_pose(kin, e, self.angles).position_m)
                     for e in ("left", "right"))
        return draw.Head(tuple(float(v) for v in neck.position_m), eyes,  # type: ignore[arg-type]
                         math.atan2(neck.rotation[1, 0], neck.rotation[0, 0]),
                         tuple(float(v) for v in cam.position_m),  # type: ignore[arg-type]
                         tuple(float(v) for v in cam.rotation[:, 0]),  # type: ignore[arg-type]
                         shoulders)

    def _scene(self, stamp_s: float, want: Callable[[str], bool]) -> list[ViewMessage]:
        self._scene_s = stamp_s
        if not want(SCENE_TOPIC):
            return []
        t = draw.timestamp(stamp_s)
        d = self.decision
        head = self.head()
        gaze_m = None if d is None else tuple(float(v) for v in d.gaze.position_m)
        label = "" if d is None else f"{d.gaze.kind} {d.gaze.name} ({d.gaze.reason})"
        pointing = None
        if d is not None and d.pointing is not None:
            pointing = (d.pointing.exhibit, tuple(float(v) for v in d.pointing.position_m))
            if d.pointing.arm in head.shoulders_m:
                head = draw.Head(head.neck_m, head.eyes_m, head.neck_yaw_rad, head.camera_m,
                                 head.view_dir, {d.pointing.arm: head.shoulders_m[d.pointing.arm]})
        entities = [draw.floor_entity(t)]
        entities += draw.robot_entities(t, head, gaze_m, label, pointing)  # type: ignore[arg-type]
        entities += draw.person_entities(t, self.persons,
                                         None if d is None else d.gaze.track_id)
        entities += draw.exhibit_entities(t, self.exhibits)
        if self.truth is not None:
            entities += draw.truth_entities(t, self.truth(stamp_s))
        s = self.sound
        if s is not None and stamp_s - s.stamp_s <= SOUND_SHOWN_S:
            entities.append(draw.sound_entity(t, s.origin_m, float(s.azimuth_rad)))
        return [ViewMessage(SCENE_TOPIC, stamp_s, draw.scene(stamp_s, entities).encode())]
