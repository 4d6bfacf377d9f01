"""``robotinho emulate-board``: the board emulator on a pty, for the live agent to talk to."""

from __future__ import annotations

import argparse
import os
import signal
import threading
from pathlib import Path

from app.errors import UserError
from config import RobotConfig


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("emulate-board", help="run the controller-board emulator on a pty")
    p.add_argument("--port-link", metavar="PATH",
                   help="make PATH a symlink to the emulator's pty (point board.port at it)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    p.add_argument("--drop", type=float, default=0.0, metavar="RATE",
                   help="share of command frames to ignore (fault)")
    p.add_argument("--corrupt", type=float, default=0.0, metavar="RATE",
                   help="share of status frames with a flipped bit (fault)")
    p.add_argument("--delay-ms", type=float, default=0.0, help="delay before each answer")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="stop after S seconds (default: run until Ctrl-C)")
    p.set_defaults(run=run)
    return p


def _link(path: Path, target: str) -> None:
    if path.is_symlink():
        path.unlink()
    elif path.exists():
        raise UserError(f"--port-link {path}: exists and is not a symlink; not replacing it")
    try:
        path.symlink_to(target)
    except OSError as exc:
        raise UserError(f"--port-link {path}: cannot create: {exc.strerror or exc}") from None


def run(args: argparse.Namespace, cfg: RobotConfig) -> int:
    from hardware.emulators.board import BoardEmulator
    from hardware.joints import ActuatorTable

    for name in ("drop", "corrupt"):
        if not 0.0 <= getattr(args, name) <= 1.0:
            raise UserError(f"--{name} must be between 0 and 1")
    table = ActuatorTable.from_config(cfg)
    emulator = BoardEmulator(table, cfg.control_period_s, seed=args.seed)
    emulator.faults.drop_rate = args.drop
    emulator.faults.corrupt_rate = args.corrupt
    emulator.faults.delay_s = args.delay_ms / 1e3
    link = Path(args.port_link) if args.port_link else None
    done = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    try:
        if link is not None:
            _link(link, emulator.port)
        emulator.start()
        where = f" (linked at {link})" if link else ""
        print(f"board emulator for {table.size} actuators on {emulator.port}{where}; "
              "Ctrl-C stops it", flush=True)
        done.wait(args.duration)
    except KeyboardInterrupt:
        pass
    finally:
        emulator.stop()
        if link is not None and link.is_symlink() and os.readlink(link) == emulator.port:
            link.unlink()
    print(f"board emulator: {emulator.commands_applied} commands applied, "
          f"{emulator.statuses_sent} statuses sent, decoder errors "
          f"{emulator.decoder.counts.errors()}")
    return 0
