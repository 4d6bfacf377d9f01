"""Measurements that perception hands to the belief: frozen records in the global frame."""

from __future__ import annotations

from dataclasses import dataclass

from perception.camera import Frame
from perception.faces import Detection

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]


@dataclass(frozen=True)
class FaceMeasurement:
    """A face seen by one camera: bearing from the camera's optical centre in the global frame,
    range from the face's size, and their covariance.

    ``covariance`` is over (azimuth_rad, elevation_rad, range_m); ``box_px`` is the detector's
    box (x, y, w, h) in the image; ``origin_m`` the camera's position at capture time;
    ``mouth_activity`` the visual speech activity in [0, 1] of the face's mouth over the last
    few tenths of a second (``perception.mouth_activity``; about 0.5 and above: talking), None
    when the face is new to its camera or has no landmarks.
    """

    stamp_s: float
    camera: str
    azimuth_rad: float
    elevation_rad: float
    range_m: float
    covariance: Mat3
    origin_m: Vec3
    score: float
    box_px: tuple[float, float, float, float]
    mouth_activity: float | None = None

    def position_m(self) -> Vec3:
        """The face's position in the global frame (origin + range along the bearing)."""
        import math

        c = math.cos(self.elevation_rad)
        ox, oy, oz = self.origin_m
        return (ox + self.range_m * c * math.cos(self.azimuth_rad),
                oy + self.range_m * c * math.sin(self.azimuth_rad),
                oz + self.range_m * math.sin(self.elevation_rad))


@dataclass(frozen=True)
class SoundMeasurement:
    """The direction of a sound block from the stereo microphone.

    Two microphones measure only the cone angle about their axis: ``cone_angle_rad`` =
    asin(c tau / d), positive towards the left microphone (channel 0), with standard deviation
    ``sigma_rad``. A source at angle phi from the pair's broadside plane gives that angle
    wherever it lies on the cone, front or back. ``axis_m`` is the unit vector from the right to
    the left microphone and ``forward_m`` the mount's forward unit vector, both in the global
    frame at the block's time; ``origin_m`` the pair's midpoint. ``azimuth_rad`` is the bearing
    in the global frame under the front, same-height assumption (for display; the belief
    predicts the cone angle from a person's 3-D position instead).
    """

    stamp_s: float
    cone_angle_rad: float
    sigma_rad: float
    confidence: float
    voiced: bool
    origin_m: Vec3
    axis_m: Vec3
    forward_m: Vec3
    azimuth_rad: float
    duration_s: float = 0.0  # the block's length about ``stamp_s`` (its centre); 0: not known
    new_talker: bool = False  # the direction tracker turned to another talker with this block


@dataclass(frozen=True)
class FrameResult:
    """What one camera frame gave: its detections and their measurements."""

    frame: Frame
    detections: tuple[Detection, ...]
    measurements: tuple[FaceMeasurement, ...]
