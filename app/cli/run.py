"""``robotinho run`` and ``robotinho record``: the live agent on real devices (or on files and
the emulator), and the devices to a log with the robot holding still (app.runtime.live).

Every device is opened, and a missing one named in one line, before anything moves. A camera
or the microphone dropping out is survived (the capture thread reopens it); the board link
reconnects; Ctrl-C or SIGTERM walks the robot to neutral, then relaxes it.
"""

from __future__ import annotations

import argparse
import signal
from collections.abc import Callable
from typing import TYPE_CHECKING

from app.cli import ros2, view
from config import RobotConfig

if TYPE_CHECKING:
    import cv2

    from app.runtime.sinks import QueuedSink


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("run", help="live: cameras, microphone and controller board")
    p.add_argument("--wide", metavar="DEV", help="wide camera: index, path, URL or "
                   "ros2:TOPIC of Image or CompressedImage (config)")
    p.add_argument("--narrow", metavar="DEV", help="narrow camera: index, path or URL (config)")
    p.add_argument("--no-narrow", action="store_true", help="run with the wide camera only")
    p.add_argument("--mic", metavar="DEV", help="sounddevice input name or index (default), "
                   "or ros2:TOPIC of audio_common_msgs audio")
    p.add_argument("--audio-file", metavar="WAV", help="play a stereo WAV as the microphone")
    p.add_argument("--port", metavar="PORT", help="board serial port or URL (config)")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--record", metavar="LOG.mcap", help="record cameras, audio, joints, "
                   "tracks and decisions to an MCAP log while running")
    p.add_argument("--decisions-from", choices=("ros2",), help="the loop and the board only, "
                   "following decisions of robotinho perceive over ROS 2 (needs --ros2; "
                   "--record logs the joints)")
    ros2.add_arguments(p)
    view.add_arguments(p)
    p.set_defaults(run=run, still=False)
    return p


def add_record_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """``robotinho record``: the devices to a log, with the robot holding still."""
    p = sub.add_parser("record", help="record cameras, audio and joint readings to a log")
    for flag, meta, text in (("--wide", "DEV", "wide camera"), ("--narrow", "DEV",
                             "narrow camera"), ("--mic", "DEV", "sounddevice input or ros2:TOPIC"),
                             ("--audio-file", "WAV", "a stereo WAV as the microphone"),
                             ("--port", "PORT", "board serial port or URL")):
        p.add_argument(flag, metavar=meta, help=text)
    p.add_argument("--no-narrow", action="store_true", help="the wide camera only")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--out", dest="record", metavar="LOG.mcap", required=True,
                   help="the log to write")
    p.set_defaults(run=run, still=True)
    return p


def run(args: argparse.Namespace, cfg: RobotConfig,
        camera_opener: Callable[[str | int], cv2.VideoCapture] | None = None) -> int:
    """The live agent until ``--duration`` or a signal; ``camera_opener`` as for open_devices
    (None: ``cv2.VideoCapture``)."""
    if getattr(args, "decisions_from", None) == "ros2":
        from app.cli.perceive import run_following

        return run_following(args, cfg)
    import cv2  # here, not at the top: the other commands' start-up needs none of these

    from app.runtime.agent import Agent
    from app.runtime.live import LiveRun, open_devices, say
    from app.runtime.sinks import log_sink
    from hardware.clock import MonotonicClock, wall_offset_s
    from perception.detector_pool import DetectorPool

    if camera_opener is None:
        camera_opener = cv2.VideoCapture
    clock = MonotonicClock()
    cfg = ros2.configured(args, cfg)
    node = commands = None
    topics = [d for d in (getattr(args, c.name, None) or c.device for c in cfg.cameras)
              if isinstance(d, str) and d.startswith("ros2:")]
    if isinstance(args.mic, str) and args.mic.startswith("ros2:"):
        topics.append(args.mic)
    if cfg.ros2.enabled or topics:  # a camera or microphone from a topic needs the node too
        from app.ros2.node import open_node

        node = open_node(cfg)
    try:
        cameras, mic, link = open_devices(args, cfg, clock, camera_opener, node)
    except BaseException:
        if node is not None:
            node.close()
        raise

    def close_devices() -> None:
        for dev in (*cameras.values(), mic, link):
            dev.close()

    sinks: list[QueuedSink] = []
    try:
        if args.record:
            sinks.append(log_sink(args.record, args.config, "monotonic", live=True,
                                  view=view.log_encoder(cfg)))
        sinks += view.sinks(args, cfg)
        if cfg.ros2.enabled:
            from app.ros2.node import ros2_sink

            sinks.append(ros2_sink(cfg, node, live=True, stamp_offset_s=wall_offset_s(clock)))
        # builds every camera's detector: a model that does not load fails before any move
        pool = DetectorPool(cfg, workers=len(cfg.cameras))
    except BaseException:
        close_devices()
        for sink in sinks:
            sink.close()
        if node is not None:
            node.close()
        raise
    agent = Agent(cfg, sinks, drive=not args.still, speak=None if args.still else say)
    if cfg.ros2.enabled and not args.still:
        from app.ros2.node import Commands

        commands = Commands(node, agent.request)
    live = LiveRun(agent, cameras, mic, link, clock, pool)
    old_term = signal.signal(signal.SIGTERM, lambda *_: live.loop.stop())
    cycles = None if args.duration is None else int(args.duration / cfg.control_period_s)
    print(f"running: cameras {', '.join(cameras)}, microphone, {link.name}; Ctrl-C stops",
          flush=True)
    try:
        stats = live.run(cycles=cycles)  # Ctrl-C ends it: to neutral, then relaxed
    finally:
        signal.signal(signal.SIGTERM, old_term)
        if commands is not None:
            commands.close()
        try:
            live.close()
        finally:
            if node is not None:
                node.close()
    c = agent.pipeline.counts
    print(stats.line())
    if args.record:
        dropped = agent.sinks.dropped
        print(f"recorded to {args.record}" + (f" ({dropped} records dropped: the disk was "
                                              "too slow)" if dropped else ""))
    print(f"perception: {c.frames} frames, {c.detections} detections, {c.voiced_blocks} "
          f"voiced of {c.audio_blocks} audio blocks, {c.decisions} decisions; camera drops "
          + ", ".join(f"{n} {s.dropped}" for n, s in cameras.items()) + "; camera reopens "
          + ", ".join(f"{n} {getattr(s, 'reopens', 0)}" for n, s in cameras.items()))
    return 0
