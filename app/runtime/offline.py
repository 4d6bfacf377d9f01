"""The agent over recorded material, as fast as it goes: plain media files (videos of the
cameras, a stereo WAV, the head at neutral), a robot log (with the head pose it recorded) or
a rosbag2 (its images, audio and joint states, read as a log: ``app.logs.bag_reader``),
everything in stamp order, the faces found on a pool of detector threads ahead of the belief
(the same result as one thread). Decisions fall on the arbiter's grid of the data's time.
A ``pace`` (app.runtime.pacing.Pacer) given to the feeds holds each item back to its stamp's
time, for watching the replay in the live view."""

from __future__ import annotations

import heapq
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import numpy as np

from app.logs.messages import ImageMsg, JointsMsg
from app.runtime.agent import Agent
from app.runtime.detect_procs import DetectorProcesses, Motion, Result
from app.runtime.sinks import FramesRecord, Sink
from attention.metrics import attention_share
from config import RobotConfig
from gaze.kinematics import GazeAngles
from gaze.smoothness import SmoothnessMeter
from perception.camera import FakeCamera, Frame
from perception.detector_pool import DetectorPool, ahead, single_threaded_opencv
from perception.microphone import AudioBlock, FakeMicrophone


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


def feed_media(agent: Agent, cameras: dict[str, FakeCamera], mic: FakeMicrophone | None,
                 workers: int = 2, pace: Callable[[float], None] | None = None
                 ) -> tuple[float, float]:
    """Feed media files to ``agent`` (each item when ``pace`` lets it go, if given); returns
    (start, end) of the material in seconds."""
    agent.pipeline.joints(0.0, GazeAngles())  # the head at neutral throughout
    end = 0.0
    pending: dict[str, tuple[Frame, list]] = {}
    every = agent.cfg.faces.full_frame_every
    with single_threaded_opencv(), DetectorPool(agent.cfg, workers, every) as pool:
        def submit(source: tuple[str, Any]):
            name, item = source
            return None if name == "audio" else pool.submit(name, item.image)

        for (name, item), fut in ahead(merged(cameras, mic), submit, 40):
            stamp = item.stamp_s
            if pace is not None:
                pace(stamp)
            agent.step(stamp)
            if fut is None:
                agent.audio(item)
                end = max(end, stamp + item.samples.shape[0] / item.sample_rate_hz)
                continue
            pending[name] = (item, fut.result()[1])
            if len(pending) == len(cameras):  # a frame from every camera: one batch
                agent.frames(stamp, [f for f, _ in pending.values()],
                             [d for _, d in pending.values()])
                agent.step(stamp)
                pending.clear()
            end = max(end, stamp)
    return 0.0, end


def detected(reader, pool: DetectorPool, lookahead: int = 40
             ) -> Iterator[tuple[Any, list | None]]:
    """The log's messages in order; camera images decoded and their faces found on ``pool``,
    up to ``lookahead`` messages (about 0.2 s of log) ahead, enough that both workers stay
    busy while the belief waits on one image. A JPEG that does not decode ends the replay
    there, marked as damage on ``reader``."""
    from app.logs.writer import LogMessage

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


def processed(reader, procs: DetectorProcesses, motion: Motion, lookahead: int = 250
              ) -> Iterator[tuple[Any, Result | None]]:
    """As ``detected``, on processes that also score the mouths (the camera's rotation from
    the joints read so far, as the pipeline will have them) and analyse the audio blocks
    (their result in place of the detections); images are not decoded here (an empty array
    stands for them). ``lookahead``: about 1.2 s of log, cheap with JPEGs held, so that a
    worker the machine holds back does not stall the others."""
    from app.logs.writer import LogMessage

    def submit(msg: LogMessage):
        if isinstance(msg.payload, JointsMsg):
            motion.joints(msg.stamp_s, dict(zip(msg.payload.names, msg.payload.positions_rad)))
        if msg.topic == "/audio":
            return procs.audio(msg.payload)
        if not msg.topic.startswith("/camera/") or not msg.topic.endswith("/image"):
            return None
        camera = msg.topic.split("/")[2]
        return procs.submit(camera, msg.stamp_s, msg.payload,
                            motion.homography(camera, msg.stamp_s))

    for msg, fut in ahead(reader.messages(decode_images=False), submit, lookahead):
        if fut is None:
            yield msg, None
            continue
        if msg.topic == "/audio":
            yield msg, fut.result()
            continue
        try:
            result = fut.result()
        except ValueError as exc:
            reader.mark_damage(msg.topic, msg.stamp_s, exc)
            return
        yield LogMessage(msg.topic, msg.stamp_s, _NO_IMAGE), result


_NO_IMAGE = np.zeros((0, 0, 3), np.uint8)  # a frame's image that nothing downstream reads


def feed_log(agent: Agent, reader, workers: int = 2,
             joints: Callable[[JointsMsg], None] | None = None,
             pace: Callable[[float], None] | None = None) -> tuple[float, float]:
    """Feed a robot log to ``agent`` in log-time order (each message when ``pace`` lets it
    go, if given), with the head pose it recorded, and each JointsMsg to ``joints``; returns
    (start, end) of the log in seconds (a live log's clock starts anywhere). Without a sink
    for the images, faces and mouths are found on processes (``DetectorProcesses``), else
    on threads; the result is the same."""
    fs = agent.cfg.microphones.sample_rate_hz
    start: float | None = None
    end = 0.0
    batch: list[Frame] = []
    found: list[list] = []
    scores: list[list] = []

    def flush() -> None:
        if batch:
            agent.frames(batch[0].stamp_s, list(batch), list(found),
                         list(scores) if scores else None)
            agent.step(batch[0].stamp_s)  # as live: someone new, a new speaker, at once
            batch.clear()
            found.clear()
            scores.clear()

    with ExitStack() as stack:
        if agent.sinks.wants(ImageMsg) or agent.sinks.wants(FramesRecord):
            stack.enter_context(single_threaded_opencv())
            pool = stack.enter_context(DetectorPool(agent.cfg, workers,
                                                    agent.cfg.faces.full_frame_every))
            messages: Iterator[tuple[Any, Any]] = detected(reader, pool)
        else:
            procs = stack.enter_context(DetectorProcesses(agent.cfg, workers))
            messages = processed(reader, procs, Motion(agent.cfg, agent.pipeline.history.span_s))
        for msg, dets in messages:
            if pace is not None:
                pace(msg.stamp_s)
            if start is None:
                start = end = msg.stamp_s
            if batch and (msg.stamp_s != batch[0].stamp_s
                          or not msg.topic.startswith("/camera/")):
                flush()
            agent.step(msg.stamp_s)
            end = max(end, msg.stamp_s)
            if isinstance(msg.payload, JointsMsg):
                agent.joints(msg.stamp_s, dict(zip(msg.payload.names,
                                                   msg.payload.positions_rad)))
                agent.sinks.put(msg.payload)  # the recorded joints, e.g. for the live view
                if joints is not None:
                    joints(msg.payload)
            elif msg.topic == "/audio":  # analysed on a process, or None
                agent.audio(AudioBlock(msg.stamp_s, msg.payload, fs), dets)
            elif msg.topic.startswith("/camera/") and msg.topic.endswith("/image"):
                name = msg.topic.split("/")[2]
                batch.append(Frame(name, msg.stamp_s,
                                   agent.pipeline.counts.frames + len(batch), msg.payload))
                if isinstance(dets, tuple):  # from a process: the faces and mouth scores
                    found.append(dets[0])
                    scores.append(dets[1])
                else:
                    found.append(dets)
        flush()
    return (end if start is None else start), end


def feed_bag(agent: Agent, path, topics: Mapping[str, str | None] | None = None,
             workers: int = 2, pace: Callable[[float], None] | None = None
             ) -> tuple[float, float]:
    """Feed a rosbag2 to ``agent`` as a log (``feed_log``), its topics chosen by ``topics``
    (a camera name, ``audio`` or ``joints`` -> a topic, ``none``, or None: found by type;
    ``BagReader.select``); returns (start, end) of the bag's stamps in seconds. ``path`` may
    also be an open ``BagReader`` with its topics selected."""
    from app.logs.bag_reader import BagReader

    if isinstance(path, BagReader):
        return feed_log(agent, path, workers, pace=pace)
    with BagReader(path, agent.cfg.microphones.sample_rate_hz) as bag:
        bag.select([c.name for c in agent.cfg.cameras], topics or {})
        return feed_log(agent, bag, workers, pace=pace)


def replay_summary(agent: Agent, start_s: float, end_s: float) -> dict:
    """What a replay from ``start_s`` to ``end_s`` found: counts, the people tracked, and
    attention per track."""
    pipe = agent.pipeline
    log = pipe.arbiter.focus_log
    shares = attention_share(log, end_s=max(end_s, agent.decided_until_s)) if log else {}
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


def replay(cfg: RobotConfig, cameras: dict[str, FakeCamera], mic: FakeMicrophone | None,
           out: Path, video: bool = True, workers: int = 2, sinks: Sequence[Sink] = (),
           pace: Callable[[float], None] | None = None) -> dict:
    """The agent over media files, with the video and timelines in ``out`` (and ``sinks``
    besides, e.g. ROS 2, the live view), paced by ``pace`` if given; the summary."""
    return _replayed(cfg, out, video, list(cameras),
                     lambda agent: feed_media(agent, cameras, mic, workers, pace), sinks)


def replay_log(cfg: RobotConfig, reader, out: Path, video: bool = True,
               workers: int = 2, sinks: Sequence[Sink] = (),
               pace: Callable[[float], None] | None = None) -> dict:
    """The agent over a robot log, with the video and timelines in ``out`` (and ``sinks``
    besides); the summary, with the ``smoothness`` of the joints the log recorded (every
    cycle's readings and commands: ``gaze.smoothness``)."""
    meter = SmoothnessMeter(period_s=cfg.control_period_s)

    def joints(msg: JointsMsg) -> None:
        meter.add(msg.stamp_s, msg.names, msg.positions_rad, msg.commands_rad)

    summary = _replayed(cfg, out, video, [c.name for c in cfg.cameras],
                        lambda agent: feed_log(agent, reader, workers, joints, pace), sinks)
    return {**summary, "smoothness": meter.result(), "damage": reader.damage}


def replay_bag(cfg: RobotConfig, bag, out: Path, video: bool = True, workers: int = 2,
               sinks: Sequence[Sink] = (), pace: Callable[[float], None] | None = None) -> dict:
    """The agent over an open ``BagReader`` (topics selected), with the video and timelines
    in ``out`` (and ``sinks`` besides); the summary, with the topics read."""
    cameras = [c.name for c in cfg.cameras if c.name in bag.selected.cameras]
    summary = _replayed(cfg, out, video, cameras,
                        lambda agent: feed_bag(agent, bag, workers=workers, pace=pace), sinks)
    return {**summary, "damage": bag.damage, "topics": bag.selected.as_dict()}


def _replayed(cfg: RobotConfig, out: Path, video: bool, cameras: list[str],
              feed: Callable[[Agent], tuple[float, float]], extra: Sequence[Sink] = ()
              ) -> dict:
    """One replay: the agent without a drive, its sinks (video, timelines, ``extra``), the
    summary."""
    from app.report.timelines import TimelineSink
    from app.runtime.sinks import QueuedSink, VideoSink

    timelines = TimelineSink(out)
    sinks: list = [QueuedSink(timelines, "timelines", batch=256)]  # read only at the end
    if video and cameras:
        sinks.append(QueuedSink(VideoSink(out / "cameras.mp4", cameras), "video", capacity=8))
    sinks.extend(extra)
    agent = Agent(cfg, sinks, drive=False, catch_up=True)
    try:
        start, end = feed(agent)
    finally:
        agent.close()
    return {**replay_summary(agent, start, end), "track_spans": timelines.summary()}
