"""ROS 2 over DDS, loopback only: the generated DDS types serialize as rosbags does, and a
second process receives every message type we publish with ROS's DDS type name, the bytes of
rosbags' serialization and the RIHS01 type hash in the endpoint's USER_DATA."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cyclonedds")
pytest.importorskip("rosbags")

from app.logs.messages import ImageMsg, JointsMsg, PersonMsg, TracksMsg  # noqa: E402
from app.ros2 import types as T  # noqa: E402
from app.ros2.messages import RosMessages, decision_json, decision_of  # noqa: E402
from app.runtime.sinks import DecisionRecord, SoundRecord  # noqa: E402
from attention.records import Decision, GazeTarget, PointingTarget, Utterance  # noqa: E402
from config import load_config  # noqa: E402
from perception.measurements import SoundMeasurement  # noqa: E402

# only the tests of DDS in real time carry the realtime marker (scripts/test.sh runs those
# alone); the rest have no timing and run with the other tests, in parallel

ROOT = Path(__file__).resolve().parents[1]


def test_domain() -> int:
    """A domain of this test process alone (other test runs may share the machine)."""
    return 100 + os.getpid() % 120


test_domain.__test__ = False  # type: ignore[attr-defined]


def records(cfg) -> list:
    names = tuple(a.name for a in cfg.actuators)
    image = np.zeros((48, 64, 3), np.uint8)
    image[10:20, 10:30] = (0, 128, 255)
    decision = Decision(
        GazeTarget(2.0, (1.2, 0.8, 0.9), "exhibit", "poster", "explain", None, (0.1, 0, 0)),
        PointingTarget(2.0, (1.2, 0.8, 0.9), "poster", "left"),
        Utterance(2.0, "This is our poster.", "poster"), None)
    sound = SoundMeasurement(2.2, 0.3, 0.05, 0.9, True, (0.0, 0.0, 1.4), (0.0, 1.0, 0.0),
                             (1.0, 0.0, 0.0), 0.3)
    return [JointsMsg(1.5, names, tuple(0.01 * i for i in range(len(names))),
                      tuple(0.02 * i for i in range(len(names)))),
            TracksMsg(2.0, (PersonMsg(3, (1.0, 0.5, 1.6), "confirmed", True, "face"),
                            PersonMsg(4, (2.0, -0.5, 1.5), "confirmed", False, "voice"),
                            PersonMsg(5, (2.0, -0.5, 1.5), "tentative", False, "face"))),
            DecisionRecord(2.0, decision),
            ImageMsg("wide", 2.1, image),
            SoundRecord(2.2, sound)]


def published(cfg) -> dict[str, tuple[str, object]]:
    """topic -> (ROS type, message), the last of each topic."""
    return {topic: (ros_type, msgs[-1]) for topic, (ros_type, msgs) in all_published(cfg).items()}


def all_published(cfg) -> dict[str, tuple[str, list]]:
    """topic -> (ROS type, its messages) (/tf has frames of the joints and of the people)."""
    out: dict[str, tuple[str, list]] = {}
    for record in records(cfg):
        for topic, ros_type, msg in RosMessages(cfg)(record):
            out.setdefault(topic, (ros_type, []))[1].append(msg)
    return out


def test_every_type_serializes_as_rosbags() -> None:
    cfg = load_config()
    msgs = published(cfg)
    types = {t for t, _ in msgs.values()}
    assert types == {"sensor_msgs/msg/JointState", "tf2_msgs/msg/TFMessage",
                     "geometry_msgs/msg/PointStamped", "std_msgs/msg/String",
                     "geometry_msgs/msg/Vector3Stamped", "hri_msgs/msg/IdsList",
                     "std_msgs/msg/Bool", "sensor_msgs/msg/CompressedImage"}
    for ros_type, msg in msgs.values():
        want = T.serialize(msg, ros_type)
        sample = T.to_dds(msg, ros_type)
        assert sample.serialize(use_version_2=False) == want, ros_type
        back = T.from_dds(T.dds_class(ros_type).deserialize(want), ros_type)
        assert T.serialize(back, ros_type) == want, ros_type
        assert T.dds_class(ros_type).__idl_typename__ == T.dds_type_name(ros_type).replace(
            "::", ".")
    assert T.dds_type_name("sensor_msgs/msg/JointState") == "sensor_msgs::msg::dds_::JointState_"
    assert T.type_hash("std_msgs/msg/String") == (
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18")


def test_what_is_published() -> None:
    cfg = load_config()
    msgs = published(cfg)
    assert "/camera/wide/image_raw/compressed" in msgs
    persons = msgs["/humans/persons/tracked"][1]
    assert list(persons.ids) == ["t3", "t4"]  # the tentative one left out
    assert list(msgs["/humans/faces/tracked"][1].ids) == ["t3"]
    assert list(msgs["/humans/voices/tracked"][1].ids) == ["t3", "t4"]
    assert msgs["/humans/voices/t3/is_speaking"][1].data is True
    frames = {t.child_frame_id for t in msgs["/tf"][1].transforms}
    assert {"person_t3", "face_t3", "person_t4", "voice_t4"} <= frames
    joints = RosMessages(cfg)(records(cfg)[0])
    tf = next(m for topic, _, m in joints if topic == "/tf")
    frames = {t.child_frame_id: t for t in tf.transforms}
    assert {"base_link", "torso", "head", "wide_camera", "wide_camera_optical"} <= set(frames)
    q = frames["wide_camera_optical"].transform.rotation
    assert (q.x, q.y, q.z, q.w) == pytest.approx((-0.5, 0.5, -0.5, 0.5))
    decision = json.loads(msgs["/attention/decision"][1].data)
    assert decision["pointing"]["exhibit"] == "poster"
    assert decision["utterance"]["text"] == "This is our poster."
    d = records(cfg)[2].decision
    assert decision_of(decision_json(2.0, d)) == d


@pytest.mark.realtime  # DDS between processes, in real time
def test_a_second_process_receives_every_type() -> None:
    from app.ros2.dds import Node
    from app.ros2.node import Ros2Sink

    cfg = load_config()
    msgs = published(cfg)
    domain = test_domain()
    proc = subprocess.Popen([sys.executable, "-m", "tests.ros2_receiver", str(domain),
                             *msgs], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
        sink = Ros2Sink(Node(domain, loopback=True), RosMessages(cfg))
        end = time.monotonic() + 20
        while proc.poll() is None and time.monotonic() < end:
            for record in records(cfg):  # volatile topics: again until the reader has one
                sink.put(record)
            time.sleep(0.05)
        out = [json.loads(line) for line in proc.stdout]
        sink.close()
    finally:
        proc.kill()
        proc.wait()
    assert {o["topic"] for o in out} == set(msgs)
    every = all_published(cfg)
    for o in out:
        ros_type, candidates = every[o["topic"]]
        assert o.get("type_name") == T.dds_type_name(ros_type), o["topic"]
        assert o.get("user_data") == f"typehash={T.type_hash(ros_type)};", o["topic"]
        got = bytes.fromhex(o["bytes"])
        wanted = [T.serialize(m, ros_type) for m in candidates]
        # DDS pads a sample to 4 bytes, and may say how many in the CDR header's options
        assert any(got[:2] == w[:2] and got[3] & 3 in (0, (-len(w)) % 4)
                   and got[4:] == w[4:] + bytes((-len(w)) % 4) for w in wanted), o["topic"]


def test_the_ros2_section_and_its_flags(tmp_path: Path) -> None:
    import argparse

    from app.cli import ros2
    from app.errors import UserError
    from config import ConfigError

    cfg = load_config()
    assert cfg.ros2.enabled is False and cfg.ros2.domain_id == 0
    bad = tmp_path / "bad.yaml"
    bad.write_text("ros2:\n  hold_s: 3.0\n  neutral_after_s: 1.0\n")
    with pytest.raises(ConfigError, match="ros2.neutral_after_s"):
        load_config(bad)
    bad.write_text("ros2:\n  domain_id: 300\n")
    with pytest.raises(ConfigError, match="ros2.domain_id"):
        load_config(bad)
    args = argparse.Namespace(ros2=True, ros2_domain=42, ros2_loopback=True)
    on = ros2.configured(args, cfg).ros2
    assert (on.enabled, on.domain_id, on.loopback_only) == (True, 42, True)
    with pytest.raises(UserError, match="--ros2-domain"):
        ros2.configured(argparse.Namespace(ros2=True, ros2_domain=-1, ros2_loopback=False),
                        cfg)


def test_requests_look_at_explain_and_mode() -> None:
    from app.runtime.agent import Agent

    cfg = load_config()
    agent = Agent(cfg, drive=False, catch_up=True)
    agent.step(0.0)
    agent.request("look_at", (2.0, 1.0, 1.5))
    d = agent.step(0.01)  # a request decides at once
    assert d is not None and d.gaze.position_m == (2.0, 1.0, 1.5)
    assert (d.gaze.name, d.gaze.reason) == ("look_at", "requested")
    d = agent.step(0.01 + cfg.ros2.look_at_hold_s - 0.1)
    assert d is not None and d.gaze.name == "look_at"
    d = agent.step(0.01 + cfg.ros2.look_at_hold_s + 0.1)
    assert d is not None and d.gaze.name != "look_at"  # the hold is over
    agent.request("mode", "engaged")
    agent.request("explain", "poster")
    t = 0.01 + cfg.ros2.look_at_hold_s + 0.2
    d = agent.step(t)
    assert agent.pipeline.arbiter.mode == "engaged"
    assert d is not None and d.gaze.kind == "exhibit" and d.gaze.name == "poster"
    agent.request("mode", "sleepy")  # refused with a line on stderr, nothing else changes
    agent.step(t + 0.1)
    assert agent.pipeline.arbiter.mode == "engaged"


SENDER = """
import sys, time
from app.ros2.dds import Node
from app.ros2.types import ros_class
from app.ros2.messages import header
node = Node(int(sys.argv[1]), loopback=True)
g = "geometry_msgs/msg/"
point = ros_class(g + "PointStamped")(header=header(0.0, "world"),
                                        point=ros_class(g + "Point")(x=2.0, y=1.0, z=1.5))
elsewhere = ros_class(g + "PointStamped")(header=header(0.0, "map"),
                                            point=ros_class(g + "Point")(x=9.0, y=9.0, z=9.0))
text = ros_class("std_msgs/msg/String")
end = time.monotonic() + 15
while time.monotonic() < end and sys.stdin.readline().strip() == "again":
    node.publish("/attention/look_at", "geometry_msgs/msg/PointStamped", point)
    node.publish("/attention/look_at", "geometry_msgs/msg/PointStamped", elsewhere)
    node.publish("/attention/explain", "std_msgs/msg/String", text(data="poster"))
    node.publish("/attention/mode", "std_msgs/msg/String", text(data="unengaged"))
    print("sent", flush=True)
node.close()
"""


@pytest.mark.realtime  # DDS between processes, in real time
def test_commands_from_another_process_reach_the_agent() -> None:
    import threading

    from app.ros2.dds import Node
    from app.ros2.node import Commands

    domain = test_domain()
    got: list[tuple[str, object]] = []
    lock = threading.Lock()

    def request(kind: str, value: object) -> None:
        with lock:
            got.append((kind, value))

    node = Node(domain, loopback=True)
    commands = Commands(node, request)
    proc = subprocess.Popen([sys.executable, "-c", SENDER, str(domain)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert proc.stdin is not None and proc.stdout is not None
        end = time.monotonic() + 15
        while time.monotonic() < end:
            proc.stdin.write("again\n")
            proc.stdin.flush()
            assert proc.stdout.readline().strip() == "sent"
            time.sleep(0.2)
            with lock:
                if {k for k, _ in got} == {"look_at", "explain", "mode"}:
                    break
        proc.stdin.close()
    finally:
        commands.close()
        node.close()
        proc.kill()
        proc.wait()
    assert ("look_at", (2.0, 1.0, 1.5)) in got
    assert ("explain", "poster") in got and ("mode", "unengaged") in got
    assert all(v != (9.0, 9.0, 9.0) for _, v in got)  # the point in another frame refused


@pytest.mark.realtime  # DDS between processes, in real time
def test_a_camera_from_a_compressed_image_topic() -> None:
    from app.ros2.dds import Node
    from app.ros2.sources import TopicCamera
    from hardware.clock import MonotonicClock

    cfg = load_config()
    domain = test_domain() + 2
    node = Node(domain, loopback=True)
    camera = TopicCamera("wide", "/robot/camera/compressed", node, MonotonicClock())
    camera.open()
    image = next(r for r in records(cfg) if isinstance(r, ImageMsg))
    _, ros_type, msg = RosMessages(cfg)(image)[0]
    try:
        frame = None
        end = time.monotonic() + 10
        while frame is None and time.monotonic() < end:
            node.publish("/robot/camera/compressed", ros_type, msg)
            frame = camera.read(0.1)
    finally:
        camera.close()
        node.close()
    assert frame is not None and frame.camera == "wide"
    assert frame.image.shape == image.image.shape
    assert np.abs(frame.image.astype(int) - image.image).mean() < 3  # JPEG


def test_perceive_and_following_need_ros2() -> None:
    for args in (["perceive", "--wide", "x.avi"], ["run", "--decisions-from", "ros2"]):
        proc = subprocess.run([sys.executable, "-m", "app", *args], capture_output=True,
                              text=True, timeout=60, cwd=ROOT)
        assert proc.returncode == 2
        assert "add --ros2" in proc.stderr, proc.stderr


def test_the_sink_drops_the_topics_of_people_gone_and_counts_failed_writes() -> None:
    from app.ros2.node import Ros2Sink

    class FakeNode:
        def __init__(self) -> None:
            self.dropped: list[str] = []
            self.fail = False

        def publish(self, topic, ros_type, msg, profile) -> int:
            return -10 if self.fail else 0

        def drop_writer(self, topic: str) -> None:
            self.dropped.append(topic)

        def close(self) -> None:
            pass

    cfg = load_config()
    node = FakeNode()
    sink = Ros2Sink(node, RosMessages(cfg))  # type: ignore[arg-type]
    person = PersonMsg(3, (1.0, 0.5, 1.6), "confirmed", True, "face")
    sink.put(TracksMsg(1.0, (person,)))
    sink.put(TracksMsg(1.1, (person,)))
    assert node.dropped == []
    sink.put(TracksMsg(1.2, ()))
    assert node.dropped == ["/humans/voices/t3/is_speaking"]
    node.fail = True
    sink.put(TracksMsg(1.3, ()))
    assert sink.failed == 3 and sink.published > 0  # the three IdsLists; nothing raised
