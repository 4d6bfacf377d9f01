"""Where the agent's records go: the sink interface, a sink on a thread of its own behind a
queue (so the 12 ms loop never encodes, compresses, writes or waits on a lock held by such
work), and the MCAP recorder as a sink.

A sink takes typed records (app.logs.messages, and ``FramesRecord`` for the annotated video)
through ``put`` and picks those it wants; ``close`` ends it. Offline commands (simulate,
replay) lose nothing: a full queue makes the producer wait. Live, a full queue drops the record
and counts it, because the loop must not wait.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from app.logs.messages import (
    AudioMsg,
    DecisionMsg,
    ImageMsg,
    JointsMsg,
    LogRecord,
    TracksMsg,
)
from attention.records import Decision

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class FramesRecord:
    """The cameras' frames of one stamp, as the pipeline saw them (``results``: FrameResult
    per camera), with the decision in force and the tracks' positions, for the video."""

    stamp_s: float
    results: tuple[Any, ...]
    decision: Decision | None
    tracks: dict[int, Vec3]


@dataclass(frozen=True)
class DecisionRecord:
    """An arbiter decision in full (the gaze and pointing targets with their velocities),
    for sinks that hand decisions on to another loop (ROS 2); the log keeps DecisionMsg."""

    stamp_s: float
    decision: Decision


@dataclass(frozen=True)
class SoundRecord:
    """The direction of a voiced audio block (a perception.measurements.SoundMeasurement)."""

    stamp_s: float
    measurement: Any


@dataclass(frozen=True)
class PersonsRecord:
    """The belief's people at a decision in full (attention.belief.PersonEstimate, with their
    covariance), for the live view's uncertainty ellipses; the log keeps TracksMsg."""

    stamp_s: float
    persons: tuple[Any, ...]


@dataclass(frozen=True)
class VoiceRecord:
    """Whether an audio block starting at ``stamp_s`` was voiced (the voice activity)."""

    stamp_s: float
    voiced: bool


Record = LogRecord | FramesRecord | DecisionRecord | SoundRecord | PersonsRecord | VoiceRecord


class Sink(Protocol):
    """Takes the agent's records; never called from the 12 ms loop's thread directly when it
    does I/O (wrap it in a ``QueuedSink``). A sink may name the record types it takes in a
    ``takes`` attribute (a tuple of classes); without one it is given every record."""

    def put(self, record: Record) -> None: ...

    def close(self) -> None: ...


def takes(sink: Any, kind: type) -> bool:
    """Whether ``sink`` takes records of ``kind`` (by its ``takes``; none: every kind)."""
    kinds = getattr(sink, "takes", None)
    return kinds is None or issubclass(kind, kinds)


_END = object()


class _Batch(list):
    """Records queued together (``QueuedSink`` with ``batch``): one wake-up of the sink's
    thread for many records, in their order."""


class QueuedSink:
    """Runs ``sink`` on a thread of its own: ``put`` only enqueues. ``drop_when_full``: a
    full queue drops the record (counted in ``dropped``) instead of waiting, for live use.
    An error of the sink is raised again by ``close``, never lost (the sink takes nothing
    after it).
    ``batch`` > 1 (offline, for a sink nobody watches as it goes, e.g. the timelines):
    records go to the thread ``batch`` at a time (the rest at ``close``), which saves the
    producer a thread wake-up per record; nothing is lost or reordered."""

    def __init__(self, sink: Sink, name: str, capacity: int = 2048,
                 drop_when_full: bool = False, batch: int = 1) -> None:
        self.sink = sink
        self.takes = getattr(sink, "takes", None)  # what is not taken is never queued
        self.dropped = 0
        self.error: BaseException | None = None
        self._drop = drop_when_full
        self._batch = 1 if drop_when_full else max(1, batch)
        self._held = _Batch()  # records not yet queued (with ``batch``)
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=capacity)
        self._thread = threading.Thread(target=self._drain, name=f"sink-{name}", daemon=True)
        self._thread.start()

    def _drain(self) -> None:
        while True:
            item = self._queue.get()
            if item is _END:
                return
            for record in item if type(item) is _Batch else (item,):
                if self.error is not None:
                    break  # a failed sink takes nothing more; close() raises its error
                try:
                    self.sink.put(record)
                except BaseException as exc:  # handed to the producer at close()
                    self.error = exc

    def put(self, record: Record) -> None:
        if not takes(self, type(record)):
            return
        if self._drop:
            try:
                self._queue.put_nowait(record)
            except queue.Full:
                self.dropped += 1
        elif self._batch > 1:
            self._held.append(record)
            if len(self._held) >= self._batch:
                self._queue.put(self._held)
                self._held = _Batch()
        else:
            self._queue.put(record)

    def close(self) -> None:
        """Waits for the queue to drain, then closes the sink; raises the sink's error."""
        if self._held:
            self._queue.put(self._held)
            self._held = _Batch()
        self._queue.put(_END)
        self._thread.join()
        try:
            self.sink.close()
        finally:
            if self.error is not None:
                raise self.error


class Sinks:
    """Several sinks as one; closing closes all (every one, even if one fails). Which sinks
    take a record type is looked up once per type (the agent asks for every record)."""

    def __init__(self, sinks: Sequence[Sink] = ()) -> None:
        self.sinks = list(sinks)
        self._takers: dict[type, tuple[Sink, ...]] = {}  # the sinks that take a type

    def takers(self, kind: type) -> tuple[Sink, ...]:
        """The sinks that take records of ``kind``, in their order."""
        found = self._takers.get(kind)
        if found is None:
            found = self._takers[kind] = tuple(s for s in self.sinks if takes(s, kind))
        return found

    def put(self, record: Record) -> None:
        for sink in self.takers(type(record)):
            sink.put(record)

    def wants(self, kind: type) -> bool:
        """Whether any sink takes records of ``kind``: the agent builds only those."""
        return bool(self.takers(kind))

    def close(self) -> None:
        errors = []
        for sink in self.sinks:
            try:
                sink.close()
            except BaseException as exc:  # the others still close; the first is raised
                errors.append(exc)
        if errors:
            raise errors[0]

    @property
    def dropped(self) -> int:
        return sum(getattr(s, "dropped", 0) for s in self.sinks)


class RecorderSink:
    """The MCAP log (app.logs.writer.LogWriter) as a sink: every log record, written in the
    order it came; with ``view`` (an app.view.encoder.ViewEncoder) also the live view's
    channels, so Foxglove shows a log as it shows the live view."""

    logged: tuple[type, ...] = (JointsMsg, TracksMsg, DecisionMsg, ImageMsg, AudioMsg)
    takes = logged

    def __init__(self, writer: Any, view: Any = None) -> None:  # an app.logs.writer.LogWriter
        self.writer = writer
        self.view = view
        if view is not None:
            self.takes = tuple(dict.fromkeys(self.takes + tuple(view.takes)))

    def put(self, record: Record) -> None:
        if isinstance(record, self.logged):
            self.writer.write(record)
        if self.view is not None:
            for msg in self.view.messages(record):
                self.writer.write_view(self.view.channels[msg.topic], msg)

    def close(self) -> None:
        self.writer.close()


class VideoSink:
    """The annotated video (app.report.sim_outputs.VideoOut) as a sink: one picture of every
    camera's newest frame per frame of the first camera (a live log's cameras take their
    frames at different stamps). Opened at once when the camera size is known (so a folder
    it cannot write to fails before the run), else at the first picture, with its size.
    While the robot points at an exhibit, the pictures name what it said about it (from the
    decision that began the utterance)."""

    takes = (FramesRecord, DecisionMsg)

    def __init__(self, path: Any, cameras: Sequence[str], fps: float = 25.0,
                 size_px: tuple[int, int] | None = None, scale: float = 1.0) -> None:
        self.path = path
        self.scale = scale  # the panels' fraction of the cameras' resolution
        self.cameras = tuple(cameras)
        self.fps = fps
        self.video: Any = None
        self._latest: dict[str, Any] = {}  # camera -> its newest FrameResult
        self._said: tuple[str | None, str] | None = None  # (exhibit, text) said last
        if size_px is not None:
            self._open(*size_px)

    def _open(self, width: int, height: int) -> None:
        from app.report.sim_outputs import VideoOut

        self.video = VideoOut(self.path, width, height, self.fps, panels=len(self.cameras),
                              scale=self.scale)

    def put(self, record: Record) -> None:
        if isinstance(record, DecisionMsg) and record.utterance is not None:
            self._said = (record.pointing, record.utterance)
        if not isinstance(record, FramesRecord):
            return
        for result in record.results:
            self._latest[result.frame.camera] = result
        lead = {r.frame.camera for r in record.results}
        if self.cameras[0] not in lead or any(c not in self._latest for c in self.cameras):
            return
        if self.video is None:
            h, w = self._latest[self.cameras[0]].frame.image.shape[:2]
            self._open(w, h)
        pointing = record.decision.pointing if record.decision is not None else None
        saying = None
        if pointing is not None and self._said is not None and self._said[0] == pointing.exhibit:
            saying = self._said[1]
        self.video.add(record.stamp_s, [self._latest[c] for c in self.cameras],
                       record.decision, record.tracks, saying)

    def close(self) -> None:
        if self.video is not None:
            self.video.close()


def log_sink(path: str, config_file: str | None, clock_name: str,
             live: bool = False, view: Any = None) -> QueuedSink:
    """The MCAP log at ``path`` as a queued sink, holding the merged config of the run;
    ``live``: drop (counting) rather than make the loop wait. With ``view`` (an encoder of
    the live view's channels, app.cli.view.log_encoder), its annotations, scene and voice go
    in too. A path that cannot be written is the user's error, in one line."""
    from app.errors import UserError
    from app.logs.writer import LogWriter
    from config.loader import merged_text

    try:
        writer = LogWriter(path, merged_text(config_file), clock_name=clock_name)
    except OSError as exc:
        raise UserError(f"{path}: cannot write: {exc.strerror}") from None
    return QueuedSink(RecorderSink(writer, view), "log", capacity=256, drop_when_full=live)
