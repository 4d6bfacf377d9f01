"""The belief's measurement models, pure functions of a track's state: a face's azimuth,
elevation and range seen from a camera, a bearing alone, a sound's cone angle about the
microphones' axis, a horizontal range; their Jacobians and residuals."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

_ENDFIRE = 1e-6  # floor of 1 - u^2 in the cone angle's derivative


def face_hx(x: np.ndarray, origin_m: Sequence[float]) -> np.ndarray:
    """Azimuth, elevation and range of the position in ``x`` seen from ``origin_m``."""
    return np.array(face_hx_floats(x, origin_m))


def face_hx_floats(x: Sequence[float], origin_m: Sequence[float]
                   ) -> tuple[float, float, float]:
    """``face_hx`` as a tuple of floats (for loops over many tracks)."""
    px, py, pz = _position(x)
    dx, dy, dz = px - origin_m[0], py - origin_m[1], pz - origin_m[2]
    rxy = math.hypot(dx, dy)
    return math.atan2(dy, dx), math.atan2(dz, rxy), math.sqrt(rxy * rxy + dz * dz)


def face_jacobian(x: np.ndarray, origin_m: Sequence[float]) -> np.ndarray:
    """d(azimuth, elevation, range)/d(state), 3x6 (zero in the velocities)."""
    px, py, pz = _position(x)
    dx, dy, dz = px - origin_m[0], py - origin_m[1], pz - origin_m[2]
    rxy2 = max(dx * dx + dy * dy, 1e-12)
    rxy = math.sqrt(rxy2)
    r2 = rxy2 + dz * dz
    r = math.sqrt(r2)
    return np.array(((-dy / rxy2, dx / rxy2, 0.0, 0.0, 0.0, 0.0),
                     (-dx * dz / (r2 * rxy), -dy * dz / (r2 * rxy), rxy / r2, 0.0, 0.0, 0.0),
                     (dx / r, dy / r, dz / r, 0.0, 0.0, 0.0)))


def face_residual(z: np.ndarray, hx: np.ndarray) -> np.ndarray:
    """z - h(x) with both angles wrapped into [-pi, pi)."""
    y = z - hx
    y[0] = (y[0] + math.pi) % (2.0 * math.pi) - math.pi
    y[1] = (y[1] + math.pi) % (2.0 * math.pi) - math.pi
    return y


def bearing_hx(x: np.ndarray, origin_m: Sequence[float]) -> np.ndarray:
    """Azimuth and elevation of the position in ``x`` seen from ``origin_m``."""
    return face_hx(x, origin_m)[:2]


def bearing_jacobian(x: np.ndarray, origin_m: Sequence[float]) -> np.ndarray:
    """d(azimuth, elevation)/d(state), 2x6."""
    return face_jacobian(x, origin_m)[:2]


def cone_hx(x: np.ndarray, origin_m: Sequence[float], axis_m: Sequence[float]) -> np.ndarray:
    """The cone angle asin(((p - o) . axis) / |p - o|) of the position in ``x`` about the
    microphone axis. It is the same for every point on the cone, front or back."""
    return np.array([cone_angle(x, origin_m, axis_m)])


def _position(x: Sequence[float]) -> list[float]:
    """The state's position as floats (one conversion of an array: numpy's scalars would
    give the same floats, each operation slower)."""
    return x[:3].tolist() if isinstance(x, np.ndarray) else list(x[:3])


def cone_angle(x: Sequence[float], origin_m: Sequence[float], axis_m: Sequence[float]
               ) -> float:
    """``cone_hx`` as a float (its one entry)."""
    px, py, pz = _position(x)
    dx, dy, dz = px - origin_m[0], py - origin_m[1], pz - origin_m[2]
    r = max(math.sqrt(dx * dx + dy * dy + dz * dz), 1e-9)
    u = (dx * axis_m[0] + dy * axis_m[1] + dz * axis_m[2]) / r
    return math.asin(max(-1.0, min(1.0, u)))


def cone_angle_gradient(x: Sequence[float], origin_m: Sequence[float],
                        axis_m: Sequence[float]
                        ) -> tuple[float, tuple[float, float, float]]:
    """``cone_angle`` and ``cone_jacobian``'s position entries (its velocity ones are zero) at
    once, the offset and its length made once."""
    px, py, pz = _position(x)
    d = (px - origin_m[0], py - origin_m[1], pz - origin_m[2])
    r = max(math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]), 1e-9)
    along = d[0] * axis_m[0] + d[1] * axis_m[1] + d[2] * axis_m[2]
    u = along / r
    scale = 1.0 / math.sqrt(max(1.0 - u * u, _ENDFIRE))
    r3 = r**3
    return math.asin(max(-1.0, min(1.0, u))), (
        (axis_m[0] / r - along * d[0] / r3) * scale,
        (axis_m[1] / r - along * d[1] / r3) * scale,
        (axis_m[2] / r - along * d[2] / r3) * scale)


def cone_jacobian(x: np.ndarray, origin_m: Sequence[float], axis_m: Sequence[float]
                  ) -> np.ndarray:
    """d(cone angle)/d(state), 1x6: (axis / r - (d . axis) d / r^3) / sqrt(1 - u^2)."""
    return np.array([(*cone_angle_gradient(x, origin_m, axis_m)[1], 0.0, 0.0, 0.0)])


def range_xy_hx(x: np.ndarray, origin_m: Sequence[float]) -> np.ndarray:
    """Horizontal distance of the position in ``x`` from ``origin_m``."""
    px, py, _ = _position(x)
    return np.array([math.hypot(px - origin_m[0], py - origin_m[1])])


def range_xy_jacobian(x: np.ndarray, origin_m: Sequence[float]) -> np.ndarray:
    """d(horizontal distance)/d(state), 1x6."""
    px, py, _ = _position(x)
    dx, dy = px - origin_m[0], py - origin_m[1]
    r = max(math.hypot(dx, dy), 1e-9)
    return np.array([(dx / r, dy / r, 0.0, 0.0, 0.0, 0.0)])


def proportional_range(r: np.ndarray, measured_m: float, predicted_m: float) -> np.ndarray:
    """The face covariance ``r`` (changed in place) with its range sd rescaled from the
    measured to the predicted range. Perception gives a sd proportional to the measured
    range; weighting by that favours short readings and pulls estimates in by a few %."""
    scale = min(max(predicted_m / measured_m, 0.5), 2.0)
    r[2, :] *= scale
    r[:, 2] *= scale
    return r
