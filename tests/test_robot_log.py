"""The robot log (MCAP): round trip, Foxglove-readable layout, damage handling and SIGKILL."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from mcap.data_stream import ReadDataStream
from mcap.reader import breakup_chunk, make_reader
from mcap.records import Chunk, Message

from app.logs.messages import DecisionMsg, JointsMsg, PersonMsg, TracksMsg
from app.logs.reader import LogReader
from app.logs.writer import MAGIC, LogError, LogMessage, LogWriter

ROOT = Path(__file__).resolve().parents[1]
CONFIG_YAML = (ROOT / "config" / "robotinho.yaml").read_text()
RATE_HZ = 16000
DECISION = DecisionMsg(0.5, "person", "3", "speaking", (1.5, -0.25, 1.7), 3, "exhibit A",
                       "Hello, I am Robotinho.")
PERSONS = (PersonMsg(3, (1.5, -0.25, 1.7), "confirmed", True),
           PersonMsg(7, (2.5, 1.0, 1.6), "tentative", False, "voice"))


def _image(i: int, height: int = 120, width: int = 160) -> np.ndarray:
    """A smooth colour image (JPEG keeps it nearly exact) that changes with i."""
    y, x = np.mgrid[0:height, 0:width]
    return np.stack([(x * 255 // width + i) % 256, y * 255 // height,
                     np.full_like(x, (40 * i) % 256)], axis=-1).astype(np.uint8)


def _audio(i: int, n: int = 320) -> np.ndarray:
    t = (np.arange(n) + i * n) / RATE_HZ
    return np.stack([0.5 * np.sin(2 * np.pi * 440 * t), 0.25 * np.cos(2 * np.pi * 300 * t)],
                    axis=1).astype(np.float32)


def _write_run(path: Path, steps: int, image_size: tuple[int, int] = (120, 160)) -> None:
    """A run at 50 Hz: per step two images, one audio block, joints, tracks and a decision."""
    with LogWriter(path, CONFIG_YAML) as log:
        for i in range(steps):
            stamp_s = 0.02 * i
            log.image("wide", stamp_s, _image(i, *image_size))
            log.image("narrow", stamp_s, _image(i + 1, *image_size))
            log.audio(stamp_s, _audio(i), RATE_HZ)
            log.joints(stamp_s, ["eye_yaw", "neck_yaw"], [0.01 * i, -0.02 * i])
            log.write(TracksMsg(stamp_s, PERSONS))
            log.write(replace(DECISION, stamp_s=stamp_s))


@pytest.fixture(scope="module")
def run_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("log") / "run.mcap"
    _write_run(path, steps=60)
    return path


@pytest.fixture(scope="module")
def full_replay(run_log: Path) -> list[LogMessage]:
    reader = LogReader(run_log)
    assert reader.damage is None
    return list(reader)


def test_round_trip_of_every_message_kind(tmp_path: Path) -> None:
    path = tmp_path / "one.mcap"
    bgr = _image(5, 582, 765)
    samples = _audio(2, 1024)
    with LogWriter(path, CONFIG_YAML, clock_name="wall") as log:
        log.write(DECISION)  # written first, replayed last: log-time order
        log.image("wide", 0.1, bgr)
        log.audio(0.2, samples, RATE_HZ)
        log.joints(0.3, ["eye_yaw", "neck_yaw"], np.array([0.125, -0.5]), [0.25, -0.75])
        log.write(TracksMsg(0.4, PERSONS))
    reader = LogReader(path)
    messages = list(reader)
    assert reader.damage is None
    assert reader.config_yaml == CONFIG_YAML
    assert reader.metadata["robot_log"]["clock"] == "wall"
    assert [m.topic for m in messages] == ["/camera/wide/image", "/audio", "/joints",
                                           "/tracks", "/decision"]
    assert [m.stamp_s for m in messages] == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.5], abs=1e-9)
    image, audio, joints, tracks, decision = (m.payload for m in messages)
    assert image.shape == bgr.shape and image.dtype == np.uint8
    assert np.abs(image.astype(int) - bgr).mean() < 2.0
    assert audio.shape == (1024, 2) and audio.dtype == np.float32
    assert np.abs(audio - samples).max() <= 0.5 / 32767 + 1e-6
    assert joints == JointsMsg(0.3, ("eye_yaw", "neck_yaw"), (0.125, -0.5), (0.25, -0.75))
    assert tracks == TracksMsg(0.4, PERSONS)
    assert decision == DECISION


def test_clean_file_is_standard_indexed_mcap_with_foxglove_schemas(run_log: Path) -> None:
    with open(run_log, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == 60 * 6
        schemas = {s.name: s for s in summary.schemas.values()}
        assert {"foxglove.CompressedImage", "foxglove.RawAudio"} <= set(schemas)
        assert all(s.encoding == "jsonschema" for s in schemas.values())
        assert all(c.message_encoding == "json" for c in summary.channels.values())
        by_topic = {}
        for _, channel, message in reader.iter_messages():
            by_topic.setdefault(channel.topic, json.loads(message.data))
    image = by_topic["/camera/narrow/image"]
    assert image["format"] == "jpeg" and image["frame_id"] == "narrow"
    assert set(image["timestamp"]) == {"sec", "nsec"}
    audio = by_topic["/audio"]
    assert (audio["format"], audio["sample_rate"], audio["number_of_channels"]) == (
        "pcm-s16", RATE_HZ, 2)


def test_replay_is_in_log_time_order(full_replay: list[LogMessage]) -> None:
    stamps = [m.stamp_s for m in full_replay]
    assert len(stamps) == 60 * 6 and stamps == sorted(stamps)


def _messages_in_complete_chunks(path: Path, cut: int) -> int:
    """Messages of the chunks that lie wholly before byte `cut` of the clean file."""
    data = path.read_bytes()
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    count = 0
    for index in summary.chunk_indexes:
        if index.chunk_start_offset + index.chunk_length <= cut:
            body = data[index.chunk_start_offset + 9:index.chunk_start_offset
                        + index.chunk_length]
            chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
            count += sum(isinstance(r, Message) for r in breakup_chunk(chunk))
    return count


@pytest.mark.parametrize("fraction", [0.02, 0.1, 0.33, 0.5, 0.77, 0.95, 0.999])
def test_truncated_file_replays_every_complete_chunk(
        tmp_path: Path, run_log: Path, full_replay: list[LogMessage], fraction: float) -> None:
    data = run_log.read_bytes()
    cut = int(len(data) * fraction)
    path = tmp_path / "cut.mcap"
    path.write_bytes(data[:cut])
    reader = LogReader(path)
    replay = list(reader)
    assert reader.damage is not None and "\n" not in reader.damage
    assert "damaged at byte" in reader.damage
    expected = _messages_in_complete_chunks(run_log, cut)
    assert len(replay) == expected
    assert [(m.topic, m.stamp_s) for m in replay] == [
        (m.topic, m.stamp_s) for m in full_replay[:expected]]
    if fraction >= 0.33:  # past the config metadata and the first chunk
        assert expected > 0
        assert f"last good stamp {replay[-1].stamp_s:.6f} s" in reader.damage


def test_file_cut_at_chunk_boundary_reports_missing_footer(tmp_path: Path,
                                                           run_log: Path) -> None:
    with open(run_log, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    boundary = summary.chunk_indexes[3].chunk_start_offset  # previous chunk's index written
    path = tmp_path / "boundary.mcap"
    path.write_bytes(run_log.read_bytes()[:boundary])
    reader = LogReader(path)
    assert len(list(reader)) == _messages_in_complete_chunks(run_log, boundary) > 0
    assert reader.damage is not None and "without footer" in reader.damage


@pytest.mark.parametrize("fraction", [0.3, 0.5, 0.7])
def test_corrupted_middle_replays_up_to_the_damage(
        tmp_path: Path, run_log: Path, full_replay: list[LogMessage], fraction: float) -> None:
    data = bytearray(run_log.read_bytes())
    flip = int(len(data) * fraction)
    for k in range(flip, flip + 16):
        data[k] ^= 0xA5
    path = tmp_path / "flipped.mcap"
    path.write_bytes(bytes(data))
    reader = LogReader(path)
    replay = list(reader)
    assert reader.damage is not None
    damaged_at = int(reader.damage.split("damaged at byte ")[1].split()[0])
    assert damaged_at <= flip
    assert 0 < len(replay) <= _messages_in_complete_chunks(run_log, flip + 1)
    assert [(m.topic, m.stamp_s) for m in replay] == [
        (m.topic, m.stamp_s) for m in full_replay[:len(replay)]]


def test_damage_in_a_message_index_is_found_where_it_is(tmp_path: Path, run_log: Path,
                                                      full_replay: list[LogMessage]) -> None:
    """Message indexes (after each chunk) have no CRC of their own: a damaged one is found
    against its chunk, not only by the data section's CRC at the end."""
    import struct

    data = bytearray(run_log.read_bytes())
    offsets = []
    offset = len(MAGIC)
    while len(offsets) < 3:
        opcode, length = struct.unpack("<BQ", data[offset:offset + 9])
        if opcode == 0x07:  # a message index
            offsets.append((offset, length))
        offset += 9 + length
    start, length = offsets[2]
    for where in (start + 9 + 2, start + 9 + 6 + 16 * ((length - 6) // 32)):  # size, an entry
        bad = bytearray(data)
        for k in range(where, where + 4):
            bad[k] ^= 0xA5
        path = tmp_path / "flipped.mcap"
        path.write_bytes(bytes(bad))
        reader = LogReader(path)
        replay = list(reader)
        assert reader.damage is not None and f"damaged at byte {start} " in reader.damage
        assert 0 < len(replay) <= _messages_in_complete_chunks(run_log, start)
        assert [(m.topic, m.stamp_s) for m in replay] == [
            (m.topic, m.stamp_s) for m in full_replay[:len(replay)]]


def test_flipped_chunk_header_byte_is_damage_not_a_skip(tmp_path: Path, run_log: Path) -> None:
    with open(run_log, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    offset = summary.chunk_indexes[5].chunk_start_offset
    data = bytearray(run_log.read_bytes())
    data[offset] ^= 0xFF  # the chunk's opcode: mcap's StreamReader would skip it silently
    path = tmp_path / "opcode.mcap"
    path.write_bytes(bytes(data))
    reader = LogReader(path)
    assert len(list(reader)) == _messages_in_complete_chunks(run_log, offset)
    assert reader.damage is not None and f"at byte {offset} " in reader.damage


CHILD = """
import sys, time
import numpy as np
from app.logs.writer import LogWriter
y, x = np.mgrid[0:240, 0:320]
image = np.stack([x % 256, y % 256, (x + y) % 256], axis=-1).astype(np.uint8)
log = LogWriter(sys.argv[1], "robot: test\\n", clock_name="wall")
t0 = time.monotonic()
i = 0
while True:
    stamp_s = 0.02 * i
    log.image("wide", stamp_s, image)
    log.audio(stamp_s, np.full((320, 2), 0.1, np.float32), 16000)
    log.joints(stamp_s, ["eye_yaw"], [0.001 * i])
    print(f"{stamp_s:.6f}", flush=True)
    i += 1
    time.sleep(max(0.0, t0 + 0.02 * i - time.monotonic()))  # real time, 50 Hz
"""


@pytest.mark.realtime  # a writer at 50 Hz killed after 1 s of wall time
def test_sigkilled_writer_leaves_a_replayable_prefix(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], cwd=ROOT,
                             stdout=subprocess.PIPE, text=True)
    try:
        first = child.stdout.readline()  # imports done, the loop runs
        assert first, "the writer child did not start"
        # 1 s, some 50 records: the 0.5 s of loss the bounds below allow is then both the
        # half of what was written and the "at most one chunk plus scheduling"
        time.sleep(1.0)
        os.kill(child.pid, signal.SIGKILL)
        rest, _ = child.communicate(timeout=10)
    finally:
        if child.poll() is None:
            child.kill()
    assert child.returncode == -signal.SIGKILL
    written = [float(line) for line in (first + rest).split()]
    assert len(written) > 20
    reader = LogReader(path)
    replay = list(reader)
    assert reader.damage is not None and reader.config_yaml == "robot: test\n"
    assert replay, reader.damage
    last_s = replay[-1].stamp_s
    assert last_s >= 0.5 * written[-1]
    assert written[-1] - last_s <= 0.5  # lose at most ~one chunk (0.2 s) plus scheduling
    assert {m.topic for m in replay} == {"/camera/wide/image", "/audio", "/joints"}


def test_missing_or_non_mcap_file_raises_one_line_log_error(tmp_path: Path) -> None:
    text = tmp_path / "notes.mcap"
    text.write_text("not a log at all\n")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    for path in (tmp_path / "missing.mcap", text, empty, tmp_path):
        with pytest.raises(LogError) as info:
            LogReader(path)
        assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_writer_rejects_bad_input(tmp_path: Path) -> None:
    with LogWriter(tmp_path / "bad.mcap", "") as log:
        with pytest.raises(ValueError):
            log.audio(0.0, np.zeros((10, 1), np.float32), RATE_HZ)
        with pytest.raises(ValueError):
            log.joints(-1.0, ["a"], [0.0])
        with pytest.raises(ValueError):
            log.joints(0.0, ["a", "b"], [0.0])
    reader = LogReader(tmp_path / "bad.mcap")
    assert list(reader) == [] and reader.damage is None and reader.config_yaml == ""


def test_random_cuts_and_flips_never_raise_and_replay_a_prefix(
        tmp_path: Path, run_log: Path, full_replay: list[LogMessage]) -> None:
    data = run_log.read_bytes()
    full = [(m.topic, m.stamp_s) for m in full_replay]
    rng = np.random.default_rng(7)
    path = tmp_path / "fuzz.mcap"
    for trial in range(120):
        damaged = bytearray(data)
        if trial % 2 == 0:
            damaged = damaged[:int(rng.integers(len(MAGIC), len(data)))]
        else:
            at = int(rng.integers(len(MAGIC), len(data)))
            damaged[at] ^= 1 << int(rng.integers(8))
        path.write_bytes(bytes(damaged))
        reader = LogReader(path)
        replay = [(m.topic, m.stamp_s) for m in reader]
        assert replay == full[:len(replay)]
        assert reader.damage is not None  # every cut and every flipped bit is noticed



def test_chunks_close_by_log_time_when_data_is_sparse(tmp_path: Path) -> None:
    path = tmp_path / "joints.mcap"
    with LogWriter(path, "", chunk_max_age_s=0.2) as log:
        for i in range(250):  # 3 s of joints at the 12 ms control period: a few kB only
            log.joints(0.012 * i, ["eye_yaw"], [0.0])
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and len(summary.chunk_indexes) >= 14
    # the message that reaches the age closes the chunk: span <= age + one period
    assert all(c.message_end_time - c.message_start_time <= 0.2e9 + 12e6
               for c in summary.chunk_indexes)


def test_reads_an_unchunked_mcap_file(tmp_path: Path) -> None:
    from mcap.writer import Writer

    path = tmp_path / "plain.mcap"
    with open(path, "wb") as f:
        writer = Writer(f, use_chunking=False)
        writer.start()
        channel = writer.register_channel("/joints", "json", 0)
        for i in range(3):
            writer.add_message(channel, log_time=i * 10**8, publish_time=0,
                               data=json.dumps({"stamp_s": i * 0.1}).encode())
        writer.finish()
    reader = LogReader(path)
    assert [m.payload["stamp_s"] for m in reader] == [0.0, 0.1, 0.2]
    assert reader.damage is None and reader.config_yaml is None


def test_image_that_passes_its_crc_but_does_not_decode_ends_the_replay(tmp_path: Path) -> None:
    from mcap.writer import Writer

    from app.logs.writer import SCHEMAS

    path = tmp_path / "badjpeg.mcap"
    with open(path, "wb") as f:
        writer = Writer(f)
        writer.start()
        schema = writer.register_schema("foxglove.CompressedImage", "jsonschema",
                                        json.dumps(SCHEMAS["foxglove.CompressedImage"]).encode())
        channel = writer.register_channel("/camera/wide/image", "json", schema)
        joints = writer.register_channel("/joints", "json", 0)
        writer.add_message(joints, log_time=0, publish_time=0, data=b'{"stamp_s": 0.0}')
        writer.add_message(channel, log_time=10**8, publish_time=0, data=json.dumps(
            {"data": "bm90IGEganBlZw==", "format": "jpeg"}).encode())
        writer.add_message(joints, log_time=2 * 10**8, publish_time=0, data=b'{"stamp_s": 0.2}')
        writer.finish()
    reader = LogReader(path)
    assert reader.damage is None
    assert [m.topic for m in reader] == ["/joints"]
    assert reader.damage is not None and "/camera/wide/image at 0.100000 s" in reader.damage
