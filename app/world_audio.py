"""The stereo microphone's sound in the simulated world: voices from where people stand.

Every person has a voice (``perception.signals.speech_like``, seeded by the person's
``voice_seed``, as long as the world) that plays in world time and is heard only inside the
person's speaking intervals (with short fades at their edges). A microphone at ``m`` hears at
time ``t`` what the mouth said at ``t - |p - m| / c``, attenuated as 1 / |p - m|: the
fractional delay is read from the voice by 4-point (cubic Lagrange) interpolation, so the
time difference between the microphones, which gives the direction, is exact to well below
a sample. Room noise is white, independent per channel, at the world's level (dBFS RMS), and
seeded by the block's first sample index, so the same ``t0_s`` gives the same noise. In a
repeating world (``World(spec, repeat=True)``) the voices and their gates are read at the
scenario's time, so every period sounds the same, while the noise stays seeded by the run's
time and never repeats.

No reverberation is simulated: the room is anechoic apart from the noise.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from app.world import PersonSpec, World
from config.schema import RobotConfig
from perception.doa import SPEED_OF_SOUND_M_S
from perception.signals import speech_like

VOICE_GAIN_AT_1M = 0.6  # the voice's peak amplitude at 1 m (speech_like peaks at 0.5)
MIN_DISTANCE_M = 0.3  # 1 / r is capped here (a mouth right at the microphone)
FADE_S = 0.02  # speaking intervals fade in and out over this long
_MARGIN_S = 1.0  # voices run this much past the world's end
_TRAVEL_S = 0.1  # sound takes less than this across the room


def _lagrange4(signal: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """``signal`` read at fractional sample positions ``pos`` (zero outside it)."""
    base = np.floor(pos).astype(np.int64)
    f = pos - base
    n = signal.size
    out = np.zeros(pos.size)
    # taps at base-1, base, base+1, base+2
    weights = (
        -f * (f - 1.0) * (f - 2.0) / 6.0,
        (f + 1.0) * (f - 1.0) * (f - 2.0) / 2.0,
        -(f + 1.0) * f * (f - 2.0) / 2.0,
        (f + 1.0) * f * (f - 1.0) / 6.0,
    )
    for k, w in zip((-1, 0, 1, 2), weights):
        idx = base + k
        ok = (idx >= 0) & (idx < n)
        out[ok] += w[ok] * signal[idx[ok]]
    return out


def _gate(spec: PersonSpec, t_s: np.ndarray) -> np.ndarray:
    """The speaking envelope at times ``t_s``: 1 inside an interval, linear fades of FADE_S
    just inside its edges, 0 outside."""
    g = np.zeros(t_s.size)
    for start, end in spec.speaking:
        fade = min(FADE_S, 0.5 * (end - start))
        inside = np.clip((t_s - start) / fade, 0.0, 1.0) * np.clip((end - t_s) / fade, 0.0, 1.0)
        np.maximum(g, inside, out=g)
    return g


class WorldAudio:
    """Blocks of stereo audio (channel 0 left) heard by the robot's microphones in ``world``.

    ``cfg`` gives the microphones' spacing and sample rate; ``seed`` (with the world's seed)
    the room noise. Pure: the same arguments give the same block.
    """

    def __init__(self, world: World, cfg: RobotConfig, seed: int = 0) -> None:
        self.world = world
        self.fs = int(cfg.microphones.sample_rate_hz)
        self.spacing_m = float(cfg.microphones.spacing_m)
        self.seed = int(seed)
        self.noise_rms = 10.0 ** (world.spec.noise_level_db / 20.0)
        self._voices: dict[int, np.ndarray] = {}

    def voice(self, index: int) -> np.ndarray:
        """Person ``index``'s voice at 1 m, from world time 0 (made once, then cached)."""
        if index not in self._voices:
            spec = self.world.spec.people[index]
            rng = np.random.default_rng(spec.voice_seed)
            signal, _ = speech_like(self.world.duration_s + _MARGIN_S, self.fs, rng)
            self._voices[index] = VOICE_GAIN_AT_1M * signal
        return self._voices[index]

    def microphones_m(self, origin_m: Sequence[float],
                      axis_m: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """Left and right microphone positions: origin +- axis * spacing / 2."""
        o = np.asarray(origin_m, dtype=float)
        a = np.asarray(axis_m, dtype=float)
        half = 0.5 * self.spacing_m * a / max(float(np.linalg.norm(a)), 1e-12)
        return o + half, o - half

    def block(self, t0_s: float, n: int,
              angles_origin_axis: tuple[Sequence[float], Sequence[float]]) -> np.ndarray:
        """``n`` samples (n, 2) float32 from world time ``t0_s``, heard by the microphone pair
        whose midpoint and right-to-left unit axis are ``angles_origin_axis`` (as from
        ``perception.sound_bearing.microphone_frame``); channel 0 is the LEFT microphone."""
        n = int(n)
        origin_m, axis_m = angles_origin_axis
        mics = self.microphones_m(origin_m, axis_m)
        t = t0_s + np.arange(n) / self.fs
        t_end = t0_s + n / self.fs
        ramp = np.arange(n) / max(n, 1)
        out = np.zeros((n, 2))
        w0 = self.world.scenario_time(t0_s)  # t0_s itself unless the world repeats
        w1 = w0 + n / self.fs
        near_wrap = self.world.repeat and (w1 >= self.world.duration_s or
                                           (w0 < _TRAVEL_S <= t0_s))
        for i, spec in enumerate(self.world.spec.people):
            if not spec.speaking:
                continue
            first, last = min(s for s, _ in spec.speaking), max(e for _, e in spec.speaking)
            if not near_wrap and (w1 < first or w0 > last + _TRAVEL_S):
                continue
            p0 = np.asarray(self.world.position_at(i, t0_s))
            p1 = np.asarray(self.world.position_at(i, t_end))
            voice = self.voice(i)
            for ch, mic in enumerate(mics):
                d0, d1 = np.linalg.norm(p0 - mic), np.linalg.norm(p1 - mic)
                dist = d0 + (d1 - d0) * ramp  # people move little within a block
                emitted = t - dist / SPEED_OF_SOUND_M_S
                if self.world.repeat:
                    emitted = np.fmod(emitted, self.world.duration_s)  # as scenario_time
                gain = _gate(spec, emitted) / np.maximum(dist, MIN_DISTANCE_M)
                if not gain.any():
                    continue
                out[:, ch] += gain * _lagrange4(voice, emitted * self.fs)
        start = int(round(t0_s * self.fs)) % (1 << 62)
        rng = np.random.default_rng([self.seed, self.world.spec.seed, start])
        out += self.noise_rms * rng.standard_normal((n, 2))
        np.clip(out, -1.0, 1.0, out=out)
        return out.astype(np.float32)
