"""Generated signals for the fake microphone, tests, benches and simulation.

There is no recorded speech on the robot's computer, so ``speech_like`` makes it: a glottal
pulse train with a wandering pitch through a parallel formant synthesiser (random vowels, F5-F8
for the high band, so its long-term spectrum is within a few dB of the long-term average
speech spectrum up to 7 kHz), in syllables with fricative onsets, envelopes and pauses.
``noise`` makes the noises a voice detector must reject (white, pink, fan, mains hum).
"""

from __future__ import annotations

import math

import numpy as np

# (F1, F2, F3, F4) in Hz of the vowels a, e, i, o, u, ae, schwa (adult averages).
VOWELS = ((730, 1090, 2440, 3400), (530, 1840, 2480, 3500), (270, 2290, 3010, 3700),
          (570, 840, 2410, 3300), (300, 870, 2240, 3300), (660, 1720, 2410, 3400),
          (500, 1500, 2500, 3500))
_HIGHER_FORMANTS_HZ = (4500.0, 5500.0, 6500.0, 7500.0)
_FORMANT_GAINS = tuple(10.0 ** (-db / 20.0) for db in (0, -3, -6, -4, -2, 0, 2, 2))
NOISES = ("white", "pink", "fan", "hum50", "hum60")


def _peak_resonator(x: np.ndarray, freq_hz: float, bw_hz: float, fs: int) -> np.ndarray:
    """A two-pole resonator with unit gain at its centre frequency."""
    r = math.exp(-math.pi * bw_hz / fs)
    w = 2.0 * math.pi * freq_hz / fs
    a1, a2 = -2.0 * r * math.cos(w), r * r
    z = np.exp(-1j * w)
    gain = abs(1.0 / (1.0 + a1 * z + a2 * z * z))
    from scipy.signal import lfilter  # here: the world's modules import this one

    return lfilter([1.0 / gain], [1.0, a1, a2], x)


def _vowel(source: np.ndarray, formants: tuple[int, ...], rng: np.random.Generator,
           fs: int) -> np.ndarray:
    """A parallel formant synthesiser: F1-F4 of the vowel and fixed F5-F8, each a resonator
    of unit peak gain at a level falling with frequency like the long-term speech spectrum,
    with alternating signs so the valleys between formants stay shallow."""
    out = np.zeros(source.size)
    freqs = [f * rng.uniform(0.92, 1.08) for f in formants] + list(_HIGHER_FORMANTS_HZ)
    for k, f in enumerate(freqs):
        if f >= 0.45 * fs:
            break
        bw = 60.0 + 40.0 * k if k < 4 else 0.06 * f
        out += (-1.0) ** k * _FORMANT_GAINS[k] * _peak_resonator(source, f, bw, fs)
    return out


def _pulses(f0_hz: np.ndarray, fs: int, rng: np.random.Generator) -> np.ndarray:
    """A glottal source: one pulse per period (the pitch wanders a little, 5 % shimmer),
    shaped by a two-pole glottal low-pass and lip radiation (net about -6 dB per octave)."""
    jittered = f0_hz * (1.0 + 0.01 * rng.standard_normal(f0_hz.size).cumsum() / 30.0)
    phase = np.cumsum(jittered / fs)
    idx = np.flatnonzero(np.diff(np.floor(phase), prepend=0.0) > 0)
    x = np.zeros(f0_hz.size)
    x[idx] = 1.0 + 0.05 * rng.standard_normal(idx.size)
    g = math.exp(-2.0 * math.pi * 100.0 / fs)
    from scipy.signal import lfilter

    x = lfilter([1.0], [1.0, -2.0 * g, g * g], x)
    return np.diff(x, prepend=0.0)


def speech_like(duration_s: float, fs: int, rng: np.random.Generator,
                f0_range_hz: tuple[float, float] = (100.0, 250.0),
                ) -> tuple[np.ndarray, np.ndarray]:
    """A speech-like signal (peak 0.5) and its per-sample voicing mask (True in vowels).

    Phrases of 3-8 syllables separated by 200-500 ms of silence; a syllable is an optional
    30-70 ms fricative (band-passed noise) then a 110-220 ms vowel with an attack-decay
    envelope; syllables are 40-140 ms apart. The pitch falls over a phrase with an accent on
    random syllables, inside ``f0_range_hz``.
    """
    n = int(duration_s * fs)
    out = np.zeros(n)
    voiced = np.zeros(n, dtype=bool)
    t = int(rng.uniform(0.05, 0.2) * fs)
    lo, hi = f0_range_hz
    while t < n:
        base = rng.uniform(lo + 0.15 * (hi - lo), hi - 0.2 * (hi - lo))
        n_syll = int(rng.integers(3, 9))
        for s in range(n_syll):
            if rng.random() < 0.6:  # fricative onset
                m = int(rng.uniform(0.03, 0.07) * fs)
                fr = rng.standard_normal(m) * np.hanning(m)
                fr = np.diff(_peak_resonator(fr, rng.uniform(2500, 5500), 1500.0, fs), prepend=0)
                out[t:t + m] += 0.08 * fr[: out[t:t + m].size] / (np.abs(fr).max() + 1e-12)
                t += m
            m = int(rng.uniform(0.11, 0.22) * fs)
            f_start = base * (1.0 - 0.25 * s / max(1, n_syll - 1))  # declination
            f_start *= rng.uniform(1.0, 1.3) if rng.random() < 0.35 else 1.0  # accent
            f0 = np.clip(np.linspace(f_start, f_start * rng.uniform(0.85, 1.05), m), lo, hi)
            v = _vowel(_pulses(f0, fs, rng), VOWELS[int(rng.integers(len(VOWELS)))], rng, fs)
            env = np.minimum(1.0, np.arange(m) / (0.025 * fs))  # 25 ms attack, then decay
            env *= np.linspace(1.0, rng.uniform(0.2, 0.6), m) ** 0.7
            v *= env * rng.uniform(0.5, 1.0) / (np.abs(v).max() + 1e-12)
            out[t:t + m] += v[: out[t:t + m].size]
            voiced[t:t + m] = True
            t += m + int(rng.uniform(0.04, 0.14) * fs)
        t += int(rng.uniform(0.2, 0.5) * fs)
    peak = np.abs(out).max()
    return (0.5 * out / peak if peak > 0 else out), voiced


def _coloured(n: int, exponent: float, rng: np.random.Generator) -> np.ndarray:
    """Gaussian noise with power spectrum ~ f**-exponent (0 white, 1 pink, 2 brown)."""
    spec = np.fft.rfft(rng.standard_normal(n))
    f = np.arange(spec.size, dtype=float)
    f[0] = 1.0
    return np.fft.irfft(spec / f ** (exponent / 2.0), n)


def noise(kind: str, duration_s: float, fs: int, rng: np.random.Generator,
          rms: float = 0.01) -> np.ndarray:
    """Noise-only test audio at RMS ``rms``: white, pink, fan (broadband hump around a few
    hundred Hz, blade-pass tone with harmonics, slow wobble) or mains hum at 50/60 Hz with
    harmonics and a little hiss."""
    n = int(duration_s * fs)
    t = np.arange(n) / fs
    if kind == "white":
        x = rng.standard_normal(n)
    elif kind == "pink":
        x = _coloured(n, 1.0, rng)
    elif kind == "fan":
        x = _peak_resonator(_coloured(n, 1.0, rng), rng.uniform(200, 500), 400.0, fs)
        x /= x.std()
        bpf = rng.uniform(90.0, 200.0)  # blades x rotation rate
        for k in (1, 2, 3):
            x += (0.5 / k) * np.sin(2 * np.pi * k * bpf * t + rng.uniform(0, 2 * np.pi))
        x *= 1.0 + 0.1 * np.sin(2 * np.pi * rng.uniform(0.5, 3.0) * t)
    elif kind in ("hum50", "hum60"):
        f_mains = 50.0 if kind == "hum50" else 60.0
        x = np.zeros(n)
        for k in range(1, 20):
            amp = (1.0 if k % 2 else 0.4) / k
            x += amp * np.sin(2 * np.pi * k * f_mains * t + rng.uniform(0, 2 * np.pi))
        x += 0.01 * rng.standard_normal(n)
    else:
        raise ValueError(f"unknown noise {kind!r}; one of {', '.join(NOISES)}")
    return rms * x / (x.std() + 1e-20)
