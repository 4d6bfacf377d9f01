"""``robotinho export LOG.mcap --out DIR``: a log as files for VLC, Audacity and pandas: one
video per camera, the stereo WAV, and CSVs of joints, tracks and decisions. ``--ros2-bag DIR``
writes it as a rosbag2 for ``ros2 bag play`` (``app.logs.bag_writer``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from app.errors import UserError
from config import RobotConfig

if TYPE_CHECKING:
    import cv2
    import numpy as np


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("export", help="a log as videos, a WAV and CSV files, or a rosbag2")
    p.add_argument("log", metavar="LOG.mcap", help="a log of record, run or simulate")
    p.add_argument("--out", metavar="DIR", help="output folder of the videos, WAV and CSVs")
    p.add_argument("--ros2-bag", metavar="DIR", dest="ros2_bag",
                   help="write the log as a rosbag2 (MCAP storage) in this new folder")
    p.add_argument("--fps", type=float, default=25.0, help="frame rate of the videos (25)")
    p.set_defaults(run=run)
    return p


def run(args: argparse.Namespace, cfg: RobotConfig) -> int:
    import cv2  # here, not at the top: the other commands' start-up needs none of these
    import numpy as np

    from app.logs.messages import (
        DECISION_COLUMNS,
        TRACK_COLUMNS,
        DecisionMsg,
        JointsMsg,
        TracksMsg,
        decision_row,
        track_rows,
    )
    from app.logs.reader import open_log
    from app.report.outputs import out_dir, write_csv
    from perception.microphone import write_wav

    if args.out is None and args.ros2_bag is None:
        raise UserError("export needs --out DIR and/or --ros2-bag DIR")
    if args.ros2_bag is not None and Path(args.ros2_bag).exists():
        raise UserError(f"{args.ros2_bag} exists already: a rosbag2 is written to a new folder")
    reader = open_log(args.log)
    if args.ros2_bag is not None:
        _export_bag(args, cfg, reader)
        if args.out is None:
            return 0
        reader = open_log(args.log)
    out = out_dir(args.out)
    writers: dict[str, cv2.VideoWriter] = {}
    audio: list[np.ndarray] = []
    joints, tracks, decisions = [], [], []
    names: list[str] = []
    commanded = False  # the log holds the commands too (logs of every cycle)
    for msg in reader:
        if msg.topic.startswith("/camera/"):
            cam = msg.topic.split("/")[2]
            if cam not in writers:
                h, w = msg.payload.shape[:2]
                writers[cam] = cv2.VideoWriter(str(out / f"{cam}.mp4"),
                                               cv2.VideoWriter_fourcc(*"mp4v"), args.fps, (w, h))
            writers[cam].write(msg.payload)
        elif msg.topic == "/audio":
            audio.append(msg.payload)
        elif isinstance(msg.payload, JointsMsg):
            j = msg.payload
            names = names or list(j.names)
            commanded = commanded or j.commands_rad is not None
            joints.append((msg.stamp_s, *j.positions_rad,
                           *(j.commands_rad or (None,) * len(j.names))))
        elif isinstance(msg.payload, TracksMsg):
            tracks.extend(track_rows(msg.payload))
        elif isinstance(msg.payload, DecisionMsg):
            decisions.append(decision_row(msg.payload))
    for w in writers.values():
        w.release()
    files = [out / f"{cam}.mp4" for cam in writers]
    if audio:
        write_wav(out / "audio.wav", np.concatenate(audio), cfg.microphones.sample_rate_hz)
        files.append(out / "audio.wav")
    if joints:
        header = [f"{n}_rad" for n in names]
        if commanded:
            header += [f"{n}_command_rad" for n in names]
        else:
            joints = [row[:1 + len(names)] for row in joints]
        files.append(write_csv(out / "joints.csv", ["stamp_s", *header], joints))
    if tracks:
        files.append(write_csv(out / "tracks.csv", TRACK_COLUMNS, tracks))
    if decisions:
        files.append(write_csv(out / "decisions.csv", DECISION_COLUMNS, decisions))
    print(f"exported {args.log} to {out}/: " + ", ".join(Path(f).name for f in files))
    if reader.damage:
        print(f"exported up to the damage: {reader.damage}", file=sys.stderr)
    return 0


def _export_bag(args: argparse.Namespace, cfg: RobotConfig, reader) -> None:
    from app.logs.bag_writer import write_bag

    counts = write_bag(reader, args.ros2_bag, cfg.microphones.sample_rate_hz)
    print(f"exported {args.log} to the rosbag2 {args.ros2_bag}/: {sum(counts.values())} "
          f"messages on " + ", ".join(f"{t} ({n})" for t, n in sorted(counts.items())))
    if reader.damage:
        print(f"exported up to the damage: {reader.damage}", file=sys.stderr)
