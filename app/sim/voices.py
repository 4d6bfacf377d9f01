"""The dry voices of the simulated world's people, each as long as the world, at 1 m.

A person's ``voice`` is one of:

* ``synthetic``: ``app.sim.signals.speech_like``, seeded by ``voice_seed`` (the default);
* ``espeak``: espeak-ng's speech (its English voice with a variant picked by ``voice_seed``,
  reading sentences in turn), laid into each speaking interval from its start;
* ``arctic``: the CMU ARCTIC recording (a real human voice) that pysptk ships, if installed;
* the path of a WAV file (a real recording, mono or stereo), laid in the same way.

Utterances are repeated to fill an interval and cut at its end (the world's gate fades
them); every voice but the synthetic one is scaled to the synthetic voice's active speech
level, so only where a person stands decides how loud they are heard.
"""

from __future__ import annotations

import functools
import math
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from app.sim.signals import speech_like
from config.validate import ConfigError

BUILT_IN = ("synthetic", "espeak", "arctic")
ESPEAK_VARIANTS = ("m1", "f2", "m3", "f4", "m7", "f1", "m2", "f5")
SENTENCES = (
    "Hello robot, can you tell me what this exhibit is about?",
    "I think the one on the left is older than the other one.",
    "We came here this morning to see the new museum guide.",
    "Could you show us where the poster about the soccer robots is?",
    "That is interesting, how long did it take to build you?",
    "My sister told me about this place last week.",
)
VOICE_GAIN_AT_1M = 0.6  # the synthetic voice's peak amplitude at 1 m (speech_like peaks at 0.5)
SPEECH_RMS = 0.041  # the other voices' active level at 1 m: the synthetic voice's (measured)


class VoiceError(ConfigError):
    """A voice that cannot be made: espeak-ng or pysptk missing, an unreadable WAV file."""


def _read_wav(path: Path, fs: int) -> np.ndarray:
    """A WAV file as a mono float signal at ``fs``."""
    try:
        from scipy.io import wavfile  # here: the world's module imports this one

        rate, data = wavfile.read(path)
    except (OSError, ValueError) as exc:
        raise VoiceError("voice", f"cannot read {path}: {exc}") from None
    x = data.astype(float)
    if data.dtype.kind in "iu":
        x /= float(np.iinfo(data.dtype).max)
    if x.ndim == 2:
        x = x.mean(axis=1)
    if rate != fs:
        from scipy.signal import resample_poly

        g = np.gcd(int(rate), int(fs))
        x = resample_poly(x, fs // g, int(rate) // g)
    return x


def _frame_powers(x: np.ndarray, hop: int) -> np.ndarray:
    """Mean power of each whole frame of ``hop`` samples."""
    n = x.size // max(hop, 1)
    return (x[: n * hop].reshape(n, hop) ** 2).mean(axis=1) if n else np.empty(0)


def _active_level(x: np.ndarray, fs: int) -> float:
    """RMS over the 20 ms frames within 30 dB of the loudest (the speech, not the pauses)."""
    power = _frame_powers(x, fs // 50)
    if power.size == 0:
        return float(np.sqrt(np.mean(x * x))) if x.size else 0.0
    loud = power > power.max() * 1e-3
    return float(np.sqrt(power[loud].mean()))


@functools.lru_cache(maxsize=16)
def espeak_utterances(voice: str, fs: int, texts: tuple[str, ...] = SENTENCES
                      ) -> tuple[np.ndarray, ...]:
    """espeak-ng reading ``texts`` with ``voice`` (e.g. 'en-us+m3'), at ``fs`` (made once)."""
    exe = shutil.which("espeak-ng")
    if exe is None:
        raise VoiceError("voice", "espeak needs espeak-ng (apt-get install espeak-ng)")
    out = []
    with tempfile.TemporaryDirectory() as folder:
        for i, text in enumerate(texts):
            path = Path(folder) / f"{i}.wav"
            subprocess.run([exe, "-v", voice, "-w", str(path), text],
                           check=True, capture_output=True)
            out.append(_read_wav(path, fs))
    return tuple(out)


def arctic_path() -> Path:
    """The CMU ARCTIC recording pysptk ships (``arctic_a0007.wav``, a real voice)."""
    try:
        from pysptk.util import example_audio_file
    except ImportError:
        raise VoiceError("voice", "arctic needs pysptk (pip install pysptk)") from None
    return Path(example_audio_file())


def _trimmed(x: np.ndarray, fs: int, floor_db: float = 20.0) -> np.ndarray:
    """A recording without its lead-in and tail: from its first to its last 10 ms frame
    within ``floor_db`` of its active level (a recording's room noise before the first
    word is not speech)."""
    hop = max(1, fs // 100)
    power = _frame_powers(x, hop)
    if power.size == 0:
        return x
    level = _active_level(x, fs)
    loud = np.flatnonzero(power > level * level * 10.0 ** (-floor_db / 10.0))
    return x[loud[0] * hop: (loud[-1] + 1) * hop] if loud.size else x


def _lay(utterances: tuple[np.ndarray, ...], intervals, duration_s: float, fs: int,
         gap_s: float = 0.25) -> np.ndarray:
    """The utterances in turn (with ``gap_s`` between them) from the start of each interval,
    cut at its end, on a silent track of ``duration_s``."""
    track = np.zeros(int(round(duration_s * fs)))
    k = 0
    for start, end in intervals:
        pos, stop = int(round(start * fs)), min(track.size, int(round(end * fs)))
        while pos < stop:
            u = utterances[k % len(utterances)]
            k += 1
            n = min(u.size, stop - pos)
            track[pos:pos + n] = u[:n]
            pos += n + int(gap_s * fs)
    return track


def dry_voice(voice: str, seed: int, intervals, duration_s: float, fs: int) -> np.ndarray:
    """The person's voice at 1 m over the world's time (see the module text)."""
    if voice == "synthetic":
        x, _ = speech_like(duration_s, fs, np.random.default_rng(seed))
        return VOICE_GAIN_AT_1M * x
    if voice == "espeak":
        utterances = espeak_utterances(
            "en-us+" + ESPEAK_VARIANTS[seed % len(ESPEAK_VARIANTS)], fs)
    else:
        path = arctic_path() if voice == "arctic" else Path(voice)
        utterances = (_trimmed(_read_wav(path, fs), fs),)
    level = _active_level(np.concatenate(utterances), fs)
    scale = SPEECH_RMS / level if level > 0 else 1.0
    return _lay(tuple(u * scale for u in utterances), intervals, duration_s, fs)


def sounding(voice_1m: np.ndarray, intervals, fs: int, floor_db: float = 30.0,
             frame_s: float = 0.01) -> list[tuple[float, float]]:
    """Each speaking interval trimmed to where the voice is heard: from its first to its
    last 10 ms frame within ``floor_db`` of the voice's active level (a voice may begin an
    interval in a pause between phrases); intervals it is silent in are left out."""
    hop = max(1, int(frame_s * fs))
    level = _active_level(voice_1m, fs)
    out = []
    for start, end in intervals:
        a, b = int(round(start * fs)), min(voice_1m.size, int(round(end * fs)))
        power = _frame_powers(voice_1m[a:b], hop) if b > a else np.empty(0)
        if power.size == 0:
            continue
        loud = np.flatnonzero(power > level * level * 10.0 ** (-floor_db / 10.0))
        if loud.size:
            first, last = float(loud[0] * hop / fs), float((loud[-1] + 1) * hop / fs)
            out.append((start + first, start + last))
    return out


def speech_turns(spec, end_s: float, repeat: bool, audio=None) -> list[tuple[str, float, float]]:
    """The world's speech turns (who, start_s, end_s) up to ``end_s``, the scenario played
    again every ``duration_s`` when it repeats; with the world's ``audio``
    (``app.sim.world_audio.WorldAudio``) each turn runs from the voice's first sound to its last
    (``app.sim.voices.sounding``), not from the interval's start."""
    turns = []
    periods = math.ceil(end_s / spec.duration_s) if repeat else 1
    for i, p in enumerate(spec.people):
        spoken = p.speaking if audio is None else sounding(audio.voice(i), p.speaking, audio.fs)
        for k in range(max(periods, 1)):
            offset = k * spec.duration_s
            turns += [(p.name, offset + a, offset + b) for a, b in spoken if offset + a < end_s]
    return sorted(turns, key=lambda turn: turn[1])
