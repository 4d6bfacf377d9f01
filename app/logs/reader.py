"""Reading a robot log (see ``app.logs.writer`` for the format and the writer).

What: `LogReader` replays a log's messages in log-time order, images decoded or (for a
detector pool) as encoded JPEG. Why a scan instead of the index: a killed writer leaves no
summary, so the reader walks the file record by record, checks every chunk's CRC and stops at
the first damage, saying where it was, instead of raising.
"""

from __future__ import annotations

import heapq
import io
import json
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import breakup_chunk
from mcap.records import (
    Channel,
    Chunk,
    DataEnd,
    Footer,
    Message,
    MessageIndex,
    Metadata,
    Schema,
)

from app.logs.messages import NS_PER_S, decode
from app.logs.writer import (
    CONFIG_METADATA,
    MAGIC,
    LogError,
    LogMessage,
)

_KNOWN_OPCODES = {int(op) for op in Opcode}


def _decode(schema_name: str, data: bytes, decode_images: bool = True) -> Any:
    """Decodes one JSON message into the payload its schema promises (raises on bad data)."""
    return decode(schema_name, json.loads(data), decode_images)


@dataclass(frozen=True)
class _Unit:
    """A piece of the data section holding messages: a chunk or one top-level message."""

    offset: int
    start_ns: int
    messages: tuple[Message, ...] | None  # None: a chunk, re-read from `offset` on replay


class LogReader:
    """Replays a robot log in log-time order, stopping cleanly at the first damage.

    Opening scans the file record by record (no index needed, so a killed writer's file
    works): it checks each chunk's CRC and that its messages parse as JSON, and remembers the
    intact prefix; a payload that still fails to decode on replay ends the replay likewise.
    `damage` is None for an intact, closed file, else one line saying where it stopped.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            with open(self.path, "rb") as f:
                head = f.read(len(MAGIC))
            self.size_bytes = self.path.stat().st_size
        except OSError as e:
            raise LogError(f"cannot read log {self.path}: {e.strerror or e}") from e
        if head != MAGIC:
            raise LogError(f"not an MCAP log: {self.path}")
        self.damage: str | None = None
        self.config_yaml: str | None = None
        self.metadata: dict[str, dict[str, str]] = {}
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.message_count = 0
        self.last_good_stamp_s: float | None = None
        self._units: list[_Unit] = []
        self._scan()

    def _scan(self) -> None:
        self._data_crc = zlib.crc32(MAGIC)
        self._summary_start: int | None = None  # set at the Data End record
        # the last chunk's message times, size and channels, for the message indexes after it
        self._chunk: tuple[int, int, int, set[int]] | None = None
        with open(self.path, "rb") as f:
            f.seek(len(MAGIC))
            offset = len(MAGIC)
            while True:
                try:
                    done = self._scan_record(f, offset)
                except Exception as e:  # damaged data of any kind ends the intact prefix
                    self._set_damage(offset, str(e) or type(e).__name__)
                    return
                if done:
                    return
                offset = f.tell()

    def _set_damage(self, offset: int | None, what: str) -> None:
        last = ("no message" if self.last_good_stamp_s is None
                else f"last good stamp {self.last_good_stamp_s:.6f} s")
        where = "in a payload" if offset is None else f"at byte {offset} of {self.size_bytes}"
        self.damage = (f"{self.path}: damaged {where} ({what}); "
                       f"{self.message_count} messages intact, {last}")

    def mark_damage(self, topic: str, stamp_s: float, error: Exception) -> None:
        """A payload found bad where it was decoded: the replay ends there, and says so."""
        self._set_damage(None, f"{topic} at {stamp_s:.6f} s: {error}")

    def _scan_record(self, f: io.BufferedReader, offset: int) -> bool:
        """Reads and checks one record at `offset`; True when the scan is over."""
        header = f.read(9)
        if not header:
            raise ValueError("file ends without footer: writer did not close")
        if len(header) < 9:
            raise ValueError("truncated record header")
        opcode, length = struct.unpack("<BQ", header)
        if opcode not in _KNOWN_OPCODES:
            raise ValueError(f"unknown record opcode 0x{opcode:02x}")
        if length > self.size_bytes - offset - 9:
            raise ValueError(f"truncated record: needs {length} bytes, "
                             f"{self.size_bytes - offset - 9} left")
        body = f.read(length)
        stream = ReadDataStream(io.BytesIO(body))
        if opcode == Opcode.FOOTER:
            self._check_footer(f, offset, Footer.read(stream))
            return True
        if self._summary_start is not None:
            return False  # summary records repeat the data section; the footer CRC guards them
        if opcode == Opcode.DATA_END:
            expected_crc = DataEnd.read(stream).data_section_crc
            if expected_crc not in (0, self._data_crc):
                raise ValueError("data section CRC mismatch (a record outside the chunks)")
            self._summary_start = offset + 9 + length
            return False
        self._data_crc = zlib.crc32(body, zlib.crc32(header, self._data_crc))
        if opcode == Opcode.CHUNK:
            chunk = Chunk.read(stream)
            if chunk.uncompressed_crc == 0:
                raise ValueError("chunk without CRC")
            messages = self._accept(breakup_chunk(chunk, validate_crc=True))
            self._chunk = (chunk.message_start_time, chunk.message_end_time,
                           chunk.uncompressed_size, {m.channel_id for m in messages})
            if messages:
                self._units.append(_Unit(offset, chunk.message_start_time, None))
        elif opcode == Opcode.MESSAGE_INDEX:
            self._check_index(MessageIndex.read(stream), length)
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE):
            record = {Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read}.get(
                Opcode(opcode), lambda s: Message.read(s, length))(stream)
            for message in self._accept([record]):
                self._units.append(_Unit(offset, message.log_time, (message,)))
        elif opcode == Opcode.METADATA:
            metadata = Metadata.read(stream)
            if metadata.name == CONFIG_METADATA:
                text = metadata.metadata["yaml"]
                if f"{zlib.crc32(text.encode()):08x}" != metadata.metadata.get("crc32"):
                    raise ValueError("robot_config metadata CRC mismatch")
                self.config_yaml = text
            self.metadata[metadata.name] = dict(metadata.metadata)
        return False

    def _check_index(self, index: MessageIndex, length: int) -> None:
        """A message index has no CRC of its own (the data section's, checked only at its end,
        covers it): it must fit the chunk before it, so damage in it is found where it is."""
        if self._chunk is None or 6 + 16 * len(index.records) != length:
            raise ValueError("message index without its chunk, or of a wrong length")
        start, end, size, channels = self._chunk
        if index.channel_id not in channels or not all(
                start <= t <= end and 0 <= off < size for t, off in index.records):
            raise ValueError("message index does not match its chunk")

    def _check_footer(self, f: io.BufferedReader, offset: int, footer: Footer) -> None:
        """Checks the closing magic and the summary CRC (summary records plus footer head)."""
        if f.read(len(MAGIC)) != MAGIC:
            raise ValueError("footer not followed by closing magic")
        if footer.summary_crc == 0:
            return
        start = footer.summary_start or offset
        if self._summary_start is not None and start != self._summary_start:
            raise ValueError("footer points to a wrong summary start")
        f.seek(start)
        crc = zlib.crc32(f.read(offset - start))
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, footer.summary_start,
                                     footer.summary_offset_start), crc)
        if crc != footer.summary_crc:
            raise ValueError("summary CRC mismatch")

    def _accept(self, records: list) -> list[Message]:
        """Registers schemas and channels and checks that every message decodes."""
        messages: list[Message] = []
        staged: dict[int, Channel] = {}
        for record in records:
            if isinstance(record, Schema):
                self.schemas[record.id] = record
            elif isinstance(record, Channel):
                staged[record.id] = record
            elif isinstance(record, Message):
                channel = staged.get(record.channel_id) or self.channels.get(record.channel_id)
                if channel is None:
                    raise ValueError(f"message on unknown channel {record.channel_id}")
                if channel.message_encoding == "json":  # the view's protobuf: not replayed
                    json.loads(record.data)  # CRCs guard the bytes; images decode on replay
                messages.append(record)
        self.channels.update(staged)
        if messages:
            self.message_count += len(messages)
            last_s = max(m.log_time for m in messages) / NS_PER_S
            self.last_good_stamp_s = max(last_s, self.last_good_stamp_s or 0.0)
        return messages

    def _load(self, f: io.BufferedReader, unit: _Unit) -> list[Message]:
        if unit.messages is not None:
            return list(unit.messages)
        f.seek(unit.offset + 1)
        (length,) = struct.unpack("<Q", f.read(8))
        chunk = Chunk.read(ReadDataStream(io.BytesIO(f.read(length))))
        return [r for r in breakup_chunk(chunk) if isinstance(r, Message)]

    def __iter__(self) -> Iterator[LogMessage]:
        """Yields the intact messages merged by log time (file order among equal times)."""
        return self.messages()

    def messages(self, decode_images: bool = True) -> Iterator[LogMessage]:
        """As iterating, with images as ``EncodedImage`` unless ``decode_images``; the user of
        an encoded image reports a JPEG that does not decode through ``mark_damage``."""
        units = sorted(self._units, key=lambda u: (u.start_ns, u.offset))
        heap: list[tuple[int, int, Message]] = []
        serial = 0
        next_unit = 0
        with open(self.path, "rb") as f:
            while heap or next_unit < len(units):
                while next_unit < len(units) and (
                        not heap or units[next_unit].start_ns <= heap[0][0]):
                    try:
                        loaded = self._load(f, units[next_unit])
                    except Exception as e:  # the file changed since it was scanned
                        self._set_damage(units[next_unit].offset, f"on replay: {e}")
                        return
                    for message in loaded:
                        heapq.heappush(heap, (message.log_time, serial, message))
                        serial += 1
                    next_unit += 1
                log_time, _, message = heapq.heappop(heap)
                channel = self.channels[message.channel_id]
                if channel.message_encoding != "json":
                    continue
                topic = channel.topic
                schema = self.schemas.get(channel.schema_id)
                try:
                    payload = _decode(schema.name if schema else "", message.data, decode_images)
                except Exception as e:  # a payload that passed its CRC but does not decode
                    self._set_damage(None, f"{topic} at {log_time / NS_PER_S:.6f} s: {e}")
                    return
                yield LogMessage(topic, log_time / NS_PER_S, payload)


def open_log(path: str | Path) -> LogReader:
    """A reader of the log a user named; a file that is not a log is their error, one line."""
    from app.errors import UserError

    try:
        return LogReader(path)
    except LogError as exc:
        raise UserError(str(exc)) from None
