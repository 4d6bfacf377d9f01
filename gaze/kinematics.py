"""Forward kinematics of the chain floor -> [legs] -> spine -> neck -> eye -> camera.

Each level sits at its link offset in its parent's frame and turns first in yaw (about its z)
and then in pitch (about the turned y; positive pitch tilts the x axis down). The two eyes
share the pitch; in yaw the left eye turns to ``eye_yaw - vergence / 2`` and the right one to
``eye_yaw + vergence / 2`` (vergence positive: the eyes converge). A camera is
mounted on its eye by an offset and a roll-pitch-yaw rotation. Frames follow REP-103: x
forward, y left, z up; the camera's viewing direction is its x axis.

The tracking errors of a target seen from a camera are its azimuth (yaw error, positive left)
and its depression (pitch error, positive down) in the camera's frame: the angles the chain
must still turn for the image centre to lie on the target. With zero offsets and zero pitch
they reduce to the paper's planar case, target angle minus the sum of the chain's yaw angles.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from config.schema import Camera, Kinematics


@dataclass(frozen=True)
class GazeAngles:
    """The angles of the gaze joints (rad). ``eye_yaw_rad`` is the mean of the eyes' yaws (their
    version) and ``vergence_rad`` the right eye's yaw minus the left one's; the eyes share
    ``eye_pitch_rad``."""

    spine_yaw_rad: float = 0.0
    spine_pitch_rad: float = 0.0
    neck_yaw_rad: float = 0.0
    neck_pitch_rad: float = 0.0
    eye_yaw_rad: float = 0.0
    eye_pitch_rad: float = 0.0
    legs_yaw_rad: float = 0.0
    vergence_rad: float = 0.0

    def eye_yaw(self, eye: str) -> float:
        """The yaw of the ``left`` or ``right`` eye."""
        half = 0.5 * self.vergence_rad
        return self.eye_yaw_rad - half if eye == "left" else self.eye_yaw_rad + half


@dataclass(frozen=True)
class Pose:
    """A rigid transform into the global frame: ``rotation`` (3x3) and ``position_m`` (3)."""

    rotation: np.ndarray
    position_m: np.ndarray

    def to_local(self, point_m: Sequence[float]) -> np.ndarray:
        """A global point in this pose's frame."""
        return self.rotation.T @ (np.asarray(point_m, dtype=float) - self.position_m)


@dataclass(frozen=True)
class TrackingError:
    """Angles the gaze must still turn: yaw (positive left) and pitch (positive down)."""

    yaw_rad: float
    pitch_rad: float


def rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_rpy(rpy: Sequence[float]) -> np.ndarray:
    """Rotation of roll, pitch, yaw about fixed x, y, z (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    return rot_z(rpy[2]) @ rot_y(rpy[1]) @ rot_x(rpy[0])


Mat3 = tuple[float, float, float, float, float, float, float, float, float]
Vec = tuple[float, float, float]


def _mul(a: Mat3, b: Mat3) -> Mat3:
    """Product of two row-major 3x3 matrices (plain floats: the 12 ms loop calls this)."""
    return (
        a[0] * b[0] + a[1] * b[3] + a[2] * b[6], a[0] * b[1] + a[1] * b[4] + a[2] * b[7],
        a[0] * b[2] + a[1] * b[5] + a[2] * b[8],
        a[3] * b[0] + a[4] * b[3] + a[5] * b[6], a[3] * b[1] + a[4] * b[4] + a[5] * b[7],
        a[3] * b[2] + a[4] * b[5] + a[5] * b[8],
        a[6] * b[0] + a[7] * b[3] + a[8] * b[6], a[6] * b[1] + a[7] * b[4] + a[8] * b[7],
        a[6] * b[2] + a[7] * b[5] + a[8] * b[8],
    )


def _apply(a: Mat3, v: Sequence[float]) -> Vec:
    return (
        a[0] * v[0] + a[1] * v[1] + a[2] * v[2],
        a[3] * v[0] + a[4] * v[1] + a[5] * v[2],
        a[6] * v[0] + a[7] * v[1] + a[8] * v[2],
    )


def _yaw_pitch(yaw: float, pitch: float) -> Mat3:
    """Rz(yaw) @ Ry(pitch) in closed form."""
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    return (cy * cp, -sy, cy * sp, sy * cp, cy, sy * sp, -sp, 0.0, cp)


def _level(rot: Mat3, pos: Vec, offset: Sequence[float], yaw: float, pitch: float
           ) -> tuple[Mat3, Vec]:
    """The frame of a link at ``offset`` in the frame ``rot``, ``pos``, after its joints:
    ``_mul(rot, _yaw_pitch(yaw, pitch))`` and ``pos + _apply(rot, offset)`` written out, the
    same products and sums in the same order (every camera pose of every cycle runs this)."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = rot
    ox, oy, oz = offset
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    b0, b1, b2, b3, b4, b5, b6, b8 = cy * cp, -sy, cy * sp, sy * cp, cy, sy * sp, -sp, cp
    b7 = 0.0
    return (
        (a0 * b0 + a1 * b3 + a2 * b6, a0 * b1 + a1 * b4 + a2 * b7, a0 * b2 + a1 * b5 + a2 * b8,
         a3 * b0 + a4 * b3 + a5 * b6, a3 * b1 + a4 * b4 + a5 * b7, a3 * b2 + a4 * b5 + a5 * b8,
         a6 * b0 + a7 * b3 + a8 * b6, a6 * b1 + a7 * b4 + a8 * b7, a6 * b2 + a7 * b5 + a8 * b8),
        (pos[0] + (a0 * ox + a1 * oy + a2 * oz), pos[1] + (a3 * ox + a4 * oy + a5 * oz),
         pos[2] + (a6 * ox + a7 * oy + a8 * oz)),
    )


def _chain(kin: Kinematics, q: GazeAngles, upto: str, eye: str = "left") -> tuple[Mat3, Vec]:
    """Rotation and position of a link ('floor', 'spine', 'neck' or 'eye') after its joints."""
    if upto == "floor":
        return _yaw_pitch(q.legs_yaw_rad, 0.0), (0.0, 0.0, 0.0)
    if upto not in ("neck", "eye"):
        return _level(_yaw_pitch(q.legs_yaw_rad, 0.0), (0.0, 0.0, 0.0), kin.spine_offset_m,
                      q.spine_yaw_rad, q.spine_pitch_rad)
    rot, pos = _level(*_level(_yaw_pitch(q.legs_yaw_rad, 0.0), (0.0, 0.0, 0.0),
                              kin.spine_offset_m, q.spine_yaw_rad, q.spine_pitch_rad),
                      kin.neck_offset_m, q.neck_yaw_rad, q.neck_pitch_rad)
    if upto == "neck":
        return rot, pos
    offset = kin.left_eye_offset_m if eye == "left" else kin.right_eye_offset_m
    return _level(rot, pos, offset, q.eye_yaw(eye), q.eye_pitch_rad)


def _camera_frame(kin: Kinematics, cam: Camera, q: GazeAngles) -> tuple[Mat3, Vec]:
    rot, pos = _chain(kin, q, "eye", cam.eye)
    d = _apply(rot, cam.mount_offset_m)
    pos = (pos[0] + d[0], pos[1] + d[1], pos[2] + d[2])
    if any(cam.mount_rpy_rad):
        rot = _mul(rot, tuple(rot_rpy(cam.mount_rpy_rad).ravel()))  # type: ignore[arg-type]
    return rot, pos


def _pose(frame: tuple[Mat3, Vec]) -> Pose:
    return Pose(np.array(frame[0]).reshape(3, 3), np.array(frame[1]))


def eye_pose(kin: Kinematics, eye: str, q: GazeAngles) -> Pose:
    """Pose of the left or right eye (after its yaw and pitch) in the global frame."""
    return _pose(_chain(kin, q, "eye", eye))


def link_pose(kin: Kinematics, link: str, q: GazeAngles) -> Pose:
    """Pose of the floor, spine or neck link (after its joints) in the global frame."""
    if link not in ("floor", "spine", "neck"):
        raise ValueError(f"unknown link {link!r}")
    return _pose(_chain(kin, q, link))


def camera_pose(kin: Kinematics, cam: Camera, q: GazeAngles) -> Pose:
    """Pose of camera ``cam`` in the global frame for joint angles ``q``."""
    return _pose(_camera_frame(kin, cam, q))


def eye_yaw_to(kin: Kinematics, eye: str, q: GazeAngles, target_m: Sequence[float]) -> float:
    """The yaw that turns the ``left`` or ``right`` eye (its x axis, whatever its pitch) towards
    ``target_m`` from its own position, with the neck and spine at ``q``."""
    rot, pos = _chain(kin, q, "neck")
    offset = kin.left_eye_offset_m if eye == "left" else kin.right_eye_offset_m
    d = _apply(rot, offset)
    dx, dy, dz = (target_m[0] - pos[0] - d[0], target_m[1] - pos[1] - d[1],
                  target_m[2] - pos[2] - d[2])
    vx = rot[0] * dx + rot[3] * dy + rot[6] * dz
    vy = rot[1] * dx + rot[4] * dy + rot[7] * dz
    return math.atan2(vy, vx)


def vergence_to(kin: Kinematics, q: GazeAngles, target_m: Sequence[float]) -> float:
    """The vergence that turns each eye to ``target_m`` from its own position: the right
    eye's yaw to it minus the left eye's (about 2 atan(d / 2r) for eyes d apart at range r)."""
    return eye_yaw_to(kin, "right", q, target_m) - eye_yaw_to(kin, "left", q, target_m)


def camera_tracking_error(kin: Kinematics, cam: Camera, q: GazeAngles,
                          target_m: Sequence[float]) -> TrackingError:
    """``tracking_error(camera_pose(...), target_m)`` without building arrays (the hot path)."""
    rot, pos = _camera_frame(kin, cam, q)
    dx, dy, dz = target_m[0] - pos[0], target_m[1] - pos[1], target_m[2] - pos[2]
    vx = rot[0] * dx + rot[3] * dy + rot[6] * dz
    vy = rot[1] * dx + rot[4] * dy + rot[7] * dz
    vz = rot[2] * dx + rot[5] * dy + rot[8] * dz
    return TrackingError(math.atan2(vy, vx), math.atan2(-vz, math.hypot(vx, vy)))


def tracking_error(pose: Pose, target_m: Sequence[float]) -> TrackingError:
    """Yaw and pitch errors of a global 3-D target seen from a camera at ``pose``."""
    v = pose.to_local(target_m)
    yaw = math.atan2(v[1], v[0])
    pitch = math.atan2(-v[2], math.hypot(v[0], v[1]))
    return TrackingError(yaw, pitch)


def wrap_angle(angle: float) -> float:
    """``angle`` wrapped into [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def planar_error(target_rad: float, angles_rad: Sequence[float]) -> float:
    """The paper's planar tracking error: target angle minus the sum of the chain's angles."""
    return target_rad - math.fsum(angles_rad)
