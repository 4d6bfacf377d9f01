"""YuNet on onnxruntime: the same network and decoding as ``cv2.FaceDetectorYN``, about 2.3x
faster on one core than OpenCV's DNN, which is most of the cost of replay.

The 2023mar model declares a fixed 640x640 input, but its graph only reshapes to (1, -1, k)
and resizes by scale factors, so the declared sizes are made symbolic when loading (in the
protobuf's bytes, without the ``onnx`` package); the image
is then padded to a multiple of 32 as OpenCV does. Decoding follows OpenCV's
``FaceDetectorYNImpl::postProcess``: score = sqrt(cls * obj), box centre and log-size per
anchor cell at strides 8, 16 and 32, then OpenCV's own ``NMSBoxes`` on integer boxes.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

STRIDES = (8, 16, 32)
DIVISOR = 32  # the network halves the image five times


# field numbers of onnx.proto3 on the path to the graph's declared shapes
_MODEL_GRAPH = 7  # ModelProto.graph
_GRAPH_INPUT, _GRAPH_OUTPUT, _GRAPH_VALUE_INFO = 11, 12, 13  # GraphProto
_VALUE_TYPE, _TYPE_TENSOR, _TENSOR_SHAPE, _SHAPE_DIM = 2, 1, 2, 1  # ValueInfo ... Dimension
_DIM_PARAM = 2  # TensorShapeProto.Dimension.dim_param (a oneof with dim_value, 1)
_LEN = 2  # the wire type of a length-delimited field


def _varint(data: bytes, i: int) -> tuple[int, int]:
    """The varint at ``data[i:]`` and the index after it."""
    value = shift = 0
    while True:
        b = data[i]
        value |= (b & 0x7F) << shift
        i += 1
        if b < 0x80:
            return value, i
        shift += 7


def _enc_varint(value: int) -> bytes:
    """``value`` (>= 0) as a protobuf varint."""
    out = bytearray()
    while value >= 0x80:
        out.append(value & 0x7F | 0x80)
        value >>= 7
    out.append(value)
    return bytes(out)


def _fields(data: bytes) -> list[tuple[int, int, bytes, bytes]]:
    """The top-level fields of a protobuf message: (number, wire type, the whole field's
    bytes, the payload of a length-delimited field or b"")."""
    out, i = [], 0
    while i < len(data):
        start = i
        key, i = _varint(data, i)
        number, wire = key >> 3, key & 7
        payload = b""
        if wire == 0:
            _, i = _varint(data, i)
        elif wire == 1:
            i += 8
        elif wire == 5:
            i += 4
        elif wire == _LEN:
            n, i = _varint(data, i)
            payload, i = data[i:i + n], i + n
        else:
            raise ValueError(f"protobuf wire type {wire} (groups) is not handled")
        out.append((number, wire, data[start:i], payload))
    return out


def _field(number: int, payload: bytes) -> bytes:
    """A length-delimited field ``number`` holding ``payload``."""
    return _enc_varint(number << 3 | _LEN) + _enc_varint(len(payload)) + payload


def _edit(data: bytes, number: int, change: Callable[[int, bytes], bytes | None]) -> bytes:
    """``data`` with each length-delimited field ``number`` replaced by ``change(k,
    payload)`` (k: its occurrence), or dropped where that gives None; the rest as it was."""
    out, k = [], 0
    for num, wire, raw, payload in _fields(data):
        if num == number and wire == _LEN:
            new = change(k, payload)
            k += 1
            if new is not None:
                out.append(_field(num, new))
        else:
            out.append(raw)
    return b"".join(out)


def _symbolic(value_info: bytes, params: dict[int, str]) -> bytes:
    """A ValueInfoProto of a tensor with its dimensions ``params`` (index -> name) symbolic."""
    def dim(k: int, d: bytes) -> bytes:
        if k not in params:
            return d
        rest = b"".join(raw for num, _, raw, _ in _fields(d) if num > _DIM_PARAM)
        return _field(_DIM_PARAM, params[k].encode()) + rest  # dim_value goes (oneof)
    return _edit(value_info, _VALUE_TYPE, lambda _, t: _edit(
        t, _TYPE_TENSOR, lambda _, tt: _edit(
            tt, _TENSOR_SHAPE, lambda _, s: _edit(s, _SHAPE_DIM, dim))))


@lru_cache(maxsize=4)
def dynamic_model_bytes(path: str) -> bytes:
    """The model at ``path`` with its input and output sizes made symbolic, edited in the
    protobuf's wire format (importing ``onnx`` for it costs 14 MiB of the process)."""
    def graph(_: int, g: bytes) -> bytes:
        g = _edit(g, _GRAPH_INPUT, lambda k, v: _symbolic(v, {2: "height", 3: "width"})
                  if k == 0 else v)
        g = _edit(g, _GRAPH_OUTPUT, lambda _, v: _symbolic(v, {1: "anchors"}))
        # inferred for 640x640; onnxruntime infers them again
        return _edit(g, _GRAPH_VALUE_INFO, lambda _, v: None)
    return _edit(Path(path).read_bytes(), _MODEL_GRAPH, graph)


def padded(size_px: int) -> int:
    """``size_px`` rounded up to the network's divisor, as OpenCV pads."""
    return ((size_px - 1) // DIVISOR + 1) * DIVISOR


def blob(image: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """The BGR image as the network's input: float NCHW, zero-padded bottom and right; in
    ``out`` (float32, of the padded shape, any content) if given, which saves a fresh array
    of a few MiB, and its page faults, per frame."""
    h, w = image.shape[:2]
    shape = (1, 3, padded(h), padded(w))
    if out is None:
        out = np.zeros(shape, np.float32)
    else:
        if out.shape != shape or out.dtype != np.float32:
            raise ValueError(f"blob buffer {out.shape} {out.dtype}, not {shape} float32")
        out[0, :, h:, :] = 0.0  # the padding, whatever an image of another size left there
        out[0, :, :h, w:] = 0.0
    # the pixels' channels apart by OpenCV's transpose of the (pixel, channel) matrix, then
    # into the planes as float: a quarter faster than numpy's strided copy of the channels
    planes = cv2.transpose(np.ascontiguousarray(image).reshape(h * w, 3))
    out[0, :, :h, :w] = planes.reshape(3, h, w)
    return out


def decode(outputs: dict[str, np.ndarray], pad_w: int, pad_h: int,
           score_threshold: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Boxes (x, y, w, h in input pixels), scores and landmarks (five x, y pairs: right eye,
    left eye, nose tip, right and left mouth corner, in input pixels) of the anchors over the
    threshold."""
    boxes, scores, marks = [], [], []
    # a score sqrt(p) >= t needs p >= t^2 but for rounding, and clipping only lowers a
    # positive product, so every face's anchor has its raw cls * obj over 0.99 t^2: its
    # exact score is then taken of these few anchors alone
    bound = 0.99 * score_threshold * score_threshold if score_threshold > 0.0 else None
    for stride in STRIDES:
        cols, rows = pad_w // stride, pad_h // stride
        cls = outputs[f"cls_{stride}"].reshape(-1)
        assert rows * cols == cls.size, "YuNet output does not match the input size"
        obj = outputs[f"obj_{stride}"].reshape(-1)
        if bound is None:
            cand = np.arange(cls.size)
        else:
            cand = np.flatnonzero(cls * obj >= bound)
            if cand.size == 0:
                continue
        score = np.sqrt(np.clip(cls[cand], 0.0, 1.0) * np.clip(obj[cand], 0.0, 1.0))
        hit = score >= score_threshold
        keep = cand[hit]
        if keep.size == 0:
            continue
        r, c = np.divmod(keep, cols)
        cell = np.stack([c, r], axis=1)  # (column, row) of each anchor
        bbox = outputs[f"bbox_{stride}"].reshape(-1, 4)[keep]
        centre = (cell + bbox[:, :2]) * stride
        size = np.exp(bbox[:, 2:]) * stride
        boxes.append(np.concatenate([centre - size / 2.0, size], axis=1))
        scores.append(score[hit])
        kps = outputs[f"kps_{stride}"].reshape(-1, 10)[keep]
        marks.append((kps + np.tile(cell, 5)) * stride)  # (column, row) under each x, y
    if not boxes:
        return (np.zeros((0, 4), np.float32), np.zeros(0, np.float32),
                np.zeros((0, 10), np.float32))
    return (np.concatenate(boxes).astype(np.float32),
            np.concatenate(scores).astype(np.float32),
            np.concatenate(marks).astype(np.float32))


def nms(boxes: np.ndarray, scores: np.ndarray, score_threshold: float,
        nms_threshold: float, top_k: int) -> np.ndarray:
    """Indices kept by OpenCV's ``NMSBoxes`` on the integer boxes, best first."""
    if len(boxes) <= 1:
        return np.arange(len(boxes))
    if np.isfinite(boxes).all():  # truncated toward zero, as int() does, all at once
        rects = [tuple(r) for r in boxes.astype(np.int64).tolist()]
    else:  # int() raises on a box that is not finite, as it should
        rects = [tuple(int(v) for v in b) for b in boxes]
    keep = cv2.dnn.NMSBoxes(rects, scores.tolist(), score_threshold, nms_threshold,
                            1.0, top_k)
    return np.asarray(keep, dtype=int).reshape(-1)


class YuNetSession:
    """One onnxruntime session of YuNet, on one thread so that results are reproducible and
    the detector pool decides how many cores detection uses."""

    def __init__(self, model_path: str | Path, score_threshold: float,
                 nms_threshold: float, top_k: int) -> None:
        import onnxruntime as ort

        options = ort.SessionOptions()
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        # no memory pattern: it plans and keeps a block per input size on top of the arena
        # (37 MiB less over the four sessions of a simulation's pool, as fast)
        options.enable_mem_pattern = False
        self._session = ort.InferenceSession(dynamic_model_bytes(str(model_path)), options,
                                             providers=["CPUExecutionProvider"])
        self._input = self._session.get_inputs()[0].name
        self._names = [o.name for o in self._session.get_outputs()]
        self.score_threshold = score_threshold
        self.nms_threshold = nms_threshold
        self.top_k = top_k
        # the input buffer of the largest image so far (the camera's whole frame, every
        # full_every-th frame): a fresh one of its MiB costs page faults; a region's crop
        # is small and varies in size, so its input is a fresh array
        self._blob: np.ndarray | None = None

    def detect(self, image: np.ndarray) -> np.ndarray:
        """Rows of (x, y, w, h, 5 landmarks as x, y, score) in the pixels of ``image``, as
        FaceDetectorYN gives."""
        h, w = image.shape[:2]
        kept = self._blob
        if kept is not None and kept.shape[2:] == (padded(h), padded(w)):
            x = blob(image, kept)  # onnxruntime reads its input only while it runs
        else:
            x = blob(image)
            if kept is None or x.size > kept.size:
                self._blob = x
        values = self._session.run(self._names, {self._input: x})
        boxes, scores, marks = decode(dict(zip(self._names, values)), x.shape[3], x.shape[2],
                                      self.score_threshold)
        keep = nms(boxes, scores, self.score_threshold, self.nms_threshold, self.top_k)
        return np.concatenate([boxes[keep], marks[keep], scores[keep, None]], axis=1)
