"""Detections turned into measurements in the global frame, with the head pose of the frame's
capture time.

Bearing: the ray through the box centre, undistorted, rotated by the camera's orientation from
forward kinematics at the capture stamp. Range: the face's angular width (between the rays
through the box's left and right edges) against an average face width,
r = W / (2 tan(alpha / 2)). Near the image's side edge the face is partly cut off, so the box
narrows while its height holds: there the width is taken as at least the height over the
detector's usual box aspect. Covariance (diagonal over azimuth, elevation, range): the box centre
is uncertain by ``box_sigma_fraction`` of the box width in pixels; the range by the spread of
face widths and the same fraction of the box width, combined in quadrature.
"""

from __future__ import annotations

import math

import numpy as np

from config.schema import Camera, Faces, RobotConfig
from gaze.kinematics import Pose, camera_pose
from perception.camera import Frame
from perception.camera_model import CameraModel, bearing_of
from perception.faces import Detection, FaceDetector, make_detector
from perception.joint_history import JointHistory
from perception.measurements import FaceMeasurement
from perception.mouth_activity import MouthTracker


def face_range_m(model: CameraModel, det: Detection, face_width_m: float,
                 width_px: float | None = None) -> float:
    """Distance of a face of width ``face_width_m`` that spans the box horizontally (or
    ``width_px`` about the box's centre)."""
    u, v = det.centre_px
    half = (det.w_px if width_px is None else width_px) / 2.0
    rays = model.pixel_to_ray([u - half, u + half], [v, v])
    alpha = math.acos(min(max(float(rays[0] @ rays[1]), -1.0), 1.0))  # np.clip's, on a float
    return face_width_m / (2.0 * math.tan(alpha / 2.0))


BORDER_PX = 2.0  # a box this close to the image's edge may be a face the edge cuts off
BORDER_RANGE_SIGMA_FRACTION = 0.5  # such a face's range: this uncertain, relative
NEAR_BORDER_WIDTHS = 0.25  # a box nearer the side edge than this many of its widths narrows
NEAR_BORDER_RANGE_SIGMA_FRACTION = 0.25  # its range from the box height: this uncertain


def cut_by_border(det: Detection, model: CameraModel) -> bool:
    """Whether the box reaches the image's left or right edge (its width then says little)."""
    return det.x_px <= BORDER_PX or det.x_px + det.w_px >= model.width_px - BORDER_PX


def near_border(det: Detection, model: CameraModel) -> bool:
    """Whether the box is within a quarter of its width of the image's left or right edge,
    where the edge starts cutting the face (the box narrows before it touches the edge)."""
    gap = min(det.x_px, model.width_px - det.x_px - det.w_px)
    return gap < NEAR_BORDER_WIDTHS * det.w_px


def measure(det: Detection, model: CameraModel, rotation: np.ndarray, origin_m: np.ndarray,
            faces: Faces, camera: str, stamp_s: float,
            mouth_activity: float | None = None) -> FaceMeasurement:
    """One detection as a FaceMeasurement for a camera at ``rotation``/``origin_m``."""
    u, v = det.centre_px
    ray = model.pixel_to_ray(u, v)[0]
    az, el = bearing_of(rotation, ray)
    width_px = det.w_px
    rel = math.hypot(faces.face_width_sigma_m / faces.face_width_m, faces.box_sigma_fraction)
    if near_border(det, model):  # a face cut off looks narrow, so too far: its height holds
        width_px = max(width_px, det.h_px / faces.box_aspect)
        rel = max(rel, NEAR_BORDER_RANGE_SIGMA_FRACTION)
    if cut_by_border(det, model):
        rel = max(rel, BORDER_RANGE_SIGMA_FRACTION)
    rng = face_range_m(model, det, faces.face_width_m, width_px)
    sigma_px = faces.box_sigma_fraction * width_px
    sigma_az = sigma_px / model.fx / max(math.cos(el), 0.1)
    sigma_el = sigma_px / model.fy
    sigma_r = rng * rel
    cov = ((sigma_az**2, 0.0, 0.0), (0.0, sigma_el**2, 0.0), (0.0, 0.0, sigma_r**2))
    return FaceMeasurement(
        stamp_s=stamp_s, camera=camera, azimuth_rad=az, elevation_rad=el, range_m=rng,
        covariance=cov, origin_m=tuple(origin_m.tolist()),  # type: ignore[arg-type]
        score=det.score, box_px=(det.x_px, det.y_px, det.w_px, det.h_px),
        mouth_activity=mouth_activity,
    )


_BODY_TO_OPTICAL = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


def rotation_homography(model: CameraModel, rotation_before: np.ndarray,
                        rotation_now: np.ndarray) -> np.ndarray:
    """The homography from a frame's pixels to a later frame's of the same camera, rotated
    from ``rotation_before`` to ``rotation_now`` (camera to global frame): where a distant
    still point moves by the camera's own rotation (distortion ignored)."""
    return _homography(model.camera_matrix, np.linalg.inv(model.camera_matrix),
                       rotation_before, rotation_now)


def _homography(k: np.ndarray, k_inv: np.ndarray, rotation_before: np.ndarray,
                rotation_now: np.ndarray) -> np.ndarray:
    """``rotation_homography`` with the camera matrix's inverse given (a camera's own, kept)."""
    r = _BODY_TO_OPTICAL @ rotation_now.T @ rotation_before @ _BODY_TO_OPTICAL.T
    return k @ r @ k_inv


class CameraTurn:
    """A camera's own rotation from frame to frame, as the ``rotation_homography`` the mouth
    tracker needs: ``step`` per frame, in the frames' order."""

    def __init__(self, model: CameraModel) -> None:
        self.model = model
        self._k_inv = np.linalg.inv(model.camera_matrix)  # the same every frame
        self._rotation: np.ndarray | None = None  # the camera's at the last frame

    def step(self, rotation: np.ndarray, homography: bool = True) -> np.ndarray | None:
        """The homography from the last frame's rotation to ``rotation`` (None at the first
        frame, or when not asked for), which becomes the last."""
        before, self._rotation = self._rotation, rotation
        if before is None or not homography:
            return None
        return _homography(self.model.camera_matrix, self._k_inv, before, rotation)


class FacePerception:
    """Per camera: detector, camera model, the joint history that places each frame, and the
    mouth tracker that follows its faces' visual speech activity from frame to frame."""

    def __init__(self, cfg: RobotConfig, camera: Camera, history: JointHistory | None = None,
                 detector: FaceDetector | None = None) -> None:
        self.cfg = cfg
        self.camera = camera
        self.model = CameraModel.from_config(camera)
        self._detector = detector
        self.history = history if history is not None else JointHistory()
        self.mouths = MouthTracker()
        self._turn = CameraTurn(self.model)
        self.pose: Pose | None = None  # the camera's at the last frame measured

    @property
    def detector(self) -> FaceDetector:
        """The camera's detector, built when first needed: the application's pipeline
        detects on a DetectorPool and never needs this one."""
        if self._detector is None:
            self._detector = make_detector(self.cfg.faces, self.camera)
        return self._detector

    def measure_frame(self, frame: Frame) -> tuple[list[Detection], list[FaceMeasurement]]:
        """Detections in ``frame`` and their measurements with the pose at its stamp."""
        dets = self.detector.detect(frame.image)
        return dets, self.measurements(frame, dets)

    def measurements(self, frame: Frame, dets: list[Detection],
                     activity: list[float | None] | None = None) -> list[FaceMeasurement]:
        """``dets`` found in ``frame`` (here or on a detector pool) as measurements; frames
        must come in the order of their stamps, as the mouth tracker compares each face with
        its last frame. ``activity``: the mouth scores found elsewhere (a replay's detector
        process), instead of this camera's tracker."""
        pose = camera_pose(self.cfg.kinematics, self.camera, self.history.at(frame.stamp_s))
        self.pose = pose  # the pipeline's view of this frame is from the same pose
        motion = self._turn.step(pose.rotation, homography=activity is None)
        if activity is None:
            activity = self.mouths.update(frame.stamp_s, frame.image, dets, motion)
        if not dets:
            return []
        out = [measure(d, self.model, pose.rotation, pose.position_m, self.cfg.faces,
                       self.camera.name, frame.stamp_s, a) for d, a in zip(dets, activity)]
        return out
