"""YuNet on onnxruntime against YuNet on OpenCV's DNN: the same network, so the same faces."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.bench.detect import _photo, placed_face
from config import RobotConfig
from perception.faces import DetectorError, YuNetDetector, default_yunet_model, make_detector
from perception.yunet_ort import YuNetSession, blob, decode, dynamic_model_bytes, nms, padded

pytest.importorskip("skimage")


def _pairs(cfg: RobotConfig, camera: str) -> tuple[YuNetDetector, YuNetDetector]:
    cam = cfg.camera(camera)
    ort = make_detector(replace(cfg.faces, backend="onnxruntime"), cam)
    cv = make_detector(replace(cfg.faces, backend="opencv"), cam)
    assert isinstance(ort, YuNetDetector) and ort.backend == "onnxruntime"
    assert isinstance(cv, YuNetDetector) and cv.backend == "opencv"
    return ort, cv


@pytest.mark.parametrize("camera", ["wide", "narrow"])
def test_both_backends_find_the_same_boxes(cfg: RobotConfig, camera: str) -> None:
    ort, cv = _pairs(cfg, camera)
    rng = np.random.default_rng(4)
    found = 0
    for face_w in (30, 48, 70, 110, 180, 260):
        for photo in ("astronaut", "camera"):
            frame, _ = placed_face(photo, face_w, 765, 582, rng, _photo("coffee"))
            a, b = ort.detect(frame), cv.detect(frame)
            assert len(a) == len(b)
            for da, db in zip(a, b):
                assert abs(da.x_px - db.x_px) < 0.01 and abs(da.y_px - db.y_px) < 0.01
                assert abs(da.w_px - db.w_px) < 0.01 and abs(da.h_px - db.h_px) < 0.01
                assert abs(da.score - db.score) < 1e-3
                assert len(da.landmarks_px) == len(db.landmarks_px) == 5
                assert np.abs(np.subtract(da.landmarks_px, db.landmarks_px)).max() < 0.01
            found += len(a)
    assert found >= 8  # the comparison is over real detections, not empty lists


def test_two_faces_are_both_kept_and_overlapping_anchors_merged(cfg: RobotConfig) -> None:
    ort, cv = _pairs(cfg, "wide")
    left, _ = placed_face("astronaut", 90, 380, 582, np.random.default_rng(5), _photo("rocket"))
    right, _ = placed_face("camera", 90, 385, 582, np.random.default_rng(6), _photo("rocket"))
    frame = np.concatenate([left, right], axis=1)
    a, b = ort.detect(frame), cv.detect(frame)
    assert len(a) == len(b) == 2
    assert sorted(round(d.x_px) for d in a) == sorted(round(d.x_px) for d in b)


def test_input_is_padded_to_the_networks_divisor() -> None:
    assert [padded(n) for n in (1, 32, 33, 485, 582)] == [32, 32, 64, 512, 608]
    image = np.full((485, 638, 3), 7, np.uint8)
    x = blob(image)
    assert x.shape == (1, 3, 512, 640) and x.dtype == np.float32
    assert x[0, :, :485, :638].min() == 7 and x[0, :, 485:, :].max() == 0


def _blob_formula(image: np.ndarray) -> np.ndarray:
    """The network's input by its definition: zeros, the image's channels as planes."""
    h, w = image.shape[:2]
    out = np.zeros((1, 3, padded(h), padded(w)), np.float32)
    out[0, :, :h, :w] = np.moveaxis(image, 2, 0)
    return out


def test_blob_in_a_reused_buffer_is_the_formulas_after_any_size() -> None:
    rng = np.random.default_rng(3)
    buffers: dict[tuple[int, int], np.ndarray] = {}
    # the same padded size (512 x 640) after a bigger image, a smaller one, a crop (not
    # contiguous); then one without padding, and a 1-pixel image
    for h, w in [(485, 638), (512, 640), (481, 609), (490, 620), (64, 96), (1, 1), (33, 31)]:
        image = rng.integers(0, 256, (h, w, 3), np.uint8)
        if (h, w) == (490, 620):
            image = rng.integers(0, 256, (500, 700, 3), np.uint8)[5:495, 40:660]
        expected = _blob_formula(image)
        key = expected.shape[2:]
        buffer = buffers.setdefault(key, np.full(expected.shape, np.nan, np.float32))
        got = blob(image, buffer)
        assert got is buffer and np.array_equal(got, expected)
        assert np.array_equal(blob(image), expected)
    with pytest.raises(ValueError):
        blob(np.zeros((40, 40, 3), np.uint8), np.zeros((1, 3, 32, 32), np.float32))


def test_a_session_gives_the_same_rows_for_a_size_seen_again(cfg: RobotConfig) -> None:
    session = YuNetSession(default_yunet_model(), 0.7, 0.3, 50)
    face, _ = placed_face("astronaut", 90, 380, 582, np.random.default_rng(5), _photo("rocket"))
    first = session.detect(face)
    h, w = face.shape[:2]
    assert padded(h - 3) == padded(h) and padded(w - 3) == padded(w)
    session.detect(np.full((h - 3, w - 3, 3), 200, np.uint8))  # the same padded size
    session.detect(face[:100, :100])
    assert np.array_equal(session.detect(face), first) and len(first) == 1


def _decode_formula(outputs: dict[str, np.ndarray], pad_w: int, pad_h: int,
                    threshold: float) -> list[np.ndarray]:
    """``decode`` by its definition: every anchor's score, then those over the threshold."""
    boxes, scores, marks = [], [], []
    for stride in (8, 16, 32):
        cols = pad_w // stride
        cls = np.clip(outputs[f"cls_{stride}"].reshape(-1), 0.0, 1.0)
        obj = np.clip(outputs[f"obj_{stride}"].reshape(-1), 0.0, 1.0)
        score = np.sqrt(cls * obj)
        keep = np.flatnonzero(score >= threshold)
        bbox = outputs[f"bbox_{stride}"].reshape(-1, 4)[keep]
        r, c = np.divmod(keep, cols)
        cx, cy = (c + bbox[:, 0]) * stride, (r + bbox[:, 1]) * stride
        w, h = np.exp(bbox[:, 2]) * stride, np.exp(bbox[:, 3]) * stride
        boxes.append(np.stack([cx - w / 2.0, cy - h / 2.0, w, h], axis=1))
        scores.append(score[keep])
        kps = outputs[f"kps_{stride}"].reshape(-1, 10)[keep]
        marks.append((kps + np.tile(np.stack([c, r], axis=1), 5)) * stride)
    return [np.concatenate(x).astype(np.float32) for x in (boxes, scores, marks)]


@pytest.mark.parametrize("threshold", [0.0, 0.3, 0.7, 0.9])
def test_decode_keeps_the_anchors_and_values_of_its_definition(threshold: float) -> None:
    rng = np.random.default_rng(8)
    pad_w, pad_h = 128, 96
    outputs = {}
    for stride in (8, 16, 32):
        n = (pad_w // stride) * (pad_h // stride)
        # scores around every threshold, a few outside 0..1 and NaN, as a network may give
        cls = rng.uniform(-0.2, 1.3, n).astype(np.float32)
        obj = rng.uniform(0.3, 1.1, n).astype(np.float32)
        cls[:3], obj[3:6] = np.nan, -0.5
        near = np.float32(threshold) ** 2  # products right at the threshold's square
        cls[6:9] = np.nextafter(near, 0.0), near, np.nextafter(near, 1.0)
        obj[6:9] = 1.0
        outputs[f"cls_{stride}"] = cls.reshape(1, n, 1)
        outputs[f"obj_{stride}"] = obj.reshape(1, n, 1)
        outputs[f"bbox_{stride}"] = rng.normal(0.0, 1.0, (1, n, 4)).astype(np.float32)
        outputs[f"kps_{stride}"] = rng.normal(0.0, 2.0, (1, n, 10)).astype(np.float32)
    got = decode(outputs, pad_w, pad_h, threshold)
    want = _decode_formula(outputs, pad_w, pad_h, threshold)
    assert len(want[1]) > 5
    for g, w in zip(got, want):
        assert g.dtype == w.dtype and g.shape == w.shape and g.tobytes() == w.tobytes()


def test_decode_places_an_anchor_box_in_input_pixels() -> None:
    pad_w, pad_h = 64, 32
    outputs = {}
    for stride in (8, 16, 32):
        n = (pad_w // stride) * (pad_h // stride)
        outputs[f"cls_{stride}"] = np.zeros((1, n, 1), np.float32)
        outputs[f"obj_{stride}"] = np.zeros((1, n, 1), np.float32)
        outputs[f"bbox_{stride}"] = np.zeros((1, n, 4), np.float32)
        outputs[f"kps_{stride}"] = np.zeros((1, n, 10), np.float32)
    # stride 16: 4 columns x 2 rows; anchor at row 1, column 2 with offset (0.5, 0.25)
    outputs["cls_16"][0, 6, 0] = 0.81
    outputs["obj_16"][0, 6, 0] = 1.0
    outputs["bbox_16"][0, 6] = (0.5, 0.25, np.log(2.0), 0.0)
    outputs["kps_16"][0, 6] = (0.5, 0.25, 1.0, 0.0, 0.0, 1.0, -0.5, 0.5, 1.5, 2.0)
    boxes, scores, marks = decode(outputs, pad_w, pad_h, 0.5)
    assert scores.tolist() == pytest.approx([0.9])
    cx, cy, w, h = (2 + 0.5) * 16, (1 + 0.25) * 16, 32.0, 16.0
    assert boxes.tolist() == [pytest.approx([cx - w / 2, cy - h / 2, w, h])]
    assert marks.tolist() == [pytest.approx(
        [40, 20, 48, 16, 32, 32, 24, 24, 56, 48])]  # (column + dx, row + dy) * stride
    assert decode(outputs, pad_w, pad_h, 0.95)[0].shape == (0, 4)


def test_a_model_file_onnxruntime_cannot_load_is_named(cfg: RobotConfig, tmp_path: Path) -> None:
    bad = tmp_path / "yunet.onnx"
    bad.write_bytes(b"this is not an onnx model")
    with pytest.raises(DetectorError) as info:
        make_detector(replace(cfg.faces, model_path=str(bad)), cfg.camera("wide"))
    assert str(bad) in str(info.value) and "\n" not in str(info.value)


def test_opencv_backend_still_runs_on_a_blank_frame(cfg: RobotConfig) -> None:
    _, cv = _pairs(cfg, "narrow")
    assert cv.detect(np.zeros((582, 765, 3), np.uint8)) == []


def test_the_symbolic_model_is_the_one_onnx_writes() -> None:
    onnx = pytest.importorskip("onnx")
    model = onnx.load(str(default_yunet_model()))
    graph = model.graph
    dims = graph.input[0].type.tensor_type.shape.dim
    dims[2].dim_param, dims[3].dim_param = "height", "width"
    for out in graph.output:
        out.type.tensor_type.shape.dim[1].dim_param = "anchors"
    del graph.value_info[:]
    assert dynamic_model_bytes(str(default_yunet_model())) == model.SerializeToString()


def test_a_session_does_not_import_onnx() -> None:
    code = ("import sys; from perception.faces import default_yunet_model; "
            "from perception.yunet_ort import YuNetSession; "
            "YuNetSession(default_yunet_model(), 0.7, 0.3, 50); "
            "assert 'onnx' not in sys.modules and 'onnxruntime' in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(__file__).parents[1])


def test_nms_truncates_boxes_toward_zero_as_int_does() -> None:
    rng = np.random.default_rng(9)
    boxes = np.concatenate([rng.uniform(-20.0, 40.0, (30, 2)), rng.uniform(5.0, 30.0, (30, 2))],
                           axis=1).astype(np.float32)
    scores = rng.uniform(0.7, 1.0, 30).astype(np.float32)
    rects = [tuple(int(v) for v in b) for b in boxes]
    want = np.asarray(cv2.dnn.NMSBoxes(rects, scores.tolist(), 0.7, 0.3, 1.0, 50)).reshape(-1)
    assert nms(boxes, scores, 0.7, 0.3, 50).tolist() == want.tolist() and len(want) > 2
    boxes[3, 0] = np.inf
    with pytest.raises(OverflowError):
        nms(boxes, scores, 0.7, 0.3, 50)
