"""The ``--view`` flags of ``run``, ``simulate`` and ``replay``: a Foxglove live view served
while the command runs (docs/live_view.md), on loopback unless ``--view-host`` says otherwise;
and the pace (``--realtime``, ``--rate``) at which ``replay`` and ``simulate`` go, so a viewer
can watch them."""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from typing import Any

from app.view import DEFAULT_HOST, DEFAULT_PORT


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--view", action="store_true",
                   help="serve a Foxglove live view (WebSocket) while running")
    p.add_argument("--view-port", type=int, default=DEFAULT_PORT, metavar="PORT",
                   help=f"the live view's port ({DEFAULT_PORT}; 0: a free one)")
    p.add_argument("--view-host", default=DEFAULT_HOST, metavar="HOST",
                   help=f"the address to serve on ({DEFAULT_HOST}; another is reachable "
                   "from the network)")


def sinks(args: argparse.Namespace, cfg: Any,
          truth: Callable[[float], Sequence[Any]] | None = None,
          exhibits: Sequence[Any] | None = None) -> list:
    """The live view's sink if ``--view`` was given (else none); a port out of range is the
    user's error."""
    if not getattr(args, "view", False):
        return []
    from app.errors import UserError
    from app.view.server import view_sink

    if not 0 <= args.view_port <= 65535:
        raise UserError(f"--view-port must be in 0..65535, got {args.view_port}")
    return [view_sink(cfg, args.view_host, args.view_port, truth=truth, exhibits=exhibits)]


def add_pace_arguments(p: argparse.ArgumentParser, realtime_help: str) -> None:
    """``--realtime`` and ``--rate X``: the pace of material that could go as fast as the CPU."""
    p.add_argument("--realtime", action="store_true",
                   help=f"{realtime_help} (the default with --view)")
    p.add_argument("--rate", type=float, metavar="X",
                   help="go at X times that speed (e.g. 0.5, 2)")


def pacer(args: argparse.Namespace) -> Any:
    """The pace of a replay or simulation: None (as fast as it goes) unless ``--realtime``,
    ``--rate`` or ``--view`` (at 1x) asks for one; a rate that is not positive is the user's
    error."""
    from app.errors import UserError
    from app.runtime.pacing import Pacer
    from hardware.clock import MonotonicClock

    rate = getattr(args, "rate", None)
    if rate is not None and not rate > 0:
        raise UserError(f"--rate must be positive, got {rate:g}")
    if rate is None and (getattr(args, "realtime", False) or getattr(args, "view", False)):
        rate = 1.0
    return None if rate is None else Pacer(MonotonicClock(), rate)


def log_encoder(cfg: Any, truth: Callable[[float], Sequence[Any]] | None = None,
                exhibits: Sequence[Any] | None = None) -> Any:
    """The live view's annotations, scene and voice for a log (the log keeps its own camera
    and JSON topics), so Foxglove shows a log as it shows the live view."""
    from app.view.encoder import ViewEncoder

    return ViewEncoder(cfg, images=False, log_topics=False, truth=truth, exhibits=exhibits)
