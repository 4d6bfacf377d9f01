"""The robot log's messages as typed records, with the one encoder and the one decoder of their
JSON form: the writer, the reader, ``export`` and the replay's timelines all go through here,
so a field is named and converted in one place."""

from __future__ import annotations

import base64
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

if TYPE_CHECKING:  # annotations only: the attention package imports scipy (most of a second)
    from attention.belief import PersonEstimate
    from attention.records import Decision

Vec3 = tuple[float, float, float]
NS_PER_S = 1_000_000_000
INT16_FULL_SCALE = 32767.0


@dataclass(frozen=True)
class JointsMsg:
    """One 12 ms cycle: every actuator's reading and the command sent (None: none this cycle,
    e.g. the robot held still by ``record``)."""

    stamp_s: float
    names: tuple[str, ...]
    positions_rad: tuple[float, ...]
    commands_rad: tuple[float, ...] | None = None


@dataclass(frozen=True)
class PersonMsg:
    """A tracked person at a decision: ``kind`` 'face' for a face track, 'voice' for a
    speaker heard but not yet seen (its range a guess)."""

    track_id: int
    position_m: Vec3
    status: str
    speaking: bool
    kind: str = "face"


@dataclass(frozen=True)
class TracksMsg:
    stamp_s: float
    persons: tuple[PersonMsg, ...]


@dataclass(frozen=True)
class DecisionMsg:
    """An arbiter decision: where to look (``kind`` person, exhibit or idle; ``name`` the
    track id or exhibit), why, and the exhibit pointed at and the words begun, if any."""

    stamp_s: float
    kind: str
    name: str | None
    reason: str
    position_m: Vec3
    track_id: int | None = None
    pointing: str | None = None
    utterance: str | None = None


@dataclass(frozen=True)
class ImageMsg:
    """A camera image (BGR uint8) at its capture stamp; JPEG-encoded only by the writer."""

    camera: str
    stamp_s: float
    image: np.ndarray


@dataclass(frozen=True)
class AudioMsg:
    """A stereo block, (n, 2) float in [-1, 1], its first sample at ``stamp_s``."""

    stamp_s: float
    samples: np.ndarray
    sample_rate_hz: float


LogRecord = JointsMsg | TracksMsg | DecisionMsg | ImageMsg | AudioMsg


def tracks_msg(stamp_s: float, persons: list[PersonEstimate]) -> TracksMsg:
    """The belief's people at ``stamp_s`` as a log message."""
    return TracksMsg(stamp_s, tuple(
        PersonMsg(p.track_id, tuple(float(v) for v in p.position_m), p.status,  # type: ignore[arg-type]
                  bool(p.speaking), "voice" if p.unseen_speaker else "face")
        for p in persons))


def decision_msg(stamp_s: float, decision: Decision) -> DecisionMsg:
    """An arbiter decision as a log message."""
    g = decision.gaze
    return DecisionMsg(stamp_s, g.kind, g.name, g.reason,
                       tuple(float(v) for v in g.position_m),  # type: ignore[arg-type]
                       g.track_id,
                       None if decision.pointing is None else decision.pointing.exhibit,
                       None if decision.utterance is None else decision.utterance.text)


def _time(stamp_s: float) -> dict[str, int]:
    sec, nsec = divmod(stamp_ns(stamp_s), NS_PER_S)
    return {"sec": sec, "nsec": nsec}


def stamp_ns(stamp_s: float) -> int:
    """Log time in integer nanoseconds; MCAP times are unsigned, so stamps must be >= 0."""
    if not np.isfinite(stamp_s) or stamp_s < 0:
        raise ValueError(f"stamp_s must be finite and >= 0, got {stamp_s}")
    return round(float(stamp_s) * NS_PER_S)


def encode(msg: LogRecord, jpeg_quality: int = 85) -> tuple[str, str, dict[str, Any]]:
    """(topic, schema name, JSON object) of a log message."""
    if isinstance(msg, JointsMsg):
        if len(msg.names) != len(msg.positions_rad):
            raise ValueError(f"{len(msg.names)} joint names but {len(msg.positions_rad)} "
                             "positions")
        body: dict[str, Any] = {"stamp_s": msg.stamp_s, "names": list(msg.names),
                                "positions_rad": [float(p) for p in msg.positions_rad]}
        if msg.commands_rad is not None:
            body["commands_rad"] = [float(c) for c in msg.commands_rad]
        return "/joints", "robotinho.Joints", body
    if isinstance(msg, TracksMsg):
        return "/tracks", "robotinho.Tracks", {"stamp_s": msg.stamp_s, "persons": [
            {"track_id": p.track_id, "position_m": list(p.position_m), "status": p.status,
             "speaking": p.speaking, "kind": p.kind} for p in msg.persons]}
    if isinstance(msg, DecisionMsg):
        return "/decision", "robotinho.Decision", {
            "stamp_s": msg.stamp_s,
            "gaze": {"kind": msg.kind, "name": msg.name, "reason": msg.reason,
                     "position_m": list(msg.position_m), "track_id": msg.track_id},
            "pointing": msg.pointing, "utterance": msg.utterance}
    if isinstance(msg, ImageMsg):
        ok, jpeg = cv2.imencode(".jpg", msg.image, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
        if not ok:
            raise ValueError(f"cannot JPEG-encode image of shape {msg.image.shape}")
        return f"/camera/{msg.camera}/image", "foxglove.CompressedImage", {
            "timestamp": _time(msg.stamp_s), "frame_id": msg.camera,
            "data": base64.b64encode(jpeg.tobytes()).decode("ascii"), "format": "jpeg"}
    if isinstance(msg, AudioMsg):
        block = np.asarray(msg.samples, dtype=np.float64)
        if block.ndim != 2 or block.shape[1] != 2:
            raise ValueError(f"audio samples must have shape (n, 2), got {block.shape}")
        pcm = np.round(np.clip(block, -1.0, 1.0) * INT16_FULL_SCALE).astype("<i2")
        return "/audio", "foxglove.RawAudio", {
            "timestamp": _time(msg.stamp_s),
            "data": base64.b64encode(pcm.tobytes()).decode("ascii"), "format": "pcm-s16",
            "sample_rate": round(msg.sample_rate_hz), "number_of_channels": 2}
    raise TypeError(f"not a log message: {type(msg).__name__}")


@dataclass(frozen=True)
class EncodedImage:
    """A camera image still as its JPEG, for decoding where it is used (a worker thread)."""

    jpeg: np.ndarray  # uint8

    def decode(self) -> np.ndarray:
        """The BGR image; raises ValueError if the JPEG does not decode."""
        image = cv2.imdecode(self.jpeg, cv2.IMREAD_COLOR)
        if image is None:
            raise ValueError("JPEG does not decode")
        return image


def _vec3(value: Any) -> Vec3:
    x, y, z = (float(v) for v in value)
    return (x, y, z)


def decode(schema_name: str, message: dict[str, Any], decode_images: bool = True) -> Any:
    """The payload a JSON message of ``schema_name`` stands for: a typed record for the
    robot's own topics (logs of every version), a BGR image (or ``EncodedImage``) for a
    camera, an (n, channels) float32 array for audio, the object itself for anything else.
    Raises on a malformed message."""
    if schema_name == "foxglove.CompressedImage":
        encoded = EncodedImage(np.frombuffer(base64.b64decode(message["data"]), dtype=np.uint8))
        return encoded.decode() if decode_images else encoded
    if schema_name == "foxglove.RawAudio":
        pcm = np.frombuffer(base64.b64decode(message["data"]), dtype="<i2")
        channels = int(message["number_of_channels"])
        return pcm.reshape(-1, channels).astype(np.float32) / np.float32(INT16_FULL_SCALE)
    if schema_name == "robotinho.Joints":
        commands = message.get("commands_rad")
        return JointsMsg(float(message["stamp_s"]), tuple(message["names"]),
                         tuple(map(float, message["positions_rad"])),
                         None if commands is None else tuple(map(float, commands)))
    if schema_name == "robotinho.Tracks":
        return TracksMsg(float(message["stamp_s"]), tuple(
            PersonMsg(int(p["track_id"]), _vec3(p["position_m"]), str(p["status"]),
                      bool(p["speaking"]), str(p.get("kind", "face")))
            for p in message["persons"]))
    if schema_name == "robotinho.Decision":
        g = message["gaze"]
        track_id = g.get("track_id")
        return DecisionMsg(float(message["stamp_s"]), str(g["kind"]), g["name"],
                           str(g["reason"]), _vec3(g["position_m"]),
                           None if track_id is None else int(track_id),
                           message.get("pointing"), message.get("utterance"))
    return message


DECISION_COLUMNS = ("stamp_s", "kind", "name", "track_id", "reason", "x_m", "y_m", "z_m",
                    "pointing", "utterance")
TRACK_COLUMNS = ("stamp_s", "track_id", "kind", "x_m", "y_m", "z_m", "status", "speaking")


def decision_row(msg: DecisionMsg) -> tuple:
    """A decision as a row of ``DECISION_COLUMNS`` (decisions.csv of export and replay)."""
    return (msg.stamp_s, msg.kind, msg.name, msg.track_id, msg.reason, *msg.position_m,
            msg.pointing, msg.utterance)


def track_rows(msg: TracksMsg) -> list[tuple]:
    """The people of a tracks message as rows of ``TRACK_COLUMNS`` (tracks.csv)."""
    return [(msg.stamp_s, p.track_id, p.kind, *p.position_m, p.status, p.speaking)
            for p in msg.persons]
