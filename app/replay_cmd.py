"""``robotinho replay``: the whole pipeline over recorded media, as fast as it goes.

Plain media files from other tools: ``--wide VIDEO``, ``--narrow VIDEO`` and ``--audio WAV``
(stereo, channel 0 left), with the head taken at its neutral posture. Each source keeps its own
time from its start (frames by their rate, audio by its samples); everything is processed in
stamp order. Outputs as ``simulate`` without the truth: the annotated video and
``summary.json`` (frames, detections, voiced blocks, tracks, attention per track).
"""

from __future__ import annotations

import argparse
import heapq
import json
import sys
from collections.abc import Iterator
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from app.errors import UserError
from app.outputs import out_dir, write_json
from app.pipeline import Pipeline
from attention.metrics import attention_share
from config import RobotConfig
from gaze.kinematics import GazeAngles
from hardware.clock import VirtualClock
from perception.camera import CameraError, FakeCamera
from perception.microphone import FakeMicrophone, MicrophoneError


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("replay", help="run the pipeline over a recorded log or media files")
    p.add_argument("log", nargs="?", metavar="LOG.mcap", help="a log of record or simulate")
    p.add_argument("--wide", metavar="VIDEO", help="video of the wide camera")
    p.add_argument("--narrow", metavar="VIDEO", help="video of the narrow camera")
    p.add_argument("--audio", metavar="WAV", help="stereo WAV of the microphones (0 = left)")
    p.add_argument("--out", metavar="DIR", default="results", help="output folder (results)")
    p.add_argument("--no-video", action="store_true", help="skip the annotated video")
    p.add_argument("--json", action="store_true", help="print summary.json on stdout")
    p.set_defaults(run=run)
    return p


def _resampled(mic: FakeMicrophone, rate_hz: int) -> FakeMicrophone:
    if mic.sample_rate_hz == rate_hz:
        return mic
    from scipy.signal import resample_poly

    ratio = Fraction(rate_hz, mic.sample_rate_hz).limit_denominator(1000)
    data = resample_poly(mic.samples, ratio.numerator, ratio.denominator, axis=0)
    return FakeMicrophone(data.astype(np.float32), rate_hz, mic.block_frames / mic.sample_rate_hz,
                          mic.clock, name=mic.name)


def run(args: argparse.Namespace, cfg: RobotConfig) -> int:
    if args.log is not None:
        return _run_log(args, cfg)
    videos = {name: path for name, path in (("wide", args.wide), ("narrow", args.narrow))
              if path is not None}
    if not videos and args.audio is None:
        raise UserError("replay needs a LOG.mcap, or --wide, --narrow and/or --audio files")
    for path in [*videos.values(), *([args.audio] if args.audio else [])]:
        if not Path(path).is_file():
            raise UserError(f"{path}: no such file")
    names = {c.name for c in cfg.cameras}
    cameras = {}
    for name, path in videos.items():
        if name not in names:
            raise UserError(f"--{name}: the config has no camera {name!r}")
        try:
            cameras[name] = FakeCamera.from_video(name, path, VirtualClock())
        except CameraError:
            raise UserError(f"{path}: not a video OpenCV can read") from None
    mic = None
    if args.audio is not None:
        try:
            mic = FakeMicrophone.from_wav(args.audio, 0.02, VirtualClock())
        except MicrophoneError as exc:
            raise UserError(str(exc)) from None
        mic = _resampled(mic, cfg.microphones.sample_rate_hz)
    out = out_dir(args.out)
    result = replay(cfg, cameras, mic, out, video=not args.no_video)
    files = [write_json(out / "summary.json", result)]
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        shares = ", ".join(f"{k} {v:.2f}" for k, v in result["attention_share"].items())
        print(f"replayed {result['duration_s']:.1f} s: {result['frames']} frames, "
              f"{result['detections']} detections, {result['voiced_blocks']} voiced blocks, "
              f"{result['tracks']} people tracked; attention: {shares}")
        print(f"wrote to {out}/: " + ", ".join(f.name for f in files)
              + ("" if args.no_video or not cameras else ", cameras.mp4"))
    return 0


def merged(cameras: dict[str, FakeCamera], mic: FakeMicrophone | None
           ) -> Iterator[tuple[str, Any]]:
    """Frames of every camera and the microphone's blocks, in stamp order (ties in the order
    they were read): (source name, Frame or AudioBlock)."""
    queue: list[tuple[float, int, str, object]] = []
    order = 0
    for cam in cameras.values():
        cam.open()
    if mic is not None:
        mic.open()

    def pull(name: str) -> None:
        nonlocal order
        item = mic.read() if name == "audio" else cameras[name].read()  # type: ignore[union-attr]
        if item is not None:
            order += 1
            heapq.heappush(queue, (item.stamp_s, order, name, item))

    for name in cameras:
        pull(name)
    if mic is not None:
        pull("audio")
    while queue:
        _, _, name, item = heapq.heappop(queue)
        yield name, item
        pull(name)


def replay(cfg: RobotConfig, cameras: dict[str, FakeCamera], mic: FakeMicrophone | None,
           out: Path, video: bool = True, workers: int = 2) -> dict:
    """Feed the sources to a pipeline in stamp order, faces found on ``workers`` threads
    ahead of the belief (the same result as one); returns the summary."""
    from app.sim_outputs import VideoOut
    from perception.detector_pool import DetectorPool, ahead, single_threaded_opencv

    pipe = Pipeline(cfg)
    pipe.joints(0.0, GazeAngles())  # the head at neutral throughout
    writer = None
    period = cfg.attention.arbiter.period_s
    t_decide = 0.0
    end = 0.0
    pending: dict[str, tuple[object, list]] = {}
    with single_threaded_opencv(), DetectorPool(cfg, workers) as pool:
        def submit(source: tuple[str, Any]):
            name, item = source
            return None if name == "audio" else pool.submit(name, item.image)

        for (name, item), fut in ahead(merged(cameras, mic), submit, 40):
            stamp = item.stamp_s
            while t_decide <= stamp:
                pipe.decide(t_decide)
                t_decide += period
            if fut is None:
                pipe.audio(item)
                end = max(end, stamp + item.samples.shape[0] / item.sample_rate_hz)
                continue
            pending[name] = (item, fut.result()[1])
            if len(pending) == len(cameras):  # a frame from every camera: one batch
                frames = [f for f, _ in pending.values()]
                results = pipe.frames(stamp, frames, [d for _, d in pending.values()])
                if pipe.urgent(stamp):
                    pipe.decide(stamp)
                pending.clear()
                if video:
                    if writer is None:
                        h, w = frames[0].image.shape[:2]  # type: ignore[attr-defined]
                        writer = VideoOut(out / "cameras.mp4", w, h, 25.0, panels=len(frames))
                    tracks = {p.track_id: p.position_m for p in pipe.persons(stamp)}
                    writer.add(stamp, results, pipe.decision, tracks)
            end = max(end, stamp)
    if writer is not None:
        writer.close()
    return replay_summary(pipe, end, t_decide)


def replay_summary(pipe: Pipeline, end_s: float, decided_s: float,
                   start_s: float = 0.0) -> dict:
    """What a replay from ``start_s`` to ``end_s`` found: counts, the people tracked, and
    attention per track."""
    log = pipe.arbiter.focus_log
    shares = attention_share(log, end_s=max(end_s, decided_s)) if log else {}
    counts = pipe.counts
    return {
        "duration_s": round(end_s - start_s, 4),
        "frames": counts.frames,
        "detections": counts.detections,
        "audio_blocks": counts.audio_blocks,
        "voiced_blocks": counts.voiced_blocks,
        "tracks": len({p.track_id for p in pipe.persons(end_s) if p.status != "tentative"}),
        "attention_share": {("nobody" if k is None else f"track {k}"): round(v, 4)
                            for k, v in sorted(shares.items(), key=lambda kv: str(kv[0]))},
        "decisions": counts.decisions,
    }





def _run_log(args: argparse.Namespace, cfg: RobotConfig) -> int:
    from app.log_reader import LogError, LogReader

    try:
        reader = LogReader(args.log)
    except LogError as exc:
        raise UserError(str(exc)) from None
    out = out_dir(args.out)
    result = replay_log(cfg, reader, out, video=not args.no_video)
    write_json(out / "summary.json", result)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"replayed {args.log}: {result['duration_s']:.1f} s, {result['frames']} frames, "
              f"{result['detections']} detections, {result['voiced_blocks']} voiced blocks, "
              f"{result['tracks']} people tracked")
    if reader.damage:
        print(f"replayed up to the damage: {reader.damage}", file=sys.stderr)
    return 0


def detected(reader, pool, lookahead: int = 40) -> Iterator[tuple[Any, list | None]]:
    """The log's messages in order; camera images decoded and their faces found on ``pool``
    (a DetectorPool), up to ``lookahead`` messages (about 0.2 s of log) ahead, enough that
    both workers stay busy while the belief waits on one image. A JPEG that does not decode
    ends the replay there, marked as damage on ``reader``."""
    from app.log_reader import LogMessage
    from perception.detector_pool import ahead

    def submit(msg: LogMessage):
        if not msg.topic.startswith("/camera/"):
            return None
        return pool.submit(msg.topic.split("/")[2], msg.payload.decode)

    for msg, fut in ahead(reader.messages(decode_images=False), submit, lookahead):
        if fut is None:
            yield msg, None
            continue
        try:
            image, dets = fut.result()
        except ValueError as exc:
            reader.mark_damage(msg.topic, msg.stamp_s, exc)
            return
        yield LogMessage(msg.topic, msg.stamp_s, image), dets


def replay_log(cfg: RobotConfig, reader, out: Path, video: bool = True,
               workers: int = 2) -> dict:
    """The pipeline over a robot log, in log-time order, with the head pose it recorded;
    faces are found on ``workers`` threads ahead of the belief (same result as one)."""
    from app.sim_outputs import VideoOut
    from gaze.gaze_controller import GazeController
    from perception.camera import Frame
    from perception.detector_pool import DetectorPool, single_threaded_opencv
    from perception.microphone import AudioBlock

    pipe = Pipeline(cfg)
    gaze = GazeController(cfg)
    fs = cfg.microphones.sample_rate_hz
    period = cfg.attention.arbiter.period_s
    start: float | None = None  # the first stamp: a live log's clock starts anywhere
    t_decide, end = 0.0, 0.0
    batch: list[Frame] = []
    found: list[list] = []
    writer = None
    n_cams = len(cfg.cameras)

    def flush() -> None:
        nonlocal writer
        if not batch:
            return
        stamp = batch[0].stamp_s
        results = pipe.frames(stamp, list(batch), list(found))
        if pipe.urgent(stamp):  # as live: someone new, a new speaker, at once
            pipe.decide(stamp)
        if video:
            if writer is None:
                h, w = batch[0].image.shape[:2]
                writer = VideoOut(out / "cameras.mp4", w, h, 25.0, panels=n_cams)
            if len(results) == n_cams:
                tracks = {p.track_id: p.position_m for p in pipe.persons(stamp)}
                writer.add(stamp, results, pipe.decision, tracks)
        batch.clear()
        found.clear()

    with single_threaded_opencv(), DetectorPool(cfg, workers) as pool:
        for msg, dets in detected(reader, pool):
            if start is None:
                start = t_decide = end = msg.stamp_s
            if batch and (msg.stamp_s != batch[0].stamp_s
                          or not msg.topic.startswith("/camera/")):
                flush()
            while t_decide <= msg.stamp_s:
                pipe.decide(t_decide)
                t_decide += period
            end = max(end, msg.stamp_s)
            if msg.topic == "/joints":
                readings = dict(zip(msg.payload["names"], msg.payload["positions_rad"]))
                if all(a in readings for a in gaze.actuators):
                    pipe.joints(msg.stamp_s, gaze.angles_of(readings))
            elif msg.topic == "/audio":
                pipe.audio(AudioBlock(msg.stamp_s, msg.payload, fs))
            elif msg.topic.startswith("/camera/"):
                name = msg.topic.split("/")[2]
                batch.append(Frame(name, msg.stamp_s, pipe.counts.frames + len(batch),
                                   msg.payload))
                found.append(dets)
        flush()
    if writer is not None:
        writer.close()
    summary = replay_summary(pipe, end, t_decide, end if start is None else start)
    return {**summary, "damage": reader.damage}
