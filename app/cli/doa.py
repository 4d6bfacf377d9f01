"""``robotinho doa WAV``: voice activity and sound direction, block by block, of a stereo WAV.

Channel 0 is the left microphone. The direction is the cone angle in the microphones' own
frame (positive to the left), which equals the azimuth for a source in front at the
microphones' height. With ``--json`` one JSON object per block goes to stdout
(``{"t_s", "azimuth_rad", "confidence", "voiced"}``, ``t_s`` the block's start in the file);
otherwise a table of the voiced segments and a summary.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import TYPE_CHECKING

from app.errors import UserError
from config import RobotConfig

if TYPE_CHECKING:
    from perception.microphone import FakeMicrophone


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("doa", help="sound direction over a stereo WAV file")
    p.add_argument("wav", metavar="WAV", help="stereo WAV file, channel 0 the left microphone")
    p.add_argument("--mic-spacing", metavar="M", type=float, default=None,
                   help="microphone spacing in metres (default: the config's)")
    p.add_argument("--block-ms", metavar="MS", type=float, default=20.0,
                   help="block length in milliseconds (default 20)")
    p.add_argument("--json", action="store_true", help="one JSON object per block on stdout")
    p.set_defaults(run=run)
    return p


def analyse(mic: FakeMicrophone, spacing_m: float, block_s: float) -> list[dict]:
    """Voice activity and direction of every block the microphone delivers."""
    from hardware.clock import stopwatch_s
    from perception.doa import DoaTracker
    from perception.vad import VoiceActivityDetector

    fs = mic.sample_rate_hz
    vad = VoiceActivityDetector(fs, block_s=block_s)
    tracker = DoaTracker(spacing_m, fs)
    rows = []
    with mic:
        while (block := mic.read()) is not None:
            t0 = stopwatch_s()
            voiced = vad.step(block.samples).voiced
            est = tracker.step(block.samples, voiced)
            rows.append({"t_s": round(block.stamp_s, 6),
                         "azimuth_rad": round(est.cone_angle_rad, 6),
                         "confidence": round(est.confidence, 4), "voiced": voiced,
                         "_ms": (stopwatch_s() - t0) * 1e3})
    return rows


def _segments(rows: list[dict], block_s: float) -> list[tuple[float, float, float, float]]:
    """Runs of voiced blocks: (start s, end s, median azimuth rad, mean confidence)."""
    import numpy as np

    out, run = [], []
    for row in [*rows, None]:
        if row is not None and row["voiced"]:
            run.append(row)
            continue
        if run:
            out.append((run[0]["t_s"], run[-1]["t_s"] + block_s,
                        float(np.median([r["azimuth_rad"] for r in run])),
                        float(np.mean([r["confidence"] for r in run]))))
            run = []
    return out


def _print_table(path: str, rows: list[dict], block_s: float, fs: int, spacing_m: float) -> None:
    import numpy as np

    voiced = [r for r in rows if r["voiced"]]
    print(f"{path}: {len(rows)} blocks of {block_s * 1e3:g} ms at {fs} Hz, pair {spacing_m:g} m")
    segments = _segments(rows, block_s)
    if segments:
        print(f"{'from s':>8} {'to s':>8} {'azimuth deg':>12} {'confidence':>11}")
        for start, end, az, conf in segments:
            print(f"{start:8.2f} {end:8.2f} {math.degrees(az):12.1f} {conf:11.2f}")
    if voiced:
        weights = np.array([r["confidence"] for r in voiced]) + 1e-9
        az = np.array([r["azimuth_rad"] for r in voiced])
        order = np.argsort(az)
        cum = np.cumsum(weights[order])
        overall = az[order][int(np.searchsorted(cum, 0.5 * cum[-1]))]
        share = 100.0 * len(voiced) / len(rows)
        print(f"voiced {len(voiced)} of {len(rows)} blocks ({share:.0f} %), direction"
              f" {math.degrees(overall):.1f} deg (confidence-weighted median, "
              "positive = left)")
    else:
        print("no voice found")
    ms = [r["_ms"] for r in rows]
    if ms:
        print(f"time per block: median {np.median(ms):.3f} ms")


def run(args: argparse.Namespace, cfg: RobotConfig) -> int:
    from hardware.clock import VirtualClock
    from perception.microphone import FakeMicrophone, MicrophoneError

    spacing = cfg.microphones.spacing_m if args.mic_spacing is None else args.mic_spacing
    if not (spacing > 0 and math.isfinite(spacing)):
        raise UserError(f"--mic-spacing {args.mic_spacing}: must be a positive number of metres")
    if not (args.block_ms > 0 and math.isfinite(args.block_ms)):
        raise UserError(f"--block-ms {args.block_ms}: must be a positive number")
    block_s = args.block_ms / 1e3
    try:
        mic = FakeMicrophone.from_wav(args.wav, block_s, VirtualClock())
    except MicrophoneError as err:
        raise UserError(str(err)) from None
    if mic.sample_rate_hz < 8000:
        raise UserError(f"{args.wav}: sample rate {mic.sample_rate_hz} Hz, needs >= 8000 Hz")
    if mic.blocks_total == 0:
        raise UserError(f"{args.wav}: shorter than one {args.block_ms:g} ms block")
    rows = analyse(mic, spacing, block_s)
    if args.json:
        for row in rows:
            print(json.dumps({k: v for k, v in row.items() if not k.startswith("_")}))
    else:
        _print_table(args.wav, rows, block_s, mic.sample_rate_hz, spacing)
    return 0
