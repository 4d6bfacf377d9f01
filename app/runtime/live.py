"""The agent on real devices: opening the cameras, the microphone and the board (naming the
first that is missing, before anything moves), the perception thread beside the 12 ms loop,
and speech through espeak-ng.

The 12 ms loop runs in the caller's thread and owns the board link; perception and attention
run in a thread beside it and hand the latest decision over through the drive's slot, and the
loop only queues records for the sinks, so the loop never waits on perception or on a file.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import threading
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import cv2

from app.errors import UserError
from app.runtime.agent import Agent
from config import RobotConfig
from hardware.clock import MonotonicClock
from hardware.joints import ActuatorTable
from hardware.link import BoardLink, LinkError
from hardware.loop import ControlLoop, LoopStats
from hardware.serial_link import SerialLink
from perception.camera import CameraError, FrameSource, VideoCaptureSource
from perception.detector_pool import DetectorPool
from perception.microphone import (
    FakeMicrophone,
    Microphone,
    MicrophoneError,
    SoundDeviceMicrophone,
)


def open_devices(args: argparse.Namespace, cfg: RobotConfig, clock: MonotonicClock,
                 opener: Callable[[str | int], cv2.VideoCapture] = cv2.VideoCapture,
                 node: Any = None) -> tuple[dict[str, FrameSource], Microphone, BoardLink]:
    """Open every device, naming the first that is missing; nothing has moved yet.

    ``opener`` opens a camera device (``cv2.VideoCapture``); tests pass one they can unplug.
    A camera ``ros2:TOPIC`` reads an Image or CompressedImage topic on ``node``, the
    microphone ``--mic ros2:TOPIC`` an audio_common_msgs topic (app.ros2.sources)."""
    cameras, mic = open_sensors(args, cfg, clock, opener, node)
    try:
        link = open_link(args, cfg)
    except BaseException:
        for dev in (*cameras.values(), mic):
            dev.close()
        raise
    return cameras, mic, link


def open_sensors(args: argparse.Namespace, cfg: RobotConfig, clock: MonotonicClock,
                 opener: Callable[[str | int], cv2.VideoCapture] = cv2.VideoCapture,
                 node: Any = None) -> tuple[dict[str, FrameSource], Microphone]:
    """The cameras and the microphone of ``open_devices`` (``perceive`` has no board)."""
    opened: list = []
    try:
        cameras: dict[str, FrameSource] = {}
        for cam in cfg.cameras:
            if cam.name == "narrow" and args.no_narrow:
                continue
            device = getattr(args, cam.name, None) or cam.device
            if device is None:
                raise UserError(f"camera {cam.name}: no device (--{cam.name} or config)")
            src: FrameSource
            if isinstance(device, str) and device.startswith("ros2:"):
                from app.ros2.sources import TopicCamera

                src = TopicCamera(cam.name, device.removeprefix("ros2:"), node, clock)
            else:
                src = VideoCaptureSource(
                    cam.name, device, clock, opener=opener,
                    on_message=lambda m: print(m, file=sys.stderr, flush=True),
                    latency_s=cam.latency_s)
            src.open()
            opened.append(src)
            cameras[cam.name] = src
        mic_cfg = cfg.microphones
        mic_device = getattr(args, "mic", None)
        if args.audio_file:
            mic: Microphone = FakeMicrophone.from_wav(args.audio_file, 0.02, clock)
        elif isinstance(mic_device, str) and mic_device.startswith("ros2:"):
            from app.ros2.sources import TopicMicrophone

            mic = TopicMicrophone(mic_device.removeprefix("ros2:"), node, clock,
                                  mic_cfg.sample_rate_hz, 0.02)
        else:
            mic = SoundDeviceMicrophone(args.mic, mic_cfg.sample_rate_hz, 0.02, clock)
        mic.open()
        return cameras, mic
    except (CameraError, MicrophoneError) as exc:
        for dev in opened:
            dev.close()
        raise UserError(str(exc)) from None


def open_link(args: argparse.Namespace, cfg: RobotConfig) -> BoardLink:
    """The board link of ``--port`` or the config, open (a missing one: the user's error)."""
    table = ActuatorTable.from_config(cfg)
    board = replace(cfg.board, port=args.port or cfg.board.port)
    try:
        if board.type == "dynamixel":
            from hardware.dynamixel import DynamixelLink

            link: BoardLink = DynamixelLink.from_config(replace(cfg, board=board))
        else:
            link = SerialLink(table, board)
        link.open()
    except LinkError as exc:
        raise UserError(str(exc)) from None
    return link


def say(_stamp_s: float, text: str) -> None:
    """Speak through espeak-ng where it is installed, else print."""
    if shutil.which("espeak-ng"):
        subprocess.Popen(["espeak-ng", text], stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    print(f"robot says: {text}", flush=True)


def perceive(agent: Agent, cameras: dict[str, FrameSource], mic: Microphone,
             clock: MonotonicClock, stop: threading.Event, pool: DetectorPool) -> None:
    """The perception and attention thread: every audio block, the newest frames (the
    cameras' detected side by side on ``pool``), and the decisions as they fall due."""
    while not stop.is_set():
        block = mic.read(timeout_s=0.005)
        if block is not None:
            agent.audio(block)
        frames = [f for f in (cam.read(0.0) for cam in cameras.values()) if f is not None]
        if frames:
            futures = [pool.submit(f.camera, f.image) for f in frames]
            agent.frames(max(f.stamp_s for f in frames), frames,
                         [fut.result()[1] for fut in futures])
        agent.step(clock.now())
        if block is None and not frames:
            stop.wait(0.002)


class LiveRun:
    """The agent with its devices: the loop in the calling thread, perception beside it."""

    def __init__(self, agent: Agent, cameras: dict[str, FrameSource], mic: Microphone,
                 link: BoardLink, clock: MonotonicClock, pool: DetectorPool) -> None:
        cfg = agent.cfg
        self.agent = agent
        self.cameras = cameras
        self.mic = mic
        self.link = link
        self.clock = clock
        self.pool = pool
        self.loop = ControlLoop(link, agent.table, clock, cfg.control_period_s, agent.cycle,
                                compliance=cfg.board.compliance,
                                reconnect_min_s=cfg.board.reconnect_min_s,
                                reconnect_max_s=cfg.board.reconnect_max_s)
        self._stop = threading.Event()

    def run(self, cycles: int | None = None, shutdown: bool = True) -> LoopStats:
        """The loop for ``cycles`` (None: until ``loop.stop()`` or Ctrl-C), perception beside
        it; then to neutral and relaxed (``shutdown``)."""
        worker = threading.Thread(target=perceive, name="perception", daemon=True,
                                  args=(self.agent, self.cameras, self.mic, self.clock,
                                        self._stop, self.pool))
        worker.start()
        try:
            return self.loop.run(cycles=cycles, shutdown=shutdown)
        finally:
            self._stop.set()
            worker.join(timeout=2.0)

    def close(self) -> None:
        """Closes the devices, then the sinks (everything queued is written)."""
        try:
            self.pool.close()
            for cam in self.cameras.values():
                cam.close()
            self.mic.close()
            self.link.close()
        finally:
            self.agent.close()
