"""rosbag2 in and out: ``replay BAG`` over bags written by ``rosbags`` from a video and a WAV
(MCAP and SQLite3 storage, raw and compressed images, both audio_common_msgs variants), and
``export --ros2-bag`` of a log, replayed again."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.bench.detect import _photo, placed_face
from app.logs.ros_types import AUDIO_WITH_INFO, ROS_DRIVERS_AUDIO, typestore
from app.sim.signals import speech_like
from perception.microphone import read_wav, write_wav

ROOT = Path(__file__).resolve().parents[1]
pytest.importorskip("skimage")
pytest.importorskip("rosbags")

T0_NS = 1_700_000_000 * 1_000_000_000  # bags from a robot carry the wall clock's stamps
FRAMES = 75  # 3 s at 25 Hz


def run_cli(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "app", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)


@pytest.fixture(scope="module")
def media(tmp_path_factory) -> dict:
    """A video of a person standing still (the rendered face of test_replay.py: OpenCV ships
    no sample video in its wheel) and a stereo WAV of speech, read back as files."""
    d = tmp_path_factory.mktemp("bagmedia")
    video = d / "wide.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (765, 582))
    frame, _ = placed_face("astronaut", 90, 765, 582, np.random.default_rng(0), _photo("coffee"))
    for _ in range(FRAMES):
        writer.write(frame)
    writer.release()
    voice, _ = speech_like(3.0, 48000, np.random.default_rng(1))
    delay = 9  # samples at 48 kHz: the left microphone hears it first
    wav = d / "mics.wav"
    write_wav(wav, np.stack([voice[delay:], voice[:-delay]], axis=1), 48000)
    cap = cv2.VideoCapture(str(video))
    frames = []
    while True:
        ok, image = cap.read()
        if not ok:
            break
        frames.append(image)
    samples, rate = read_wav(wav)
    return {"frames": frames, "audio": samples, "rate": rate, "dir": d}


def _pcm16(samples: np.ndarray) -> np.ndarray:
    return np.round(np.clip(samples, -1, 1) * 32767).astype("<i2")


def make_bag(path: Path, media: dict, storage: str = "mcap", images: str = "compressed",
             audio: str | None = "ros-drivers", rate: int = 48000, joints: bool = True,
             image_topic: str = "/camera/image_raw") -> Path:
    """A rosbag2 written by rosbags: the video at 25 Hz (header stamps, the log time a few ms
    later), the audio in 1024-frame messages, the joint states (the head at neutral)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from config import load_config
    from gaze.gaze_controller import GazeController

    store = typestore(AUDIO_WITH_INFO if audio == "newer" else ROS_DRIVERS_AUDIO)
    T = store.types

    def header(ns: int, frame_id: str = "cam") -> object:
        return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
            sec=ns // 10**9, nanosec=ns % 10**9), frame_id=frame_id)

    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    messages: list[tuple[int, str, str, object]] = []
    for k, frame in enumerate(media["frames"]):
        ns = T0_NS + k * 40_000_000
        if images == "compressed":
            jpeg = cv2.imencode(".jpg", frame)[1].reshape(-1)
            msg = T["sensor_msgs/msg/CompressedImage"](header=header(ns), format="jpeg",
                                                       data=jpeg)
            messages.append((ns + 7_000_000, image_topic + "/compressed",
                             "sensor_msgs/msg/CompressedImage", msg))
        else:
            rgb = cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
            h, w = rgb.shape[:2]
            msg = T["sensor_msgs/msg/Image"](header=header(ns), height=h, width=w,
                                             encoding="rgb8", is_bigendian=0, step=w * 3,
                                             data=rgb.reshape(-1))
            messages.append((ns + 7_000_000, image_topic, "sensor_msgs/msg/Image", msg))
    if audio is not None:
        samples = media["audio"]
        if rate != media["rate"]:
            from scipy.signal import resample_poly

            samples = resample_poly(samples, rate, media["rate"], axis=0)
        pcm = _pcm16(samples)
        chunk = 1024
        if audio == "ros-drivers":
            info = T["audio_common_msgs/msg/AudioInfo"](
                channels=2, sample_rate=rate, sample_format="S16LE", bitrate=rate * 32,
                coding_format="wave")
            messages.append((T0_NS, "/audio/audio_info", "audio_common_msgs/msg/AudioInfo",
                             info))
        for i in range(0, pcm.shape[0] - chunk + 1, chunk):
            ns = T0_NS + i * 10**9 // rate
            block = pcm[i:i + chunk]
            if audio == "ros-drivers":
                data = T["audio_common_msgs/msg/AudioData"](
                    data=np.frombuffer(block.tobytes(), np.uint8))
                msg = T["audio_common_msgs/msg/AudioDataStamped"](header=header(ns, "mic"),
                                                                  audio=data)
                messages.append((ns + 3_000_000, "/audio/audio_stamped",
                                 "audio_common_msgs/msg/AudioDataStamped", msg))
            else:
                empty = {f: np.zeros(0, dt) for f, dt in (
                    ("float32_data", np.float32), ("int32_data", np.int32),
                    ("int8_data", np.int8), ("uint8_data", np.uint8))}
                data = T["audio_common_msgs/msg/AudioData"](int16_data=block.reshape(-1),
                                                            **empty)
                info = T["audio_common_msgs/msg/AudioInfo"](format=8, channels=2, rate=rate,
                                                            chunk=chunk)
                msg = T["audio_common_msgs/msg/AudioStamped"](
                    header=header(ns, "mic"),
                    audio=T["audio_common_msgs/msg/Audio"](audio_data=data, info=info))
                messages.append((ns + 3_000_000, "/audio",
                                 "audio_common_msgs/msg/AudioStamped", msg))
    if joints:
        names = list(GazeController(load_config()).actuators)
        for k in range(FRAMES * 2):
            ns = T0_NS + k * 20_000_000
            empty = np.zeros(0, np.float64)
            msg = T["sensor_msgs/msg/JointState"](header=header(ns, ""), name=names,
                                                  position=np.zeros(len(names)),
                                                  velocity=empty, effort=empty)
            messages.append((ns, "/joint_states", "sensor_msgs/msg/JointState", msg))
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        conns: dict[str, object] = {}
        for log_ns, topic, msgtype, msg in sorted(messages, key=lambda m: m[0]):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(conns[topic], log_ns, store.serialize_cdr(msg, msgtype))
    return path


def test_replay_of_a_bag_from_a_video_and_a_wav(media, tmp_path: Path, capsys) -> None:
    from app.cli.main import main

    bag = make_bag(tmp_path / "bag", media)  # MCAP, JPEG, ros-drivers audio at 48 kHz
    out = tmp_path / "out"
    capsys.readouterr()
    status = main(["replay", str(bag), "--out", str(out), "--json"])  # in this process
    stdout, stderr = capsys.readouterr()
    assert status == 0, stderr
    data = json.loads(stdout)
    assert data["topics"] == {"wide": "/camera/image_raw/compressed",
                              "audio": "/audio/audio_stamped",
                              "audio_info": "/audio/audio_info", "joints": "/joint_states"}
    assert data["frames"] == FRAMES and data["detections"] >= FRAMES - 5
    assert data["voiced_blocks"] > 20 and data["tracks"] == 1
    assert data["duration_s"] == pytest.approx(3.0, abs=0.05)
    tracked = {k: v for k, v in data["attention_share"].items() if k.startswith("track")}
    assert max(tracked.values()) > 0.8
    assert (out / "cameras.mp4").stat().st_size > 10_000
    for name in ("decisions.csv", "tracks.csv"):
        assert len((out / name).read_text().splitlines()) > 10, name
    assert json.loads((out / "summary.json").read_text()) == data


def test_raw_images_in_sqlite3_with_the_newer_audio_give_the_same_perception(
        media, tmp_path: Path) -> None:
    from app.logs.bag_reader import BagReader
    from app.runtime.offline import replay_bag
    from config import load_config

    cfg = load_config()
    results = {}
    for name, kwargs in (("mcap", {}),
                         ("sqlite3", {"storage": "sqlite3", "images": "raw", "audio": "newer",
                                      "rate": 16000})):
        path = make_bag(tmp_path / name, media, **kwargs)
        with BagReader(path, cfg.microphones.sample_rate_hz) as bag:
            bag.select(["wide", "narrow"], {})
            (tmp_path / f"out-{name}").mkdir()
            results[name] = replay_bag(cfg, bag, tmp_path / f"out-{name}", video=False)
    raw = results["sqlite3"]
    assert raw["topics"]["wide"] == "/camera/image_raw"
    assert raw["topics"]["audio"] == "/audio" and raw["topics"]["audio_info"] is None
    assert raw["frames"] == FRAMES and raw["tracks"] == 1
    # the raw frames are the JPEG's source: detections within a frame or two of each other
    assert abs(raw["detections"] - results["mcap"]["detections"]) <= 2
    assert abs(raw["voiced_blocks"] - results["mcap"]["voiced_blocks"]) <= 3
    assert raw["audio_blocks"] == pytest.approx(results["mcap"]["audio_blocks"], abs=2)


@pytest.mark.parametrize("variant", ["ros-drivers", "newer"])
def test_both_audio_variants_decode_to_the_recorded_samples(media, tmp_path: Path,
                                                            variant: str) -> None:
    from app.logs.bag_reader import BagReader

    path = make_bag(tmp_path / "bag", media, audio=variant, rate=16000, joints=False)
    with BagReader(path, 16000) as bag:
        bag.select(["wide"], {"wide": "none"})
        blocks = list(bag.messages())
    assert {m.topic for m in blocks} == {"/audio"}
    assert all(m.payload.shape == (320, 2) for m in blocks)
    stamps = np.array([m.stamp_s for m in blocks])
    assert stamps[0] == pytest.approx(T0_NS / 1e9) and np.allclose(np.diff(stamps), 0.02,
                                                                 atol=1e-5)
    from scipy.signal import resample_poly

    expect = _pcm16(resample_poly(media["audio"], 1, 3, axis=0)) / 32767.0
    got = np.concatenate([m.payload for m in blocks])
    assert got.shape[0] > 16000 * 2.9
    assert np.abs(got - expect[: got.shape[0]]).max() < 1e-4


@pytest.mark.parametrize("rate", [48000, 44100, 8000, 16000])
def test_audio_resampled_in_windows_is_resampled_whole(rate: int) -> None:
    from scipy.signal import resample_poly

    from app.logs.bag_audio import AudioRun

    rng = np.random.default_rng(rate)
    samples = rng.uniform(-0.5, 0.5, (rate * 3, 2)).astype(np.float32)
    run = AudioRun(rate, 16000, window_s=0.37)  # many windows, cut anywhere
    blocks = []
    for i in range(0, samples.shape[0], 1000):
        blocks.extend(run.add(T0_NS + i * 10**9 // rate, samples[i:i + 1000]))
    blocks.extend(run.close())
    got = np.concatenate([b.payload for b in blocks])
    whole = resample_poly(samples, 16000 // np.gcd(16000, rate), rate // np.gcd(16000, rate),
                          axis=0)
    assert got.shape[0] == whole.shape[0] // 320 * 320
    assert np.abs(got - whole[: got.shape[0]]).max() < 1e-5
    stamps = np.array([b.stamp_s for b in blocks]) - T0_NS / 1e9
    assert np.allclose(stamps, 0.02 * np.arange(len(blocks)), atol=2e-6)


def test_feed_bag_gives_the_span_of_the_bag(media, tmp_path: Path) -> None:
    from app.runtime.agent import Agent
    from app.runtime.offline import feed_bag
    from config import load_config

    path = make_bag(tmp_path / "bag", {**media, "frames": []}, audio="newer", rate=16000,
                    joints=False)
    agent = Agent(load_config(), drive=False, catch_up=True)
    start, end = feed_bag(agent, path, {"audio": "/audio"})  # the sound alone
    agent.close()
    assert start == pytest.approx(T0_NS / 1e9)
    assert end - start == pytest.approx(2.98, abs=0.07)
    assert agent.pipeline.counts.audio_blocks == pytest.approx(150, abs=4)
    assert agent.pipeline.counts.voiced_blocks > 20


def test_raw_encodings_decode_to_bgr() -> None:
    from app.logs.bag_images import RawImage

    bgr = np.random.default_rng(0).integers(0, 255, (4, 5, 3), dtype=np.uint8)
    padded = np.zeros((4, 16), np.uint8)  # rows padded to a step of 16 bytes
    padded[:, :15] = bgr.reshape(4, 15)
    assert np.array_equal(RawImage(4, 5, "bgr8", 16, padded.reshape(-1)).decode(), bgr)
    rgb = bgr[:, :, ::-1].reshape(-1)
    assert np.array_equal(RawImage(4, 5, "rgb8", 15, rgb).decode(), bgr)
    mono = bgr[:, :, 0].copy()
    assert np.array_equal(RawImage(4, 5, "mono8", 5, mono.reshape(-1)).decode(),
                          np.repeat(mono[:, :, None], 3, axis=2))
    with pytest.raises(ValueError, match="16UC1"):
        RawImage(4, 5, "16UC1", 10, np.zeros(40, np.uint8)).decode()


@pytest.mark.slow
def test_export_to_a_bag_and_replay_it_gives_what_the_log_gives(simulated_log,
                                                                tmp_path: Path,
                                                                capsys) -> None:
    from app.cli.main import main

    log, _ = simulated_log  # simulate --duration 3 --no-video --record, shared
    bag = tmp_path / "bag"
    capsys.readouterr()
    status = main(["export", str(log), "--ros2-bag", str(bag)])  # in this process
    out, err = capsys.readouterr()
    assert status == 0, err
    assert "/joint_states" in out
    from ruamel.yaml import YAML

    meta = YAML(typ="safe").load((bag / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    assert info["storage_identifier"] == "mcap" and info["version"] == 9
    topics = {t["topic_metadata"]["name"]: t["topic_metadata"]
              for t in info["topics_with_message_count"]}
    assert {"/joint_states", "/camera/wide/image_raw/compressed", "/audio/audio_stamped",
            "/audio/audio_info", "/attention/decision", "/attention/gaze_target",
            "/attention/tracks"} <= set(topics)
    assert all(t["type_description_hash"].startswith("RIHS01_") for t in topics.values())
    from mcap.reader import make_reader

    with open(bag / info["relative_file_paths"][0], "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        schemas = {s.name: s for s in reader.get_summary().schemas.values()}
    assert schemas["audio_common_msgs/msg/AudioDataStamped"].encoding == "ros2msg"
    assert b"uint8[] data" in schemas["audio_common_msgs/msg/AudioDataStamped"].data
    from app.logs.bag_reader import is_ros2_bag

    # both are MCAP: the bag's file is told from the log by its profile and schemas
    assert is_ros2_bag(bag / info["relative_file_paths"][0]) and not is_ros2_bag(log)

    replays = {}
    for name, path in (("log", log), ("bag", bag)):
        capsys.readouterr()
        assert main(["replay", str(path), "--no-video", "--out", str(tmp_path / name),
                     "--json"]) == 0
        replays[name] = json.loads(capsys.readouterr().out)
    for key in ("duration_s", "frames", "detections", "audio_blocks", "voiced_blocks",
                "tracks", "decisions"):
        assert replays["bag"][key] == replays["log"][key], key
    assert replays["bag"]["frames"] > 100


def test_bag_errors_are_one_line(media, tmp_path: Path, capsys) -> None:
    from app.cli.main import main
    from app.logs.bag_reader import is_ros2_bag

    blind = make_bag(tmp_path / "blind", {"frames": []}, audio=None)  # joint states only
    good = make_bag(tmp_path / "good", media, audio=None, joints=False)
    plain = tmp_path / "plain"
    plain.mkdir()
    (tmp_path / "exists").mkdir()
    assert is_ros2_bag(blind) and not is_ros2_bag(plain)
    for args, expect in (
            (["replay", str(blind)], f"error: {blind}: no image topic"),
            (["replay", str(good), "--bag-wide", "/nope"], f"error: {good}: no topic /nope"),
            (["replay", str(good), "--bag-audio", "/camera/image_raw/compressed"],
             f"error: {good}: /camera/image_raw/compressed is sensor_msgs/msg/CompressedImage,"
             " not audio"),
            (["replay", str(plain)], f"error: {plain}: a directory without metadata.yaml"),
            (["export", str(tmp_path / "x.mcap"), "--ros2-bag", str(tmp_path / "exists")],
             f"error: {tmp_path / 'exists'} exists already"),
            (["export", str(tmp_path / "x.mcap")], "error: export needs"),
            (["replay", "--bag-audio", "/a"], "error: --bag-audio names a topic of a rosbag2")):
        status = main(args)
        err = capsys.readouterr().err
        assert status == 2 and err.startswith(expect), err
        assert len(err.strip().splitlines()) == 1
    # the exit status of the command itself
    proc = run_cli("replay", str(good), "--bag-joints", "/nope", timeout=120)
    assert proc.returncode == 2 and proc.stderr.startswith(f"error: {good}: no topic /nope")
