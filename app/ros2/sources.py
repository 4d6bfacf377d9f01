"""Devices from ROS 2 topics, for a robot whose drivers are ROS nodes: a camera from a
``sensor_msgs/Image`` or ``sensor_msgs/CompressedImage`` topic (``--wide ros2:/camera/image_raw``)
and the microphone from an audio_common_msgs topic (``--mic ros2:/audio/audio_stamped``).

A topic's type is the one its publisher announces (DDS discovery); for a camera whose
publisher is not there yet, a topic ending in ``/compressed`` is CompressedImage, any other
Image. A frame is stamped with the arrival time on our clock (the publisher's stamps are its
own clock's), and only the newest frame is kept, as a live camera's. Audio blocks are
stamped by the publisher's header stamps mapped onto our clock (docs/ros2.md)."""

from __future__ import annotations

import threading
import time
from types import SimpleNamespace
from typing import Any

import numpy as np

from app.logs.bag_audio import (
    AUDIO_INFO,
    AUDIO_TYPES,
    AudioRun,
    audio_info_problem,
    audio_samples,
)
from app.logs.bag_images import COMPRESSED_IMAGE, IMAGE, IMAGE_TYPES, image_of
from app.ros2.dds import Node, publishers
from hardware.clock import Clock
from perception.camera import CameraError, Frame, FrameSlot, FrameSource
from perception.microphone import AudioBlock, BlockQueue, Microphone, MicrophoneError

PREFIX = "ros2:"
NS_PER_S = 1_000_000_000


def image_type(topic: str, announced: list[str]) -> str:
    """The image type of ``topic``: the one its publisher announces, else by the suffix
    rule (``.../compressed``: CompressedImage, else Image)."""
    for ros_type in announced:
        if ros_type in IMAGE_TYPES:
            return ros_type
    if announced:
        return announced[0]  # not an image: refused
    return COMPRESSED_IMAGE if topic.rstrip("/").endswith("/compressed") else IMAGE


def decode_image(msg: Any, ros_type: str) -> np.ndarray | None:
    """A BGR image of an Image (bgr8, rgb8, mono8 and the others `bag_images.RawImage` reads) or a
    CompressedImage (JPEG, PNG) message; None if it does not decode."""
    try:
        return image_of(msg, ros_type).decode()
    except ValueError:
        return None


def is_topic(device: object) -> bool:
    return isinstance(device, str) and device.startswith(PREFIX)


class TopicCamera(FrameSource):
    """A camera whose frames come from an Image or a CompressedImage (JPEG or PNG) topic;
    ``ros_type`` None: the publisher's, or the suffix rule (``image_type``)."""

    def __init__(self, name: str, topic: str, node: Node, clock: Clock,
                 poll_s: float = 0.005, ros_type: str | None = None,
                 discover_s: float = 1.0) -> None:
        self.name = name
        self.topic = topic
        self.node = node
        self.clock = clock
        self.poll_s = poll_s
        self.skipped = 0  # messages superseded in one take, never decoded
        self.undecodable = 0
        self._slot = FrameSlot()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._reader = None
        self.ros_type = ros_type
        self.discover_s = discover_s

    def open(self) -> None:
        if self.ros_type is None:
            self.ros_type = image_type(self.topic, publishers(self.node, self.topic,
                                                              self.discover_s))
        if self.ros_type not in IMAGE_TYPES:
            raise CameraError(f"camera {self.name}: {self.topic} is {self.ros_type}, not "
                              f"{IMAGE} or {COMPRESSED_IMAGE}")
        self._reader = self.node.reader(self.topic, self.ros_type, "sensor")
        self._thread = threading.Thread(target=self._run, name=f"camera-{self.name}",
                                        daemon=True)
        self._thread.start()

    def _run(self) -> None:
        assert self._reader is not None
        index = 0
        while not self._stop.wait(self.poll_s):
            msgs = self._reader.take(8)
            if not msgs:
                continue
            image = decode_image(msgs[-1], self.ros_type)
            self.skipped += len(msgs) - 1
            if image is None:
                self.undecodable += 1
                continue
            self._slot.put(Frame(self.name, self.clock.now(), index, image))
            index += 1

    @property
    def dropped(self) -> int:  # type: ignore[override]
        """Frames the reader never got: superseded in the topic's queue or in the slot."""
        return self.skipped + self._slot.dropped

    @property
    def captured(self) -> int:
        return self._slot.captured

    def read(self, timeout_s: float = 1.0) -> Frame | None:
        return self._slot.take(timeout_s)

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)


def info_topic_of(topic: str) -> str:
    """The AudioInfo topic beside ``topic``: ``/audio/audio_stamped`` -> ``/audio/audio_info``
    (ros-drivers' audio_capture publishes both in one namespace)."""
    head = topic.rstrip("/").rsplit("/", 1)[0]
    return f"{head}/audio_info"


class TopicMicrophone(Microphone):
    """The stereo microphone from an audio_common_msgs topic, either package: the newer
    ``AudioStamped``/``Audio`` (their info inside), or ros-drivers' ``AudioDataStamped``/
    ``AudioData`` with channels, rate and sample format from the ``AudioInfo`` topic
    ``info_topic`` (default: beside the audio, ``info_topic_of``); until one comes, for
    ``info_wait_s``, the audio is dropped, then taken as 2 channels of S16LE at the config's
    rate (``sample_rate_hz``). Blocks of ``block_s`` at ``sample_rate_hz``, resampled as a
    bag's audio is (``bag_audio.AudioRun``, in windows of ``block_s``).

    Stamps: the header stamp of the first message of a run (audio without gaps) is mapped
    onto our clock so that the message ends at its arrival; the others of the run keep their
    distance from it by their header stamps. Unstamped ``AudioData`` continues the run's
    samples, a run starting at arrival minus its duration. A gap (``GAP_S``) or a new rate
    starts a new run; a hole of a lost message within a run flags the next block
    ``overflow`` (and counts in ``overflows``). The type is the one the publisher announces
    (waited for ``discover_s``)."""

    def __init__(self, topic: str, node: Node, clock: Clock, sample_rate_hz: int,
                 block_s: float = 0.02, info_topic: str | None = None,
                 info_wait_s: float = 1.0, discover_s: float = 5.0, poll_s: float = 0.005,
                 queue_blocks: int = 50) -> None:
        self.topic = topic
        self.node = node
        self.clock = clock
        self.sample_rate_hz = int(sample_rate_hz)
        self.block_s = block_s
        self.info_topic = info_topic or info_topic_of(topic)
        self.info_wait_s = info_wait_s
        self.discover_s = discover_s
        self.poll_s = poll_s
        self.name = f"microphone ros2:{topic}"
        self.overflows = 0
        self.dropped = 0  # messages dropped waiting for the AudioInfo
        self.received = 0
        self.ros_type: str | None = None
        self.info: Any = None
        self._blocks = BlockQueue(queue_blocks)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def open(self) -> None:
        if self._thread is not None:
            return
        announced = publishers(self.node, self.topic, self.discover_s, want=tuple(AUDIO_TYPES))
        self.ros_type = next((t for t in announced if t in AUDIO_TYPES), None)
        if self.ros_type is None:
            raise MicrophoneError(
                f"{self.name}: " + (f"is {', '.join(announced)}, not audio_common_msgs audio"
                                    if announced else
                                    f"no publisher within {self.discover_s:g} s (its type is "
                                    "taken from the publisher)"))
        reader = self.node.reader(self.topic, self.ros_type, "sensor")
        info_reader = None
        if not AUDIO_TYPES[self.ros_type]:
            info_reader = self.node.reader(self.info_topic, AUDIO_INFO)
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, args=(reader, info_reader),
                                        name="microphone-ros2", daemon=True)
        self._thread.start()

    def _default_info(self) -> Any:
        return SimpleNamespace(channels=2, sample_rate=self.sample_rate_hz,
                               sample_format="S16LE", coding_format="wave")

    def _run(self, reader: Any, info_reader: Any) -> None:
        opened = time.monotonic()
        run: AudioRun | None = None
        offset_ns = 0.0  # our clock minus the publisher's, for the current run
        while not self._stop.wait(self.poll_s):
            if info_reader is not None:
                for info in info_reader.take(8):
                    if audio_info_problem(info):
                        continue
                    self.info = info
            msgs = reader.take(32)
            if info_reader is not None and self.info is None:
                if time.monotonic() - opened < self.info_wait_s:
                    self.dropped += len(msgs)
                    continue
                self.info = self._default_info()
            arrival_ns = self.clock.now() * NS_PER_S
            for msg in msgs:
                try:
                    samples, rate = audio_samples(msg, self.info)
                except (ValueError, KeyError):
                    continue
                n = samples.shape[0]
                if not n:
                    continue
                self.received += 1
                duration_ns = n / rate * NS_PER_S
                header = getattr(msg, "header", None)
                own_ns = (int(header.stamp.sec) * NS_PER_S + int(header.stamp.nanosec)
                          if header is not None else 0)
                if own_ns > 0:
                    ns = own_ns + offset_ns
                elif run is not None:
                    ns = run.end_ns()
                else:
                    ns = arrival_ns - duration_ns
                if run is not None and not run.continued_by(ns, rate):
                    self._put(run.close())
                    run = None
                elif run is not None and ns - run.end_ns() > 0.5 * duration_ns:
                    self.overflows += 1  # a message lost (best effort): flag the hole
                    self._blocks.lost()
                if run is None:
                    ns = arrival_ns - duration_ns
                    offset_ns = ns - own_ns if own_ns > 0 else 0.0
                    run = AudioRun(rate, self.sample_rate_hz, window_s=self.block_s)
                self._put(run.add(int(ns), samples))
        if run is not None:
            self._put(run.close())

    def _put(self, messages: Any) -> None:
        for m in messages:
            dropped = self._blocks.dropped
            self._blocks.put(m.stamp_s, m.payload, self.sample_rate_hz)
            self.overflows += self._blocks.dropped - dropped  # the reader fell behind

    def read(self, timeout_s: float | None = None) -> AudioBlock | None:
        if self._thread is None:
            raise MicrophoneError(f"{self.name}: not open")
        return self._blocks.get(timeout_s)

    def close(self) -> None:
        thread, self._thread = self._thread, None
        if thread is not None:
            self._stop.set()
            thread.join(timeout=1.0)
