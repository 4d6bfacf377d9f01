"""``robotinho bench loop --view``: the loop while the live view serves every cycle's joints
and both cameras' frames (25 fps, with the scene and annotations they give), first with no
viewer connected, then with one (app.view.client in a process of its own) subscribed to every
channel: the loop's figures beside those without the view, in one run."""

from __future__ import annotations

import multiprocessing as mp
import threading
import time
from typing import Any

from config import RobotConfig


class _FramesFeeder:
    """Both cameras' frames at 25 fps into ``sink`` as the agent hands them to the view
    (FramesRecord, no faces), from a thread of their own like the perception thread."""

    def __init__(self, cfg: RobotConfig, sink: Any) -> None:
        from app.bench.loop import _CameraFeeder

        self.inner = _CameraFeeder(cfg, sink)  # its rendered frames and timing; our thread
        self.inner._thread = threading.Thread(target=self._run, name="cameras", daemon=True)

    def _run(self) -> None:
        from app.runtime.sinks import FramesRecord
        from hardware.clock import MonotonicClock
        from perception.camera import Frame
        from perception.measurements import FrameResult

        inner = self.inner
        clock = MonotonicClock()
        deadline = clock.now()
        while not inner._stop.is_set():
            now = clock.now()
            results = tuple(FrameResult(Frame(name, now, inner.frames, image), (), ())
                            for name, image in inner.images.items())
            inner.sink.put(FramesRecord(now, results, None, {}))
            inner.frames += len(results)
            deadline += inner.period_s
            clock.sleep_until(deadline)

    def __enter__(self) -> _FramesFeeder:
        self.inner.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self.inner.__exit__(*exc)

    @property
    def frames(self) -> int:
        return self.inner.frames


def _subscribed(view: Any, timeout_s: float) -> bool:
    """Waits until a viewer has subscribed to every channel of ``view`` (a ViewSink)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if all(c.has_sinks() for c in view.channels.values()):
            return True
        time.sleep(0.05)
    return False


def view_runs(cfg: RobotConfig, cycles: int, load: bool) -> dict:
    """The loop with the view serving, without and with a connected viewer."""
    from app.bench.loop import _bench_loop
    from app.runtime.sinks import QueuedSink
    from app.view.client import watch
    from app.view.encoder import ViewEncoder
    from app.view.server import QUEUE_CAPACITY, ViewSink

    out = {}
    for client in (False, True):
        view = ViewSink(ViewEncoder(cfg), port=0)
        sink = QueuedSink(view, "view", capacity=QUEUE_CAPACITY, drop_when_full=True)
        ctx = mp.get_context("spawn")
        stop = ctx.Event()
        parent, child = ctx.Pipe()
        proc = None
        try:
            if client:
                proc = ctx.Process(target=watch, args=(f"ws://127.0.0.1:{view.port}", stop,
                                                       child), daemon=True)
                proc.start()
                if not _subscribed(view, 30.0):
                    raise RuntimeError("the viewer did not subscribe within 30 s")
            with _FramesFeeder(cfg, sink) as cameras:
                run = _bench_loop(cfg, cycles, load, sink)
        finally:
            stop.set()
            received = parent.recv() if proc is not None and parent.poll(10.0) else None
            if proc is not None:
                proc.join(timeout=5.0)
            sink.close()
        run["view"] = {"frames": cameras.frames, "dropped": sink.dropped, "sent": view.sent,
                       "client": client, "received": received}
        out["with_view_client" if client else "with_view"] = run
    return out
