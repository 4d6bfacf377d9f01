"""Camera sources: ``cv2.VideoCapture`` in a capture thread, and a fake with the same interface.

The capture thread stamps each frame when it is grabbed, with the injected clock, less the
camera's configured latency (the picture was taken that long before), keeps only
the newest one (a slow consumer never stalls capture; frames it never took are counted as
dropped), and reopens a device that vanished, with backoff and a message naming it.
"""

from __future__ import annotations

import threading
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from hardware.clock import Clock


@dataclass(frozen=True)
class Frame:
    """One image (BGR, uint8) with its capture stamp; ``index`` counts frames of its source."""

    camera: str
    stamp_s: float
    index: int
    image: np.ndarray


class CameraError(Exception):
    """A camera the user named cannot be opened; the message names it."""


class FrameSource(ABC):
    """A camera: open, take the newest frame, close."""

    name: str = "camera"
    dropped: int = 0

    @abstractmethod
    def open(self) -> None: ...

    @abstractmethod
    def read(self, timeout_s: float = 1.0) -> Frame | None:
        """The newest frame not yet taken, waiting up to ``timeout_s``; None at the end."""

    @abstractmethod
    def close(self) -> None: ...

    def __enter__(self) -> FrameSource:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class FrameSlot:
    """The newest frame from a capture thread to the reader: a frame not taken before the
    next one arrives is dropped (counted in ``dropped``); ``end()`` says no more will come."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._latest: Frame | None = None
        self._ended = False
        self.dropped = 0
        self.captured = 0

    def put(self, frame: Frame) -> None:
        with self._cond:
            if self._latest is not None:
                self.dropped += 1  # the consumer never took the previous one
            self._latest = frame
            self.captured += 1
            self._cond.notify_all()

    def end(self) -> None:
        with self._cond:
            self._ended = True
            self._cond.notify_all()

    def take(self, timeout_s: float) -> Frame | None:
        """The newest frame not yet taken, waiting up to ``timeout_s`` unless ended."""
        with self._cond:
            if self._latest is None and not self._ended and timeout_s > 0:
                self._cond.wait(timeout_s)
            frame, self._latest = self._latest, None
            return frame


def parse_device(device: str | int) -> str | int:
    """A device index ("0") as int, anything else (a path, a URL) as it is."""
    if isinstance(device, int):
        return device
    return int(device) if device.strip().isdigit() else device


class VideoCaptureSource(FrameSource):
    """A live camera (index, path or URL) read by a thread of its own; each frame stamped
    when grabbed less ``latency_s`` (the camera's own delay before the grab)."""

    def __init__(self, name: str, device: str | int, clock: Clock,
                 reopen_min_s: float = 0.2, reopen_max_s: float = 5.0,
                 on_message: Callable[[str], None] | None = None,
                 opener: Callable[[str | int], cv2.VideoCapture] = cv2.VideoCapture,
                 latency_s: float = 0.0) -> None:
        self.name = name
        self.latency_s = latency_s
        self.opener = opener
        self.device = parse_device(device)
        self.clock = clock
        self.reopen_min_s = reopen_min_s
        self.reopen_max_s = reopen_max_s
        self.on_message = on_message or (lambda msg: None)
        self.reopens = 0
        self._cap: cv2.VideoCapture | None = None
        self._slot = FrameSlot()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def dropped(self) -> int:  # type: ignore[override]
        return self._slot.dropped

    @property
    def captured(self) -> int:
        return self._slot.captured

    def _open_capture(self) -> cv2.VideoCapture | None:
        try:
            cap = self.opener(self.device)
        except Exception:  # a backend may raise (cv2.error) instead of returning a closed one
            return None
        if not cap.isOpened():
            cap.release()
            return None
        return cap

    def open(self) -> None:
        cap = self._open_capture()
        if cap is None:
            raise CameraError(f"camera {self.name}: cannot open {self.device!r}")
        self._cap = cap
        self._thread = threading.Thread(target=self._run, name=f"camera-{self.name}",
                                        daemon=True)
        self._thread.start()

    def _is_file(self) -> bool:
        return isinstance(self.device, str) and Path(self.device).is_file()

    def _run(self) -> None:
        backoff = self.reopen_min_s
        index = 0
        # a video file plays at its own frame rate, as a camera would deliver it
        fps = self._cap.get(cv2.CAP_PROP_FPS) if self._cap is not None and self._is_file() else 0
        start = self.clock.now()
        while not self._stop.is_set():
            cap = self._cap
            if fps and fps > 0:
                self.clock.sleep_until(start + index / fps)
            try:
                ok, image = (False, None) if cap is None else cap.read()
            except Exception:  # a device erroring out is a device gone: reopen it, not die
                ok, image = False, None
            stamp = self.clock.now() - self.latency_s
            if ok:
                backoff = self.reopen_min_s
                self._slot.put(Frame(self.name, stamp, index, image))
                index += 1
                continue
            if self._is_file() and cap is not None:
                self._slot.end()  # a video file has ended
                return
            if cap is not None:
                cap.release()
                self._cap = None
                self.on_message(f"camera {self.name}: {self.device!r} vanished; reopening")
            if self._stop.wait(backoff):
                return
            backoff = min(backoff * 2.0, self.reopen_max_s)
            self._cap = self._open_capture()
            if self._cap is not None:
                self.reopens += 1
                self.on_message(f"camera {self.name}: {self.device!r} reopened")

    def read(self, timeout_s: float = 1.0) -> Frame | None:
        return self._slot.take(timeout_s)

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._cap is not None:
            self._cap.release()
            self._cap = None


class FakeCamera(FrameSource):
    """Frames from a video file, a list of images or a render function, stamped at the
    source's frame rate on the injected clock (a virtual clock: as fast as they are read)."""

    def __init__(self, name: str, frames: Iterable[np.ndarray] | Callable[[float], np.ndarray],
                 clock: Clock, fps: float = 25.0, count: int | None = None) -> None:
        self.name = name
        self.clock = clock
        self.fps = fps
        self.count = count
        self.dropped = 0
        self._frames = frames
        self._it: Iterator[np.ndarray] | None = None
        self._index = 0
        self._t0 = 0.0

    @classmethod
    def from_video(cls, name: str, path: str | Path, clock: Clock) -> FakeCamera:
        cap = cv2.VideoCapture(str(path))
        if not cap.isOpened():
            raise CameraError(f"camera {name}: cannot read video {path}")
        fps = cap.get(cv2.CAP_PROP_FPS) or 25.0

        def frames() -> Iterator[np.ndarray]:
            try:
                while True:
                    ok, image = cap.read()
                    if not ok:
                        return
                    yield image
            finally:
                cap.release()

        return cls(name, frames(), clock, fps)

    def open(self) -> None:
        self._t0 = self.clock.now()
        self._index = 0
        if not callable(self._frames):
            self._it = iter(self._frames)

    def read(self, timeout_s: float = 1.0) -> Frame | None:
        if self.count is not None and self._index >= self.count:
            return None
        stamp = self._t0 + self._index / self.fps
        if callable(self._frames):
            image = self._frames(stamp)
        else:
            assert self._it is not None, "open() the camera first"
            image = next(self._it, None)
            if image is None:
                return None
        self.clock.sleep_until(stamp)  # the frame is there when its time has come
        frame = Frame(self.name, stamp, self._index, image)
        self._index += 1
        return frame

    def close(self) -> None:
        self._it = None
