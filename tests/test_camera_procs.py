"""A simulation with its cameras on processes (``app.sim.camera_procs``) runs as the one on
threads: the same frames, faces, mouth scores, belief and gaze; a camera process that cannot
load its model is reported at the start."""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from app.sim.camera_procs import CameraProcesses
from app.sim.render import render, render_draws
from app.sim.simulation import Simulation
from app.sim.world import World, load_world
from config import load_config
from gaze.kinematics import camera_pose
from perception.camera_model import CameraModel


def _run(processes: bool, seconds: float = 3.0) -> tuple[list, Simulation]:
    """Every frame pair's image digests, faces and mouth scores, and the run itself."""
    seen: list = []

    def on_frames(t: float, results: list, _decision: object) -> None:
        seen.append((t, [(r.frame.camera, hashlib.sha1(r.frame.image.tobytes()).hexdigest(),
                          r.detections, [m.mouth_activity for m in r.measurements])
                         for r in results]))

    sim = Simulation(load_config(), World(load_world(None)), seed=4, on_frames=on_frames,
                     processes=processes)
    sim.run(seconds)
    return seen, sim


def test_processes_give_the_threads_frames_faces_and_gaze() -> None:
    threads, a = _run(False)
    procs, b = _run(True)
    assert len(threads) > 60 and sum(len(r[2]) for _, rs in threads for r in rs) > 50
    assert procs == threads  # same images (digests), faces and mouth scores, frame by frame
    assert b.log.focus == a.log.focus
    assert [f.estimates for f in b.log.truth_frames] == [f.estimates for f in a.log.truth_frames]


def test_without_a_reader_of_the_images_none_come_back() -> None:
    sim = Simulation(load_config(), World(load_world(None)), seed=4, processes=True)
    sim.run(1.0)
    assert sim.pipeline.counts.frames > 40 and not sim._images


def test_draws_taken_apart_draw_the_same_frame() -> None:
    cfg = load_config()
    world = World(load_world(None))
    sim = Simulation(cfg, world)
    angles = sim.drive.gaze.angles_of(dict.fromkeys(sim.table.names, 0.0))
    for t in (3.0, 7.5):  # someone speaking: a mouth draw per speaking face in view
        people = world.people_at(t)
        for cam in cfg.cameras:
            model = CameraModel.from_config(cam)
            pose = camera_pose(cfg.kinematics, cam, angles)
            a = render(model, pose, people, np.random.default_rng(9))
            draws = render_draws(model, pose, people, np.random.default_rng(9))
            assert np.array_equal(render(model, pose, people, draws), a)


def test_a_camera_process_that_cannot_load_its_model_is_reported(tmp_path: Path) -> None:
    cfg = load_config()
    cfg = replace(cfg, faces=replace(cfg.faces, model_path=str(tmp_path / "none.onnx")))
    sim = Simulation(cfg, World(load_world(None)), processes=True)
    with pytest.raises(Exception, match="none.onnx"):
        sim.run(1.0)


def test_a_camera_process_imports_no_scipy() -> None:
    # what the process imports to draw, detect and follow mouths: SciPy would add about
    # 70 MiB to each of them
    code = ("import sys, app.sim.camera_procs, app.sim.render, perception.faces, "
            "perception.mouth_activity, perception.region_detection; "
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'scipy', 'matplotlib', "
            "'attention', 'filterpy'}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "[]"


def test_a_camera_process_that_ends_mid_run_ends_the_run_in_order() -> None:
    sim: Simulation | None = None

    def on_frames(t: float, _results: list, _decision: object) -> None:
        assert sim is not None and sim._procs is not None
        if t > 1.0 and sim.failure is None:
            os.kill(sim._procs._workers["wide"].process.pid, signal.SIGKILL)

    sim = Simulation(load_config(), World(load_world(None)), seed=4, on_frames=on_frames,
                     processes=True)
    stats = sim.run(6.0)
    assert sim.failure is not None and "camera-wide ended (exit code -9)" in sim.failure
    assert 0.8 / 0.012 < stats.cycles < 2.0 / 0.012  # stopped at once, not after 6 s
    assert stats.controller_errors == 1  # the cycle that found it out


def test_a_camera_process_leaves_ctrl_c_to_the_command() -> None:
    # Ctrl-C in a terminal reaches the whole process group; the command ends the run in
    # order, so its camera processes must go on answering until they are closed
    cfg = load_config()
    procs = CameraProcesses(cfg, {c.name: 1 for c in cfg.cameras}, images=False)
    try:
        procs.wait_ready()
        pid = procs._workers["wide"].process.pid
        os.kill(pid, signal.SIGINT)
        sim = Simulation(cfg, World(load_world(None)))
        angles = sim.drive.gaze.angles_of(dict.fromkeys(sim.table.names, 0.0))
        cam = cfg.camera("wide")
        pose = camera_pose(cfg.kinematics, cam, angles)
        people = World(load_world(None)).people_at(3.0)
        draws = render_draws(CameraModel.from_config(cam), pose, people,
                             np.random.default_rng(1))
        dets, scores = procs.submit("wide", 3.0, pose, people, draws, [], None).result(30)
        assert dets and len(scores) == len(dets)
        assert procs._workers["wide"].process.is_alive()
    finally:
        procs.close()
