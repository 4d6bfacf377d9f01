"""``robotinho replay``: the whole pipeline over recorded media, as fast as it goes.

A rosbag2 (``replay BAG``: a directory with metadata.yaml, or a ROS 2 .mcap/.db3 file) is
read as a log: its images, audio and joint states, the topics found by type or named with
``--bag-wide``, ``--bag-narrow``, ``--bag-audio``, ``--bag-joints`` (``none``: not read).
Plain media files from other tools: ``--wide VIDEO``, ``--narrow VIDEO`` and ``--audio WAV``
(stereo, channel 0 left), with the head taken at its neutral posture. Each source keeps its own
time from its start (frames by their rate, audio by its samples); everything is processed in
stamp order. Outputs as ``simulate`` without the truth: the annotated video and
``summary.json`` (frames, detections, voiced blocks, tracks, attention per track, each
track's mean position and time seen), and the timelines ``decisions.csv`` and ``tracks.csv``.
A log's ``summary.json`` also has the ``smoothness`` of the gaze joints it recorded (every
cycle's readings and commands; see docs/gaze.md). As fast as it goes by default; ``--realtime``
or ``--rate X`` paces the material by its stamps (the default with ``--view``, to watch it).
"""

from __future__ import annotations

import argparse
import json
import sys
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING

from app.cli import ros2, view
from app.errors import UserError
from config import RobotConfig

if TYPE_CHECKING:
    from perception.microphone import FakeMicrophone


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("replay", help="run the pipeline over a recorded log or media files")
    p.add_argument("log", nargs="?", metavar="LOG.mcap",
                   help="a log of record or simulate, or a rosbag2 (directory or file)")
    p.add_argument("--wide", metavar="VIDEO", help="video of the wide camera")
    p.add_argument("--narrow", metavar="VIDEO", help="video of the narrow camera")
    p.add_argument("--audio", metavar="WAV", help="stereo WAV of the microphones (0 = left)")
    for name, what in (("wide", "the wide camera's images"), ("narrow", "the narrow camera's"),
                       ("audio", "the microphones (audio_common_msgs)"),
                       ("joints", "the joint states (head pose)")):
        p.add_argument(f"--bag-{name}", metavar="TOPIC", dest=f"bag_{name}",
                       help=f"a bag's topic of {what} (default: found by type; none: skip)")
    p.add_argument("--out", metavar="DIR", default="results", help="output folder (results)")
    p.add_argument("--no-video", action="store_true", help="skip the annotated video")
    p.add_argument("--json", action="store_true", help="print summary.json on stdout")
    view.add_pace_arguments(p, "replay at the speed the material was recorded")
    ros2.add_arguments(p)
    view.add_arguments(p)
    p.set_defaults(run=run)
    return p


def _resampled(mic: FakeMicrophone, rate_hz: int) -> FakeMicrophone:
    if mic.sample_rate_hz == rate_hz:
        return mic
    import numpy as np
    from scipy.signal import resample_poly

    from perception.microphone import FakeMicrophone

    ratio = Fraction(rate_hz, mic.sample_rate_hz).limit_denominator(1000)
    data = resample_poly(mic.samples, ratio.numerator, ratio.denominator, axis=0)
    return FakeMicrophone(data.astype(np.float32), rate_hz, mic.block_frames / mic.sample_rate_hz,
                          mic.clock, name=mic.name)


def _bag_flags(args: argparse.Namespace) -> list[str]:
    return [f"--bag-{k}" for k in ("wide", "narrow", "audio", "joints")
            if getattr(args, f"bag_{k}") is not None]


def run(args: argparse.Namespace, cfg: RobotConfig) -> int:
    cfg = ros2.configured(args, cfg)
    args.pace = view.pacer(args)
    shown = view.sinks(args, cfg)
    if not cfg.ros2.enabled:
        return _run(args, cfg, shown)
    from app.ros2.node import open_node, ros2_sink

    node = open_node(cfg)
    try:
        return _run(args, cfg, [ros2_sink(cfg, node, live=False), *shown])
    finally:
        node.close()


def _run(args: argparse.Namespace, cfg: RobotConfig, sinks: list) -> int:
    from app.report.outputs import out_dir, write_json
    from app.runtime.offline import replay
    from hardware.clock import VirtualClock
    from perception.camera import CameraError, FakeCamera
    from perception.microphone import FakeMicrophone, MicrophoneError

    if args.log is not None:
        return _run_log(args, cfg, sinks)
    if _bag_flags(args):
        raise UserError(f"{_bag_flags(args)[0]} names a topic of a rosbag2: replay BAG ...")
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
    result = replay(cfg, cameras, mic, out, video=not args.no_video, sinks=sinks,
                    pace=args.pace)
    files = [write_json(out / "summary.json", result)]
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        shares = ", ".join(f"{k} {v:.2f}" for k, v in result["attention_share"].items())
        print(f"replayed {result['duration_s']:.1f} s: {result['frames']} frames, "
              f"{result['detections']} detections, {result['voiced_blocks']} voiced blocks, "
              f"{result['tracks']} people tracked; attention: {shares}")
        print(f"wrote to {out}/: " + ", ".join(f.name for f in files)
              + ", decisions.csv, tracks.csv"
              + ("" if args.no_video or not cameras else ", cameras.mp4"))
    return 0


def _run_log(args: argparse.Namespace, cfg: RobotConfig, sinks: list) -> int:
    from app.logs.bag_reader import is_ros2_bag
    from app.logs.reader import open_log
    from app.report.outputs import out_dir, write_json
    from app.runtime.offline import replay_log
    from gaze.smoothness import line as smoothness_line

    if is_ros2_bag(args.log) or Path(args.log).is_dir():
        return _run_bag(args, cfg, sinks)
    if _bag_flags(args):
        raise UserError(f"{_bag_flags(args)[0]} names a topic of a rosbag2; {args.log} is a "
                        "robot log")
    reader = open_log(args.log)
    out = out_dir(args.out)
    result = replay_log(cfg, reader, out, video=not args.no_video, sinks=sinks,
                        pace=args.pace)
    write_json(out / "summary.json", result)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"replayed {args.log}: {result['duration_s']:.1f} s, {result['frames']} frames, "
              f"{result['detections']} detections, {result['voiced_blocks']} voiced blocks, "
              f"{result['tracks']} people tracked")
        print(smoothness_line(result["smoothness"]))
        print(f"wrote to {out}/: summary.json, decisions.csv, tracks.csv"
              + ("" if args.no_video else ", cameras.mp4"))
    if reader.damage:
        print(f"replayed up to the damage: {reader.damage}", file=sys.stderr)
    return 0


def _run_bag(args: argparse.Namespace, cfg: RobotConfig, sinks: list) -> int:
    from app.logs.bag_reader import BagError, open_bag
    from app.report.outputs import out_dir, write_json
    from app.runtime.offline import replay_bag

    requested = {name: getattr(args, f"bag_{name}", None)
                 for name in ("wide", "narrow", "audio", "joints")}
    cameras = [c.name for c in cfg.cameras]
    for name in list(requested)[:2]:
        if requested[name] is not None and name not in cameras:
            raise UserError(f"--bag-{name}: the config has no camera {name!r}")
    bag = open_bag(args.log, cfg.microphones.sample_rate_hz, cameras, requested)
    out = out_dir(args.out)
    try:
        result = replay_bag(cfg, bag, out, video=not args.no_video, sinks=sinks,
                            pace=args.pace)
    except BagError as exc:
        raise UserError(str(exc)) from None
    finally:
        bag.close()
    write_json(out / "summary.json", result)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        read = ", ".join(f"{k} {v}" for k, v in result["topics"].items() if v)
        print(f"replayed {args.log} ({read}): {result['duration_s']:.1f} s, "
              f"{result['frames']} frames, {result['detections']} detections, "
              f"{result['voiced_blocks']} voiced blocks, {result['tracks']} people tracked")
        print(f"wrote to {out}/: summary.json, decisions.csv, tracks.csv"
              + ("" if args.no_video or not bag.selected.cameras else ", cameras.mp4"))
    if bag.damage:
        print(f"replayed up to the damage: {bag.damage}", file=sys.stderr)
    return 0
