"""The ``--view`` flags of ``run``, ``simulate`` and ``replay``: a Foxglove live view served
while the command runs (docs/live_view.md), on loopback unless ``--view-host`` says otherwise."""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from typing import Any

from app.view.server import DEFAULT_HOST, DEFAULT_PORT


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
