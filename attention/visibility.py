"""What a camera can see at one moment: its viewing frustum and range in the global frame.

The belief counts a missed detection against a person only when that person's predicted
position lies inside a view the detector looked at; people outside every view keep their
track with growing uncertainty (the paper's belief about people out of the field of view).
"Inside" keeps ``margin_m`` from the frustum's sides: a face whose centre is just inside the
image is cut off by its edge and cannot be expected to be detected. Nor can a face right
behind a nearer person (``hidden_behind``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from config.schema import Camera, RobotConfig
from gaze.kinematics import GazeAngles, Pose, camera_pose

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]


@dataclass(frozen=True)
class CameraView:
    """One camera's view at ``stamp_s``: orientation (camera frame -> global, REP-103 body
    frame with x the optical axis), optical centre, full fields of view, detection range,
    and the margin a face's centre keeps from the frustum's sides to be seen whole."""

    camera: str
    stamp_s: float
    rotation: Mat3
    origin_m: Vec3
    hfov_rad: float
    vfov_rad: float
    max_range_m: float
    margin_m: float = 0.0

    def local(self, point_m: Sequence[float]) -> Vec3:
        """``point_m`` (global) in the camera's frame."""
        r, o = self.rotation, self.origin_m
        dx, dy, dz = point_m[0] - o[0], point_m[1] - o[1], point_m[2] - o[2]
        return (r[0][0] * dx + r[1][0] * dy + r[2][0] * dz,
                r[0][1] * dx + r[1][1] * dy + r[2][1] * dz,
                r[0][2] * dx + r[1][2] * dy + r[2][2] * dz)

    def sees(self, point_m: Sequence[float]) -> bool:
        """True if ``point_m`` lies in front of the camera, inside the pinhole frustum less the
        margin (|y| + m <= x tan(hfov/2), |z| + m <= x tan(vfov/2)), within ``max_range_m``."""
        x, y, z = self.local(point_m)
        if not x > 0.0 or x * x + y * y + z * z > self.max_range_m**2:
            return False
        m = self.margin_m
        return (abs(y) + m <= x * math.tan(0.5 * self.hfov_rad)
                and abs(z) + m <= x * math.tan(0.5 * self.vfov_rad))

    def sees_many(self, points_m: np.ndarray) -> np.ndarray:
        """``sees`` for an (N, 3) array of global points: a boolean array (N,)."""
        pts = np.asarray(points_m, dtype=float).reshape(-1, 3)
        loc = (pts - np.asarray(self.origin_m)) @ np.asarray(self.rotation)
        x = loc[:, 0]
        m = self.margin_m
        tans = np.array((math.tan(0.5 * self.hfov_rad), math.tan(0.5 * self.vfov_rad)))
        with np.errstate(invalid="ignore"):
            return ((x > 0.0)
                    & (np.einsum("ij,ij->i", loc, loc) <= self.max_range_m**2)
                    & (np.abs(loc[:, 1:]) + m <= x[:, None] * tans).all(axis=1))


def hidden_behind(points_m: np.ndarray, origin_m: Sequence[float], occluders: np.ndarray,
                  radius_m: float) -> np.ndarray:
    """For (N, 3) points seen from ``origin_m``: whether one of the points marked in
    ``occluders`` stands nearer and within ``radius_m`` of the line of sight, at its own
    distance (a head in front hides a face behind it). A boolean array (N,)."""
    rel = np.asarray(points_m, dtype=float).reshape(-1, 3) - np.asarray(origin_m, dtype=float)
    idx = np.flatnonzero(occluders)
    if len(rel) < 2 or idx.size == 0:
        return np.zeros(len(rel), dtype=bool)
    dist = np.sqrt(np.add.reduce(rel * rel, axis=1))  # np.linalg.norm's sum, without its checks
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = rel / dist[:, None]
        cos = unit @ unit[idx].T  # (N, occluders): cosine of the angle between the two
        near = dist[idx]
        cos_limit = near / np.sqrt(near * near + radius_m * radius_m)  # the radius's angle
        nearer = near[None, :] < dist[:, None]
        return (nearer & (cos > cos_limit[None, :])).any(axis=1)


@lru_cache(maxsize=32)
def fields_of_view(cam: Camera) -> tuple[float, float]:
    """Horizontal and vertical full field of view (rad) of ``cam``: from its calibration's
    focal lengths if it has one, else hfov from config and vfov from the resolution and
    pixel aspect (fy = fx * pixel_aspect)."""
    w, h = cam.resolution_px
    if cam.calibration_file is not None:
        from perception.camera_model import CameraModel

        model = CameraModel.from_config(cam)
        return (2.0 * math.atan(0.5 * model.width_px / model.fx),
                2.0 * math.atan(0.5 * model.height_px / model.fy))
    fx = 0.5 * w / math.tan(0.5 * cam.hfov_rad)
    fy = fx * cam.pixel_aspect
    return cam.hfov_rad, 2.0 * math.atan(0.5 * h / fy)


def camera_view(cfg: RobotConfig, camera: str | Camera, angles: GazeAngles,
                stamp_s: float) -> CameraView:
    """The view of ``camera`` (a name or its record) with the gaze joints at ``angles``,
    as it was at ``stamp_s``; range and margin from ``cfg.attention.belief``."""
    cam = cfg.camera(camera) if isinstance(camera, str) else camera
    return pose_view(cfg, cam, camera_pose(cfg.kinematics, cam, angles), stamp_s)


def pose_view(cfg: RobotConfig, cam: Camera, pose: Pose, stamp_s: float) -> CameraView:
    """``camera_view`` of ``cam`` at ``pose`` (the camera's, found already: a frame's)."""
    hfov, vfov = fields_of_view(cam)
    rot = tuple(map(tuple, pose.rotation.tolist()))
    origin = tuple(pose.position_m.tolist())
    belief = cfg.attention.belief
    return CameraView(cam.name, stamp_s, rot, origin, hfov, vfov,  # type: ignore[arg-type]
                      belief.max_view_range_m, belief.view_margin_m)
