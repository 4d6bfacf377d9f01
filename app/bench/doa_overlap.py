"""``robotinho bench doa``'s overlapping talkers: how soon the direction tracker reports a talker
who begins while another still talks, in pyroomacoustics rooms (material we did not make).

Each room (random shoebox about 6 x 5.5 x 2.9 m, RT60 0.2-0.6 s, SNR 10-30 dB over the first
talker) has talker A from t = 0 and talker B from 0.1-0.4 s before A stops, at azimuths at
least 20 deg apart within +-60 deg, 1-2.5 m from the pair and 0.2-0.5 m above it;
``speech_like`` and espeak-ng (if installed) take turns. Per room: the time from B's onset,
and from A's end, to the first voiced block the tracker reports within ``REACHED_DEG`` of B's
cone angle; with the second talker (the default tracker) and without it.
"""

from __future__ import annotations

import math

import numpy as np

from app.bench.doa_calibration import espeak_available, speech_signal
from config import RobotConfig

_FS = 16000
_BLOCK = 320
REACHED_DEG = 5.0
CONDITIONS = [(rt, snr) for rt in (0.2, 0.4, 0.6) for snr in (10.0, 20.0, 30.0)]
_MAX_ORDER = 40  # image sources; later reflections are weak at these absorptions


def overlap_room(rng: np.random.Generator, spacing_m: float, rt60_s: float, snr_db: float,
                 espeak: bool) -> tuple[np.ndarray, float, float, float]:
    """One room's (n, 2) samples (channel 0 left), B's cone angle (deg), B's onset and A's
    end (s)."""
    import pyroomacoustics as pra

    dim = [rng.uniform(5.0, 7.0), rng.uniform(5.0, 6.5), rng.uniform(2.6, 3.2)]
    centre = np.array([dim[0] * 0.35, dim[1] / 2, 1.2])
    while True:
        az_a, az_b = rng.uniform(-60.0, 60.0, 2)
        if abs(az_a - az_b) >= 20.0:
            break
    d_a, d_b = rng.uniform(1.0, 2.5, 2)
    len_a, len_b, overlap = rng.uniform(1.5, 2.5), rng.uniform(1.5, 2.0), rng.uniform(0.1, 0.4)

    def talk(seconds: float) -> np.ndarray:
        source = "espeak" if espeak else "speech_like"
        return speech_signal(source, seconds, _FS, rng)[0]

    a, b = talk(len_a), talk(len_b)
    absorption, order = pra.inverse_sabine(rt60_s, dim)
    room = pra.ShoeBox(dim, fs=_FS, materials=pra.Material(absorption),
                       max_order=min(order, _MAX_ORDER))
    onset_b = a.size / _FS - overlap
    cone_b = 0.0
    for az, dist, signal, delay in ((az_a, d_a, a, 0.0), (az_b, d_b, b, onset_b)):
        r = math.radians(az)
        v = np.array([dist * math.cos(r), dist * math.sin(r), rng.uniform(0.2, 0.5)])
        cone_b = math.degrees(math.asin(v[1] / float(np.linalg.norm(v))))
        room.add_source(centre + v, signal=signal, delay=delay)
    room.add_microphone_array(np.array([[centre[0]] * 2,
                                        [centre[1] + spacing_m / 2, centre[1] - spacing_m / 2],
                                        [centre[2]] * 2]))
    room.simulate()
    x = room.mic_array.signals.T[: int((onset_b + b.size / _FS + 0.3) * _FS)]
    power = float(np.mean(x[: a.size] ** 2))
    x = x + rng.standard_normal(x.shape) * math.sqrt(power / 10 ** (snr_db / 10))
    return x, cone_b, onset_b, a.size / _FS


def reached_s(x: np.ndarray, spacing_m: float, cone_deg: float, after_s: float,
              second_talker: bool) -> float:
    """When the tracker (behind the voice activity detector) first reports a voiced block
    within REACHED_DEG of ``cone_deg`` after ``after_s`` (inf: never)."""
    from perception.doa import DoaTracker
    from perception.vad import VoiceActivityDetector

    tracker = DoaTracker(spacing_m, _FS, second_talker=second_talker)
    vad = VoiceActivityDetector(_FS)
    for i in range(0, x.shape[0] - _BLOCK + 1, _BLOCK):
        block = x[i:i + _BLOCK]
        voiced = vad.step(block).voiced
        est = tracker.step(block, voiced)
        t_s = (i + _BLOCK) / _FS
        if t_s > after_s and voiced and abs(math.degrees(est.cone_angle_rad) - cone_deg) \
                < REACHED_DEG:
            return t_s
    return math.inf


def _figures(onset_s: list[float], end_s: list[float]) -> dict:
    a, b = np.array(onset_s), np.array(end_s)
    found = np.isfinite(a)
    if not found.any():
        return {"never": int(a.size)}
    return {"never": int((~found).sum()),
            "onset_median_s": float(np.median(a[found])),
            "onset_p90_s": float(np.percentile(a[found], 90)),
            "after_end_median_s": float(np.median(b[found])),
            "after_end_p90_s": float(np.percentile(b[found], 90))}


def bench_overlaps(cfg: RobotConfig, rooms: int, seed: int) -> dict:
    """``rooms`` overlapping-talker rooms over the RT60 x SNR conditions: when B is reported
    after its onset and after A's end (median, p90), with and without the second talker."""
    spacing = cfg.microphones.spacing_m
    rng = np.random.default_rng([seed, 0x0B2])
    times: dict[bool, tuple[list[float], list[float]]] = {True: ([], []), False: ([], [])}
    for k in range(max(1, rooms)):
        rt60, snr = CONDITIONS[k % len(CONDITIONS)]
        x, cone_b, onset_b, end_a = overlap_room(rng, spacing, rt60, snr,
                                                 espeak_available() and k % 2 == 1)
        for second in (True, False):
            t = reached_s(x, spacing, cone_b, onset_b, second)
            times[second][0].append(t - onset_b)
            times[second][1].append(t - end_a)
    return {"rooms": max(1, rooms), "second_talker": _figures(*times[True]),
            "without_second_talker": _figures(*times[False])}


def overlap_lines(result: dict) -> list[str]:
    """The overlaps as two lines, with and without the second talker."""
    out = [f"overlapping talkers ({result['rooms']} pyroomacoustics rooms): B reported "
           f"within {REACHED_DEG:g} deg, median / p90 after B's onset; after A's end"]
    for key, name in (("second_talker", "with the second talker"),
                      ("without_second_talker", "without it")):
        f = result[key]
        if "onset_median_s" not in f:
            out.append(f"  {name}: never reached in {f['never']} rooms")
            continue
        out.append(f"  {name}: {f['onset_median_s']:.3f} / {f['onset_p90_s']:.3f} s; "
                   f"{f['after_end_median_s']:.3f} / {f['after_end_p90_s']:.3f} s; "
                   f"never {f['never']}")
    return out
