"""``robotinho bench doa``: sound direction in simulated rooms, ours against pyroomacoustics',
and the voice activity detector's hit and false-alarm rates.

The speech is ``app.sim.signals.speech_like`` and, where espeak-ng is installed, its voice
(there is no recorded speech on the robot's computer), the noises ``app.sim.signals.noise``.
pyroomacoustics, a test dependency, is imported only when rooms are simulated; without it the
bench is a one-line user error.
"""

from __future__ import annotations

import math
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import numpy as np

from app.bench.doa_calibration import (
    calibration,
    calibration_lines,
    espeak_available,
    speech_signal,
)
from app.bench.doa_overlap import bench_overlaps, overlap_lines
from app.sim.signals import NOISES, noise, speech_like
from config import RobotConfig
from hardware.clock import stopwatch_s

# --- rooms -----------------------------------------------------------------------------------

RT60S_S = (0.2, 0.4, 0.6)
SNRS_DB = (10.0, 20.0, 30.0)
PRA_METHODS = ("SRP", "NormMUSIC", "TOPS")
GOALS = {"median_deg": 1.0, "p90_deg": 5.0, "block_ms": 0.3}
_FS = 16000
_BLOCK = 320  # 20 ms at 16 kHz


def _import_pra():  # the optional module
    try:
        import pyroomacoustics as pra
    except ImportError:
        from app.errors import UserError

        raise UserError("bench doa needs pyroomacoustics: pip install pyroomacoustics") from None
    return pra


def simulate_room(rng: np.random.Generator, spacing_m: float, rt60_s: float, snr_db: float,
                  azimuth_rad: float, distance_m: float = 1.5, duration_s: float = 2.5,
                  speech: tuple[np.ndarray, np.ndarray] | None = None,
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Speech from ``azimuth_rad`` (at the microphones' height) in a random shoebox room.

    The room is 5-8 x 4-6 x 2.6-3.2 m with walls of one absorption from
    ``pra.inverse_sabine(rt60_s)``; the pair's midpoint is at 1.2 m, its axis along the
    room's y (the robot faces +x), channel 0 the left microphone. White sensor noise is added
    at ``snr_db`` below the speech power at the microphones. ``speech`` (signal, voicing mask)
    replaces ``duration_s`` of ``speech_like``. Returns (samples (n, 2), voicing
    mask, microphone positions (3, 2), the simulated RT60 measured by pyroomacoustics).
    """
    pra = _import_pra()
    dim = np.array([rng.uniform(5, 8), rng.uniform(4, 6), rng.uniform(2.6, 3.2)])
    toward = np.array([math.cos(azimuth_rad), math.sin(azimuth_rad), 0.0])
    for _ in range(200):
        centre = np.array([rng.uniform(0.5, dim[0] - 0.5), rng.uniform(0.5, dim[1] - 0.5), 1.2])
        source = centre + distance_m * toward
        if np.all(source[:2] > 0.4) and np.all(source[:2] < dim[:2] - 0.4):
            break
    else:
        raise ValueError(f"no room position fits a source {distance_m} m away")
    absorption, max_order = pra.inverse_sabine(rt60_s, dim)
    room = pra.ShoeBox(dim, fs=_FS, materials=pra.Material(absorption), max_order=max_order)
    signal, voiced = speech_like(duration_s, _FS, rng) if speech is None else speech
    room.add_source(source, signal=signal)
    mics = np.array([[centre[0], centre[0]], [centre[1] + spacing_m / 2, centre[1] - spacing_m / 2],
                     [centre[2], centre[2]]])
    room.add_microphone_array(mics)
    room.simulate()
    x = room.mic_array.signals.T[: signal.size].copy()
    power = float(np.mean(x[voiced] ** 2))
    x += rng.standard_normal(x.shape) * math.sqrt(power / 10.0 ** (snr_db / 10.0))
    measured = float(np.mean(room.measure_rt60()))
    return x, voiced, mics, measured


def _pra_estimate(pra, name: str, x: np.ndarray, voiced: np.ndarray, mics: np.ndarray,
                  band_hz: tuple[float, float]) -> float:
    """Azimuth by one pyroomacoustics algorithm over the voiced STFT frames (front grid)."""
    nfft = 512
    frames = np.array([pra.transform.stft.analysis(x[:, i], nfft, nfft // 2) for i in (0, 1)])
    n = frames.shape[1]
    keep = np.array([voiced[i * nfft // 2: i * nfft // 2 + nfft].mean() > 0.5 for i in range(n)])
    spectra = np.transpose(frames[:, keep if keep.any() else slice(None)], (0, 2, 1))
    grid = np.radians(np.arange(-90.0, 90.01, 0.5))
    doa = pra.doa.algorithms[name](mics[:2], _FS, nfft, c=343.0, num_src=1, azimuth=grid)
    doa.locate_sources(spectra, freq_range=list(band_hz))
    return math.remainder(float(doa.azimuth_recon[0]), 2 * math.pi)


def _ours(x: np.ndarray, spacing_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                    list[float], int]:
    """Our VAD + tracker over 20 ms blocks: the cone angles of the voiced blocks, their raw
    angles (before the broadside correction), their sigmas, the tracker's step times (ms) and
    its second talker's takeovers (on one talker: each a false one)."""
    from perception.doa import DoaTracker
    from perception.vad import VoiceActivityDetector

    tracker = DoaTracker(spacing_m, _FS)
    vad = VoiceActivityDetector(_FS)
    angles, raw, sigmas, times = [], [], [], []
    for i in range(0, x.shape[0] - _BLOCK + 1, _BLOCK):
        block = x[i:i + _BLOCK]
        voiced = vad.step(block).voiced
        t0 = stopwatch_s()
        est = tracker.step(block, voiced)
        times.append((stopwatch_s() - t0) * 1e3)
        if voiced:
            angles.append(est.cone_angle_rad)
            raw.append(est.cone_angle_rad - est.bias_rad)
            sigmas.append(est.sigma_rad)
    return np.array(angles), np.array(raw), np.array(sigmas), times, tracker.takeovers


def _stats(errors_deg: list[float]) -> dict:
    arr = np.asarray(errors_deg, dtype=float)
    arr = arr[np.isfinite(arr)]
    if arr.size == 0:
        return {"n": 0, "median_deg": float("nan"), "p90_deg": float("nan")}
    return {"n": int(arr.size), "median_deg": float(np.median(arr)),
            "p90_deg": float(np.percentile(arr, 90))}


def bench_doa(cfg: RobotConfig, trials: int, seed: int, vad: bool = True,
              sources: tuple[str, ...] | None = None, overlaps: int | None = None) -> dict:
    """``trials`` simulated utterances spread over RT60 x SNR conditions and speech
    ``sources`` (by default ``speech_like`` and, if installed, espeak-ng, taking turns after
    each round of conditions); per method and condition the median and 90th percentile of the
    absolute azimuth error (degrees), and the calibration of our per-block sigma and bias per
    condition and source (``app.bench.doa_calibration.calibration``).

    Methods: ``ours`` (the median of the tracker's answers over the utterance's voiced blocks),
    ``ours_block`` (every voiced 20 ms block on its own: what the belief receives),
    and pyroomacoustics' SRP, NormMUSIC and TOPS over the utterance's voiced frames. Also the
    tracker's time per 20 ms block and its false takeovers by a second talker; with ``vad``
    also ``bench_vad``'s figures; ``overlaps`` (None: half of ``trials``, 0: none) rooms of
    two talkers overlapping (``app.bench.doa_overlap``).
    """
    pra = _import_pra()
    spacing = cfg.microphones.spacing_m
    rng = np.random.default_rng(seed)
    conditions = [(rt, snr) for rt in RT60S_S for snr in SNRS_DB]
    if sources is None:
        sources = ("speech_like", "espeak") if espeak_available() else ("speech_like",)
    methods = ("ours", "ours_block", *PRA_METHODS)
    errors = {c: {m: [] for m in methods} for c in conditions}
    # per condition and source: errors, raw errors, sigmas, azimuths of every voiced block
    blocks = {c: {s: ([], [], [], []) for s in sources} for c in conditions}
    measured: dict[tuple, list[float]] = {c: [] for c in conditions}
    failures = {m: 0 for m in PRA_METHODS}
    times: list[float] = []
    takeovers = 0
    t_start = stopwatch_s()
    for k in range(max(1, trials)):
        cond = conditions[k % len(conditions)]
        source = sources[(k // len(conditions)) % len(sources)]
        azimuth = rng.uniform(-math.pi / 3, math.pi / 3)
        distance = rng.uniform(1.0, 2.5)
        talk = None if source == "speech_like" else speech_signal(source, 2.5, _FS, rng)
        x, voiced, mics, rt = simulate_room(rng, spacing, cond[0], cond[1], azimuth, distance,
                                            speech=talk)
        measured[cond].append(rt)
        angles, raw, sigmas, step_ms, taken = _ours(x, spacing)
        times.extend(step_ms)
        takeovers += taken
        for store, values in zip(blocks[cond][source],
                                 (angles - azimuth, raw - azimuth, sigmas,
                                  np.full(angles.size, azimuth)), strict=True):
            store.extend(values.tolist())
        utterance = float(np.median(angles)) if angles.size else float("nan")
        errors[cond]["ours"].append(math.degrees(abs(utterance - azimuth)))
        errors[cond]["ours_block"].extend(np.degrees(np.abs(angles - azimuth)).tolist())
        for name in PRA_METHODS:
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    est = _pra_estimate(pra, name, x, voiced, mics, (200.0, 7800.0))
                errors[cond][name].append(math.degrees(abs(est - azimuth)))
            except Exception:  # a method that breaks on two microphones is counted
                failures[name] += 1
    overall = {m: _stats([e for c in conditions for e in errors[c][m]]) for m in methods}
    rooms = max(1, trials) // 2 if overlaps is None else overlaps

    def calib(cs: list[tuple], names: tuple[str, ...]) -> dict:
        cols = [np.concatenate([np.asarray(blocks[c][s][i], dtype=float) for c in cs
                                for s in names]) for i in range(4)]
        return calibration(*cols)

    def by_source(cs: list[tuple]) -> dict:
        found = {s: calib(cs, (s,)) for s in sources}
        return {"all": calib(cs, sources), **found} if len(sources) > 1 else found
    return {
        "trials": max(1, trials), "seed": seed, "spacing_m": spacing, "sample_rate_hz": _FS,
        "azimuth_range_deg": 60.0, "distance_range_m": [1.0, 2.5],
        "speech_sources": list(sources),
        "overall": overall,
        "calibration": by_source(conditions),
        "conditions": [
            {"rt60_s": c[0], "snr_db": c[1],
             "rt60_measured_s": float(np.mean(measured[c])) if measured[c] else float("nan"),
             "methods": {m: _stats(errors[c][m]) for m in methods},
             "calibration": by_source([c])}
            for c in conditions
        ],
        "pra_failures": failures,
        "block_ms": {"median": float(np.median(times)), "p90": float(np.percentile(times, 90))},
        "single_talker_takeovers": takeovers,
        "overlaps": bench_overlaps(cfg, rooms, seed) if rooms > 0 else None,
        "seconds": stopwatch_s() - t_start,
        "goals": GOALS,
        "vad": bench_vad(seed) if vad else None,
    }


# --- voice activity ---------------------------------------------------------------------------

VAD_LEVELS_DB = (-60.0, -45.0, -30.0, -15.0)
VAD_SNRS_DB = (20.0, 10.0, 5.0)


def _vad_blocks(x: np.ndarray) -> np.ndarray:
    from perception.vad import voice_activity

    return np.array([r.voiced for r in voice_activity(x, _FS)])


def _block_any(mask: np.ndarray, share: float = 0.0) -> np.ndarray:
    n = mask.size // _BLOCK
    frac = mask[: n * _BLOCK].reshape(n, _BLOCK).mean(axis=1)
    return frac >= share if share > 0 else frac > 0


def _espeak(rng: np.random.Generator) -> dict | None:
    """espeak-ng's voice in pink noise at 20 dB SNR after 1 s of noise alone, if installed:
    hits on blocks within 20 dB of the loudest, false alarms in the lead-in."""
    if shutil.which("espeak-ng") is None:
        return None
    from scipy.io import wavfile
    from scipy.signal import resample_poly

    text = ("Hello, my name is Robotinho. I am a humanoid robot and I will show you around "
            "the museum today. Please follow me to the next exhibit.")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "speech.wav"
        subprocess.run(["espeak-ng", "-w", str(path), text], check=True, capture_output=True)
        rate, pcm = wavfile.read(path)
    speech = resample_poly(pcm.astype(float) / 32768.0, _FS, rate)
    lead = _FS
    x = np.concatenate([np.zeros(lead), speech])
    rms = math.sqrt(float(np.mean(speech[np.abs(speech) > 0.01] ** 2))) / 10.0
    x = x + noise("pink", x.size / _FS + 0.1, _FS, rng, rms=rms)[: x.size]
    voiced = _vad_blocks(x)
    n = speech.size // _BLOCK
    level = 10 * np.log10((speech[: n * _BLOCK].reshape(n, _BLOCK) ** 2).mean(axis=1) + 1e-12)
    loud = level > level.max() - 20.0
    body = voiced[lead // _BLOCK:][: loud.size]
    return {"seconds": speech.size / _FS, "hit_rate": float(body[loud[: body.size]].mean()),
            "false_alarm_rate": float(voiced[: lead // _BLOCK].mean())}


def bench_vad(seed: int) -> dict:
    """The detector's false-alarm rate on 10 s of each noise at each level, its hit rate on
    vowel blocks of synthetic speech in each noise at 20, 10 and 5 dB SNR (and false alarms
    in the pauses, 100 ms or more from speech), espeak-ng's speech if installed, and how long
    a loud noise that switches on is taken for voice."""
    rng = np.random.default_rng(seed)
    t_start = stopwatch_s()
    noise_only = {}
    for kind in NOISES:
        rates = []
        for level in VAD_LEVELS_DB:
            x = noise(kind, 10.0, _FS, rng, rms=10.0 ** (level / 20.0))
            rates.append(float(_vad_blocks(np.stack([x, np.roll(x, 3)], axis=1)).mean()))
        noise_only[kind] = dict(zip([f"{v:g}" for v in VAD_LEVELS_DB], rates))
    speech = {}
    for snr in VAD_SNRS_DB:
        hits, alarms = [], []
        for kind in NOISES:
            for _ in range(2):
                s, mask = speech_like(10.0, _FS, rng)
                rms = math.sqrt(float(np.mean(s[mask] ** 2)) / 10.0 ** (snr / 10.0))
                voiced = _vad_blocks(s + noise(kind, 10.0, _FS, rng, rms=rms))
                vowels = _block_any(mask, 0.5)[: voiced.size]
                near = np.convolve(_block_any(mask | (np.abs(s) > 1e-4)), np.ones(11), "same")
                hits.extend(voiced[vowels].tolist())
                alarms.extend(voiced[near[: voiced.size] == 0].tolist())
        speech[f"{snr:g}"] = {"hit_rate": float(np.mean(hits)),
                              "pause_false_alarm_rate": float(np.mean(alarms))}
    onset = {}
    for kind in NOISES:
        x = np.concatenate([noise("white", 2.0, _FS, rng, rms=10 ** (-70 / 20)),
                            noise(kind, 3.0, _FS, rng, rms=0.1)])
        onset[kind] = float(_vad_blocks(x)[100:].sum() * _BLOCK / _FS)
    all_noise = [r for rates in noise_only.values() for r in rates.values()]
    return {"noise_false_alarm_rate": noise_only,
            "noise_false_alarm_overall": float(np.mean(all_noise)),
            "noise_blocks": len(all_noise) * 500, "speech": speech,
            "espeak": _espeak(rng), "noise_onset_voiced_s": onset,
            "seconds": stopwatch_s() - t_start}


def _vad_lines(v: dict) -> list[str]:
    out = [f"voice activity: false alarms on noise alone ({v['noise_blocks']} blocks, "
           f"{', '.join(f'{x:g}' for x in VAD_LEVELS_DB)} dBFS): "
           f"{100 * v['noise_false_alarm_overall']:.2f} %"]
    out.append("  " + ", ".join(f"{k} {100 * max(r.values()):.2f} %"
                                for k, r in v["noise_false_alarm_rate"].items()) + " (worst level)")
    found = ", ".join(
        f"{snr} dB {100 * r['hit_rate']:.1f} % / {100 * r['pause_false_alarm_rate']:.2f} %"
        for snr, r in v["speech"].items())
    out.append(f"  synthetic speech, vowel blocks found / pause blocks taken for voice: {found}")
    e = v["espeak"]
    out.append("  espeak-ng: not installed" if e is None else
               f"  espeak-ng speech in pink noise at 20 dB: {100 * e['hit_rate']:.1f} % of loud "
               f"blocks found, {100 * e['false_alarm_rate']:.1f} % false alarms before it")
    out.append("  a loud noise switching on is taken for voice for: " + ", ".join(
        f"{k} {s:.2f} s" for k, s in v["noise_onset_voiced_s"].items()))
    return out


def lines(result: dict) -> list[str]:
    """The bench's result as a short table."""
    methods = list(result["overall"])
    out = [f"{result['trials']} simulated utterances, |azimuth| <= "
           f"{result['azimuth_range_deg']:g} deg, {result['distance_range_m'][0]:g}-"
           f"{result['distance_range_m'][1]:g} m, pair {result['spacing_m']:g} m; "
           "absolute error median / p90 in degrees"]
    out.append(f"{'RT60 s':>7} {'SNR dB':>7} " + " ".join(f"{m:>14}" for m in methods))
    for c in result["conditions"]:
        cells = " ".join(f"{s['median_deg']:6.2f} /{s['p90_deg']:6.2f}"
                         for s in (c["methods"][m] for m in methods))
        out.append(f"{c['rt60_s']:7.1f} {c['snr_db']:7.0f} {cells}")
    cells = " ".join(f"{s['median_deg']:6.2f} /{s['p90_deg']:6.2f}"
                     for s in (result["overall"][m] for m in methods))
    out.append(f"{'all':>15} {cells}")
    b, g = result["block_ms"], result["goals"]
    out.append(f"tracker time per 20 ms block: median {b['median']:.3f} ms, p90 {b['p90']:.3f} ms"
               f" (goal <= {g['block_ms']:g} ms); goal error median <= {g['median_deg']:g} deg,"
               f" p90 <= {g['p90_deg']:g} deg")
    if "single_talker_takeovers" in result:
        out.append(f"second talker's takeovers on a single talker (false): "
                   f"{result['single_talker_takeovers']} in {result['trials']} utterances")
    if result.get("overlaps"):
        out.extend(overlap_lines(result["overlaps"]))
    failed = {k: v for k, v in result["pra_failures"].items() if v}
    if failed:
        out.append("pyroomacoustics failures: " + ", ".join(f"{k} {v}" for k, v in failed.items()))
    if "calibration" in result:
        out.extend(calibration_lines(result))
    if result.get("vad"):
        out.extend(_vad_lines(result["vad"]))
    return out
