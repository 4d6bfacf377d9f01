"""A minimal Foxglove WebSocket viewer (subprotocol ``foxglove.sdk.v1``): subscribes to every
channel a server advertises and counts what arrives, without decoding; the stand-in for a
connected Foxglove in ``bench loop --view``."""

from __future__ import annotations

import asyncio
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
