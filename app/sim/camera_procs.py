"""The simulated cameras on processes, one per camera: each draws its camera's frames
(``render``, with the random draws the loop took for them), finds the faces (around the last
ones and where the belief expects faces) and follows their mouths, in frame order.

Why processes: on threads the drawing, the detector's Python and numpy work and the loop's own
(hearing, the belief) contend for one GIL, so a simulation used about one core. The loop takes
each frame's draws from its one random generator in the order the threads did, so the frames,
faces and mouth scores are the same as on threads. A frame comes back only if a sink wants it,
through a file mapped by both processes (1.3 MB a frame; nothing to pickle); boxes and scores
come through the pipe.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import tempfile
from collections.abc import Sequence
from concurrent.futures import Future
from typing import Any

import numpy as np

from app.runtime.detect_procs import Result, Worker
from app.runtime.proc_worker import ignore_interrupts, next_job, picklable
from config.schema import RobotConfig


def _peak_kib(pid: int | None) -> int | None:
    """A running process's peak resident set (VmHWM, KiB), or None where /proc has none."""
    try:
        with open(f"/proc/{pid}/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1])
    except (OSError, ValueError):
        pass
    return None


def cores_to_spare() -> bool:
    """Whether this process may run on more than one core: camera processes then pay."""
    return len(os.sched_getaffinity(0)) > 1


def _frame_shape(cfg: RobotConfig, camera: str) -> tuple[int, int, int]:
    """The shape of ``camera``'s BGR frames."""
    from perception.camera_model import CameraModel

    model = CameraModel.from_config(cfg.camera(camera))
    return model.height_px, model.width_px, 3


def _frame_file(height_px: int, width_px: int, channels: int) -> str:
    """A new file the size of one frame, in memory where the system has /dev/shm."""
    folder = "/dev/shm" if os.path.isdir("/dev/shm") else None
    fd, path = tempfile.mkstemp(prefix="robotinho-frame-", dir=folder)
    with os.fdopen(fd, "wb") as f:
        f.truncate(height_px * width_px * channels)
    return path


class CameraProcesses:
    """One process per camera of ``cfg``: ``submit`` a frame's pose, people, draws, hints and
    rotation, get its faces and mouth scores; ``image`` then gives the frame itself (with
    ``images``). ``every``: each camera's whole-frame cadence (``RegionDetector``). The
    processes start at once; ``wait_ready`` before the first frame."""

    def __init__(self, cfg: RobotConfig, every: dict[str, int], images: bool) -> None:
        ctx = mp.get_context("spawn")  # no fork of a process with threads running
        self._workers: dict[str, Worker] = {}
        self._frames: dict[str, np.ndarray] = {}
        self._pending: dict[str, Future] = {}
        self._paths: list[str] = []
        self.peaks_kib: dict[str, int] = {}  # each camera process's peak RSS, read at close
        paths = self._paths
        try:
            for cam in cfg.cameras:
                path = None
                if images:
                    shape = _frame_shape(cfg, cam.name)
                    path = _frame_file(*shape)
                    paths.append(path)
                    self._frames[cam.name] = np.memmap(path, np.uint8, "r+", shape=shape)
                self._workers[cam.name] = Worker(ctx, f"camera-{cam.name}", serve_camera,
                                                 (cfg, cam.name, every[cam.name], path))
        except BaseException:
            self.close()
            raise

    def wait_ready(self) -> None:
        """Wait until every process has started (they start while the caller goes on);
        raises what stopped one, e.g. a model that does not load."""
        try:
            for worker in self._workers.values():
                worker.ready.result()
        finally:
            for path in self._paths:  # both sides have it mapped: nothing is left behind
                os.unlink(path)
            self._paths = []

    def submit(self, camera: str, stamp_s: float, pose: Any, people: Sequence[Any],
               draws: Any, hints: list, motion: np.ndarray | None) -> Future[Result]:
        """Draw, detect and score ``camera``'s next frame; its result before the next."""
        if camera in self._pending and not self._pending[camera].done():
            raise RuntimeError(f"camera {camera}: a frame submitted before the last's result")
        fut = self._workers[camera].submit((stamp_s, pose, tuple(people), draws, hints,
                                            motion))
        self._pending[camera] = fut
        return fut

    def image(self, camera: str) -> np.ndarray:
        """A copy of ``camera``'s last frame (after its result has come)."""
        return np.array(self._frames[camera])

    def close(self) -> None:
        """Stop the processes (each told, then joined), their peak memory read first."""
        for name, worker in self._workers.items():
            peak = _peak_kib(worker.process.pid)
            if peak is not None:
                self.peaks_kib[name] = peak
            worker.close()
        for path in self._paths:
            os.unlink(path)
        self._workers, self._frames, self._paths = {}, {}, []


def serve_camera(conn: Any, cfg: RobotConfig, camera: str, every: int,
                 frame_path: str | None) -> None:
    """A camera's process: answers each job (stamp, pose, people, draws, hints, rotation)
    with ("ok", (faces, mouth scores)), the frame written to ``frame_path`` if given, or
    ("error", exception) and stops."""
    ignore_interrupts()
    try:
        _serve(conn, cfg, camera, every, frame_path)
    finally:
        conn.close()
        os._exit(0)


def _serve(conn: Any, cfg: RobotConfig, camera: str, every: int,
           frame_path: str | None) -> None:
    import cv2

    from app.sim.render import render
    from perception.camera_model import CameraModel
    from perception.faces import make_detector
    from perception.mouth_activity import MouthTracker
    from perception.region_detection import RegionDetector

    cv2.setNumThreads(1)  # reproducible, and the processes share the cores
    try:
        cam = cfg.camera(camera)
        model = CameraModel.from_config(cam)
        detector = RegionDetector(make_detector(cfg.faces, cam), every)
        mouths = MouthTracker()
        out = None if frame_path is None else np.memmap(
            frame_path, np.uint8, "r+", shape=_frame_shape(cfg, camera))
        conn.send(("ready", None))
    except BaseException as exc:  # a model that does not load: said at the start
        conn.send(("error", picklable(exc)))
        return
    while (job := next_job(conn)) is not None:
        stamp_s, pose, people, draws, hints, motion = job
        try:
            image = render(model, pose, people, draws)
            dets = detector.detect(image, hints)
            scores = mouths.update(stamp_s, image, dets, motion)
            if out is not None:
                out[:] = image
            conn.send(("ok", (dets, scores)))
        except BaseException as exc:
            conn.send(("error", picklable(exc)))
            return
