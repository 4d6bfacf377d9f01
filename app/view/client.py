"""A minimal Foxglove WebSocket viewer (subprotocol ``foxglove.sdk.v1``): subscribes to every
channel a server advertises and counts what arrives, without decoding; the stand-in for a
connected Foxglove in ``bench loop --view``. ``protobuf_decoder`` reads the view's protobuf
messages back (needs ``protobuf``, a test dependency), for the tests and the docs' picture."""

from __future__ import annotations

import asyncio
import base64
import json
from typing import Any

SUBPROTOCOL = "foxglove.sdk.v1"


async def _watch(url: str, stop: Any, counts: dict[str, int]) -> None:
    import websockets

    async with websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
        while not stop.is_set():
            try:
                raw = await asyncio.wait_for(ws.recv(), timeout=0.2)
            except asyncio.TimeoutError:
                continue
            except websockets.ConnectionClosed:
                return
            if isinstance(raw, str):
                msg = json.loads(raw)
                if msg.get("op") == "advertise":
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": c["id"], "channelId": c["id"]} for c in msg["channels"]]}))
                continue
            counts["messages"] += 1
            counts["bytes"] += len(raw)


def watch(url: str, stop: Any, result: Any = None) -> dict[str, int]:
    """Watches the server at ``url`` until the event ``stop`` is set (or the server goes);
    the messages and bytes received, also sent through the pipe end ``result`` if given."""
    counts = {"messages": 0, "bytes": 0}
    asyncio.run(_watch(url, stop, counts))
    if result is not None:
        result.send(counts)
    return counts


def protobuf_decoder(schema_name: str, schema_b64: str):
    """A function decoding messages of ``schema_name`` from its FileDescriptorSet (base64)
    into plain dicts (field names as in the .proto)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, json_format, message_factory

    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(schema_b64))
    pool = descriptor_pool.DescriptorPool()
    pending = list(fds.file)
    while pending:  # files in an order that adds dependencies first
        progressed = False
        for f in list(pending):
            if all(any(p.name == d for p in fds.file if p not in pending) for d in f.dependency):
                pool.Add(f)
                pending.remove(f)
                progressed = True
        if not progressed:
            raise ValueError(f"schema {schema_name}: unresolved dependencies")
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))

    def decode(data: bytes) -> dict:
        return json_format.MessageToDict(cls.FromString(data), preserving_proto_field_name=True,
                                         always_print_fields_with_no_presence=True)

    return decode
