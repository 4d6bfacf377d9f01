"""The robot's log format: one MCAP file per run, readable by Foxglove and crash-safe.

What: `LogWriter` records camera images (foxglove.CompressedImage, JPEG), stereo audio
(foxglove.RawAudio, pcm-s16), joints, person tracks and attention decisions (JSON) plus the
robot config (metadata record "robot_config"), and the live view's channels (image
annotations and the 3-D scene in Foxglove's protobuf schemas, the voice as JSON: app.view);
`LogReader` replays them in log-time order (the protobuf channels are for Foxglove only).
Why: a recording must survive the robot being killed mid-run, so the writer closes small
chunks and flushes each to the OS at once, and the reader scans record by record, checks every
chunk's CRC and stops at the first damage instead of raising. Layout: docs/log_format.md.
"""

from __future__ import annotations

import io
import json
import os
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from mcap.opcode import Opcode
from mcap.writer import CompressionType, Writer

from app.logs.messages import (
    AudioMsg,
    ImageMsg,
    JointsMsg,
    LogRecord,
    encode,
    stamp_ns,
)
from app.logs.schemas import SCHEMAS

MAGIC = b"\x89MCAP0\r\n"
CHUNK_SIZE_BYTES = 64 * 1024
CHUNK_MAX_AGE_S = 0.2
CONFIG_METADATA = "robot_config"
LOG_METADATA = "robot_log"
FORMAT_VERSION = "1"
_KNOWN_OPCODES = {int(op) for op in Opcode}


class LogError(Exception):
    """A log file that cannot be opened at all (missing, unreadable, not MCAP): one line."""


@dataclass(frozen=True)
class LogMessage:
    """One replayed message: its topic, log time in seconds and decoded payload.

    payload is a BGR uint8 image for /camera/*/image, an (n, 2) float32 array for /audio
    and a typed record of app.logs.messages for the robot's JSON topics.
    """

    topic: str
    stamp_s: float
    payload: Any


def _json_default(value: Any) -> Any:
    """Lets numpy arrays and scalars go into JSON messages as lists and numbers."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


class _FlushingFile:
    """File wrapper that pushes every write to the OS at once.

    Why: mcap's Writer writes only whole records (a chunk plus its message index), so flushing
    each write makes every finished chunk reach the kernel; a SIGKILL then loses at most the
    open chunk. fsync (power loss) is optional because it costs milliseconds per chunk.
    """

    def __init__(self, raw: io.BufferedWriter, fsync: bool) -> None:
        self._raw = raw
        self._fsync = fsync

    def write(self, data: bytes) -> int:
        written = self._raw.write(data)
        self._raw.flush()
        if self._fsync:
            os.fsync(self._raw.fileno())
        return written

    def tell(self) -> int:
        return self._raw.tell()

    def flush(self) -> None:
        self._raw.flush()

    def close(self) -> None:
        self._raw.close()


class LogWriter:
    """Writes one robot log (MCAP, JSON messages with jsonschema schemas) to `path`.

    A context manager; `close()` writes the summary so the file is indexed. A chunk is closed
    when it exceeds `chunk_size_bytes` or spans more than `chunk_max_age_s` of log time, and
    is flushed to the OS at once, so a killed writer loses only the last fraction of a second.
    """

    def __init__(self, path: str | Path, config_yaml: str, clock_name: str = "virtual",
                 chunk_size_bytes: int = CHUNK_SIZE_BYTES,
                 chunk_max_age_s: float = CHUNK_MAX_AGE_S, fsync: bool = False) -> None:
        self.path = Path(path)
        self._file = _FlushingFile(open(self.path, "wb"), fsync)  # noqa: SIM115
        try:
            self._mcap = Writer(self._file, chunk_size=chunk_size_bytes,
                                compression=CompressionType.LZ4, enable_data_crcs=True)
            self._mcap.start(profile="", library="robotinho robot_log " + FORMAT_VERSION)
            self._mcap.add_metadata(LOG_METADATA, {
                "clock": clock_name, "format_version": FORMAT_VERSION,
                "audio": "pcm-s16 interleaved little-endian"})
            self._mcap.add_metadata(CONFIG_METADATA, {
                "yaml": config_yaml, "crc32": f"{zlib.crc32(config_yaml.encode()):08x}"})
        except BaseException:
            self._file.close()
            raise
        self._schema_ids: dict[str, int] = {}
        self._channel_ids: dict[str, int] = {}
        self._chunk_max_age_ns = stamp_ns(chunk_max_age_s)
        self._chunk_start_ns: int | None = None
        self._closed = False

    def __enter__(self) -> LogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _channel(self, topic: str, schema_name: str, schema_encoding: str = "jsonschema",
                 schema_data: bytes | None = None, message_encoding: str = "json") -> int:
        if topic not in self._channel_ids:
            if schema_name not in self._schema_ids:
                data = schema_data if schema_data is not None else json.dumps(
                    SCHEMAS[schema_name]).encode()
                self._schema_ids[schema_name] = self._mcap.register_schema(
                    schema_name, schema_encoding, data)
            self._channel_ids[topic] = self._mcap.register_channel(
                topic, message_encoding, self._schema_ids[schema_name])
        return self._channel_ids[topic]

    def _write(self, topic: str, schema_name: str, stamp_s: float, message: dict) -> None:
        data = json.dumps(message, default=_json_default, separators=(",", ":")).encode()
        self._add(self._channel(topic, schema_name), stamp_s, data)

    def write_view(self, spec: Any, msg: Any) -> None:
        """Logs one message of the live view (an app.view.encoder ViewMessage) on its channel
        (a ChannelSpec: protobuf or JSON, with its schema), as the view serves it."""
        channel_id = self._channel(spec.topic, spec.schema_name, spec.schema_encoding,
                                   spec.schema_data, spec.message_encoding)
        self._add(channel_id, msg.stamp_s, msg.data)

    def _add(self, channel_id: int, stamp_s: float, data: bytes) -> None:
        if self._closed:
            raise ValueError(f"log {self.path} is closed")
        log_time_ns = stamp_ns(stamp_s)
        written_bytes = self._file.tell()
        self._mcap.add_message(channel_id, log_time=log_time_ns, publish_time=log_time_ns,
                               data=data)
        if self._file.tell() != written_bytes:  # the size limit closed the chunk
            self._chunk_start_ns = None
        elif self._chunk_start_ns is None:
            self._chunk_start_ns = log_time_ns
        elif abs(log_time_ns - self._chunk_start_ns) >= self._chunk_max_age_ns:
            self.flush()

    def flush(self) -> None:
        """Closes the open chunk and hands it to the OS (mcap >= 1.6; else size-bound only)."""
        flush = getattr(self._mcap, "flush", None)
        if flush is not None:
            flush()
        self._chunk_start_ns = None

    def write(self, record: LogRecord) -> None:
        """Logs one typed message (app.logs.messages) on its topic."""
        topic, schema_name, body = encode(record)
        self._write(topic, schema_name, record.stamp_s, body)

    def image(self, camera: str, stamp_s: float, bgr: np.ndarray) -> None:
        """Logs a BGR uint8 image as JPEG on /camera/<camera>/image (foxglove.CompressedImage)."""
        self.write(ImageMsg(camera, stamp_s, bgr))

    def audio(self, stamp_s: float, samples: np.ndarray, sample_rate_hz: float) -> None:
        """Logs an (n, 2) float block in [-1, 1] on /audio as interleaved little-endian int16."""
        self.write(AudioMsg(stamp_s, samples, sample_rate_hz))

    def joints(self, stamp_s: float, names: Sequence[str], positions: Sequence[float],
               commands: Sequence[float] | None = None) -> None:
        """Logs joint readings and commands (rad) on /joints."""
        self.write(JointsMsg(stamp_s, tuple(names), tuple(positions),
                             None if commands is None else tuple(commands)))

    def close(self) -> None:
        """Writes the last chunk, the summary and the footer; safe to call twice."""
        if self._closed:
            return
        self._closed = True
        try:
            self._mcap.finish()
        finally:
            self._file.close()
