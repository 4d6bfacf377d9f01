"""The live view as a sink: a Foxglove WebSocket server (``foxglove-sdk``) serving the view's
channels while the agent runs. Off the 12 ms loop's thread (behind a dropping queue), encoding
only what a connected viewer subscribed to, and a slow viewer loses its oldest messages (the
server's small per-client backlog) instead of holding anything up."""

from __future__ import annotations

import ipaddress
import sys
from collections.abc import Callable, Sequence
from typing import Any

from app.logs.messages import stamp_ns
from app.runtime.sinks import QueuedSink, Record
from app.view import DEFAULT_HOST, DEFAULT_PORT
from app.view.encoder import ViewEncoder

CLIENT_BACKLOG = 32  # messages buffered per viewer before its oldest are dropped
QUEUE_CAPACITY = 64  # records waiting for the encoder before new ones are dropped


def is_loopback(host: str) -> bool:
    """Whether ``host`` is reachable only from this machine."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class ViewSink:
    """Serves ``encoder``'s channels on ``host``:``port`` (all advertised at once, before the
    run). ``port`` 0 picks a free one (``port`` after). A port that cannot be served is the
    user's error, in one line."""

    def __init__(self, encoder: ViewEncoder, host: str = DEFAULT_HOST,
                 port: int = DEFAULT_PORT, backlog: int = CLIENT_BACKLOG) -> None:
        import foxglove

        from app.errors import UserError

        self.encoder = encoder
        self.takes = encoder.takes  # the records the encoder turns into messages
        self.context = foxglove.Context()
        try:
            self.server = foxglove.start_server(
                name="robotinho", host=host, port=port, context=self.context,
                message_backlog_size=backlog)
        except Exception as exc:  # the SDK raises its own error for a port in use
            raise UserError(f"--view-port {port}: cannot serve on {host}:{port}: {exc}") from None
        self.port = self.server.port
        self.channels = {
            topic: foxglove.Channel(topic, schema=foxglove.Schema(
                name=spec.schema_name, encoding=spec.schema_encoding, data=spec.schema_data),
                message_encoding=spec.message_encoding, context=self.context)
            for topic, spec in encoder.channels.items()}
        self.sent = 0

    def _wanted(self, topic: str) -> bool:
        return self.channels[topic].has_sinks()

    def put(self, record: Record) -> None:
        for msg in self.encoder.messages(record, self._wanted):
            self.channels[msg.topic].log(msg.data, log_time=stamp_ns(max(0.0, msg.stamp_s)))
            self.sent += 1

    def close(self) -> None:
        self.server.stop()


def view_sink(cfg: Any, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
              truth: Callable[[float], Sequence[Any]] | None = None,
              exhibits: Sequence[Any] | None = None) -> QueuedSink:
    """The live view of ``cfg``'s robot as a queued sink that drops rather than waits (the
    run never slows for it); says where it serves, warning when not on loopback only."""
    sink = ViewSink(ViewEncoder(cfg, truth=truth, exhibits=exhibits), host, port)
    print(f"view: Foxglove live view on ws://{host}:{sink.port} (open it in Foxglove: "
          "Open connection, Foxglove WebSocket)", file=sys.stderr, flush=True)
    if not is_loopback(host):
        print(f"view: warning: --view-host {host} serves the cameras to the network, "
              "unauthenticated", file=sys.stderr, flush=True)
    return QueuedSink(sink, "view", capacity=QUEUE_CAPACITY, drop_when_full=True)
