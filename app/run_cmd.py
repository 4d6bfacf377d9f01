"""``robotinho run``: the live autonomous agent on real devices (or on files and the emulator).

The 12 ms loop runs in the main thread and owns the board link; perception and attention run
in a thread beside it and hand the latest decision over through the drive's slot, so they never
block the loop. Every device is opened, and a missing one named in one line, before anything
moves. A camera or the microphone dropping out is survived (the capture thread reopens it);
the board link reconnects; Ctrl-C or SIGTERM walks the robot to neutral, then relaxes it.
"""

from __future__ import annotations

import argparse
import shutil
import signal
import subprocess
import sys
import threading
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import cv2

from app.attention_drive import AttentionDrive
from app.errors import UserError
from app.pipeline import Pipeline
from config import RobotConfig
from hardware.clock import MonotonicClock
from hardware.joints import ActuatorTable
from hardware.link import BoardLink, LinkError
from hardware.loop import ControlLoop, LoopState
from hardware.serial_link import SerialLink
from perception.camera import CameraError, FrameSource, VideoCaptureSource
from perception.detector_pool import DetectorPool
from perception.errors import DetectorError
from perception.microphone import (
    FakeMicrophone,
    Microphone,
    MicrophoneError,
    SoundDeviceMicrophone,
)


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("run", help="live: cameras, microphone and controller board")
    p.add_argument("--wide", metavar="DEV", help="wide camera: index, path or URL (config)")
    p.add_argument("--narrow", metavar="DEV", help="narrow camera: index, path or URL (config)")
    p.add_argument("--no-narrow", action="store_true", help="run with the wide camera only")
    p.add_argument("--mic", metavar="DEV", help="sounddevice input name or index (default)")
    p.add_argument("--audio-file", metavar="WAV", help="play a stereo WAV as the microphone")
    p.add_argument("--port", metavar="PORT", help="board serial port or URL (config)")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--record", metavar="LOG.mcap", help="record cameras, audio, joints, "
                   "tracks and decisions to an MCAP log while running")
    p.set_defaults(run=run, still=False)
    return p


def add_record_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """``robotinho record``: the devices to a log, with the robot holding still."""
    p = sub.add_parser("record", help="record cameras, audio and joint readings to a log")
    for flag, meta, text in (("--wide", "DEV", "wide camera"), ("--narrow", "DEV",
                             "narrow camera"), ("--mic", "DEV", "sounddevice input"),
                             ("--audio-file", "WAV", "a stereo WAV as the microphone"),
                             ("--port", "PORT", "board serial port or URL")):
        p.add_argument(flag, metavar=meta, help=text)
    p.add_argument("--no-narrow", action="store_true", help="the wide camera only")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--out", dest="record", metavar="LOG.mcap", required=True,
                   help="the log to write")
    p.set_defaults(run=run, still=True)
    return p


class LockedLog:
    """A LogWriter shared by the loop thread (joints) and the perception thread."""

    def __init__(self, writer: Any) -> None:  # an app.robot_log.LogWriter
        self._writer = writer
        self._lock = threading.Lock()

    def __getattr__(self, name: str) -> Callable[..., Any]:
        method = getattr(self._writer, name)

        def locked(*args: Any, **kwargs: Any) -> Any:
            with self._lock:
                return method(*args, **kwargs)

        return locked


def open_devices(args: argparse.Namespace, cfg: RobotConfig, clock: MonotonicClock,
                 opener: Callable[[str | int], cv2.VideoCapture] = cv2.VideoCapture
                 ) -> tuple[dict[str, FrameSource], Microphone, BoardLink]:
    """Open every device, naming the first that is missing; nothing has moved yet.

    ``opener`` opens a camera device (``cv2.VideoCapture``); tests pass one they can unplug."""
    opened: list = []
    try:
        cameras: dict[str, FrameSource] = {}
        for cam in cfg.cameras:
            if cam.name == "narrow" and args.no_narrow:
                continue
            device = getattr(args, cam.name, None) or cam.device
            if device is None:
                raise UserError(f"camera {cam.name}: no device (--{cam.name} or config)")
            src = VideoCaptureSource(cam.name, device, clock, opener=opener,
                                     on_message=lambda m: print(m, file=sys.stderr, flush=True))
            src.open()
            opened.append(src)
            cameras[cam.name] = src
        mic_cfg = cfg.microphones
        if args.audio_file:
            mic: Microphone = FakeMicrophone.from_wav(args.audio_file, 0.02, clock)
        else:
            mic = SoundDeviceMicrophone(args.mic, mic_cfg.sample_rate_hz, 0.02, clock)
        mic.open()
        opened.append(mic)
        table = ActuatorTable.from_config(cfg)
        board = replace(cfg.board, port=args.port or cfg.board.port)
        if board.type == "dynamixel":
            from hardware.dynamixel import DynamixelLink

            link: BoardLink = DynamixelLink.from_config(replace(cfg, board=board))
        else:
            link = SerialLink(table, board)
        link.open()
        return cameras, mic, link
    except (CameraError, MicrophoneError, LinkError) as exc:
        for dev in opened:
            dev.close()
        raise UserError(str(exc)) from None


def say(text: str) -> None:
    """Speak through espeak-ng where it is installed, else print."""
    if shutil.which("espeak-ng"):
        subprocess.Popen(["espeak-ng", text], stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    print(f"robot says: {text}", flush=True)


def perceive(pipe: Pipeline, drive: AttentionDrive | None, cameras: dict[str, FrameSource],
             mic: Microphone, clock: MonotonicClock, stop: threading.Event,
             pool: DetectorPool, log: LockedLog | None = None) -> None:
    """The perception and attention thread: newest frames (the cameras' detected side by
    side on ``pool``), every audio block, decisions."""
    period = pipe.cfg.attention.arbiter.period_s
    next_decision = clock.now()
    while not stop.is_set():
        block = mic.read(timeout_s=0.005)
        if block is not None:
            pipe.audio(block)
            if log is not None:
                log.audio(block.stamp_s, block.samples, block.sample_rate_hz)
        frames = [f for f in (cam.read(0.0) for cam in cameras.values()) if f is not None]
        if frames:
            futures = [pool.submit(f.camera, f.image) for f in frames]
            pipe.frames(max(f.stamp_s for f in frames), frames,
                        [fut.result()[1] for fut in futures])
            if log is not None:
                for f in frames:
                    log.image(f.camera, f.stamp_s, f.image)
        now = clock.now()
        if now >= next_decision or pipe.urgent(now):  # someone new, a new speaker
            decision = pipe.decide(now)
            if drive is not None:
                drive.set_decision(decision)
            if log is not None:
                g = decision.gaze
                log.decision(now, {"stamp_s": now, "gaze": {
                    "kind": g.kind, "name": g.name, "reason": g.reason,
                    "position_m": list(g.position_m)}, "pointing": None, "utterance": None})
                log.tracks(now, [{"track_id": e.track_id, "position_m": list(e.position_m),
                                  "status": e.status, "speaking": e.speaking}
                                 for e in pipe.persons(now)])
            if decision.utterance is not None and drive is not None:
                say(decision.utterance.text)
            next_decision = now + period
        if block is None and not frames:
            stop.wait(0.002)


def run(args: argparse.Namespace, cfg: RobotConfig,
        camera_opener: Callable[[str | int], cv2.VideoCapture] = cv2.VideoCapture) -> int:
    """The live agent until ``--duration`` or a signal; ``camera_opener`` as for open_devices."""
    clock = MonotonicClock()
    cameras, mic, link = open_devices(args, cfg, clock, camera_opener)
    table = ActuatorTable.from_config(cfg)
    drive = AttentionDrive(cfg)
    pipe = Pipeline(cfg)
    try:  # builds every camera's detector: a model that does not load fails before any move
        pool = DetectorPool(cfg, workers=len(cfg.cameras))
    except DetectorError:
        for dev in (*cameras.values(), mic, link):
            dev.close()
        raise
    log = None
    if args.record:
        from app.robot_log import LogWriter
        from config.loader import default_text

        try:
            log = LockedLog(LogWriter(args.record, default_text(), clock_name="monotonic"))
        except OSError as exc:
            pool.close()
            for dev in (*cameras.values(), mic, link):
                dev.close()
            raise UserError(f"{args.record}: cannot write: {exc.strerror}") from None

    def controller(state: LoopState):
        if state.status is not None:
            readings = dict(zip(table.names, state.status.positions_rad))
            pipe.joints(state.stamp_s, drive.gaze.angles_of(readings))
            if log is not None:
                log.joints(state.stamp_s, table.names, state.status.positions_rad)
        return None if args.still else drive(state)  # still: hold where the robot is

    loop = ControlLoop(link, table, clock, cfg.control_period_s, controller,
                       compliance=cfg.board.compliance, reconnect_min_s=cfg.board.reconnect_min_s,
                       reconnect_max_s=cfg.board.reconnect_max_s)
    stop = threading.Event()
    worker = threading.Thread(target=perceive, name="perception", daemon=True,
                              args=(pipe, None if args.still else drive, cameras, mic, clock,
                                    stop, pool, log))
    old_term = signal.signal(signal.SIGTERM, lambda *_: loop.stop())
    worker.start()
    cycles = None if args.duration is None else int(args.duration / cfg.control_period_s)
    print(f"running: cameras {', '.join(cameras)}, microphone, {link.name}; Ctrl-C stops",
          flush=True)
    try:
        stats = loop.run(cycles=cycles)  # Ctrl-C ends it: to neutral, then relaxed
    finally:
        signal.signal(signal.SIGTERM, old_term)
        stop.set()
        worker.join(timeout=2.0)
        pool.close()
        for cam in cameras.values():
            cam.close()
        mic.close()
        link.close()
        if log is not None:
            log.close()
    c = pipe.counts
    print(stats.line())
    if args.record:
        print(f"recorded to {args.record}")
    print(f"perception: {c.frames} frames, {c.detections} detections, {c.voiced_blocks} "
          f"voiced of {c.audio_blocks} audio blocks, {c.decisions} decisions; camera drops "
          + ", ".join(f"{n} {s.dropped}" for n, s in cameras.items()) + "; camera reopens "
          + ", ".join(f"{n} {getattr(s, 'reopens', 0)}" for n, s in cameras.items()))
    return 0
