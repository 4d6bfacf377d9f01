"""The live view's parts: its geometry, the converters to Foxglove messages (decoded back as a
viewer would), the encoder's channels and state, the log carrying them, the pacer of replays,
and the one-line errors of its flags."""

from __future__ import annotations

import base64
import math
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.errors import UserError
from app.logs.messages import JointsMsg
from app.runtime.pacing import Pacer
from app.runtime.sinks import (
    DecisionRecord,
    FramesRecord,
    PersonsRecord,
    SoundRecord,
    VoiceRecord,
)
from app.view import draw
from app.view.encoder import ViewEncoder, channel_specs
from app.view.geometry import (
    direction_quaternion,
    ellipsoid,
    field_in_image,
    nearest_track,
    quaternion,
)
from app.view.server import ViewSink, is_loopback
from attention.records import Decision, GazeTarget, PointingTarget
from config import load_config
from gaze.kinematics import Pose, rot_rpy
from hardware.clock import VirtualClock
from perception.camera import Frame
from perception.camera_model import CameraModel
from perception.faces import Detection
from perception.measurements import FaceMeasurement, FrameResult, SoundMeasurement
from tests.foxglove_client import protobuf_decoder

ROOT = Path(__file__).resolve().parents[1]


def _rotate(q, v) -> np.ndarray:
    """``v`` rotated by the unit quaternion ``q`` (x, y, z, w)."""
    x, y, z, w = q
    u = np.array([x, y, z])
    v = np.asarray(v, dtype=float)
    return 2 * u.dot(v) * u + (w * w - u.dot(u)) * v + 2 * w * np.cross(u, v)


def _decoder(kind):
    schema = kind.get_schema()
    return protobuf_decoder(schema.name, base64.b64encode(bytes(schema.data)).decode())


@settings(max_examples=60, deadline=None)
@given(st.tuples(*[st.floats(-3.1, 3.1)] * 3))
def test_quaternion_of_a_rotation_rotates_as_it(rpy) -> None:
    r = rot_rpy(rpy)
    q = quaternion(r)
    assert math.isclose(sum(c * c for c in q), 1.0, rel_tol=1e-9)
    for axis in np.eye(3):
        assert np.allclose(_rotate(q, axis), r @ axis, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
def test_direction_quaternion_turns_x_onto_the_direction(x, y, z) -> None:
    d = np.array([x, y, z])
    if np.linalg.norm(d) < 1e-3:
        return
    assert np.allclose(_rotate(direction_quaternion(d), [1, 0, 0]), d / np.linalg.norm(d),
                       atol=1e-9)


def test_ellipsoid_axes_are_two_sigma_each_side_along_the_eigenvectors() -> None:
    r = rot_rpy((0.0, 0.0, 0.7))
    cov = r @ np.diag([0.04, 0.01, 0.0025]) @ r.T  # sigmas 0.2, 0.1, 0.05 m
    size, q = ellipsoid(cov)
    axes = sorted(zip(size, np.eye(3)), key=lambda a: -a[0])
    assert [s for s, _ in axes] == pytest.approx([0.8, 0.4, 0.2])
    longest = _rotate(q, axes[0][1])
    assert abs(longest @ (r @ [1, 0, 0])) == pytest.approx(1.0)


def test_nearest_track_within_reach_only() -> None:
    tracks = {1: (2.0, 0.0, 1.5), 2: (2.0, 1.0, 1.5)}
    assert nearest_track(tracks, (2.1, 0.1, 1.5)) == 1
    assert nearest_track(tracks, (2.0, 0.8, 1.5)) == 2
    assert nearest_track(tracks, (5.0, 0.0, 1.5)) is None


def test_narrow_field_is_centred_in_the_wide_image_when_the_cameras_coincide() -> None:
    cfg = load_config()
    wide = CameraModel.from_config(cfg.camera("wide"))
    narrow = CameraModel.from_config(cfg.camera("narrow"))
    pose = Pose(np.eye(3), np.zeros(3))
    loop = np.array(field_in_image(narrow, pose, wide, pose, depth_m=3.0))
    w = cfg.camera("wide").resolution_px[0]
    half = (w / 2) * math.tan(cfg.camera("narrow").hfov_rad / 2) / math.tan(
        cfg.camera("wide").hfov_rad / 2)
    assert loop[:, 0].min() == pytest.approx((w - 1) / 2 - half, abs=1.0)
    assert loop[:, 0].max() == pytest.approx((w - 1) / 2 + half, abs=1.0)
    assert loop[:, 1].mean() == pytest.approx((cfg.camera("wide").resolution_px[1] - 1) / 2,
                                              abs=1.0)
    behind = Pose(rot_rpy((0.0, 0.0, math.pi)), np.zeros(3))
    assert field_in_image(narrow, behind, wide, pose) == []


def _result(camera: str, stamp: float, boxes) -> FrameResult:
    dets, meas = [], []
    for (x, y, w, h), pos in boxes:
        dets.append(Detection(x, y, w, h, 0.9))
        r = math.dist(pos, (0.0, 0.0, 0.0))
        az = math.atan2(pos[1], pos[0])
        el = math.asin(pos[2] / r)
        meas.append(FaceMeasurement(stamp, camera, az, el, r, np.eye(3).tolist(),
                                    (0.0, 0.0, 0.0), 0.9, (x, y, w, h)))
    frame = Frame(camera, stamp, 0, np.zeros((582, 765, 3), np.uint8))
    return FrameResult(frame, tuple(dets), tuple(meas))


def _decision(t: float, track_id: int | None, pointing: bool = False) -> Decision:
    target = GazeTarget(t, (2.0, 0.0, 1.5), "person", str(track_id), "speaking", track_id)
    point = PointingTarget(t, (1.0, 2.0, 1.0), "globe", "left") if pointing else None
    return Decision(gaze=target, pointing=point, utterance=None, focus_id=track_id)


def test_annotations_draw_boxes_ids_ranges_the_focus_and_the_narrow_field() -> None:
    cfg = load_config()
    enc = ViewEncoder(cfg)
    result = _result("wide", 1.0, [((100, 80, 40, 50), (2.0, 0.0, 1.5)),
                                   ((400, 90, 30, 38), (3.0, -1.0, 1.5)),
                                   ((600, 90, 30, 38), (0.5, 3.0, 0.0))])
    record = FramesRecord(1.0, (result,), _decision(1.0, 7),
                          {7: (2.0, 0.05, 1.5), 8: (3.0, -1.0, 1.6)})
    msgs = enc.messages(record)
    assert [m.topic for m in msgs] == ["/camera/wide/image", "/camera/wide/annotations"]
    ann = _decoder(draw.fm.ImageAnnotations)(msgs[1].data)
    texts = [t["text"] for t in ann["texts"]]
    assert "#7 2.5 m focus" in texts and "#8 3.5 m" in texts and "? 3.0 m" in texts
    assert "narrow camera" in texts
    assert any("focus: person 7 (speaking)" in t for t in texts)
    loops = [p for p in ann["points"] if p["type"] == "LINE_LOOP"]
    assert len(loops) == 4  # three faces and the narrow camera's field
    focus = next(p for p in loops if p["outline_color"]["r"] == pytest.approx(1.0)
                 and p["outline_color"]["g"] < 0.2)
    assert {(q["x"], q["y"]) for q in focus["points"]} == {(100, 80), (140, 80), (140, 130),
                                                           (100, 130)}
    image = _decoder(draw.fm.CompressedImage)(msgs[0].data)
    assert image["format"] == "jpeg" and image["frame_id"] == "wide"
    assert image["timestamp"] == "1970-01-01T00:00:01Z"


def test_scene_holds_the_robot_people_with_uncertainty_truth_exhibits_pointing_and_sound(
) -> None:
    from app.sim.world import PersonState

    cfg = load_config()
    truth = [PersonState("ada", (2.0, 0.1, 1.5), True, 0.15, (0, 0, 0))]
    enc = ViewEncoder(cfg, truth=lambda t: truth)
    enc.messages(DecisionRecord(2.0, _decision(2.0, 4, pointing=True)))
    enc.messages(SoundRecord(2.0, SoundMeasurement(2.0, 0.1, 0.05, 1.0, True, (0.0, 0.0, 1.0),
                                                   (0.0, 1.0, 0.0), (1.0, 0.0, 0.0), 0.3)))

    class Estimate:
        track_id, position_m, status, speaking, unseen_speaker = 4, (2.0, 0.0, 1.5), \
            "confirmed", True, False
        covariance = np.diag([0.04, 0.01, 0.01]).tolist()

    msgs = enc.messages(PersonsRecord(2.0, (Estimate(),)))
    assert [m.topic for m in msgs] == ["/scene"]
    update = _decoder(draw.fm.SceneUpdate)(msgs[0].data)
    assert update["deletions"][0]["type"] == "ALL"
    ent = {e["id"]: e for e in update["entities"]}
    assert {"robot", "gaze", "pointing", "person/4", "truth/ada", "sound"} <= set(ent)
    assert {f"exhibit/{e.name}" for e in cfg.exhibits} <= set(ent)
    person = ent["person/4"]
    assert person["texts"][0]["text"] == "#4 speaking focus"
    assert sorted(person["spheres"][1]["size"].values()) == pytest.approx([0.4, 0.4, 0.8])
    assert ent["pointing"]["lines"][0]["points"][-1] == {"x": 1.0, "y": 2.0, "z": 1.0}
    voice = enc.messages(VoiceRecord(2.1, True))
    assert [m.topic for m in voice] == ["/voice"]
    assert b'"azimuth_rad":0.3' in voice[0].data and b'"voiced":true' in voice[0].data


def test_joints_give_their_json_and_a_thinned_scene() -> None:
    cfg = load_config()
    enc = ViewEncoder(cfg, scene_period_s=0.1)
    names = tuple(a.name for a in cfg.actuators)
    topics = []
    for k in range(25):  # 12 ms cycles: 0.3 s
        topics += [m.topic for m in enc.messages(JointsMsg(0.012 * k, names,
                                                            (0.0,) * len(names)))]
    assert topics.count("/joints") == 25
    assert topics.count("/scene") == 3  # at 0, 0.108 and 0.216 s
    only = enc.messages(JointsMsg(1.0, names, (0.0,) * len(names)), lambda t: t == "/scene")
    assert [m.topic for m in only] == ["/scene"]


def test_log_channels_leave_out_what_the_log_has_already() -> None:
    live = channel_specs(["wide", "narrow"])
    log = channel_specs(["wide", "narrow"], images=False, log_topics=False)
    assert set(live) - set(log) == {"/camera/wide/image", "/camera/narrow/image", "/joints",
                                    "/decision", "/tracks"}
    assert live["/scene"] == log["/scene"]


def test_a_log_with_the_view_channels_replays_its_json_topics_only(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    from app.logs.reader import LogReader
    from app.logs.writer import LogWriter
    from app.runtime.sinks import RecorderSink
    from config.loader import default_text

    cfg = load_config()
    names = tuple(a.name for a in cfg.actuators)
    path = tmp_path / "view.mcap"
    sink = RecorderSink(LogWriter(path, default_text()),
                        ViewEncoder(cfg, images=False, log_topics=False))
    for k in range(20):
        sink.put(JointsMsg(0.012 * k, names, (0.0,) * len(names)))
        sink.put(VoiceRecord(0.012 * k, k % 2 == 0))
    result = _result("wide", 0.1, [((100, 80, 40, 50), (2.0, 0.0, 1.5))])
    sink.put(FramesRecord(0.1, (result,), None, {}))
    sink.close()
    topics = {m.topic for m in LogReader(path)}
    assert topics == {"/joints", "/voice"}
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    logged = {c.topic: c.message_encoding for c in summary.channels.values()}
    assert logged == {"/joints": "json", "/voice": "json", "/scene": "protobuf",
                      "/camera/wide/annotations": "protobuf"}


def test_pacer_holds_items_to_their_stamps_at_the_rate() -> None:
    clock = VirtualClock(start_s=100.0)
    pace = Pacer(clock, rate=2.0)
    for stamp, now in ((10.0, 100.0), (10.5, 100.25), (12.0, 101.0), (11.0, 101.0)):
        pace(stamp)
        assert clock.now() == pytest.approx(now)
    assert pace.waited_s == pytest.approx(1.0)
    with pytest.raises(ValueError):
        Pacer(clock, rate=0.0)


def test_a_paced_log_replay_takes_the_log_s_time(tmp_path: Path) -> None:
    from app.logs.reader import LogReader
    from app.logs.writer import LogWriter
    from app.runtime.offline import replay_log
    from config.loader import default_text

    cfg = load_config()
    names = tuple(a.name for a in cfg.actuators)
    path = tmp_path / "joints.mcap"
    with LogWriter(path, default_text()) as writer:
        for k in range(101):
            writer.joints(5.0 + 0.012 * k, names, [0.0] * len(names))
    clock = VirtualClock()
    replay_log(cfg, LogReader(path), tmp_path, video=False, pace=Pacer(clock, rate=0.5))
    assert clock.now() == pytest.approx(2.4)  # 1.2 s of log at half speed


def test_loopback_hosts() -> None:
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.5")


def test_a_port_in_use_is_one_line_user_error() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(UserError, match=f"--view-port {port}: cannot serve"):
            ViewSink(ViewEncoder(load_config()), port=port)


def test_a_free_port_is_served_and_stopped() -> None:
    sink = ViewSink(ViewEncoder(load_config()), port=0)
    try:
        assert sink.port > 0
        with socket.create_connection(("127.0.0.1", sink.port), timeout=2):
            pass
    finally:
        sink.close()


@pytest.mark.parametrize("args, message", [
    (["replay", "--audio", "x.wav", "--rate", "0"], "--rate must be positive, got 0"),
    (["simulate", "--view", "--view-port", "70000", "--duration", "1"],
     "--view-port must be in 0..65535, got 70000"),
])
def test_flag_errors_are_one_line_with_status_2(args, message, tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "app", *args, "--out", str(tmp_path)],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1].endswith(message)


def test_the_layout_file_is_the_one_the_script_writes_and_names_every_view_channel() -> None:
    import importlib.util
    import json

    spec = importlib.util.spec_from_file_location("foxglove_layout",
                                                  ROOT / "scripts" / "foxglove_layout.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    cfg = load_config()
    written = json.loads((ROOT / "docs" / "foxglove_layout.json").read_text())
    assert written == module.layout(cfg)
    text = json.dumps(written)
    for topic in channel_specs([c.name for c in cfg.cameras]):
        if topic != "/tracks":  # the tracks are drawn in the scene
            assert f'"{topic}' in text, topic
