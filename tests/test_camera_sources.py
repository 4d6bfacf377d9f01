"""Camera sources: a real VideoCapture thread on a video file, the fake camera, reopening."""

from __future__ import annotations

import argparse
import threading
import time
import wave
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.runtime.live import open_sensors
from config import load_config
from hardware.clock import MonotonicClock, VirtualClock
from perception.camera import CameraError, FakeCamera, VideoCaptureSource, parse_device

pytestmark = pytest.mark.realtime  # wall-clock timing: scripts/test.sh runs these alone


def write_video(path: Path, frames: int = 40, fps: float = 25.0) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (160, 120))
    assert writer.isOpened()
    for i in range(frames):
        img = np.full((120, 160, 3), 0, np.uint8)
        cv2.putText(img, str(i), (40, 80), cv2.FONT_HERSHEY_SIMPLEX, 2, (255, 255, 255), 3)
        writer.write(img)
    writer.release()
    return path


def test_parse_device() -> None:
    assert parse_device("0") == 0 and parse_device(2) == 2
    assert parse_device("rtsp://cam/stream") == "rtsp://cam/stream"


def test_capture_thread_stamps_and_keeps_only_the_newest(tmp_path: Path) -> None:
    # the file plays at its own rate, as a camera delivers: at 100 fps its 60 frames take
    # 0.6 s, not the 2.4 s of 25 fps, and the 0.3 s nap below still spans some 30 of them
    video = write_video(tmp_path / "v.avi", frames=60, fps=100.0)
    src = VideoCaptureSource("wide", str(video), MonotonicClock())
    with src:
        time.sleep(0.3)  # a slow consumer: capture runs on without it
        frames = []
        while (f := src.read(1.0)) is not None:
            frames.append(f)
    assert src.captured == 60
    assert src.dropped > 0 and len(frames) + src.dropped == 60
    stamps = [f.stamp_s for f in frames]
    assert stamps == sorted(stamps)
    assert [f.index for f in frames] == sorted(f.index for f in frames)
    assert frames[-1].index == 59


def test_missing_device_is_named() -> None:
    with pytest.raises(CameraError) as info:
        VideoCaptureSource("narrow", "/nope/cam.avi", MonotonicClock()).open()
    assert "camera narrow" in str(info.value) and "/nope/cam.avi" in str(info.value)


class FlakyCapture:
    """A real capture that stops delivering after ``limit`` frames, as an unplugged device."""

    def __init__(self, path: str, limit: int) -> None:
        self._cap = cv2.VideoCapture(path)
        self._left = limit

    def isOpened(self) -> bool:  # noqa: N802 - the cv2.VideoCapture interface
        return self._cap.isOpened()

    def read(self):
        if self._left <= 0:
            return False, None
        self._left -= 1
        return self._cap.read()

    def release(self) -> None:
        self._cap.release()


def test_vanished_device_is_reopened(tmp_path: Path) -> None:
    video = str(write_video(tmp_path / "v.avi", frames=30))
    opened = []
    messages: list[str] = []
    lock = threading.Lock()

    def opener(device):
        with lock:
            opened.append(device)
            if len(opened) == 2:  # the first reopen attempt finds nothing
                return FlakyCapture("/nope.avi", 0)
            return FlakyCapture(video, 10)

    src = VideoCaptureSource("wide", 0, MonotonicClock(), reopen_min_s=0.01,
                             opener=opener, on_message=messages.append)
    with src:
        got = 0
        end = time.monotonic() + 5.0
        while src.reopens < 1 and time.monotonic() < end:
            got += src.read(0.05) is not None
        while got < 12 and time.monotonic() < end:
            got += src.read(0.05) is not None
    assert src.reopens >= 1 and got >= 12
    assert any("vanished" in m for m in messages) and any("reopened" in m for m in messages)


def test_fake_camera_from_video_images_and_render(tmp_path: Path) -> None:
    clock = VirtualClock()
    video = write_video(tmp_path / "v.avi", frames=10, fps=20.0)
    with FakeCamera.from_video("wide", video, clock) as cam:
        frames = [f for f in iter(cam.read, None)]
    assert len(frames) == 10
    assert [f.stamp_s for f in frames] == pytest.approx([i / 20.0 for i in range(10)])
    assert clock.now() == pytest.approx(9 / 20.0)
    imgs = [np.full((4, 4, 3), i, np.uint8) for i in range(3)]
    with FakeCamera("narrow", imgs, VirtualClock(), fps=10.0) as cam:
        assert [int(f.image[0, 0, 0]) for f in iter(cam.read, None)] == [0, 1, 2]
    with FakeCamera("wide", lambda t: np.full((2, 2, 3), int(t * 10), np.uint8), VirtualClock(),
                    fps=10.0, count=4) as cam:
        assert [int(f.image[0, 0, 0]) for f in iter(cam.read, None)] == [0, 1, 2, 3]


class StillCapture:
    """A device that delivers ``n`` frames at once, then nothing."""

    def __init__(self, n: int) -> None:
        self._left = n

    def isOpened(self) -> bool:  # noqa: N802 - the cv2.VideoCapture interface
        return True

    def read(self):
        if self._left <= 0:
            return False, None
        self._left -= 1
        return True, np.zeros((4, 4, 3), np.uint8)

    def release(self) -> None:
        pass


def test_a_camera_latency_is_taken_off_the_grab_stamp(tmp_path: Path) -> None:
    """A frame grabbed at 10 s from a camera 40 ms late was taken at 9.96 s; a camera's
    ``latency_s`` in the config reaches the live source (none by default)."""
    src = VideoCaptureSource("wide", 0, VirtualClock(10.0), opener=lambda _d: StillCapture(1),
                             latency_s=0.04)
    with src:
        frame = src.read(5.0)
    assert frame is not None and frame.stamp_s == pytest.approx(9.96)

    cfg = load_config()
    assert all(c.latency_s == 0.0 for c in cfg.cameras)
    cfg = replace(cfg, cameras=tuple(replace(c, latency_s=0.05) for c in cfg.cameras))
    wav = tmp_path / "a.wav"
    with wave.open(str(wav), "wb") as w:
        w.setnchannels(2)
        w.setsampwidth(2)
        w.setframerate(cfg.microphones.sample_rate_hz)
        w.writeframes(bytes(4 * 320))
    args = argparse.Namespace(wide="0", narrow="1", mic=None, audio_file=str(wav),
                              no_narrow=False)
    cameras, mic = open_sensors(args, cfg, VirtualClock(1.0), opener=lambda _d: StillCapture(1))
    try:
        frame = cameras["wide"].read(5.0)
        assert frame is not None and frame.stamp_s == pytest.approx(0.95)
    finally:
        for dev in (*cameras.values(), mic):
            dev.close()
