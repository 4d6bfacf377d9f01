"""The replay's shortcuts against the straightforward computations they stand for: the
chunk parser, the camera images read without their JSON, rays of a pinhole camera in
floats, a frame's view from its pose, the camera turn's kept inverse, the batched sink."""

from __future__ import annotations

import base64
import io
import json
import struct
import threading
from pathlib import Path

import numpy as np
import pytest
from mcap.data_stream import ReadDataStream
from mcap.reader import breakup_chunk
from mcap.records import Chunk

from app.logs.messages import JointsMsg, decode
from app.logs.reader import LogReader, _chunk_records, _decode, _parses_as_json
from app.logs.writer import LogWriter
from app.runtime.sinks import QueuedSink, Sinks
from attention.visibility import camera_view, pose_view
from config import RobotConfig
from gaze.kinematics import GazeAngles, camera_pose
from perception.camera_model import CameraModel
from perception.face_measurement import CameraTurn, rotation_homography

ROOT = Path(__file__).resolve().parents[1]


def _chunks(path: Path) -> list[Chunk]:
    reader = LogReader(path)
    out = []
    with open(path, "rb") as f:
        for unit in reader._units:
            f.seek(unit.offset + 1)
            (length,) = struct.unpack("<Q", f.read(8))
            out.append(Chunk.read(ReadDataStream(io.BytesIO(f.read(length)))))
    return out


@pytest.fixture(scope="module")
def small_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("log") / "run.mcap"
    rng = np.random.default_rng(3)
    with LogWriter(path, (ROOT / "config" / "robotinho.yaml").read_text()) as log:
        for i in range(30):
            log.image("wide", 0.04 * i, rng.integers(0, 255, (48, 64, 3), dtype=np.uint8))
            log.joints(0.04 * i, ["eye_yaw", "neck_yaw"], [0.01 * i, -0.02 * i])
    return path


def test_chunk_records_are_mcaps(small_log: Path) -> None:
    chunks = _chunks(small_log)
    assert chunks
    for chunk in chunks:
        assert _chunk_records(chunk, validate_crc=True) == breakup_chunk(chunk, True)


def test_a_chunk_that_does_not_fit_its_bytes_reads_as_mcap_reads_it(small_log: Path) -> None:
    chunk = _chunks(small_log)[0]
    raw = breakup_chunk(chunk)
    assert raw
    for cut in (5, 30, 200):  # the records' bytes cut short, uncompressed
        from mcap.stream_reader import get_chunk_data_stream

        stream, size = get_chunk_data_stream(chunk)
        short = Chunk(chunk.message_start_time, chunk.message_end_time, size - cut, 0, "",
                      stream.read(size)[:size - cut])
        try:
            expected = breakup_chunk(short)
        except Exception as exc:  # mcap's error must come out the same
            with pytest.raises(type(exc)):
                _chunk_records(short)
        else:
            assert _chunk_records(short) == expected


def _image_json(b64: str, **extra: object) -> bytes:
    body = {"timestamp": {"sec": 1, "nsec": 5}, "frame_id": "wide", "data": b64,
            "format": "jpeg", **extra}
    return json.dumps(body, separators=(",", ":")).encode()


@pytest.mark.parametrize("data", [
    _image_json(base64.b64encode(bytes(range(256)) * 3).decode()),
    _image_json(base64.b64encode(b"ab").decode()),  # padded
    _image_json(""),
    _image_json("QUJD\nREVG"),  # not strict base64: the JSON path
    _image_json("QUJ/"),
    _image_json("QUJ/").replace(b"/", b"\\/"),  # an escape: the JSON path
    _image_json("QUJD", extra=1),  # another layout
    json.dumps({"timestamp": {"sec": 1, "nsec": 5}, "frame_id": "wide", "data": "QUJD",
                "format": "jpeg"}).encode(),  # spaces
])
def test_images_decode_as_their_json_says(data: bytes) -> None:
    expected = decode("foxglove.CompressedImage", json.loads(data), decode_images=False)
    got = _decode("foxglove.CompressedImage", data, decode_images=False)
    assert got.jpeg.tobytes() == expected.jpeg.tobytes()
    assert got.jpeg.dtype == expected.jpeg.dtype
    assert _parses_as_json(data)


@pytest.mark.parametrize("data", [
    _image_json("QUJD").replace(b"QUJD", b"QU\x01D"),  # a control character
    _image_json("QUJD").replace(b"QUJD", b'QU"D'),
    _image_json("QUJD").replace(b'"sec":1', b'"sec":01'),  # not a JSON number
    _image_json("QUJD")[:-1],
])
def test_a_bad_image_message_fails_as_json_fails(data: bytes) -> None:
    with pytest.raises(ValueError):
        json.loads(data)
    with pytest.raises(ValueError):
        _parses_as_json(data)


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


def test_message_indexes_read_as_mcap_reads_them() -> None:
    from mcap.records import MessageIndex

    from app.logs.reader import _message_index

    whole = struct.pack("<HI", 3, 32) + struct.pack("<QQQQ", 5, 0, 9, 120)
    for body in (whole, whole[:-16] + b"\x00" * 3, struct.pack("<HI", 3, 0), whole[:4]):
        try:
            expected = MessageIndex.read(ReadDataStream(io.BytesIO(body)))
        except Exception as exc:
            with pytest.raises(type(exc)):
                _message_index(body, ReadDataStream(io.BytesIO(body)))
        else:
            assert _message_index(body, ReadDataStream(io.BytesIO(body))) == expected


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
