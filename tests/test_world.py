"""The simulated world: scenario loading, people over time, rendered frames the real YuNet
detector finds where the camera model projects them, and microphone audio whose direction
GCC-PHAT recovers."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from app.sim.render import project_face, render
from app.sim.world import PersonSpec, PersonState, Room, World, WorldSpec, load_world
from app.sim.world_audio import WorldAudio
from config import RobotConfig
from config.validate import ConfigError, build
from gaze.kinematics import GazeAngles, Pose, camera_pose
from perception.camera_model import CameraModel
from perception.doa import DoaTracker, cone_angle_rad, gcc_phat, max_tau_s
from perception.faces import make_detector
from perception.sound_bearing import microphone_frame, predicted_cone_angle

SKINS = ((150, 180, 225), (95, 125, 170), (120, 160, 205))
HALF_HFOV_RAD = math.radians(32.0)


# --- scenario ---------------------------------------------------------------------------

def test_default_world_has_people_in_front_who_speak_and_one_who_turns_the_robot(
        cfg: RobotConfig) -> None:
    spec = load_world()
    world = World(spec)
    assert spec.duration_s == 40.0 and len(spec.people) == 3
    assert world.exhibits(cfg.exhibits) == cfg.exhibits  # the config's exhibits
    start = world.people_at(0.0)
    for person in start:
        x, y, _ = person.position_m
        assert 1.2 <= math.hypot(x, y) <= 3.0
        assert abs(math.atan2(y, x)) < HALF_HFOV_RAD
    moved = [math.dist(a.position_m, b.position_m) for a, b in zip(start, world.people_at(40))]
    assert max(moved) > 2.0  # somebody walks across
    times = np.arange(0.0, 40.0, 0.05)
    speakers = [[p for p in world.people_at(t) if p.speaking] for t in times]
    counts = np.array([len(s) for s in speakers])
    assert (counts == 0).any() and (counts == 1).any() and (counts >= 2).any()
    outside = [p for s in speakers for p in s
               if abs(math.atan2(p.position_m[1], p.position_m[0])) > HALF_HFOV_RAD + 0.3]
    assert outside  # a speaker well outside the wide camera's view


def test_people_interpolate_between_waypoints_and_hold_at_the_ends() -> None:
    person = PersonSpec("a", ((1.0, 1.0, 0.0, 1.5), (3.0, 2.0, 1.0, 1.7)), ((2.0, 2.5),))
    world = World(WorldSpec("w", 5.0, people=(person,)))
    assert world.people_at(0.0)[0].position_m == (1.0, 0.0, 1.5)
    assert world.people_at(2.0)[0].position_m == pytest.approx((1.5, 0.5, 1.6))
    assert world.people_at(9.0)[0].position_m == (2.0, 1.0, 1.7)
    assert [world.people_at(t)[0].speaking for t in (1.9, 2.0, 2.4, 2.5)] == [
        False, True, True, False]


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "world.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def test_scenario_errors_name_the_file_and_key_path(tmp_path: Path) -> None:
    bad = _write(tmp_path, "name: w\nduration_s: 10\npeople:\n  - name: a\n"
                           "    path: [[0, 1, 0, 1.5], [0, 2, 0, 1.5]]\n")
    with pytest.raises(ConfigError) as err:
        load_world(bad)
    assert "world.yaml" in str(err.value) and "people[0].path[1]" in str(err.value)
    with pytest.raises(ConfigError, match="unknown key"):
        load_world(_write(tmp_path, "name: w\nduration_s: 10\nrooom: {}\n"))
    with pytest.raises(ConfigError, match="no such file"):
        load_world(tmp_path / "missing.yaml")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_world(_write(tmp_path, "name: [w\n"))


# --- camera images ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def wide(cfg: RobotConfig) -> tuple[CameraModel, Pose]:
    cam = cfg.camera("wide")
    return CameraModel.from_config(cam), camera_pose(cfg.kinematics, cam,
                                                     GazeAngles(eye_pitch_rad=-0.25))


def test_project_face_is_none_behind_or_outside_the_image(
        wide: tuple[CameraModel, Pose]) -> None:
    model, pose = wide
    ahead = pose.position_m + pose.rotation @ np.array([2.0, 0.0, 0.0])
    u, v, w = project_face(model, pose, ahead, 0.15)
    assert u == pytest.approx(model.camera_matrix[0, 2], abs=1e-6)
    assert v == pytest.approx(model.camera_matrix[1, 2], abs=1e-6)
    assert w == pytest.approx(model.fx * 0.15 / 2.0)
    behind = pose.position_m + pose.rotation @ np.array([-2.0, 0.0, 0.0])
    aside = pose.position_m + pose.rotation @ np.array([1.0, 3.0, 0.0])
    assert project_face(model, pose, behind, 0.15) is None
    assert project_face(model, pose, aside, 0.15) is None


def test_the_real_detector_finds_rendered_faces_where_they_project(
        cfg: RobotConfig, wide: tuple[CameraModel, Pose]) -> None:
    model, pose = wide
    detector = make_detector(cfg.faces, cfg.camera("wide"))
    rng = np.random.default_rng(1)
    found = total = 0
    k = 0
    for distance in (1.0, 1.5, 2.0, 2.5, 3.0):
        for az_deg in (-27, -15, 0, 12, 25):
            for height in (1.35, 1.6):
                az = math.radians(az_deg)
                position = (distance * math.cos(az), distance * math.sin(az), height)
                projected = project_face(model, pose, position, 0.15)
                assert projected is not None
                u, v, w = projected
                person = PersonState("p", position, k % 2 == 0, 0.15, SKINS[k % 3])
                k += 1
                if w < 40:
                    continue
                boxes = detector.detect(render(model, pose, [person], rng))
                total += 1
                found += any(math.hypot(b.centre_px[0] - u, b.centre_px[1] - v) < 0.15 * w
                             for b in boxes)
    assert total >= 20
    assert found / total >= 0.9
    assert detector.detect(render(model, pose, [], rng)) == []
    assert detector.detect(render(model, pose, [], rng, exhibits=cfg.exhibits)) == []


def test_each_person_of_the_default_world_is_found_when_looked_at(cfg: RobotConfig) -> None:
    cam = cfg.camera("wide")
    model = CameraModel.from_config(cam)
    detector = make_detector(cfg.faces, cam)
    world = World(load_world())
    rng = np.random.default_rng(3)
    for t in (1.0, 6.0, 15.0, 27.0, 38.0):  # times without occlusion
        people = world.people_at(t)
        for target in people:
            x, y, z = target.position_m
            eye_z = camera_pose(cfg.kinematics, cam, GazeAngles()).position_m[2]
            angles = GazeAngles(spine_yaw_rad=math.atan2(y, x),
                                eye_pitch_rad=-math.atan2(z - eye_z, math.hypot(x, y)))
            pose = camera_pose(cfg.kinematics, cam, angles)
            u, v, w = project_face(model, pose, target.position_m, target.face_width_m)
            image = render(model, pose, people, rng, exhibits=world.exhibits(cfg.exhibits))
            assert any(math.hypot(b.centre_px[0] - u, b.centre_px[1] - v) < 0.15 * w
                       for b in detector.detect(image)), (t, target.name)


def test_faces_partly_outside_the_image_are_clipped(wide: tuple[CameraModel, Pose]) -> None:
    model, pose = wide
    rng = np.random.default_rng(4)
    edge = pose.position_m + pose.rotation @ np.array([1.0, 0.62, 0.0])  # past the left edge
    assert project_face(model, pose, edge, 0.15) is not None
    people = [PersonState("edge", tuple(edge), True, 0.15, SKINS[0]),
              PersonState("close", (0.3, 0.0, 1.0), False, 0.15, SKINS[1])]
    img = render(model, pose, people, rng)
    assert img.shape == (model.height_px, model.width_px, 3)


def test_the_empty_room_is_one_column_of_colours_repeated_plus_small_noise(
        wide: tuple[CameraModel, Pose]) -> None:
    model, pose = wide
    img = render(model, pose, [], np.random.default_rng(5))
    assert img.flags.c_contiguous and img.shape == (model.height_px, model.width_px, 3)
    column = img.min(axis=1)  # the background's colour per row, under noise of 0..6
    assert int((img.astype(int) - column[:, None, :]).max()) <= 6
    assert int(np.ptp(column[:, 0].astype(int))) > 20  # the floor and the wall differ


def test_near_people_hide_far_ones(
        wide: tuple[CameraModel, Pose]) -> None:
    model, pose = wide
    rng = np.random.default_rng(2)
    people = [PersonState("near", (1.5, 0.0, 1.5), True, 0.15, SKINS[0]),
              PersonState("far", (3.0, 0.0, 1.5), False, 0.15, SKINS[1]),
              PersonState("side", (2.0, 0.8, 1.6), False, 0.15, SKINS[2]),
              PersonState("behind", (-1.0, 0.0, 1.5), True, 0.15, SKINS[2])]
    img = render(model, pose, people, rng)
    assert img.shape == (model.height_px, model.width_px, 3) and img.dtype == np.uint8
    u, v, _ = project_face(model, pose, people[0].position_m, 0.15)
    alone = render(model, pose, people[:1], rng)
    assert int(np.abs(img[int(v), int(u)].astype(int) - alone[int(v), int(u)]).max()) <= 8


# --- microphone audio -------------------------------------------------------------------

ANECHOIC = Room(rt60_s=0.0, ambient_noise_db=None)  # the direct sound and sensor noise only


def _one_speaker(position: tuple[float, float, float], noise_db: float = -50.0,
                 room: Room = ANECHOIC) -> World:
    """One person speaking 1-4 s at ``position``; anechoic unless ``room`` says otherwise
    (tests/test_room_acoustics.py covers the room's echoes)."""
    person = PersonSpec("a", ((0.0, *position),), ((1.0, 4.0),), voice_seed=5)
    return World(WorldSpec("w", 5.0, seed=3, noise_level_db=noise_db, people=(person,),
                           room=room))


@pytest.mark.parametrize(("az_deg", "neck_yaw_rad"), [(30.0, 0.0), (-45.0, 0.0), (0.0, 0.4)])
def test_direction_of_a_single_speaker_is_recovered(cfg: RobotConfig, az_deg: float,
                                                    neck_yaw_rad: float) -> None:
    az = math.radians(az_deg)
    position = (2.0 * math.cos(az), 2.0 * math.sin(az), 1.5)
    audio = WorldAudio(_one_speaker(position), cfg, seed=0)
    origin, axis, _ = microphone_frame(cfg, GazeAngles(neck_yaw_rad=neck_yaw_rad))
    truth = predicted_cone_angle(position, origin, axis)
    fs, n = cfg.microphones.sample_rate_hz, 512
    tracker = DoaTracker(cfg.microphones.spacing_m, fs)
    for k in range(int(4.0 * fs / n)):
        est = tracker.step(audio.block(k * n / fs, n, (origin, axis)), voiced=k * n / fs > 1.0)
    assert math.degrees(abs(est.cone_angle_rad - truth)) < 2.0
    block = audio.block(2.0, 8192, (origin, axis))
    tau, _, _ = gcc_phat(block[:, 0], block[:, 1], fs, max_tau_s(cfg.microphones.spacing_m))
    assert math.degrees(abs(cone_angle_rad(tau, cfg.microphones.spacing_m) - truth)) < 2.0


def test_silence_is_room_noise_and_speech_falls_as_one_over_r(cfg: RobotConfig) -> None:
    origin, axis, _ = microphone_frame(cfg, GazeAngles())
    fs = cfg.microphones.sample_rate_hz
    audio = WorldAudio(_one_speaker((2.0, 0.0, 1.3)), cfg)
    quiet = audio.block(0.2, 8000, (origin, axis))
    assert quiet.dtype == np.float32 and quiet.shape == (8000, 2)
    assert 20 * math.log10(float(quiet.std())) == pytest.approx(-50.0, abs=0.5)
    after = audio.block(4.1, 8000, (origin, axis))
    assert 20 * math.log10(float(after.std())) == pytest.approx(-50.0, abs=0.5)
    speech = audio.block(1.0, 3 * fs, (origin, axis))
    assert 20 * math.log10(float(speech.std())) > -40.0
    clean = [WorldAudio(_one_speaker((r, 0.0, float(origin[2])), -150.0), cfg)
             .block(1.0, 3 * fs, (origin, axis)) for r in (1.0, 2.0)]
    assert float(clean[0].std() / clean[1].std()) == pytest.approx(2.0, rel=0.02)


def test_audio_is_deterministic(cfg: RobotConfig) -> None:
    origin, axis, _ = microphone_frame(cfg, GazeAngles(neck_yaw_rad=0.2))
    world = load_world()
    a = WorldAudio(world=World(world), cfg=cfg, seed=4).block(5.5, 777, (origin, axis))
    b = WorldAudio(world=World(world), cfg=cfg, seed=4).block(5.5, 777, (origin, axis))
    c = WorldAudio(world=World(world), cfg=cfg, seed=5).block(5.5, 777, (origin, axis))
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_a_world_with_two_people_of_one_name_is_refused_at_the_second() -> None:
    people = [{"name": n, "path": [[0.0, 1.0 + k, 0.0, 1.5]]}
              for k, n in enumerate(("a", "b", "a"))]
    with pytest.raises(ConfigError, match=r"world\.people\[2\]: duplicate person 'a'"):
        build(WorldSpec, {"name": "x", "duration_s": 1.0, "people": people}, "world")
