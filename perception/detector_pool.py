"""Face detection on worker threads, for replay and simulation to use both cores.

Detection is a pure function of the image, so frames can be detected ahead of, or beside,
the sequential belief. OpenCV's DNN releases the GIL while it runs; each worker keeps its own
detector per camera (a ``cv2.FaceDetectorYN`` is not safe to share between threads), and
results come back in submission order, so the outcome does not depend on the scheduling.
With OpenCV held to one thread per call the detections are bit-reproducible.

With ``full_frame_every`` over 1 each camera detects by tracking (``perception.
region_detection``): a frame's regions follow from the frame before, so each camera's frames
run on one worker of their own, in order (the cameras side by side), and the result again does
not depend on the number of workers.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from typing import TypeVar

import cv2
import numpy as np

from config.schema import RobotConfig
from perception.faces import Detection, FaceDetector, make_detector
from perception.region_detection import RegionDetector

ImageSource = np.ndarray | Callable[[], np.ndarray]  # an image, or a function that makes one
Item = TypeVar("Item")


class DetectorPool:
    """A few worker threads, each with a detector for every camera of ``cfg``; with
    ``full_frame_every`` over 1, one tracking detector per camera on a worker of its own
    (cameras share workers round robin when there are fewer)."""

    def __init__(self, cfg: RobotConfig, workers: int = 2, full_frame_every: int = 1) -> None:
        self.cfg = cfg
        self.full_frame_every = full_frame_every
        self._local = threading.local()
        self._tracking: dict[str, RegionDetector] = {}
        names = [c.name for c in cfg.cameras]
        workers = max(1, workers)
        if full_frame_every > 1:  # each camera's frames in order, on one thread
            executors = [ThreadPoolExecutor(max_workers=1, thread_name_prefix="detect")
                         for _ in range(min(workers, max(1, len(names))))]
            self._executors = executors
            self._by_camera = {n: executors[i % len(executors)] for i, n in enumerate(names)}
        else:
            self._executors = [ThreadPoolExecutor(max_workers=workers,
                                                  thread_name_prefix="detect")]
            self._by_camera = {n: self._executors[0] for n in names}
        try:  # a model that does not load fails here, not mid-run
            for name in names:
                self._by_camera[name].submit(self._detector, name).result()
        except BaseException:
            self.close()
            raise

    def _detector(self, camera: str) -> FaceDetector:
        if self.full_frame_every > 1:
            if camera not in self._tracking:
                base = make_detector(self.cfg.faces, self.cfg.camera(camera))
                self._tracking[camera] = RegionDetector(base, self.full_frame_every)
            return self._tracking[camera]
        detectors = getattr(self._local, "detectors", None)
        if detectors is None:
            detectors = self._local.detectors = {}
        if camera not in detectors:
            detectors[camera] = make_detector(self.cfg.faces, self.cfg.camera(camera))
        return detectors[camera]

    def _run(self, camera: str, image: ImageSource) -> tuple[np.ndarray, list[Detection]]:
        img = image() if callable(image) else image
        return img, self._detector(camera).detect(img)

    def submit(self, camera: str, image: ImageSource
               ) -> Future[tuple[np.ndarray, list[Detection]]]:
        """Detect faces in ``image`` (or in what the callable returns, e.g. a JPEG decode) on a
        worker; the future gives the image and its detections."""
        return self._by_camera[camera].submit(self._run, camera, image)

    def close(self) -> None:
        for executor in self._executors:
            executor.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> DetectorPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@contextmanager
def single_threaded_opencv() -> Iterator[None]:
    """OpenCV on one thread per call while inside: its threaded DNN sums in varying order, so
    only single-threaded calls give reproducible detections."""
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        yield
    finally:
        cv2.setNumThreads(threads)


def ahead(items: Iterable[Item], submit: Callable[[Item], Future | None], lookahead: int
          ) -> Iterator[tuple[Item, Future | None]]:
    """``items`` in their order, each with the future ``submit`` started for it (None for an
    item with no work), up to ``lookahead`` items submitted ahead of the one handed out, so
    the workers run while the caller handles earlier items. Work not yet handed out is
    cancelled when the caller stops early."""
    pending: deque[tuple[Item, Future | None]] = deque()
    try:
        for item in items:
            pending.append((item, submit(item)))
            while pending and (pending[0][1] is None or pending[0][1].done()
                               or len(pending) > lookahead):
                yield pending.popleft()
        while pending:
            yield pending.popleft()
    finally:
        for _, fut in pending:
            if fut is not None:
                fut.cancel()
