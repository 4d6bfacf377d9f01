"""``robotinho bench loop``: the control loop against the emulator over a pty, beside a bare
reference loop in its own process that only sleeps to the same deadlines (the machine's floor).

This machine's scheduler has hiccups of its own, so the loop's figures are read against the
floor measured at the same time. ``--load`` adds a perception-like CPU load (face detection
on camera-sized frames) in a further process. ``--record`` runs the loop a second time while
a log of every cycle's joints and both cameras' frames is written beside it, through the same
queued sink as ``run --record``: the loop's figures with and without it, in one run.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
import tempfile
import threading
from dataclasses import replace
from multiprocessing.connection import Connection
from pathlib import Path

import numpy as np

from app.logs.messages import JointsMsg
from app.runtime.gaze_drive import GazeDrive
from config import RobotConfig
from hardware.clock import MonotonicClock
from hardware.emulators.board_process import EmulatorProcess
from hardware.joints import ActuatorTable, JointCommand
from hardware.loop import ControlLoop, LoopState
from hardware.serial_link import SerialLink


def try_realtime(priority: int = 50) -> bool:
    """SCHED_FIFO for this process where the OS allows it; quietly nothing where not."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return True
    except (AttributeError, PermissionError, OSError):
        return False


def bare_loop(period_s: float, cycles: int, start_at: float) -> dict[str, float]:
    """The floor: sleep to absolute deadlines and do nothing; same skipping rule as the loop."""
    clock = MonotonicClock()
    clock.sleep_until(start_at)
    deadline = clock.now()
    late, missed = [], 0
    for _ in range(cycles):
        clock.sleep_until(deadline)
        wake = clock.now()
        lateness = wake - deadline
        if lateness >= period_s:
            skipped = int(lateness // period_s)
            missed += skipped
            deadline += skipped * period_s
            lateness = wake - deadline
        late.append(lateness)
        deadline += period_s
    arr = np.asarray(late) * 1e3
    return {"lateness_p50_ms": float(np.percentile(arr, 50)),
            "lateness_p99_ms": float(np.percentile(arr, 99)), "missed": missed}


def _floor_process(period_s: float, cycles: int, start_at: float, conn: Connection) -> None:
    try_realtime()
    conn.send(bare_loop(period_s, cycles, start_at))


def _load_process(stop_at: float) -> None:
    import cv2

    cascade = cv2.CascadeClassifier(cv2.data.haarcascades + "haarcascade_frontalface_default.xml")
    rng = np.random.default_rng(0)
    frame = rng.integers(0, 255, (582, 765), dtype=np.uint8)
    clock = MonotonicClock()
    while clock.now() < stop_at:
        cascade.detectMultiScale(frame, 1.1, 3)


class _CameraFeeder:
    """Both cameras' frames at 25 fps into ``sink`` from a thread of their own, as the
    perception thread hands them to the recorder live."""

    def __init__(self, cfg: RobotConfig, sink, fps: float = 25.0) -> None:
        from app.sim.render import render
        from app.sim.world import PersonState
        from gaze.kinematics import GazeAngles, camera_pose
        from perception.camera_model import CameraModel

        rng = np.random.default_rng(0)
        person = PersonState("p", (1.8, 0.2, 1.6), False, 0.15, (150, 180, 225))
        self.images = {c.name: render(CameraModel.from_config(c),
                                      camera_pose(cfg.kinematics, c, GazeAngles()), [person],
                                      rng) for c in cfg.cameras}
        self.sink = sink
        self.period_s = 1.0 / fps
        self.frames = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="cameras", daemon=True)

    def _run(self) -> None:
        from app.logs.messages import ImageMsg

        clock = MonotonicClock()
        deadline = clock.now()
        while not self._stop.is_set():
            for name, image in self.images.items():
                self.sink.put(ImageMsg(name, clock.now(), image))
                self.frames += 1
            deadline += self.period_s
            clock.sleep_until(deadline)

    def __enter__(self) -> _CameraFeeder:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)


def bench_loop(cfg: RobotConfig, cycles: int, load: bool, record: bool = False) -> dict:
    """The loop beside its floor; with ``record``, then the same loop again while a log of
    its joints (every cycle) and both cameras (25 fps) is written beside it (the live view's
    runs: app.bench.view)."""
    result = _bench_loop(cfg, cycles, load, None)
    if not record:
        return result
    with tempfile.TemporaryDirectory() as tmp:
        from app.runtime.sinks import log_sink

        path = Path(tmp) / "loop.mcap"
        sink = log_sink(str(path), None, "monotonic", live=True)
        try:
            with _CameraFeeder(cfg, sink) as cameras:
                recorded = _bench_loop(cfg, cycles, load, sink)
        finally:
            sink.close()
        recorded["record"] = {"log_bytes": path.stat().st_size, "frames": cameras.frames,
                              "dropped": sink.dropped}
    return {**result, "with_record": recorded}


def _bench_loop(cfg: RobotConfig, cycles: int, load: bool, sink) -> dict:
    """One run of both loops side by side; ``sink`` (or None) takes every cycle's joints."""
    period = cfg.control_period_s
    table = ActuatorTable.from_config(cfg)
    emulator = EmulatorProcess.start(table, period)
    ctx = mp.get_context("fork")
    clock = MonotonicClock()
    start_at = clock.now() + 0.5
    duration = cycles * period + 2.0
    parent, child = ctx.Pipe()
    floor = ctx.Process(target=_floor_process, args=(period, cycles, start_at, child),
                        daemon=True)
    loads = []
    try:
        floor.start()
        if load:
            loads = [ctx.Process(target=_load_process, args=(start_at + duration,), daemon=True)
                     for _ in range(2)]
            for proc in loads:
                proc.start()
        realtime = try_realtime()
        link = SerialLink(table, replace(cfg.board, port=emulator.port))
        phase = 2.0 * math.pi / 3.0

        def target(t: float) -> tuple[float, float, float]:
            return (1.5, 1.2 * math.sin(phase * t), 1.0 + 0.2 * math.cos(phase * t))

        drive = GazeDrive(cfg, target)

        def controller(state: LoopState) -> JointCommand | None:
            cmd = drive(state)
            if sink is not None and state.status is not None:  # as Agent.command does
                sink.put(JointsMsg(state.stamp_s, table.names,
                                   tuple(state.status.positions_rad),
                                   None if cmd is None else tuple(cmd.targets_rad)))
            return cmd

        loop = ControlLoop(link, table, clock, period, controller=controller)
        clock.sleep_until(start_at)
        stats = loop.run(cycles=cycles, shutdown=False)
        floor_stats = parent.recv() if parent.poll(duration + 5.0) else {}
    finally:
        for proc in loads:
            proc.terminate()
        floor.join(timeout=5.0)
        emulator.stop()
    s = stats.summary()
    capacity = cfg.board.baud / 10.0 * period
    return {
        "loop": {
            "lateness_p50_ms": s["lateness"]["p50_ms"],
            "lateness_p99_ms": s["lateness"]["p99_ms"],
            "lateness_max_ms": s["lateness"]["max_ms"],
            "missed": s["missed"],
            "work_p99_ms": s["work"]["p99_ms"],
            "work_max_ms": s["work"]["max_ms"],
            "round_trip_p50_ms": s["round_trip"]["p50_ms"],
            "bytes_per_cycle": round(s["bytes_per_cycle"], 1),
            "link_capacity_bytes_per_cycle": int(capacity),
            "status_bytes_per_cycle": round(s["link"].get("bytes_in", 0) / max(1, s["cycles"]), 1),
            "decoder_errors": stats.link_counts.get("bad_crc", 0)
            + stats.link_counts.get("bad_length", 0),
        },
        "floor": floor_stats,
        "cycles": cycles,
        "load": load,
        "realtime": realtime,
    }
