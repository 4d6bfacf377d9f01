"""``robotinho bench latency``: from a face appearing in front of the camera to the first eye
command towards it, on the live pipeline (perception thread beside the 12 ms loop, the board
emulator behind a real pty), in real time with rendered camera frames."""

from __future__ import annotations

import math
import threading
from dataclasses import replace

import numpy as np

from app.runtime.agent import Agent
from app.runtime.live import perceive
from app.sim.render import render
from app.sim.world import PersonState
from config import RobotConfig
from gaze.kinematics import GazeAngles, camera_pose
from hardware.clock import MonotonicClock
from hardware.emulators.board import BoardEmulator
from hardware.joints import ActuatorTable, JointCommand
from hardware.loop import ControlLoop, LoopState
from hardware.serial_link import SerialLink
from perception.camera import FakeCamera
from perception.camera_model import CameraModel
from perception.detector_pool import DetectorPool
from perception.microphone import FakeMicrophone


def one_trial(cfg: RobotConfig, azimuth_rad: float, appear_s: float = 1.0,
              seed: int = 0) -> float | None:
    """Latency (s) of one face at ``azimuth_rad``, 1.8 m away, appearing after ``appear_s``."""
    clock = MonotonicClock()
    cam = cfg.camera("wide")
    model = CameraModel.from_config(cam)
    pose = camera_pose(cfg.kinematics, cam, GazeAngles())
    face = PersonState("p", (1.8 * math.cos(azimuth_rad), 1.8 * math.sin(azimuth_rad), 1.0),
                       False, 0.15, (150, 180, 225))
    rng = np.random.default_rng(seed)
    empty = render(model, pose, [], rng)
    with_face = render(model, pose, [face], rng)
    start = clock.now()
    shown: dict[str, float] = {}

    def frame(t: float) -> np.ndarray:
        if t - start < appear_s:
            return empty
        shown.setdefault("t", t)
        return with_face

    camera = FakeCamera("wide", frame, clock, fps=25.0)
    mic = FakeMicrophone(np.zeros((16000 * 30, 2), np.float32), 16000, 0.02, clock)
    one_cam = replace(cfg, cameras=(cam,))
    agent = Agent(one_cam)
    drive = agent.drive
    assert drive is not None
    table = ActuatorTable.from_config(cfg)
    eye = table.index("eye_yaw_left")
    first: dict[str, float] = {}
    with BoardEmulator(table, cfg.control_period_s, seed=seed) as emu, \
            DetectorPool(one_cam, workers=1) as pool:
        link = SerialLink(table, replace(cfg.board, port=emu.port))

        loop = ControlLoop(link, table, clock, cfg.control_period_s, agent.cycle)

        side = math.copysign(1.0, azimuth_rad)

        def watch(state: LoopState, sent: JointCommand) -> None:
            if "t" not in shown:
                first["eye0"] = sent.targets_rad[eye]  # where the idle gaze holds the eye
                return
            decision = drive.decision
            moved = (sent.targets_rad[eye] - first.get("eye0", 0.0)) * side
            if "t" not in first and decision is not None and decision.gaze.kind == "person" \
                    and moved > 1e-3:
                first["t"] = clock.now()
                loop.stop()

        loop.on_cycle = watch
        stop = threading.Event()
        camera.open()
        mic.open()
        worker = threading.Thread(target=perceive, args=(agent, {"wide": camera}, mic, clock,
                                                         stop, pool), daemon=True)
        worker.start()
        try:
            loop.run(cycles=int((appear_s + 3.0) / cfg.control_period_s), shutdown=False)
        finally:
            stop.set()
            worker.join(timeout=2.0)
    if "t" not in first or "t" not in shown:
        return None
    return first["t"] - shown["t"]


def bench_latency(cfg: RobotConfig, trials: int = 5) -> dict:
    azimuths = np.linspace(-0.35, 0.35, max(1, trials))
    lat = [one_trial(cfg, float(a) if abs(a) > 0.05 else 0.1, seed=i)
           for i, a in enumerate(azimuths)]
    found = [x * 1e3 for x in lat if x is not None]
    return {"trials": len(lat), "found": len(found),
            "latency_ms": [round(x, 1) for x in found],
            "median_ms": float(np.median(found)) if found else None,
            "max_ms": max(found) if found else None, "goal_ms": 40.0, "goal_max_ms": 60.0}


def lines(r: dict) -> list[str]:
    med = "n/a" if r["median_ms"] is None else f"{r['median_ms']:.0f} ms"
    mx = "n/a" if r["max_ms"] is None else f"{r['max_ms']:.0f} ms"
    return [f"face appearing -> first eye command towards it ({r['found']}/{r['trials']} "
            f"trials): median {med}, max {mx} (goal: median <= {r['goal_ms']:.0f} ms, max <= "
            f"{r['goal_max_ms']:.0f} ms); all: "
            f"{r['latency_ms']}"]
