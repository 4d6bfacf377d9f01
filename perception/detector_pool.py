"""Face detection on worker threads, for replay and simulation to use both cores.

Detection is a pure function of the image, so frames can be detected ahead of, or beside,
the sequential belief. OpenCV's DNN releases the GIL while it runs; each worker keeps its own
detector per camera (a ``cv2.FaceDetectorYN`` is not safe to share between threads), and
results come back in submission order, so the outcome does not depend on the scheduling.
With OpenCV held to one thread per call the detections are bit-reproducible.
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

ImageSource = np.ndarray | Callable[[], np.ndarray]  # an image, or a function that makes one
Item = TypeVar("Item")


class DetectorPool:
    """A few worker threads, each with a detector for every camera of ``cfg``."""

    def __init__(self, cfg: RobotConfig, workers: int = 2) -> None:
        self.cfg = cfg
        self._local = threading.local()
        self._pool = ThreadPoolExecutor(max_workers=max(1, workers),
                                        thread_name_prefix="detect")
        try:  # a model that does not load fails here, not mid-run
            for cam in cfg.cameras:
                self._pool.submit(self._detector, cam.name).result()
        except BaseException:
            self._pool.shutdown(wait=True)
            raise

    def _detector(self, camera: str) -> FaceDetector:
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
        return self._pool.submit(self._run, camera, image)

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)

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
