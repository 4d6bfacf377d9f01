"""Reading a rosbag2 (a directory with ``metadata.yaml``, MCAP or SQLite3 storage, or one
ROS 2 ``.mcap``/``.db3`` file) as the robot's log messages, through ``rosbags``.

What: `BagReader` picks the topics of the cameras, the microphones and the joint states
(named by the caller, else found by type), decodes them with the definitions the bag carries
and yields the same `LogMessage`s as `app.logs.reader.LogReader` (``/camera/<name>/image``
with an image to decode on a worker, ``/audio`` with ``(n, 2)`` float32 blocks of 20 ms at
the config's rate, ``/joints`` with a `JointsMsg`), so ``app.runtime.offline.feed_log``
replays a bag as it replays a log. Layout and type mapping: docs/live_and_replay.md.

Stamps are the header stamps where a message has one (and it is not zero), else the bag's
log time; messages are put in stamp order through a reorder window of ``REORDER_S``.
"""

from __future__ import annotations

import heapq
import struct
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.logs.bag_audio import (
    AUDIO_INFO,
    AUDIO_TYPES,
    AudioRun,
    audio_info_problem,
    audio_samples,
)
from app.logs.bag_images import IMAGE_TYPES, image_of
from app.logs.messages import NS_PER_S, JointsMsg
from app.logs.ros_types import bag_typestore
from app.logs.writer import MAGIC, LogMessage

JOINT_STATE = "sensor_msgs/msg/JointState"
REORDER_S = 0.5  # header stamps may trail the log time by this much

class BagError(Exception):
    """A bag that cannot be read as asked (not a bag, a missing topic): one line."""


def is_ros2_bag(path: str | Path) -> bool:
    """Whether ``path`` is a rosbag2 rather than a robot log: a directory with
    ``metadata.yaml``, a SQLite3 ``.db3`` file, or an MCAP file of profile ``ros2`` (or whose
    schemas are ROS 2 message definitions). The robot's own logs are MCAP too, with JSON."""
    p = Path(path)
    if p.is_dir():
        return (p / "metadata.yaml").is_file()
    if p.suffix == ".db3":
        return p.is_file()
    try:
        with open(p, "rb") as f:
            head = f.read(len(MAGIC) + 13)
            if not head.startswith(MAGIC) or head[len(MAGIC)] != 0x01:
                return False
            (n,) = struct.unpack_from("<I", head, len(MAGIC) + 9)
            if f.read(n) == b"ros2":
                return True
        from mcap.reader import make_reader

        with open(p, "rb") as f:
            summary = make_reader(f).get_summary()
        return summary is not None and any(
            s.encoding in ("ros2msg", "ros2idl") for s in summary.schemas.values())
    except Exception:  # unreadable, or no index: not recognisably a bag
        return False


@dataclass(frozen=True)
class BagTopics:
    """The topics a replay reads: camera name -> image topic, the audio, its AudioInfo topic
    (ros-drivers' variant), the joint states; None: not read."""

    cameras: dict[str, str] = field(default_factory=dict)
    audio: str | None = None
    audio_info: str | None = None
    joints: str | None = None

    def as_dict(self) -> dict[str, str | None]:
        return {**self.cameras, "audio": self.audio, "audio_info": self.audio_info,
                "joints": self.joints}


def _stamp_ns(msg: Any, log_time_ns: int) -> int:
    header = getattr(msg, "header", None)
    if header is not None:
        ns = int(header.stamp.sec) * NS_PER_S + int(header.stamp.nanosec)
        if ns > 0:
            return ns
    return log_time_ns


class BagReader:
    """A rosbag2 opened for replay; ``select`` picks the topics, ``messages`` yields them.

    ``sample_rate_hz`` is the rate the audio is resampled to (the config's); ``damage`` is
    None unless an image failed to decode on replay (which ends it, as in a log)."""

    def __init__(self, path: str | Path, sample_rate_hz: int) -> None:
        from rosbags.rosbag2 import Reader

        self.path = Path(path)
        self.sample_rate_hz = int(sample_rate_hz)
        self.damage: str | None = None
        self.selected = BagTopics()
        self._info_msg: Any = None
        if self.path.is_dir() and not (self.path / "metadata.yaml").is_file():
            raise BagError(f"{self.path}: a directory without metadata.yaml, not a rosbag2")
        try:
            self._reader = Reader(self.path)
            self._reader.open()
        except Exception as exc:  # rosbags' ReaderError, a bad metadata.yaml, a bad file
            raise BagError(f"{self.path}: not a rosbag2 rosbags can read ({exc})") from None
        self.connections = list(self._reader.connections)
        self.types: dict[str, str] = {c.topic: c.msgtype for c in self.connections}
        try:
            self.typestore = bag_typestore(self.connections)
        except Exception as exc:
            self.close()
            raise BagError(f"{self.path}: its message definitions do not parse ({exc})"
                           ) from None

    def close(self) -> None:
        if self._reader.is_open:
            self._reader.close()

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- choosing topics ----------------------------------------------------------------------

    def _listing(self, types: Sequence[str] | None = None) -> str:
        topics = sorted(t for t, m in self.types.items() if types is None or m in types)
        return ", ".join(f"{t} ({self.types[t]})" for t in topics) or "none"

    def _named(self, topic: str, types: Sequence[str], what: str) -> str:
        if topic not in self.types:
            raise BagError(f"{self.path}: no topic {topic} (its topics: {self._listing()})")
        if self.types[topic] not in types:
            raise BagError(f"{self.path}: {topic} is {self.types[topic]}, not {what} ("
                           + " or ".join(types) + ")")
        return topic

    def _one(self, types: Sequence[str], what: str, flag: str,
             prefer: Sequence[str] = ()) -> str | None:
        found = sorted(t for t, m in self.types.items() if m in types)
        if len(found) <= 1:
            return found[0] if found else None
        preferred = [t for t in found if t in prefer or self.types[t] in prefer]
        if len(preferred) == 1:
            return preferred[0]
        raise BagError(f"{self.path}: several {what} topics ({', '.join(found)}): "
                       f"name one with {flag} TOPIC")

    def select(self, cameras: Sequence[str], requested: Mapping[str, str | None],
               ) -> BagTopics:
        """Chooses the topics: ``requested`` maps a camera name, ``audio`` or ``joints`` to a
        topic, to ``none`` (not read) or to None (found by type: the one topic of its type;
        cameras by their name as a segment of the topic, or the one image topic for the
        first camera; ``X/compressed`` beside ``X`` is the same camera). Raises BagError."""
        chosen: dict[str, str] = {}
        off = {k for k, v in requested.items() if v is not None and v.lower() == "none"}
        for name in cameras:
            topic = requested.get(name)
            if topic is not None and name not in off:
                chosen[name] = self._named(topic, IMAGE_TYPES, "an image")
        images = sorted(t for t, m in self.types.items()
                        if m in IMAGE_TYPES and t not in chosen.values())
        images = [t for t in images if not (t.endswith("/compressed")
                                            and t.rsplit("/", 1)[0] in images)]
        free = [n for n in cameras if n not in chosen and n not in off
                and requested.get(n) is None]
        for name in free:
            by_name = [t for t in images if name in t.split("/")]
            if len(by_name) == 1:
                chosen[name] = by_name[0]
        if not chosen and free:
            if len(images) == 1:
                chosen[free[0]] = images[0]
            elif len(images) > 1:
                raise BagError(f"{self.path}: several image topics ({', '.join(images)}): "
                               f"name the {free[0]} camera's with --bag-{free[0]} TOPIC")
        audio = requested.get("audio")
        if "audio" in off:
            audio = None
        elif audio is not None:
            audio = self._named(audio, list(AUDIO_TYPES), "audio")
        else:
            audio = self._one(list(AUDIO_TYPES), "audio", "--bag-audio",
                              prefer=("audio_common_msgs/msg/AudioDataStamped",
                                      "audio_common_msgs/msg/AudioStamped"))
        sound_alone = bool(off & set(cameras)) or requested.get("audio") is not None
        if not chosen and (audio is None or not sound_alone):
            raise BagError(f"{self.path}: no image topic (sensor_msgs/msg/Image or "
                           f"CompressedImage; its topics: {self._listing()})"
                           + ("" if audio is None else
                              f"; to replay {audio} alone, name it with --bag-audio"))
        info = None
        if audio is not None and not AUDIO_TYPES[self.types[audio]]:
            info = self._audio_info(audio)
        self._info_msg = None if info is None else self._info(audio, info)
        joints = requested.get("joints")
        if "joints" in off:
            joints = None
        elif joints is not None:
            joints = self._named(joints, [JOINT_STATE], "joint states")
        else:
            joints = self._one([JOINT_STATE], "joint state", "--bag-joints",
                               prefer=("/joint_states",))
        self.selected = BagTopics(chosen, audio, info, joints)
        return self.selected

    def _audio_info(self, audio: str) -> str:
        infos = sorted(t for t, m in self.types.items() if m == AUDIO_INFO)
        near = [t for t in infos if t.rsplit("/", 1)[0] == audio.rsplit("/", 1)[0]]
        if len(near) == 1 or len(infos) == 1:
            return (near or infos)[0]
        if not infos:
            raise BagError(f"{self.path}: {audio} is {self.types[audio]}, whose channels and "
                           f"rate come on an {AUDIO_INFO} topic; the bag has none")
        raise BagError(f"{self.path}: several {AUDIO_INFO} topics ({', '.join(infos)}) and "
                       f"none beside {audio}")

    # --- replay -------------------------------------------------------------------------------

    def _connections(self, *topics: str | None) -> list:
        return [c for c in self.connections if c.topic in topics]

    def _read(self, *topics: str | None) -> Iterator[tuple[str, int, int, Any]]:
        """(topic, stamp in ns, log time in ns, message) of ``topics`` in the bag's order
        (log time)."""
        conns = self._connections(*topics)
        if not conns:
            return
        messages = self._reader.messages(connections=conns)
        log_ns = 0
        while True:
            try:
                conn, log_ns, raw = next(messages)
                msg = self.typestore.deserialize_cdr(raw, conn.msgtype)
            except StopIteration:
                return
            except Exception as exc:  # a damaged file or message: the replay ends here
                self.mark_damage(", ".join(t for t in topics if t), log_ns / NS_PER_S,
                                 ValueError(f"does not read: {exc}"))
                return
            yield conn.topic, _stamp_ns(msg, log_ns), log_ns, msg

    def mark_damage(self, topic: str, stamp_s: float, error: Exception) -> None:
        """An image that does not decode: the replay ends there, and says so."""
        self.damage = f"{self.path}: {topic} at {stamp_s:.6f} s: {error}"

    def __iter__(self) -> Iterator[LogMessage]:
        return self.messages(decode_images=True)

    def messages(self, decode_images: bool = True) -> Iterator[LogMessage]:
        """The selected topics as log messages in stamp order: images (BGR, or to decode
        with ``.decode()`` unless ``decode_images``), audio blocks, joint states."""
        sel = self.selected
        audio = self._audio_blocks() if sel.audio else iter(())
        for msg in heapq.merge(self._frames_and_joints(decode_images), audio,
                               key=lambda m: m.stamp_s):
            if self.damage:
                return
            yield msg

    def _frames_and_joints(self, decode_images: bool) -> Iterator[LogMessage]:
        sel = self.selected
        camera_of = {topic: name for name, topic in sel.cameras.items()}

        def items() -> Iterator[tuple[int, int, LogMessage]]:
            for topic, ns, log_ns, msg in self._read(*camera_of, sel.joints):
                stamp_s = ns / NS_PER_S
                if topic == sel.joints:
                    if len(msg.position) != len(msg.name):
                        continue  # a joint state without positions (velocities only)
                    yield ns, log_ns, LogMessage("/joints", stamp_s, JointsMsg(
                        stamp_s, tuple(msg.name), tuple(float(p) for p in msg.position)))
                    continue
                image = image_of(msg, msg.__msgtype__)
                if decode_images:
                    try:
                        image = image.decode()
                    except ValueError as exc:
                        self.mark_damage(topic, stamp_s, exc)
                        return
                yield ns, log_ns, LogMessage(f"/camera/{camera_of[topic]}/image", stamp_s,
                                             image)

        yield from _reordered(items())

    def _pcm(self, msg: Any, info: Any) -> tuple[np.ndarray, float]:
        """One audio message's samples, (n, channels) float32, and their rate."""
        try:
            return audio_samples(msg, info)
        except ValueError as exc:
            raise BagError(f"{self.path}: {exc}") from None

    def _info(self, audio: str, topic: str) -> Any:
        """The first AudioInfo on ``topic``, checked to describe audio this reader reads."""
        for _, _, _, msg in self._read(topic):
            problem = audio_info_problem(msg)
            if problem:
                raise BagError(f"{self.path}: {audio}: {problem}")
            return msg
        raise BagError(f"{self.path}: {topic} holds no message: the channels and rate of "
                       f"{audio} are unknown")

    def _audio_blocks(self) -> Iterator[LogMessage]:
        """The audio topic as 20 ms blocks at ``sample_rate_hz``: the messages in stamp order
        (through the reorder window), joined into runs without gaps, each run resampled as it
        comes and cut into blocks, a block stamped by the message holding its first sample (a
        run's last partial block is dropped, as for a WAV)."""
        sel = self.selected

        def pieces() -> Iterator[tuple[int, int, tuple[int, np.ndarray, float]]]:
            for _, ns, log_ns, msg in self._read(sel.audio):
                samples, rate = self._pcm(msg, self._info_msg)
                if samples.shape[0]:
                    yield ns, log_ns, (ns, samples, rate)

        run: AudioRun | None = None
        for ns, samples, rate in _reordered(pieces()):
            if run is not None and not run.continued_by(ns, rate):
                yield from run.close()
                run = None
            if run is None:
                run = AudioRun(rate, self.sample_rate_hz)
            yield from run.add(ns, samples)
        if run is not None:
            yield from run.close()


def _reordered(items) -> Iterator[Any]:
    """``items`` of (stamp ns, log time ns, item) as they come from a bag (in log time), put
    in stamp order: an item goes out once the log time is ``REORDER_S`` past its stamp."""
    window: list[tuple[int, int, Any]] = []
    for serial, (ns, log_ns, item) in enumerate(items):
        heapq.heappush(window, (ns, serial, item))
        while window and window[0][0] <= log_ns - REORDER_S * NS_PER_S:
            yield heapq.heappop(window)[2]
    while window:
        yield heapq.heappop(window)[2]


def open_bag(path: str | Path, sample_rate_hz: int, cameras: Sequence[str],
             requested: Mapping[str, str | None]) -> BagReader:
    """A bag the user named, opened and its topics chosen; their mistakes are one line."""
    from app.errors import UserError

    try:
        bag = BagReader(path, sample_rate_hz)
    except BagError as exc:
        raise UserError(str(exc)) from None
    try:
        bag.select(cameras, requested)
    except BagError as exc:
        bag.close()
        raise UserError(str(exc)) from None
    return bag
