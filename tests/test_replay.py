"""``robotinho replay`` over plain media files from other tools."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.bench.detect import _photo, placed_face
from app.sim.signals import speech_like
from perception.microphone import write_wav

ROOT = Path(__file__).resolve().parents[1]
pytest.importorskip("skimage")


@pytest.fixture(scope="session")
def media(tmp_path_factory) -> dict[str, Path]:
    """A 3 s video of a person standing still and a stereo WAV of speech from the left: the
    cameras and microphone of the replay, ``run`` and ROS 2 tests, which only read them. Made
    once a session (once a pytest-xdist worker), not once for each of the modules using it."""
    d = tmp_path_factory.mktemp("media")
    video = d / "wide.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (765, 582))
    rng = np.random.default_rng(0)
    background = _photo("coffee")
    frame, _ = placed_face("astronaut", 90, 765, 582, rng, background)
    for _ in range(75):  # 3 s of a person standing still
        writer.write(frame)
    writer.release()
    fs = 16000
    voice, _ = speech_like(3.0, fs, np.random.default_rng(1))
    delay = 3  # samples: the left microphone hears it first
    stereo = np.stack([voice[delay:], voice[:-delay]], axis=1).astype(np.float32)
    wav = d / "mics.wav"
    write_wav(wav, stereo, fs)
    return {"wide": video, "audio": wav, "dir": d}


def test_replay_of_video_and_audio(media, tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    status, stdout, stderr = _replay(capsys, "--wide", str(media["wide"]), "--audio",
                                     str(media["audio"]), "--out", str(out), "--json")
    assert status == 0, stderr
    data = json.loads(stdout)
    assert data["frames"] == 75 and data["detections"] >= 70
    assert data["voiced_blocks"] > 20 and data["tracks"] == 1
    tracked = {k: v for k, v in data["attention_share"].items() if k.startswith("track")}
    assert max(tracked.values()) > 0.8  # the one person gets the gaze
    assert (out / "cameras.mp4").stat().st_size > 10_000
    assert json.loads((out / "summary.json").read_text()) == data


def test_media_replay_gives_the_same_result_on_one_detector_thread_as_on_two(
        media, tmp_path: Path) -> None:
    from app.runtime.offline import replay
    from config import load_config
    from hardware.clock import VirtualClock
    from perception.camera import FakeCamera
    from perception.microphone import FakeMicrophone

    cfg = load_config()
    results = []
    for workers in (2, 1):
        cameras = {"wide": FakeCamera.from_video("wide", media["wide"], VirtualClock())}
        mic = FakeMicrophone.from_wav(media["audio"], 0.02, VirtualClock())
        results.append(replay(cfg, cameras, mic, tmp_path, video=False, workers=workers))
    assert results[0] == results[1]
    assert results[0]["frames"] == 75 and results[0]["detections"] >= 70


def test_replay_errors_are_one_line(tmp_path: Path) -> None:
    for args, expect in ((["replay"], "error: replay needs"),
                         (["replay", "--wide", "/nope.avi"], "error: /nope.avi: no such file")):
        proc = subprocess.run([sys.executable, "-m", "app", *args], capture_output=True,
                              text=True, timeout=120, cwd=ROOT)
        assert proc.returncode == 2 and proc.stderr.startswith(expect), proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1


def _replay(capsys, *args: str) -> tuple[int, str, str]:
    """``robotinho replay ARGS`` in this process: (status, stdout, stderr)."""
    from app.cli.main import main

    capsys.readouterr()
    status = main(["replay", *args])
    out, err = capsys.readouterr()
    return status, out, err


@pytest.mark.slow
def test_simulate_record_then_replay_round_trip(simulated_log, tmp_path: Path,
                                                capsys) -> None:
    log, live = simulated_log  # simulate --record in a process; the replays in this one
    status, out, err = _replay(capsys, str(log), "--no-video", "--out", str(tmp_path / "rep"),
                               "--json")
    assert status == 0, err
    again = json.loads(out)
    # the same frames and sound through the same pipeline give about the same perception: the
    # JPEG (quality 85) moves a face near the score threshold across it now and then, and the
    # replay's tracking by detection has no belief hints (it reads ahead of the belief). On
    # this log whole-frame detection of every frame finds 305 faces, the simulation's hinted
    # schedule 304, the replay's 290 (wide camera recall 0.945, the first 3 s turning fast)
    for key in ("frames", "audio_blocks", "voiced_blocks"):
        assert again[key] == live[key], key
    assert abs(again["detections"] - live["detections"]) <= 0.06 * live["detections"]
    assert again["damage"] is None
    # and the log's every cycle of readings and commands the same smoothness
    assert again["smoothness"] == live["smoothness"]
    assert set(live["smoothness"]["joints"]) >= {"neck_yaw", "spine_pitch", "eye_yaw_right"}
    # a log cut in half replays up to the cut and says where
    cut = tmp_path / "cut.mcap"
    data = log.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    status, out, err = _replay(capsys, str(cut), "--no-video", "--out", str(tmp_path / "half"),
                               "--json")
    assert status == 0, err
    part = json.loads(out)
    assert 0 < part["frames"] < live["frames"] and part["damage"]
    assert "replayed up to the damage" in err and "cut.mcap" in err


@pytest.mark.slow
def test_export_writes_videos_wav_and_csvs(simulated_log, tmp_path: Path, capsys) -> None:
    from app.cli.main import main

    log, _ = simulated_log
    out = tmp_path / "export"
    status = main(["export", str(log), "--out", str(out)])  # in this process
    assert status == 0, capsys.readouterr().err
    for name in ("wide.mp4", "narrow.mp4", "audio.wav", "joints.csv", "tracks.csv",
                 "decisions.csv"):
        assert (out / name).stat().st_size > 100, name
    cap = cv2.VideoCapture(str(out / "wide.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) > 40
    from perception.microphone import read_wav

    samples, rate = read_wav(out / "audio.wav")
    assert rate == 16000 and samples.shape[1] == 2 and samples.shape[0] > 16000 * 1.5
    header = (out / "joints.csv").read_text().splitlines()[0]
    assert header.startswith("stamp_s,") and "neck_yaw_rad" in header


def test_a_live_log_replays_from_its_first_stamp(tmp_path: Path) -> None:
    """A live log's stamps come from the monotonic clock, hours from zero: the replay spans
    the log, not the time since zero."""
    from app.logs.reader import LogReader
    from app.logs.writer import LogWriter
    from app.runtime.offline import replay_log
    from config import load_config
    from config.loader import default_text
    from gaze.gaze_controller import GazeController

    cfg = load_config()
    names = list(GazeController(cfg).actuators)
    frame, _ = placed_face("astronaut", 90, 765, 582, np.random.default_rng(3), _photo("coffee"))
    voice, _ = speech_like(2.0, 16000, np.random.default_rng(2))
    t0 = 23_670.25
    log = tmp_path / "live.mcap"
    with LogWriter(log, default_text(), clock_name="monotonic") as writer:
        for k in range(100):  # 2 s: frames at 25 Hz, audio blocks and joints at 50 Hz
            t = t0 + 0.02 * k
            if k % 2 == 0:
                writer.image("wide", t, frame)
                writer.image("narrow", t, frame)
            block = voice[320 * k: 320 * (k + 1)]
            writer.audio(t, np.stack([block, block], axis=1).astype(np.float32), 16000)
            writer.joints(t, names, [0.0] * len(names))
    result = replay_log(cfg, LogReader(log), tmp_path, video=False)
    assert result["duration_s"] == pytest.approx(1.98)
    assert result["frames"] == 100 and result["detections"] >= 50
    period = cfg.attention.arbiter.period_s
    # the period's, and a few urgent ones where a voice may take the floor; not one per
    # period since zero (about 300,000)
    assert -3 <= result["decisions"] - 1.98 / period <= 8
    assert result["tracks"] >= 1


def test_a_live_log_with_cameras_out_of_step_gives_a_video_and_timelines(tmp_path: Path) -> None:
    """Live cameras take their frames at different stamps: the video still shows both, one
    picture per wide frame, and the timelines list every decision and track."""
    import csv

    import cv2

    from app.logs.reader import LogReader
    from app.logs.writer import LogWriter
    from app.runtime.offline import replay_log
    from config import load_config
    from config.loader import default_text

    cfg = load_config()
    frame, _ = placed_face("astronaut", 90, 765, 582, np.random.default_rng(3), _photo("coffee"))
    blank = np.full_like(frame, 90)
    log = tmp_path / "live.mcap"
    with LogWriter(log, default_text(), clock_name="monotonic") as writer:
        for k in range(50):  # 2 s at 25 Hz, the narrow camera 13 ms after the wide
            writer.image("wide", 100.0 + 0.04 * k, frame)
            writer.image("narrow", 100.013 + 0.04 * k, blank)  # the face is out of its view
    out = tmp_path / "out"
    out.mkdir()
    result = replay_log(cfg, LogReader(log), out)
    video = cv2.VideoCapture(str(out / "cameras.mp4"))
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) >= 48
    assert int(video.get(cv2.CAP_PROP_FRAME_WIDTH)) == 2 * 765
    with (out / "decisions.csv").open() as f:
        decisions = list(csv.DictReader(f))
    assert len(decisions) == result["decisions"]
    assert any(d["kind"] == "person" and d["track_id"] for d in decisions)
    with (out / "tracks.csv").open() as f:
        tracks = list(csv.DictReader(f))
    assert {t["kind"] for t in tracks} == {"face"}
    (span,) = [s for s in result["track_spans"].values() if s["confirmed_s"] > 1.0]
    x, y, _ = span["mean_position_m"]
    assert x > 0.5 and span["kind"] == "face"
