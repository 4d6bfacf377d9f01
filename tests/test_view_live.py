"""``simulate --view`` end to end: a Foxglove WebSocket client (``foxglove.sdk.v1``) sees every
channel of the live view advertised, and what they send matches the run: the decisions the
log holds, the focus they name, face boxes where the detector finds faces; the log written
alongside holds the same channels."""

from __future__ import annotations

import base64
import json
import re
import socket
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.foxglove_client import Received, collect, protobuf_decoder
from tests.test_replay import media  # noqa: F401 - the fixture

pytestmark = [pytest.mark.slow, pytest.mark.realtime]  # servers and viewers in real time

ROOT = Path(__file__).resolve().parents[1]
PROTOBUF = {"/camera/wide/image": "foxglove.CompressedImage",
            "/camera/narrow/image": "foxglove.CompressedImage",
            "/camera/wide/annotations": "foxglove.ImageAnnotations",
            "/camera/narrow/annotations": "foxglove.ImageAnnotations",
            "/scene": "foxglove.SceneUpdate"}
JSON = {"/joints": "robotinho.Joints", "/decision": "robotinho.Decision",
        "/tracks": "robotinho.Tracks", "/voice": "robotinho.Voice"}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def live(tmp_path_factory) -> tuple[Received, Path, str]:
    out = tmp_path_factory.mktemp("view")
    port = free_port()
    log = out / "run.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-m", "app", "simulate", "--duration", "4", "--no-video", "--out",
         str(out), "--record", str(log), "--view", "--view-port", str(port)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        got = collect(port, until_s=400)  # until the run ends and the server goes
    finally:
        stdout, stderr = proc.communicate(timeout=400)
    assert proc.returncode == 0, stderr
    assert f"ws://127.0.0.1:{port}" in stderr
    return got, log, stdout


def test_every_channel_is_advertised_with_its_schema(live) -> None:
    got, _, _ = live
    assert set(got.channels) == set(PROTOBUF) | set(JSON)
    for topic, name in PROTOBUF.items():
        c = got.channels[topic]
        assert (c["encoding"], c["schemaName"], c["schemaEncoding"]) == (
            "protobuf", name, "protobuf")
    for topic, name in JSON.items():
        c = got.channels[topic]
        assert (c["encoding"], c["schemaName"], c["schemaEncoding"]) == (
            "json", name, "jsonschema")
        assert json.loads(c["schema"])["title"] == name


def test_every_channel_sends(live) -> None:
    got, _, _ = live
    for topic in got.channels:
        assert got.messages.get(topic), f"nothing on {topic}"


def _log_messages(log: Path) -> dict[str, list]:
    from app.logs.reader import LogReader

    by_topic: dict[str, list] = {}
    for msg in LogReader(log).messages(decode_images=False):
        by_topic.setdefault(msg.topic, []).append(msg)
    return by_topic


def test_decisions_and_the_focus_match_the_run(live) -> None:
    from app.logs.messages import encode

    got, log, _ = live
    logged = _log_messages(log)
    decisions = [m.payload for m in logged["/decision"]]
    bodies = [encode(d)[2] for d in decisions]
    received = [m for _, m in got.messages["/decision"]]
    assert received and all(r in bodies for r in received)
    focused = []
    for log_ns, ann in got.messages["/camera/wide/annotations"]:
        for text in ann["texts"]:
            hit = re.match(r"#(\d+) [\d.]+ m focus$", text["text"])
            if hit:
                focused.append((log_ns / 1e9, int(hit.group(1))))
    assert focused, "no face was drawn as the focus"
    for t, tid in focused:  # the decision in force at the frame (the last one before it)
        before = [d for d in decisions if d.stamp_s <= t + 1e-9]
        assert before and tid in {d.track_id for d in before[-2:]}, (t, tid)


def _boxes(ann: dict) -> list[tuple[float, float, float, float]]:
    out = []
    for p in ann["points"]:
        pts = p["points"]
        if len(pts) == 4:
            xs, ys = [q["x"] for q in pts], [q["y"] for q in pts]
            out.append((min(xs), min(ys), max(xs) - min(xs), max(ys) - min(ys)))
    return out


def _iou(a, b) -> float:
    ax, ay, aw, ah = a
    bx, by, bw, bh = b
    w = max(0.0, min(ax + aw, bx + bw) - max(ax, bx))
    h = max(0.0, min(ay + ah, by + bh) - max(ay, by))
    return w * h / (aw * ah + bw * bh - w * h)


def test_face_boxes_are_where_the_detector_finds_faces(live) -> None:
    from config import load_config
    from perception.faces import make_detector

    got, _, _ = live
    cfg = load_config()
    detector = make_detector(cfg.faces, cfg.camera("wide"))
    images = {ns: m for ns, m in got.messages["/camera/wide/image"]}
    matched = total = 0
    for ns, ann in got.messages["/camera/wide/annotations"]:
        if ns not in images:
            continue
        jpeg = np.frombuffer(base64.b64decode(images[ns]["data"]), np.uint8)
        found = [(d.x_px, d.y_px, d.w_px, d.h_px) for d in detector.detect(
            cv2.imdecode(jpeg, cv2.IMREAD_COLOR))]
        for box in _boxes(ann):
            total += 1
            matched += any(_iou(box, f) > 0.6 for f in found)
    assert total >= 20
    assert matched >= 0.9 * total  # the view's JPEG, not the frame itself, is detected here


def test_scene_shows_robot_people_truth_and_exhibits(live) -> None:
    got, _, _ = live
    tracks = {ns: {p["track_id"] for p in m["persons"]} for ns, m in got.messages["/tracks"]}
    checked = 0
    for ns, update in got.messages["/scene"]:
        ids = {e["id"] for e in update["entities"]}
        assert {"robot", "gaze", "floor"} <= ids
        assert any(i.startswith("truth/") for i in ids)
        assert any(i.startswith("exhibit/") for i in ids)
        if ns in tracks:  # a decision's scene: its people, each with an ellipsoid
            assert {f"person/{t}" for t in tracks[ns]} == {i for i in ids
                                                         if i.startswith("person/")}
            for e in update["entities"]:
                if e["id"].startswith("person/"):
                    assert len(e["spheres"]) == 2
            checked += 1
    assert checked > 0


def test_voice_activity_and_sound_direction(live) -> None:
    got, _, _ = live
    voice = [m for _, m in got.messages["/voice"]]
    assert any(v["voiced"] for v in voice)
    assert any(v["sound"] is not None and abs(v["sound"]["azimuth_rad"]) < 3.2 for v in voice)


def test_the_log_holds_the_same_channels(live) -> None:
    from mcap.reader import make_reader

    got, log, _ = live
    with open(log, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        for topic, c in got.channels.items():
            assert topic in channels, topic
            schema = summary.schemas[channels[topic].schema_id]
            assert schema.name == c["schemaName"]
            if topic.endswith("/image"):  # the log keeps its JSON images (older logs' form)
                assert channels[topic].message_encoding == "json"
                continue
            assert channels[topic].message_encoding == c["encoding"]
            assert schema.encoding == c["schemaEncoding"]
        decode = protobuf_decoder("foxglove.SceneUpdate",
                                  base64.b64encode(summary.schemas[
                                      channels["/scene"].schema_id].data).decode())
        scenes = [decode(m.data) for _, ch, m in reader.iter_messages(topics=["/scene"])]
    assert scenes and all(any(e["id"].startswith("truth/") for e in s["entities"])
                          for s in scenes)
    assert len(scenes) >= len(got.messages["/scene"])  # the view may drop; the log does not


def test_run_serves_the_view_of_the_live_agent(media) -> None:  # noqa: F811
    """``run --view`` on a video, a WAV and the board emulator: a viewer gets every channel
    and the loop's joints with their commands as it runs."""
    from config import load_config
    from hardware.emulators.board import BoardEmulator
    from hardware.joints import ActuatorTable

    cfg = load_config()
    port = free_port()
    with BoardEmulator(ActuatorTable.from_config(cfg), cfg.control_period_s) as emu:
        proc = subprocess.Popen(
            [sys.executable, "-m", "app", "run", "--wide", str(media["wide"]), "--no-narrow",
             "--audio-file", str(media["audio"]), "--port", emu.port, "--duration", "4",
             "--view", "--view-port", str(port)],
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            got = collect(port, until_s=120)
        finally:
            _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    assert set(PROTOBUF) | set(JSON) <= set(got.channels)
    joints = [m for _, m in got.messages.get("/joints", [])]
    assert len(joints) > 50 and all("commands_rad" in j for j in joints)
    assert got.messages.get("/scene")


def test_replay_serves_a_log_at_its_rate(live, tmp_path: Path) -> None:
    """``replay LOG --view --rate 2``: a viewer gets every channel of the log's replay, and
    the replay is held to half the log's length at least (its stamps, paced)."""
    import time

    _, log, _ = live
    port = free_port()
    t0 = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, "-m", "app", "replay", str(log), "--no-video", "--out",
         str(tmp_path / "r"), "--view", "--view-port", str(port), "--rate", "2"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        got = collect(port, until_s=400)
    finally:
        _, stderr = proc.communicate(timeout=400)
    wall_s = time.monotonic() - t0
    assert proc.returncode == 0, stderr
    assert set(got.channels) == set(PROTOBUF) | set(JSON)
    for topic in got.channels:
        assert got.messages.get(topic), f"nothing on {topic}"
    assert wall_s >= 4.0 / 2  # the simulated run's 4 s of log at 2x
