"""A small Foxglove WebSocket client for the live view's tests: connects speaking the
``foxglove.sdk.v1`` subprotocol, subscribes to every channel advertised and collects the
messages, JSON channels as objects and protobuf channels decoded (google.protobuf) by the
schema the server advertised."""

from __future__ import annotations

import asyncio
import json
import struct
import time
from dataclasses import dataclass, field
from typing import Any

from app.view.client import SUBPROTOCOL, protobuf_decoder

MESSAGE_DATA = 1
__all__ = ["Received", "collect", "protobuf_decoder"]


@dataclass
class Received:
    """What a client got: the channels advertised (by topic) and the messages by topic, as
    (log time ns, decoded message)."""

    channels: dict[str, dict] = field(default_factory=dict)
    messages: dict[str, list[tuple[int, Any]]] = field(default_factory=dict)


async def _collect(port: int, until_s: float, connect_s: float, server_gone_ok: bool
                   ) -> Received:
    import websockets

    got = Received()
    deadline = time.monotonic() + connect_s
    while True:
        try:
            ws = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL],
                                          max_size=None, open_timeout=2)
            break
        except (OSError, asyncio.TimeoutError):
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.1)
    by_id: dict[int, dict] = {}
    decoders: dict[int, Any] = {}
    end = time.monotonic() + until_s
    try:
        while time.monotonic() < end:
            try:
                raw = await asyncio.wait_for(ws.recv(), timeout=max(0.05, end - time.monotonic()))
            except asyncio.TimeoutError:
                break
            if isinstance(raw, str):
                msg = json.loads(raw)
                if msg["op"] == "advertise":
                    for c in msg["channels"]:
                        by_id[c["id"]] = c
                        got.channels[c["topic"]] = c
                        if c["encoding"] == "protobuf":
                            decoders[c["id"]] = protobuf_decoder(c["schemaName"], c["schema"])
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": c["id"], "channelId": c["id"]} for c in msg["channels"]]}))
                continue
            if raw[0] != MESSAGE_DATA:
                continue
            sub, log_ns = struct.unpack_from("<IQ", raw, 1)
            payload = raw[13:]
            channel = by_id[sub]
            value = decoders[sub](payload) if sub in decoders else json.loads(payload)
            got.messages.setdefault(channel["topic"], []).append((log_ns, value))
    except Exception as exc:  # the server stopping at the end of the run ends the collection
        import websockets

        if not (server_gone_ok and isinstance(exc, websockets.ConnectionClosed)):
            raise
    finally:
        await ws.close()
    return got


def collect(port: int, until_s: float, connect_s: float = 60.0,
            server_gone_ok: bool = True) -> Received:
    """Connects to the view on ``port`` (retrying for ``connect_s``), subscribes to every
    channel and collects messages for ``until_s`` or until the server goes away."""
    return asyncio.run(_collect(port, until_s, connect_s, server_gone_ok))
