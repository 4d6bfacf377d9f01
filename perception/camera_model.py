"""Camera geometry: intrinsics from the field of view or an OpenCV calibration, pixel <-> ray,
and rays turned into bearings in the global frame through the camera's pose.

Rays are given in the camera's body frame (REP-103: x along the optical axis, y left, z up);
OpenCV's optical frame (x right, y down, z forward) is used only inside the OpenCV calls.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

from config.schema import Camera


class CalibrationError(Exception):
    """A calibration file that cannot be read: the message names the file and the key."""


@dataclass(frozen=True)
class CameraModel:
    """Pinhole intrinsics with distortion (``dist`` empty: none) for one camera."""

    name: str
    width_px: int
    height_px: int
    camera_matrix: np.ndarray
    dist: np.ndarray

    @property
    def fx(self) -> float:
        return float(self.camera_matrix[0, 0])

    @property
    def fy(self) -> float:
        return float(self.camera_matrix[1, 1])

    @classmethod
    def from_config(cls, cam: Camera) -> CameraModel:
        """From the camera's calibration file if it has one, else from its field of view."""
        if cam.calibration_file is not None:
            return load_calibration(cam.calibration_file, cam.name)
        w, h = cam.resolution_px
        fx = (w / 2.0) / math.tan(cam.hfov_rad / 2.0)
        fy = fx * cam.pixel_aspect
        k = np.array([[fx, 0.0, (w - 1) / 2.0], [0.0, fy, (h - 1) / 2.0], [0.0, 0.0, 1.0]])
        return cls(cam.name, w, h, k, np.zeros(0))

    @cached_property
    def _pinhole(self) -> tuple[float, float, float, float] | None:
        """(fx, fy, cx, cy) as floats for a camera without distortion, else None."""
        if self.dist.size:
            return None
        k = self.camera_matrix
        return float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2])

    @cached_property
    def centre_column_rays(self) -> np.ndarray:
        """The unit rays (h, 3) through the image's centre column (read only): the same for
        every frame, made once per camera (the renderer's background reads them)."""
        h = self.height_px
        rays = self.pixel_to_ray(np.full(h, self.camera_matrix[0, 2]), np.arange(h, dtype=float))
        rays.setflags(write=False)
        return rays

    def pixel_to_ray(self, u: np.ndarray | float, v: np.ndarray | float) -> np.ndarray:
        """Unit rays (N, 3) in the camera body frame through pixels (u, v), undistorted."""
        pinhole = self._pinhole
        if pinhole is not None and isinstance(u, float | int | list | tuple):
            return _pinhole_rays(pinhole, u, v)  # a face's few pixels: floats, no arrays
        pts = np.column_stack([np.ravel(u), np.ravel(v)]).astype(np.float64).reshape(-1, 1, 2)
        if self.dist.size:
            norm = cv2.undistortPoints(pts, self.camera_matrix, self.dist).reshape(-1, 2)
        else:
            k = self.camera_matrix
            norm = np.column_stack([(pts[:, 0, 0] - k[0, 2]) / k[0, 0],
                                    (pts[:, 0, 1] - k[1, 2]) / k[1, 1]])
        rays = np.column_stack([np.ones(len(norm)), -norm[:, 0], -norm[:, 1]])
        return rays / np.linalg.norm(rays, axis=1, keepdims=True)

    def ray_to_pixel(self, rays: np.ndarray) -> np.ndarray:
        """Pixels (N, 2) of rays (N, 3) in the camera body frame (in front of the camera)."""
        rays = np.atleast_2d(np.asarray(rays, dtype=np.float64))
        optical = np.column_stack([-rays[:, 1], -rays[:, 2], rays[:, 0]])
        zero = np.zeros(3)
        px, _ = cv2.projectPoints(optical.reshape(-1, 1, 3), zero, zero, self.camera_matrix,
                                  self.dist if self.dist.size else None)
        return px.reshape(-1, 2)


def _pinhole_rays(pinhole: tuple[float, float, float, float], u: float | Sequence[float],
                  v: float | Sequence[float]) -> np.ndarray:
    """``CameraModel.pixel_to_ray`` without distortion for a few pixels, in float arithmetic
    that rounds as its arrays do (norm: the sum of the three squares in order, then sqrt)."""
    fx, fy, cx, cy = pinhole
    us = (u,) if isinstance(u, float | int) else u
    vs = (v,) if isinstance(v, float | int) else v
    rows = []
    for pu, pv in zip(us, vs, strict=True):
        x = (float(pu) - cx) / fx
        y = (float(pv) - cy) / fy
        n = math.sqrt(1.0 + x * x + y * y)
        rows.append((1.0 / n, -x / n, -y / n))
    return np.array(rows, dtype=np.float64).reshape(-1, 3)


def load_calibration(path: str, name: str = "camera") -> CameraModel:
    """An OpenCV calibration file (YAML or XML from ``cv::FileStorage``): ``camera_matrix``,
    ``distortion_coefficients`` and ``image_width``/``image_height``."""
    fs = cv2.FileStorage(path, cv2.FILE_STORAGE_READ)
    if not fs.isOpened():
        raise CalibrationError(f"calibration {path}: cannot be read as an OpenCV file")
    try:
        k = fs.getNode("camera_matrix").mat()
        if k is None or k.shape != (3, 3):
            raise CalibrationError(f"calibration {path}: camera_matrix: missing or not 3x3")
        dist = fs.getNode("distortion_coefficients").mat()
        dist = np.zeros(0) if dist is None else dist.astype(np.float64).ravel()
        w = int(fs.getNode("image_width").real())
        h = int(fs.getNode("image_height").real())
        if w <= 0 or h <= 0:
            raise CalibrationError(f"calibration {path}: image_width/image_height: missing")
    finally:
        fs.release()
    return CameraModel(name, w, h, k.astype(np.float64), dist)


def bearing_of(rotation: np.ndarray, ray: np.ndarray) -> tuple[float, float]:
    """Azimuth (positive left) and elevation (positive up) in the global frame of a
    camera-frame ray, for a camera whose orientation in the global frame is ``rotation``."""
    d = rotation @ np.asarray(ray, dtype=np.float64)
    return math.atan2(d[1], d[0]), math.atan2(d[2], math.hypot(d[0], d[1]))
