"""``robotinho detect PATH``: face detection on an image or a video, as one camera sees it."""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from app.errors import UserError
from config import RobotConfig

if TYPE_CHECKING:
    import numpy as np

    from perception.face_measurement import FacePerception
    from perception.faces import Detection
    from perception.measurements import FaceMeasurement

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".ppm", ".pgm"}


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("detect", help="face detection on an image or a video file")
    p.add_argument("path", metavar="PATH", help="an image or a video file")
    p.add_argument("--camera", default="wide", help="which camera's lens and settings (wide)")
    p.add_argument("--detector", choices=("yunet", "haar"), default=None,
                   help="override the configured detector")
    p.add_argument("--json", action="store_true", help="JSON on stdout")
    p.add_argument("--out", metavar="FILE", help="write the annotated image or video here")
    p.set_defaults(run=run)
    return p


def face_json(det: Detection, m: FaceMeasurement) -> dict:
    return {"x": det.x_px, "y": det.y_px, "w": det.w_px, "h": det.h_px, "score": det.score,
            "azimuth_rad": m.azimuth_rad, "elevation_rad": m.elevation_rad,
            "range_m": m.range_m}


def annotate(image: np.ndarray, dets: list[Detection], ms: list[FaceMeasurement]) -> np.ndarray:
    """The image with each face's box, score, bearing and range drawn on it."""
    import cv2

    out = image.copy()
    for det, m in zip(dets, ms):
        x, y, w, h = (round(v) for v in (det.x_px, det.y_px, det.w_px, det.h_px))
        cv2.rectangle(out, (x, y), (x + w, y + h), (0, 255, 0), 2)
        label = (f"{det.score:.2f} az {math.degrees(m.azimuth_rad):+.1f} el "
                 f"{math.degrees(m.elevation_rad):+.1f} {m.range_m:.2f} m")
        cv2.putText(out, label, (x, max(12, y - 6)), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                    (0, 255, 0), 1, cv2.LINE_AA)
    return out


def _perception(cfg: RobotConfig, camera: str, detector: str | None,
                size: tuple[int, int]) -> FacePerception:
    from perception.face_measurement import FacePerception
    from perception.faces import DetectorError, make_detector

    try:
        cam = cfg.camera(camera)
    except KeyError:
        names = ", ".join(c.name for c in cfg.cameras)
        raise UserError(f"--camera {camera}: no such camera (have: {names})") from None
    if cam.calibration_file is None and tuple(cam.resolution_px) != size:
        cam = replace(cam, resolution_px=size)  # the picture spans the lens's field of view
    try:
        det = make_detector(cfg.faces, cam, detector)
    except DetectorError as exc:
        raise UserError(str(exc)) from None
    return FacePerception(cfg, cam, detector=det)


def run(args: argparse.Namespace, cfg: RobotConfig) -> int:
    path = Path(args.path)
    if not path.is_file():
        raise UserError(f"{path}: no such file")
    if path.suffix.lower() in IMAGE_SUFFIXES:
        return _image(args, cfg, path)
    return _video(args, cfg, path)


def _image(args: argparse.Namespace, cfg: RobotConfig, path: Path) -> int:
    import cv2

    from perception.camera import Frame

    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise UserError(f"{path}: not an image OpenCV can read")
    fp = _perception(cfg, args.camera, args.detector, (image.shape[1], image.shape[0]))
    dets, ms = fp.measure_frame(Frame(fp.camera.name, 0.0, 0, image))
    if args.out and not cv2.imwrite(args.out, annotate(image, dets, ms)):
        raise UserError(f"--out {args.out}: cannot write the image")
    data = {"faces": [face_json(d, m) for d, m in zip(dets, ms)]}
    if args.json:
        print(json.dumps(data))
    else:
        print(f"{path}: {len(dets)} faces ({fp.detector.name}, camera {fp.camera.name})")
        for f in data["faces"]:
            print(f"  box {f['x']:.0f},{f['y']:.0f} {f['w']:.0f}x{f['h']:.0f} score "
                  f"{f['score']:.2f}  azimuth {math.degrees(f['azimuth_rad']):+.1f} deg, "
                  f"elevation {math.degrees(f['elevation_rad']):+.1f} deg, {f['range_m']:.2f} m")
    return 0


def _video(args: argparse.Namespace, cfg: RobotConfig, path: Path) -> int:
    import cv2

    from hardware.clock import VirtualClock
    from perception.camera import CameraError, FakeCamera

    clock = VirtualClock()
    try:
        source = FakeCamera.from_video(args.camera, path, clock)
    except CameraError:
        raise UserError(f"{path}: not an image or a video OpenCV can read") from None
    writer = None
    fp = None
    frames = faces = 0
    with source:
        while (frame := source.read()) is not None:
            if fp is None:
                h, w = frame.image.shape[:2]
                fp = _perception(cfg, args.camera, args.detector, (w, h))
                if args.out:
                    writer = cv2.VideoWriter(args.out, cv2.VideoWriter_fourcc(*"mp4v"),
                                             source.fps, (w, h))
                    if not writer.isOpened():
                        raise UserError(f"--out {args.out}: cannot write a video there")
            dets, ms = fp.measure_frame(frame)
            frames += 1
            faces += len(dets)
            if writer is not None:
                writer.write(annotate(frame.image, dets, ms))
            if args.json:
                print(json.dumps({"frame": frame.index, "t_s": frame.stamp_s,
                                  "faces": [face_json(d, m) for d, m in zip(dets, ms)]}))
    if writer is not None:
        writer.release()
    if frames == 0:
        raise UserError(f"{path}: no frames could be read")
    if not args.json:
        print(f"{path}: {frames} frames, {faces} faces")
    return 0
