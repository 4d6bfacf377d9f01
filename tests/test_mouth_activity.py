"""Visual speech activity: YuNet's landmarks, the mouth tracker on rendered talking and silent
faces with the eyes moving, and the simulator's photographed faces whose mouths move only
while they speak."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from app.bench.mouth import eye_yaw_rad, roc_auc
from app.sim.render import project_face, render
from app.sim.world import PersonState, load_world
from config import RobotConfig
from config.validate import ConfigError
from gaze.kinematics import GazeAngles, camera_pose
from perception.camera import Frame
from perception.camera_model import CameraModel
from perception.face_measurement import FacePerception, rotation_homography
from perception.faces import Detection, make_detector
from perception.joint_history import JointHistory
from perception.mouth_activity import (
    TEMPLATE,
    MouthTracker,
    activity_score,
    moved_box,
    pair_faces,
    register,
    template_transform,
)

SKIN = (140, 170, 215)


# --- landmarks --------------------------------------------------------------------------

@pytest.mark.parametrize("backend", ["onnxruntime", "opencv"])
@pytest.mark.parametrize("photo", ["astronaut", "camera"])
def test_both_backends_give_five_landmarks_inside_the_face_box(cfg: RobotConfig, backend: str,
                                                               photo: str) -> None:
    pytest.importorskip("skimage")
    from app.bench.detect import _photo, placed_face

    det = make_detector(replace(cfg.faces, backend=backend), cfg.camera("wide"))
    frame, _ = placed_face(photo, 90, 765, 582, np.random.default_rng(2), _photo("coffee"))
    (d,) = det.detect(frame)
    assert len(d.landmarks_px) == 5
    for x, y in d.landmarks_px:
        assert d.x_px <= x <= d.x_px + d.w_px and d.y_px <= y <= d.y_px + d.h_px
    (rex, rey), (lex, ley), (_, ny), (rmx, rmy), (lmx, lmy) = d.landmarks_px
    assert rex < lex and rmx < lmx  # the person's right on the image's left
    assert max(rey, ley) < ny < min(rmy, lmy)  # eyes above the nose above the mouth


def test_haar_gives_no_landmarks_and_no_mouth_activity() -> None:
    tracker = MouthTracker()
    image = np.zeros((100, 100, 3), np.uint8)
    box = Detection(20.0, 20.0, 40.0, 50.0, 0.9)
    assert tracker.update(0.0, image, [box]) == [None]
    assert tracker.update(0.04, image, [box]) == [None]


# --- pure parts -------------------------------------------------------------------------

def test_the_template_maps_onto_itself_and_a_scaled_shifted_face_onto_it() -> None:
    assert template_transform(TEMPLATE) == pytest.approx(np.hstack([np.eye(2), np.zeros((2, 1))]))
    face = TEMPLATE * 0.5 + (100.0, 40.0)
    t = template_transform(face)
    assert (face @ t[:, :2].T + t[:, 2]) == pytest.approx(TEMPLATE)


def test_registration_recovers_a_sub_pixel_shift() -> None:
    import cv2

    rng = np.random.default_rng(0)
    a = cv2.GaussianBlur(rng.random((24, 36)).astype(np.float32), (5, 5), 1.5)
    b = cv2.warpAffine(a, np.float32([[1, 0, 0.6], [0, 1, -0.4]]), (36, 24),
                       borderMode=cv2.BORDER_REFLECT)
    assert register(a, b) == pytest.approx((0.6, -0.4), abs=0.2)


def test_faces_pair_across_a_saccade_when_the_camera_rotation_is_known(
        cfg: RobotConfig) -> None:
    model = CameraModel.from_config(cfg.camera("wide"))
    before = camera_pose(cfg.kinematics, cfg.camera("wide"), GazeAngles())
    after = camera_pose(cfg.kinematics, cfg.camera("wide"), GazeAngles(eye_yaw_rad=0.15))
    h = rotation_homography(model, before.rotation, after.rotation)
    assert rotation_homography(model, before.rotation, before.rotation) == pytest.approx(
        np.eye(3))
    boxes = [(200.0, 250.0, 40.0, 50.0), (400.0, 250.0, 40.0, 50.0)]
    # a yaw to the left moves what the camera sees to the right, by about fx * 0.15
    now = [(b[0] + model.fx * math.tan(0.15), b[1], b[2], b[3]) for b in boxes]
    assert pair_faces(boxes, now, 0.6, 1.5) == {}
    assert pair_faces([moved_box(b, h) for b in boxes], now, 0.6, 1.5) == {0: 0, 1: 1}


def test_roc_auc_counts_ties_half() -> None:
    assert roc_auc([0.9, 0.8], [0.1, 0.2]) == 1.0
    assert roc_auc([0.1], [0.9]) == 0.0
    assert roc_auc([0.5], [0.5]) == 0.5


# --- the tracker on rendered faces ------------------------------------------------------

def _scene_scores(cfg: RobotConfig, people: list[PersonState], seconds: float, pan: bool
                  ) -> dict[str, list[float | None]]:
    """Per person, the mouth activity FacePerception gives each frame (None if missed)."""
    cam = cfg.camera("wide")
    model = CameraModel.from_config(cam)
    fp = FacePerception(cfg, cam, JointHistory(span_s=1.0))
    rng = np.random.default_rng(7)
    out: dict[str, list[float | None]] = {p.name: [] for p in people}
    for k in range(round(seconds * 25)):
        t = 0.04 * k
        angles = GazeAngles(eye_yaw_rad=eye_yaw_rad(t) if pan else 0.0)
        fp.history.add(t, angles)
        pose = camera_pose(cfg.kinematics, cam, angles)
        _, ms = fp.measure_frame(Frame("wide", t, k, render(model, pose, people, rng)))
        for p in people:
            u, v, w = project_face(model, pose, p.position_m, p.face_width_m)
            near = [m for m in ms if math.hypot(m.box_px[0] + m.box_px[2] / 2 - u,
                                                m.box_px[1] + m.box_px[3] / 2 - v) < 0.5 * w]
            out[p.name].append(near[0].mouth_activity if near else None)
    return out


def _eye_height(cfg: RobotConfig) -> float:
    return float(camera_pose(cfg.kinematics, cfg.camera("wide"), GazeAngles()).position_m[2])


@pytest.mark.parametrize(("talker", "silent", "pan"), [
    ("drawn", "drawn", False), ("drawn", "drawn", True), ("astronaut", "drawn", True),
    ("camera", "astronaut", True)])
def test_a_talking_face_scores_higher_than_a_silent_one(cfg: RobotConfig, talker: str,
                                                        silent: str, pan: bool) -> None:
    if (talker, silent) != ("drawn", "drawn"):
        pytest.importorskip("skimage")
    z = _eye_height(cfg)
    people = [PersonState("talks", (2.0, 0.5, z), True, 0.15, SKIN, talker),
              PersonState("silent", (2.0, -0.5, z), False, 0.15, SKIN, silent)]
    scores = _scene_scores(cfg, people, 1.2, pan)
    assert scores["talks"][0] is None and scores["silent"][0] is None  # new faces
    talks = [s for s in scores["talks"][8:] if s is not None]
    silent = [s for s in scores["silent"][8:] if s is not None]
    assert len(talks) >= 18 and len(silent) >= 18  # scored across the saccades too
    assert np.mean(talks) > np.mean(silent) + 0.15
    assert min(talks) > max(silent)  # over a 0.3 s window every frame tells them apart


def test_a_face_seen_again_after_a_gap_is_new() -> None:
    tracker = MouthTracker()
    image = np.random.default_rng(0).integers(0, 255, (200, 200, 3), dtype=np.uint8)
    marks = tuple((float(x) * 0.8 + 50, float(y) * 0.8 + 50) for x, y in TEMPLATE)
    face = Detection(50.0, 60.0, 90.0, 100.0, 0.9, marks)
    assert tracker.update(0.0, image, [face]) == [None]
    assert tracker.update(0.04, image, [face])[0] is not None
    assert tracker.update(1.0, image, [face]) == [None]  # unseen too long: a new face


# --- photographed faces in the simulator ------------------------------------------------

@pytest.mark.parametrize("photo", ["astronaut", "camera"])
def test_a_photo_face_is_found_and_its_mouth_moves_only_while_speaking(cfg: RobotConfig,
                                                                       photo: str) -> None:
    pytest.importorskip("skimage")
    cam = cfg.camera("wide")
    model = CameraModel.from_config(cam)
    pose = camera_pose(cfg.kinematics, cam, GazeAngles())
    detector = make_detector(cfg.faces, cam)
    z = _eye_height(cfg)
    for distance in (1.0, 2.0, 3.0):
        position = (distance, 0.1, z)
        u, v, w = project_face(model, pose, position, 0.15)
        frames = {}
        for speaking in (False, True):
            person = PersonState("p", position, speaking, 0.15, SKIN, photo)
            frames[speaking] = [render(model, pose, [person], np.random.default_rng(k))
                                for k in range(2)]
            for image in frames[speaking]:
                boxes = detector.detect(image)
                assert any(math.hypot(b.centre_px[0] - u, b.centre_px[1] - v) < 0.2 * w
                           for b in boxes), (photo, distance, speaking)
        # the mouth (a band below the face's centre) changes from frame to frame only while
        # speaking; the eyes never
        mouth = (slice(round(v + 0.15 * w), round(v + 0.55 * w)),
                 slice(round(u - 0.3 * w), round(u + 0.3 * w)))
        eyes = (slice(round(v - 0.4 * w), round(v - 0.1 * w)), mouth[1])

        def change(a: np.ndarray, b: np.ndarray, region: tuple[slice, slice]) -> float:
            return float(np.abs(a[region].astype(float) - b[region].astype(float)).mean())

        assert change(*frames[False], mouth) < 1.0  # the same face (noise lies under people)
        assert change(*frames[True], mouth) > 4.0
        assert change(*frames[True], eyes) < 1.0


def test_an_unknown_face_is_rejected_naming_its_key(tmp_path: Path) -> None:
    path = tmp_path / "world.yaml"
    path.write_text("name: w\nduration_s: 5\npeople:\n  - name: a\n    path: [[0, 2, 0, 1.5]]\n"
                    "    face: mona_lisa\n", encoding="utf-8")
    with pytest.raises(ConfigError) as err:
        load_world(path)
    assert "people[0].face" in str(err.value) and "astronaut" in str(err.value)
    path.write_text("name: w\nduration_s: 5\npeople:\n  - name: a\n    path: [[0, 2, 0, 1.5]]\n"
                    "    face: camera\n", encoding="utf-8")
    assert load_world(path).people[0].face == "camera"


def test_the_bundled_photo_world_has_talking_photo_faces() -> None:
    from importlib import resources

    path = resources.files("app.sim").joinpath("worlds/photos.yaml")
    spec = load_world(str(path))
    assert [p.face for p in spec.people] == ["astronaut", "camera", "drawn"]
    assert all(p.speaking for p in spec.people)


def test_patch_change_is_the_best_shift_mean_difference_to_the_bit() -> None:
    """All shifts at once give what the mean absolute difference at each shift, one by one,
    gives: the same float, for patches of many sizes and reaches."""
    from perception.mouth_activity import patch_change

    rng = np.random.default_rng(3)
    for _ in range(300):
        h, w = (int(v) for v in rng.integers(6, 40, 2))
        r = int(rng.integers(1, 3))
        a = rng.normal(0, rng.uniform(0.1, 3), (h, w)).astype(np.float32)
        b = (a + rng.normal(0, 0.3, (h, w))).astype(np.float32)
        core = b[r:h - r, r:w - r]
        one_by_one = min(float(np.mean(np.abs(a[r + dy:h - r + dy, r + dx:w - r + dx] - core)))
                         for dy in range(-r, r + 1) for dx in range(-r, r + 1))
        assert patch_change(a, b, r) == one_by_one


def test_the_shortcut_means_are_numpys_to_the_bit() -> None:
    """The patches' zero mean, the landmarks' centroid and the score's window means, summed
    and divided without numpy's mean wrapper, give numpy's mean's floats exactly."""
    from perception.mouth_activity import _mean_rows, _zero_mean

    rng = np.random.default_rng(11)
    for _ in range(200):
        h, w = (int(v) for v in rng.integers(1, 60, 2))
        patch = rng.integers(0, 256, (h, w), np.uint8)
        p = patch.astype(np.float32)
        assert _zero_mean(patch).tobytes() == (p - p.mean()).tobytes()
        points = rng.normal(300.0, 80.0, (5, 2))
        assert _mean_rows(points).tobytes() == points.mean(axis=0).tobytes()
        n = int(rng.integers(1, 12))
        mouth, still = rng.uniform(0, 0.5, n).tolist(), rng.uniform(0, 0.5, n).tolist()
        m, s = float(np.mean(mouth)), float(np.mean(still))
        assert activity_score(mouth, still, 2.0) == m / (m + 2.0 * s + 1e-6)


def test_template_transform_is_its_umeyama_formula_to_the_bit() -> None:
    rng = np.random.default_rng(12)
    mt = TEMPLATE.mean(axis=0)
    b = TEMPLATE - mt
    for _ in range(200):
        src = TEMPLATE * rng.uniform(0.5, 4.0) + rng.normal(0, 2.0, (5, 2)) + rng.uniform(
            0, 600, 2)
        ms = src.mean(axis=0)
        a = src - ms
        ac, bc = a[:, 0] + 1j * a[:, 1], b[:, 0] + 1j * b[:, 1]
        z = complex(np.vdot(ac, bc) / max(float(np.vdot(ac, ac).real), 1e-6))
        rot = np.array([[z.real, -z.imag], [z.imag, z.real]])
        want = np.hstack([rot, (mt - rot @ ms)[:, None]])
        assert template_transform(src).tobytes() == want.tobytes()


def test_patch_change_of_a_view_is_that_of_its_copy() -> None:
    from perception.mouth_activity import patch_change

    rng = np.random.default_rng(13)
    big = rng.normal(0, 1, (30, 40)).astype(np.float32)
    a, b = big[3:17:1, 5:31], rng.normal(0, 1, (14, 26)).astype(np.float32)
    assert not a.flags.c_contiguous
    assert patch_change(a, b) == patch_change(a.copy(), b)
    c = rng.normal(0, 1, (15, 20)).astype(np.float32)  # a strided view's like
    assert patch_change(big[::2, ::2], c) == patch_change(big[::2, ::2].copy(), c)
