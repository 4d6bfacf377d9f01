"""The worker processes' side of ``app.runtime.detect_procs``: a camera's detectors and mouth
trackers, or the audio's voice activity and direction, each answering its jobs in order.
Light to import (the workers are spawned): numpy at the top, the rest where it is used."""

from __future__ import annotations

import os
import signal
import traceback
from typing import TYPE_CHECKING, Any

from config.schema import RobotConfig

if TYPE_CHECKING:
    from perception.doa import DoaTracker
    from perception.vad import VoiceActivityDetector


def audio_analysers(cfg: RobotConfig) -> tuple[VoiceActivityDetector, DoaTracker]:
    """The voice activity detector and direction tracker of ``cfg``'s microphones, as the
    pipeline and the audio worker build them: ``vad.step(samples)`` then
    ``doa.step(samples, voiced)``, block after block."""
    from perception.doa import DoaTracker
    from perception.vad import VoiceActivityDetector

    mic = cfg.microphones
    return (VoiceActivityDetector(mic.sample_rate_hz),
            DoaTracker(mic.spacing_m, mic.sample_rate_hz))


def serve(conn: Any, cfg: RobotConfig, cameras: list[str]) -> None:
    """A worker process: detectors and mouth trackers for ``cameras``; answers each frame in
    order with ("ok", dets, scores), ("bad", message) for an image that does not decode, or
    ("error", exception) and stops. Exits at once when told (nothing to flush). Leaves
    Ctrl-C (SIGINT, sent to a terminal's whole process group) to the replay, which ends in
    order and then closes its workers."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        _answer(conn, cfg, cameras)
    finally:
        conn.close()
        os._exit(0)


def _answer(conn: Any, cfg: RobotConfig, cameras: list[str]) -> None:
    """The cameras' worker (no cameras: the audio's): built, then one answer per job."""
    if not cameras:
        return _hear(conn, cfg)
    import cv2

    from perception.faces import make_detector
    from perception.mouth_activity import MouthTracker
    from perception.region_detection import RegionDetector

    cv2.setNumThreads(1)  # reproducible, and the processes share the cores
    try:
        every = cfg.faces.full_frame_every
        detectors = {}
        for name in cameras:
            base = make_detector(cfg.faces, cfg.camera(name))
            detectors[name] = base if every <= 1 else RegionDetector(base, every)
        mouths = {name: MouthTracker() for name in cameras}
        conn.send(("ready", None))
    except BaseException as exc:  # a model that does not load: said at the start
        conn.send(("error", _picklable(exc)))
        return
    while (job := _job(conn)) is not None:
        camera, stamp_s, kind, data, motion = job
        try:
            image = cv2.imdecode(data, cv2.IMREAD_COLOR) if kind == "jpeg" else data
            if image is None:
                conn.send(("bad", "JPEG does not decode"))
                continue
            dets = detectors[camera].detect(image)
            conn.send(("ok", (dets, mouths[camera].update(stamp_s, image, dets, motion))))
        except BaseException as exc:
            conn.send(("error", _picklable(exc)))
            return


def _hear(conn: Any, cfg: RobotConfig) -> None:
    """The audio worker: for each job (a list of blocks) the blocks' (VadResult,
    DoaEstimate), as the pipeline finds them block after block."""
    try:
        vad, doa = audio_analysers(cfg)
    except BaseException as exc:
        conn.send(("error", _picklable(exc)))
        return
    conn.send(("ready", None))
    while (job := _job(conn)) is not None:
        try:
            out = []
            for samples in job:
                result = vad.step(samples)
                out.append((result, doa.step(samples, voiced=result.voiced)))
            conn.send(("ok", out))
        except BaseException as exc:
            conn.send(("error", _picklable(exc)))
            return


def _job(conn: Any) -> Any:
    """The next job, or None when told to stop or the parent is gone."""
    try:
        return conn.recv()
    except EOFError:
        return None


def _picklable(exc: BaseException) -> BaseException:
    import pickle

    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:
        return RuntimeError("".join(traceback.format_exception(exc)).strip())
