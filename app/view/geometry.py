"""The view's geometry, pure: a face's track by distance, the narrow camera's field as a
polygon in the wide image, an uncertainty ellipsoid from a covariance, and rotations as
quaternions (the form Foxglove's scene takes)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from gaze.kinematics import Pose
from perception.camera_model import CameraModel

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]  # x, y, z, w
TRACK_MATCH_M = 0.8  # a face measured farther than this from every track belongs to none


def nearest_track(tracks: Mapping[int, Vec3], position_m: Sequence[float],
                  within_m: float = TRACK_MATCH_M) -> int | None:
    """The id of the track nearest ``position_m`` within ``within_m`` (None: none that near),
    the face a box shows as the video labels it."""
    best, dist = None, within_m
    for tid, p in tracks.items():
        d = math.dist(p, position_m)
        if d < dist:
            best, dist = tid, d
    return best


def field_in_image(inner: CameraModel, inner_pose: Pose, outer: CameraModel, outer_pose: Pose,
                   depth_m: float = 3.0, samples: int = 8) -> list[tuple[float, float]]:
    """The border of camera ``inner``'s image as seen by camera ``outer``: points of the
    inner image's edge at ``depth_m`` along its rays, projected into the outer image (pixels,
    a closed loop's points in order); empty when the border lies behind the outer camera."""
    w, h = inner.width_px - 1.0, inner.height_px - 1.0
    t = np.linspace(0.0, 1.0, samples, endpoint=False)
    us = np.concatenate([t * w, np.full(samples, w), (1 - t) * w, np.zeros(samples)])
    vs = np.concatenate([np.zeros(samples), t * h, np.full(samples, h), (1 - t) * h])
    rays = inner.pixel_to_ray(us, vs)  # (N, 3) in the inner camera's body frame
    points = inner_pose.position_m + depth_m * rays @ inner_pose.rotation.T  # global
    local = (points - outer_pose.position_m) @ outer_pose.rotation  # in the outer's frame
    if np.any(local[:, 0] <= 1e-6):
        return []
    px = outer.ray_to_pixel(local)
    return [(float(u), float(v)) for u, v in px]


def quaternion(rotation: np.ndarray) -> Quat:
    """The unit quaternion (x, y, z, w) of a 3x3 rotation matrix."""
    m = np.asarray(rotation, dtype=float)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4)
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = (s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s)
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = ((m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = ((m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s)
    n = math.sqrt(sum(c * c for c in q))
    x, y, z, w = (c / n for c in q)
    return (x, y, z, w) if w >= 0 else (-x, -y, -z, -w)


def ellipsoid(covariance: Sequence[Sequence[float]] | np.ndarray, sigmas: float = 2.0
              ) -> tuple[Vec3, Quat]:
    """The ``sigmas``-sigma ellipsoid of a 3x3 position covariance: its full axis lengths (m)
    and its orientation (the eigenvectors as a rotation), for a scaled sphere."""
    cov = np.asarray(covariance, dtype=float)
    cov = 0.5 * (cov + cov.T)
    values, vectors = np.linalg.eigh(cov)
    if np.linalg.det(vectors) < 0:
        vectors[:, 0] = -vectors[:, 0]
    sx, sy, sz = (2.0 * sigmas * math.sqrt(max(v, 0.0)) for v in values)
    return (sx, sy, sz), quaternion(vectors)


def yaw_quaternion(yaw_rad: float) -> Quat:
    """The rotation by ``yaw_rad`` about the z axis."""
    return (0.0, 0.0, math.sin(yaw_rad / 2), math.cos(yaw_rad / 2))


def direction_quaternion(direction: Sequence[float]) -> Quat:
    """A rotation taking the x axis to ``direction`` (for an arrow along it)."""
    d = np.asarray(direction, dtype=float)
    n = float(np.linalg.norm(d))
    if n < 1e-12:
        return (0.0, 0.0, 0.0, 1.0)
    d = d / n
    yaw = math.atan2(d[1], d[0])
    pitch = -math.asin(max(-1.0, min(1.0, d[2])))  # positive pitch tilts x down (REP-103)
    cy, sy, cp, sp = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(pitch / 2), math.sin(pitch / 2)
    return (-sy * sp, cy * sp, sy * cp, cy * cp)
