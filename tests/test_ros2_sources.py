"""Sensors from ROS 2 topics over loopback DDS: a second process (tests/ros2_sender.py)
publishes raw images (bgr8, rgb8, mono8) and stereo audio in either audio_common_msgs
package; the cameras yield the images exactly and the microphone 20 ms blocks of the tones
at the config's rate."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cyclonedds")
pytest.importorskip("rosbags")

import cv2  # noqa: E402

from tests.ros2_sender import AUDIO_TOPIC, IMAGE_TOPICS, TONES, bgr_image  # noqa: E402

pytestmark = pytest.mark.realtime  # wall-clock timing: scripts/test.sh runs these alone

ROOT = Path(__file__).resolve().parents[1]


def domain(offset: int) -> int:
    """A domain of this test process alone (other test runs may share the machine)."""
    return 1 + (os.getpid() + 7 * offset) % 99


def sender(dom: int, kind: str) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", "tests.ros2_sender", str(dom), kind],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=ROOT)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
    return proc


def stop(proc: subprocess.Popen) -> None:
    try:
        assert proc.stdin is not None
        proc.stdin.close()
        proc.wait(timeout=10)
    finally:
        proc.kill()
        proc.wait()


def test_the_image_type_by_the_publisher_or_the_suffix_rule() -> None:
    from app.ros2.sources import image_type

    assert image_type("/cam/image_raw", ["sensor_msgs/msg/CompressedImage"]) == (
        "sensor_msgs/msg/CompressedImage")
    assert image_type("/cam/image_raw/compressed", []) == "sensor_msgs/msg/CompressedImage"
    assert image_type("/cam/image_raw", []) == "sensor_msgs/msg/Image"
    assert image_type("/cam/image_raw", ["sensor_msgs/msg/Imu"]) == "sensor_msgs/msg/Imu"


def test_cameras_from_raw_image_topics_of_another_process() -> None:
    from app.ros2.dds import Node
    from app.ros2.sources import TopicCamera
    from hardware.clock import MonotonicClock

    dom = domain(1)
    proc = sender(dom, "images")
    node = Node(dom, loopback=True)
    cameras = {enc: TopicCamera(enc, topic, node, MonotonicClock(), discover_s=5.0)
               for enc, topic in IMAGE_TOPICS.items()}
    frames = {}
    try:
        for cam in cameras.values():
            cam.open()
        end = time.monotonic() + 15
        while len(frames) < len(cameras) and time.monotonic() < end:
            for enc, cam in cameras.items():
                frame = cam.read(0.05)
                if frame is not None:
                    frames[enc] = frame
    finally:
        for cam in cameras.values():
            cam.close()
        node.close()
        stop(proc)
    assert {c.ros_type for c in cameras.values()} == {"sensor_msgs/msg/Image"}  # announced
    assert set(frames) == set(IMAGE_TOPICS)
    bgr = bgr_image()
    assert np.array_equal(frames["bgr8"].image, bgr)
    assert np.array_equal(frames["rgb8"].image, bgr)
    gray = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    assert np.array_equal(frames["mono8"].image, cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR))
    assert all(f.camera == enc for enc, f in frames.items())


@pytest.mark.parametrize("kind", ["ros-drivers", "newer"])
def test_the_microphone_from_an_audio_topic_of_another_process(kind: str) -> None:
    from app.ros2.dds import Node
    from app.ros2.sources import TopicMicrophone
    from hardware.clock import MonotonicClock

    dom = domain(2 if kind == "newer" else 3)
    proc = sender(dom, kind)
    node = Node(dom, loopback=True)
    clock = MonotonicClock()
    mic = TopicMicrophone(AUDIO_TOPIC, node, clock, 16000)
    blocks = []
    try:
        mic.open()
        end = time.monotonic() + 15
        while len(blocks) < 60 and time.monotonic() < end:
            block = mic.read(0.2)
            if block is not None:
                blocks.append(block)
    finally:
        mic.close()
        node.close()
        stop(proc)
    want = ("audio_common_msgs/msg/AudioDataStamped" if kind == "ros-drivers"
            else "audio_common_msgs/msg/AudioStamped")
    assert mic.ros_type == want
    assert len(blocks) == 60
    assert all(b.samples.shape == (320, 2) and b.samples.dtype == np.float32
               and b.sample_rate_hz == 16000 for b in blocks)
    steps = np.diff([b.stamp_s for b in blocks])
    assert np.all(steps > 0.02 - 1e-4)
    # one run: the publisher's stamps kept (best effort may lose a message as it starts)
    assert np.allclose(steps[5:], 0.02, atol=1e-4)
    # on our clock, recent: the sender stamps its samples as it makes them and catches up
    # without skipping, so on a loaded machine its stamps trail by a second or more (1.29 s
    # seen); another clock's stamps would be off by hours
    assert abs(blocks[-1].stamp_s + 0.02 - clock.now()) < 5.0
    x = np.concatenate([b.samples for b in blocks[5:]])  # past the resampler's start
    n = x.shape[0]
    freqs = np.fft.rfftfreq(n, 1 / 16000)
    for ch, (hz, amp) in enumerate(TONES):
        spectrum = np.abs(np.fft.rfft(x[:, ch] * np.hanning(n)))
        assert abs(freqs[np.argmax(spectrum)] - hz) < 20, ch
        assert np.sqrt(np.mean(x[:, ch] ** 2)) == pytest.approx(amp / np.sqrt(2), rel=0.05)


def test_open_sensors_takes_ros2_devices_and_names_a_silent_audio_topic(monkeypatch) -> None:
    """The silent topic is named after the discovery window: 1 s here, as the camera's (the
    microphone's default 5 s would only be waited out, nobody publishes)."""
    import argparse

    from app.errors import UserError
    from app.ros2 import sources
    from app.ros2.dds import Node
    from app.runtime.live import open_sensors
    from config import load_config
    from hardware.clock import MonotonicClock

    class QuickTopicMicrophone(sources.TopicMicrophone):
        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, discover_s=1.0, **kwargs)

    monkeypatch.setattr(sources, "TopicMicrophone", QuickTopicMicrophone)
    node = Node(domain(4), loopback=True)
    args = argparse.Namespace(wide="ros2:/nobody/image_raw", no_narrow=True, audio_file=None,
                              mic="ros2:/nobody/audio")
    try:
        with pytest.raises(UserError, match="ros2:/nobody/audio: no publisher within 1 s"):
            open_sensors(args, load_config(), MonotonicClock(), node=node)
    finally:
        node.close()
