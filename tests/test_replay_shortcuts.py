"""The replay's shortcuts against the straightforward computations they stand for: rays of
a pinhole camera in floats, a frame's view from its pose, the camera turn's kept inverse,
the face's range, the batched sink; and a log read as the writer wrote it."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest

from app.logs.messages import JointsMsg
from app.logs.reader import LogReader
from app.logs.writer import LogWriter
from app.runtime.sinks import QueuedSink, Sinks
from attention.visibility import camera_view, pose_view
from config import RobotConfig
from gaze.kinematics import GazeAngles, camera_pose
from perception.camera_model import CameraModel
from perception.face_measurement import CameraTurn, rotation_homography

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def small_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("log") / "run.mcap"
    rng = np.random.default_rng(3)
    with LogWriter(path, (ROOT / "config" / "robotinho.yaml").read_text()) as log:
        for i in range(30):
            log.image("wide", 0.04 * i, rng.integers(0, 255, (48, 64, 3), dtype=np.uint8))
            log.joints(0.04 * i, ["eye_yaw", "neck_yaw"], [0.01 * i, -0.02 * i])
    return path


def test_the_log_reads_as_mcap_and_json_read_it(small_log: Path) -> None:
    reader = LogReader(small_log)
    got = list(reader.messages(decode_images=False))
    assert reader.damage is None and len(got) == 60
    for msg in got:
        if isinstance(msg.payload, JointsMsg):
            assert msg.payload.positions_rad == tuple(float(p) for p in msg.payload.positions_rad)
        else:
            assert msg.payload.decode().shape == (48, 64, 3)


def test_pinhole_rays_in_floats_are_the_arrays(cfg: RobotConfig) -> None:
    rng = np.random.default_rng(0)
    for cam in cfg.cameras:
        model = CameraModel.from_config(cam)
        u = rng.uniform(-50, model.width_px + 50, 500)
        v = rng.uniform(-50, model.height_px + 50, 500)
        arrays = model.pixel_to_ray(u, v)  # an array: the general path
        for k in range(len(u)):
            assert np.array_equal(model.pixel_to_ray(float(u[k]), float(v[k])), arrays[k:k + 1])
        pair = model.pixel_to_ray([float(u[0]), float(u[1])], [float(v[0]), float(v[0])])
        assert np.array_equal(pair, model.pixel_to_ray(u[:2], np.array([v[0], v[0]])))
        assert np.array_equal(model.pixel_to_ray(3, 4), model.pixel_to_ray(np.array([3]), 4))


def test_a_view_from_a_frames_pose_is_camera_view(cfg: RobotConfig) -> None:
    q = GazeAngles(neck_yaw_rad=0.3, neck_pitch_rad=-0.1, spine_yaw_rad=0.05, eye_yaw_rad=0.02)
    for cam in cfg.cameras:
        pose = camera_pose(cfg.kinematics, cam, q)
        assert pose_view(cfg, cam, pose, 1.5) == camera_view(cfg, cam.name, q, 1.5)


def test_the_camera_turn_is_rotation_homography(cfg: RobotConfig) -> None:
    cam = cfg.cameras[0]
    model = CameraModel.from_config(cam)
    turn = CameraTurn(model)
    before = camera_pose(cfg.kinematics, cam, GazeAngles()).rotation
    now = camera_pose(cfg.kinematics, cam, GazeAngles(neck_yaw_rad=0.2)).rotation
    assert turn.step(before) is None
    assert np.array_equal(turn.step(now), rotation_homography(model, before, now))


class _Collect:
    def __init__(self, fail_at: int | None = None) -> None:
        self.got: list[object] = []
        self.fail_at = fail_at
        self.threads: set[str] = set()

    def put(self, record: object) -> None:
        self.threads.add(threading.current_thread().name)
        if len(self.got) == self.fail_at:
            raise RuntimeError("disk full")
        self.got.append(record)

    def close(self) -> None:
        pass


def test_a_batched_queue_loses_and_reorders_nothing() -> None:
    sink = _Collect()
    queued = QueuedSink(sink, "test", capacity=4, batch=7)  # type: ignore[arg-type]
    records = [JointsMsg(float(i), ("a",), (0.0,)) for i in range(100)]
    for r in records:
        queued.put(r)
    queued.close()
    assert sink.got == records and sink.threads == {"sink-test"}


def test_a_batched_queue_raises_the_sinks_error_at_close() -> None:
    sink = _Collect(fail_at=10)
    queued = QueuedSink(sink, "test", batch=4)  # type: ignore[arg-type]
    for i in range(30):
        queued.put(JointsMsg(float(i), ("a",), (0.0,)))
    with pytest.raises(RuntimeError, match="disk full"):
        queued.close()
    assert len(sink.got) == 10


def test_sinks_give_each_record_to_the_sinks_that_take_it() -> None:
    class Joints(_Collect):
        takes = (JointsMsg,)

    every, joints = _Collect(), Joints()
    sinks = Sinks([every, joints])  # type: ignore[list-item]
    record = JointsMsg(0.0, ("a",), (0.0,))
    for _ in range(2):  # the second time from the lookup kept
        sinks.put(record)
        sinks.put("text")  # type: ignore[arg-type]
    assert every.got == [record, "text"] * 2 and joints.got == [record] * 2
    assert sinks.wants(JointsMsg) and sinks.wants(str)
    assert not Sinks([joints]).wants(str)  # type: ignore[list-item]


def test_face_range_is_the_clipped_array_formula(cfg: RobotConfig) -> None:
    import math

    from perception.face_measurement import face_range_m
    from perception.faces import Detection

    model = CameraModel.from_config(cfg.cameras[0])
    rng = np.random.default_rng(5)
    for _ in range(300):
        det = Detection(*rng.uniform(0, 400, 2), *rng.uniform(0.01, 120, 2), 0.9)
        u, v = det.centre_px
        rays = model.pixel_to_ray(np.array([u - det.w_px / 2, u + det.w_px / 2]),
                                  np.array([v, v]))
        alpha = math.acos(float(np.clip(rays[0] @ rays[1], -1.0, 1.0)))
        assert face_range_m(model, det, 0.16) == 0.16 / (2.0 * math.tan(alpha / 2.0))
