"""Face detection and mouth activity of a replay on worker processes, one per camera.

Why processes: on threads the detector's Python and numpy work and the belief's contend for
one GIL, which bounded replay to one core. Each process takes a camera's JPEGs (small to
send), decodes them, detects (``perception.region_detection`` as the pool does) and follows
the mouths (``perception.mouth_activity``), in the camera's frame order; only boxes and scores
come back, so the outcome is the same as on the main thread's, on any number of processes.
The camera's own rotation between frames, which the mouth tracker needs, comes with each
frame from the log's joints (``Motion``).
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import threading
from collections import deque
from concurrent.futures import Future
from typing import Any

import numpy as np

from app.runtime.proc_worker import serve
from config.schema import RobotConfig
from gaze.kinematics import GazeAngles, camera_pose
from perception.camera_model import CameraModel
from perception.face_measurement import CameraTurn
from perception.faces import Detection
from perception.joint_history import JointHistory

Result = tuple[list[Detection], list[float | None]]  # a frame's faces and their mouth scores
# audio blocks sent to the audio worker in one message: a 20 ms block's own sending and waking
# cost about as much as its analysis, and 8 blocks (0.16 s of log) are well within lookahead
AUDIO_BATCH = 8


class _Batched(Future):
    """The result of one audio block of a batch; asking for it sends the batch if it has not
    gone yet (the log ends, or the caller waits on it), so that no result waits forever."""

    def __init__(self, flush: Any) -> None:
        super().__init__()
        self._flush = flush

    def result(self, timeout: float | None = None) -> Any:
        if not self.done():
            self._flush()
        return super().result(timeout)


class Motion:
    """The camera rotations of a log's frames from a copy of the joint history the pipeline
    keeps (the same readings in the same order), read ahead of the pipeline."""

    def __init__(self, cfg: RobotConfig, span_s: float = 5.0) -> None:
        from gaze.gaze_controller import GazeController

        self.cfg = cfg
        self._gaze = GazeController(cfg)
        self.history = JointHistory(span_s=span_s)
        self._turns = {c.name: CameraTurn(CameraModel.from_config(c)) for c in cfg.cameras}

    def joints(self, stamp_s: float, readings: dict[str, float]) -> None:
        """A joint reading, as ``Agent.joints`` gives it to the pipeline."""
        if all(a in readings for a in self._gaze.actuators):
            self.history.add(stamp_s, self._gaze.angles_of(readings))

    def homography(self, camera: str, stamp_s: float) -> np.ndarray | None:
        """The homography of ``camera``'s rotation since its last frame (None at its first),
        as ``FacePerception.measurements`` finds it."""
        angles: GazeAngles = self.history.at(stamp_s)
        rotation = camera_pose(self.cfg.kinematics, self.cfg.camera(camera), angles).rotation
        return self._turns[camera].step(rotation)


class _Worker:
    """One process and the thread that hands its answers to the futures, in order."""

    def __init__(self, ctx: Any, cfg: RobotConfig, cameras: list[str]) -> None:
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=serve, args=(child, cfg, cameras), daemon=True,
                                   name="detect-" + "-".join(cameras))
        self.process.start()
        child.close()
        self.pending: deque[Future] = deque()
        self.lock = threading.Lock()
        self.ready: Future = Future()
        self.thread = threading.Thread(target=self._receive, daemon=True,
                                       name=self.process.name)
        self.thread.start()

    def _receive(self) -> None:
        try:
            status, value = self.conn.recv()
            if status != "ready":
                self.ready.set_exception(value)
                return
            self.ready.set_result(None)
            while True:
                status, value = self.conn.recv()
                with self.lock:
                    fut = self.pending.popleft()
                if status == "ok":
                    fut.set_result(value)
                elif status == "bad":
                    fut.set_exception(ValueError(value))
                else:
                    fut.set_exception(value)
                    break
        except (EOFError, OSError):
            pass
        exc = RuntimeError(f"detector process {self.process.name} ended "
                           f"(exit code {self.process.exitcode})")
        if not self.ready.done():
            self.ready.set_exception(exc)
        with self.lock:
            while self.pending:
                fut = self.pending.popleft()
                if not fut.done():
                    fut.set_exception(exc)

    def submit(self, job: tuple) -> Future:
        fut: Future = Future()
        with self.lock:
            self.pending.append(fut)
        try:
            self.conn.send(job)
        except (OSError, ValueError) as exc:
            fut.set_exception(RuntimeError(f"detector process {self.process.name}: {exc}"))
        return fut

    def close(self) -> None:
        with contextlib.suppress(OSError, ValueError):
            self.conn.send(None)
        self.process.join(timeout=10.0)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(timeout=5.0)
        self.thread.join(timeout=5.0)
        self.conn.close()


class DetectorProcesses:
    """``workers`` processes (at most one per camera; cameras share round robin when fewer),
    each detecting and following the mouths of its cameras' frames in order, and with
    ``audio`` one more for the voice activity and direction of the audio blocks."""

    def __init__(self, cfg: RobotConfig, workers: int = 2, audio: bool = True) -> None:
        names = [c.name for c in cfg.cameras]
        n = max(1, min(workers, len(names)))
        groups = [names[i::n] for i in range(n)] + ([[]] if audio else [])
        ctx = mp.get_context("spawn")  # no fork of a process with threads running
        self._workers: list[_Worker] = []
        self._by_camera: dict[str, _Worker] = {}
        self._blocks: list[tuple[np.ndarray, _Batched]] = []  # audio not sent yet
        self._blocks_lock = threading.Lock()
        try:
            for group in groups:
                worker = _Worker(ctx, cfg, group)
                self._workers.append(worker)
                self._by_camera.update({name: worker for name in group})
            for worker in self._workers:  # a model that does not load fails here
                worker.ready.result()
        except BaseException:
            self.close()
            raise

    def submit(self, camera: str, stamp_s: float, image: Any,
               motion: np.ndarray | None) -> Future[Result]:
        """Detect and score the faces of ``camera``'s next frame: ``image`` an
        ``EncodedImage`` (its JPEG goes) or a BGR array."""
        jpeg = getattr(image, "jpeg", None)
        if jpeg is not None:
            return self._by_camera[camera].submit((camera, stamp_s, "jpeg", jpeg, motion))
        if not isinstance(image, np.ndarray):  # a bag's raw image: decoded here
            try:
                image = image.decode()
            except ValueError as exc:
                fut: Future[Result] = Future()
                fut.set_exception(exc)
                return fut
        return self._by_camera[camera].submit((camera, stamp_s, "image", image, motion))

    def audio(self, samples: np.ndarray) -> Future[tuple[Any, Any]]:
        """The next audio block's voice activity and direction (``Pipeline.audio``), sent
        with the next blocks, AUDIO_BATCH at a time."""
        fut = _Batched(self._send_blocks)
        with self._blocks_lock:
            self._blocks.append((samples, fut))
            full = len(self._blocks) >= AUDIO_BATCH
        if full:
            self._send_blocks()
        return fut

    def _send_blocks(self) -> None:
        """The audio blocks held so far to the audio worker, as one job (a list); its answer
        (a list, one per block) is handed to their futures."""
        with self._blocks_lock:
            blocks, self._blocks = self._blocks, []
            if not blocks:
                return
            whole = self._workers[-1].submit([samples for samples, _ in blocks])
        futures = [fut for _, fut in blocks]

        def hand_out(done: Future) -> None:
            exc = done.exception()
            for k, fut in enumerate(futures):
                if fut.set_running_or_notify_cancel():
                    if exc is None:
                        fut.set_result(done.result()[k])
                    else:
                        fut.set_exception(exc)

        whole.add_done_callback(hand_out)

    def close(self) -> None:
        for worker in self._workers:
            worker.close()

    def __enter__(self) -> DetectorProcesses:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
