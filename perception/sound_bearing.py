"""From a cone angle in the microphones' frame to a sound measurement in the global frame.

Two microphones measure only the angle between the sound's direction and their broadside
plane, the cone angle phi about their axis (positive toward the left microphone): every
direction u with u . axis = sin(phi) gives the same delay, front or back, up or down. So the
measurement carries the pair's ``origin_m`` and ``axis_m`` at the block's capture time, and the
belief predicts the cone angle of a person's 3-D position with ``predicted_cone_angle``.

For display and for starting a track there is also ``azimuth_rad``: the direction on the cone
that is horizontal in the global frame (the source at the microphones' height) and in front of
the mount. With a level mount it is the mount's yaw plus the cone angle.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from config.schema import RobotConfig
from gaze.kinematics import GazeAngles, link_pose
from perception.measurements import SoundMeasurement, Vec3


def _vec3(v: np.ndarray) -> Vec3:
    return (float(v[0]), float(v[1]), float(v[2]))


def microphone_frame(cfg: RobotConfig, angles: GazeAngles) -> tuple[Vec3, Vec3, Vec3]:
    """(origin_m, axis_m, forward_m) of the pair in the global frame for joint angles ``angles``:
    the midpoint at the mount offset on ``cfg.microphones.link``, the unit vector from the
    right to the left microphone (the mount's y) and the mount's forward x."""
    pose = link_pose(cfg.kinematics, cfg.microphones.link, angles)
    rot = pose.rotation
    origin = pose.position_m + rot @ np.asarray(cfg.microphones.mount_offset_m, dtype=float)
    return _vec3(origin), _vec3(rot[:, 1]), _vec3(rot[:, 0])


def horizontal_azimuth_rad(cone_angle_rad: float, axis_m: Sequence[float],
                           forward_m: Sequence[float]) -> float:
    """The global azimuth of the horizontal direction on the cone, in front of the mount.

    Solves cos(alpha) a_x + sin(alpha) a_y = sin(phi) for the horizontal unit vector
    (cos alpha, sin alpha, 0) and keeps the solution nearer the mount's forward direction. If
    the axis is tilted so far that no horizontal direction lies on the cone, the nearest one
    (along the axis' horizontal part) is taken.
    """
    ax, ay = float(axis_m[0]), float(axis_m[1])
    horizontal = math.hypot(ax, ay)
    if horizontal < 1e-9:  # axis vertical: the delay says nothing about the azimuth
        return math.atan2(float(forward_m[1]), float(forward_m[0]))
    beta = math.atan2(ay, ax)
    spread = math.acos(max(-1.0, min(1.0, math.sin(cone_angle_rad) / horizontal)))
    fx, fy = float(forward_m[0]), float(forward_m[1])
    candidates = (beta - spread, beta + spread)
    best = max(candidates, key=lambda a: math.cos(a) * fx + math.sin(a) * fy)
    return math.remainder(best, 2.0 * math.pi)


def sound_measurement(cfg: RobotConfig, block_stamp_s: float, cone_angle: float, sigma: float,
                      confidence: float, voiced: bool, angles: GazeAngles,
                      duration_s: float = 0.0, new_talker: bool = False) -> SoundMeasurement:
    """The measurement of one audio block: the cone angle (rad) with its standard deviation,
    placed with the microphones' pose at the block's capture time (``angles``, e.g. from
    ``JointHistory.at(block.centre_s)``)."""
    origin, axis, forward = microphone_frame(cfg, angles)
    return SoundMeasurement(
        stamp_s=block_stamp_s, cone_angle_rad=float(cone_angle), sigma_rad=float(sigma),
        confidence=float(confidence), voiced=bool(voiced), origin_m=origin, axis_m=axis,
        forward_m=forward, azimuth_rad=horizontal_azimuth_rad(cone_angle, axis, forward),
        duration_s=float(duration_s), new_talker=bool(new_talker),
    )


def axis_turn_rad(cfg: RobotConfig, angles_then: GazeAngles, angles_now: GazeAngles) -> float:
    """How far (rad) the microphones' axis turned between two head poses: a direction
    estimate averaged over that time is off by up to this much while the head turns."""
    a0 = np.asarray(microphone_frame(cfg, angles_then)[1])
    a1 = np.asarray(microphone_frame(cfg, angles_now)[1])
    return math.acos(max(-1.0, min(1.0, float(a0 @ a1))))


def predicted_cone_angle(position_m: Sequence[float], origin_m: Sequence[float],
                         axis_m: Sequence[float]) -> float:
    """The cone angle a source at ``position_m`` produces: asin(((p - o) . axis) / |p - o|)
    (0 for a source at the origin)."""
    d = np.asarray(position_m, dtype=float) - np.asarray(origin_m, dtype=float)
    norm = float(np.linalg.norm(d))
    if norm < 1e-12:
        return 0.0
    s = float(d @ np.asarray(axis_m, dtype=float)) / norm
    return math.asin(max(-1.0, min(1.0, s)))
