"""The stereo microphone's sound in the simulated world: voices from where people stand, in a room.

Every person has a voice (``app.sim.voices``: the synthetic ``speech_like`` seeded by the person's
``voice_seed``, espeak-ng's or a recording, as long as the world) that plays in world time
and is heard only inside the person's speaking intervals (with short fades at their edges).
A microphone at ``m`` hears at time ``t`` what the mouth said at ``t - |p - m| / c``,
attenuated as 1 / |p - m|: the fractional delay is read from the voice by 4-point (cubic
Lagrange) interpolation, so the time difference between the microphones, which gives the
direction, is exact to well below a sample.

The room (``app.sim.world.Room``, modelled in ``app.sim.room_acoustics``) adds its echoes when its
``rt60_s`` is above 0: the early reflections of up to ``EARLY_ORDER`` walls are image sources,
read from the voice like the direct path from the current positions of the person and the
microphones (so walking people and a turning head stay right), each with gain
``beta ** reflections / distance``; the late reverberation is a diffuse stochastic tail
(Polack's model, the two microphones' tails with the diffuse-field coherence) convolved once
per person with the gated voice, cached, and read by world time. The room's ambient noise is
diffuse pink-ish noise with the same coherence, made in overlapping 1 s chunks seeded by
their index. The microphones' own noise is white, independent per channel, at
``noise_level_db`` (dBFS RMS), and seeded by the block's first sample index, so the same
``t0_s`` gives the same noise. In a repeating world (``World(spec, repeat=True)``) the
voices, their gates and their reverberation are read at the scenario's time, so every period
sounds the same (the tail of one period rings into the next), while the noises stay seeded by
the run's time and never repeat. A room with ``rt60_s`` 0 and no ambient noise sounds exactly
as the anechoic simulator did: direct paths and white noise.

Not modelled: frequency-dependent wall and air absorption, scattering, the robot's head and
body (the microphones are free-field points), a talker's directivity, and any dependence of
the late tail on where the person stands. People are assumed inside the room.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.signal import oaconvolve

from app.sim import room_acoustics as ra
from app.sim.voices import dry_voice
from app.sim.world import PersonSpec, World
from config.schema import RobotConfig
from perception.doa import SPEED_OF_SOUND_M_S

MIN_DISTANCE_M = 0.3  # 1 / r is capped here (a mouth right at the microphone)
FADE_S = 0.02  # speaking intervals fade in and out over this long
_MARGIN_S = 1.0  # voices run this much past the world's end
_TRAVEL_S = 0.1  # the direct sound takes less than this across the room
_AMBIENT_CHUNK = 16384  # ambient noise is made in chunks this long, overlapping by half
_AMBIENT_TAG = 0x0A3B  # keeps the ambient noise's seeds apart from the sensor noise's
_TAIL_TAG = 0x7A11  # likewise for the late tails


def _padded(signal: np.ndarray) -> np.ndarray:
    """``signal`` with two zeros before and three after, for ``_lagrange4``."""
    return np.concatenate([np.zeros(2), signal, np.zeros(3)])


def _lagrange4(padded: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """A signal read at fractional sample positions ``pos`` (zero outside it), given as
    ``_padded(signal)``: taps outside the signal are clipped onto its zero padding."""
    base = np.floor(pos)
    f = pos - base
    idx = base.astype(np.int64)  # taps at idx-1 .. idx+2 are padded indices idx+1 .. idx+4
    fm1, fm2, fp1 = f - 1.0, f - 2.0, f + 1.0
    tap = np.empty(pos.shape, dtype=padded.dtype)
    if idx.size and idx.min() >= 0 and idx.max() <= padded.size - 5:
        def read(k: int) -> np.ndarray:  # no tap is clipped: padded[k:] read at idx
            return padded[k:].take(idx, mode="clip", out=tap)
    else:
        def read(k: int) -> np.ndarray:  # k = 1, 2, 3, 4 in turn
            idx[...] += 1
            return padded.take(idx, mode="clip", out=tap)
    # the weights -f (f-1) (f-2) / 6, (f+1) (f-1) (f-2) / 2, -(f+1) f (f-2) / 2,
    # (f+1) f (f-1) / 6 with their products in that order, in place: the two negative ones
    # made positive and subtracted (negation is exact: the same bits, fewer passes), the
    # halves as products by 0.5 (exactly the divisions by 2), (f+1) f made once for two
    neg = f * fm1
    neg *= fm2
    neg /= 6.0
    neg *= read(1)
    out = fp1 * fm1
    out *= fm2
    out *= 0.5
    out *= read(2)
    out -= neg  # + the first weight's tap
    fp1 *= f  # (f+1) f, for the last two weights
    np.multiply(fp1, fm2, out=neg)
    neg *= 0.5
    neg *= read(3)
    out -= neg
    fp1 *= fm1
    fp1 /= 6.0
    fp1 *= read(4)
    out += fp1
    return out


def _gate(spec: PersonSpec, t_s: np.ndarray) -> np.ndarray:
    """The speaking envelope at times ``t_s``: 1 inside an interval, linear fades of FADE_S
    just inside its edges, 0 outside."""
    g = np.zeros(t_s.size)
    if t_s.size == 0:
        return g
    first, last = float(t_s.min()), float(t_s.max())
    for start, end in spec.speaking:
        if last <= start or first >= end:  # wholly outside: 0 here, g kept as it is
            continue
        fade = min(FADE_S, 0.5 * (end - start))
        if (first - start) / fade >= 1.0 and (end - last) / fade >= 1.0:
            return np.ones(t_s.size)  # wholly in its full voice: both clips give 1 everywhere
        inside = np.clip((t_s - start) / fade, 0.0, 1.0) * np.clip((end - t_s) / fade, 0.0, 1.0)
        np.maximum(g, inside, out=g)
    return g


def _gate_knots(spec: PersonSpec) -> tuple[np.ndarray, np.ndarray] | None:
    """``_gate`` as a piecewise-linear curve (knots, values) for ``np.interp``, which is
    faster on the many samples of the images; None if the intervals overlap."""
    knots: list[float] = []
    values: list[float] = []
    for start, end in sorted(spec.speaking):
        if knots and start < knots[-1]:
            return None
        fade = min(FADE_S, 0.5 * (end - start))
        knots += [start, start + fade, end - fade, end]
        values += [0.0, 1.0, 1.0, 0.0]
    return np.array(knots), np.array(values)


def _on_plateau(knots: tuple[np.ndarray, np.ndarray], first_s: float, last_s: float) -> bool:
    """Whether ``first_s`` .. ``last_s`` lies within one interval's full voice (between its
    fades), where ``np.interp`` of the knots is exactly 1."""
    times = knots[0]
    k = int(np.searchsorted(times, first_s, side="right")) - 1  # the knot at or before
    return k % 4 == 1 and k + 1 < times.size and last_s <= times[k + 1]


def _speaks_within(spec: PersonSpec, start_s: float, end_s: float) -> bool:
    """Whether any of ``spec``'s speaking intervals overlaps (start_s, end_s)."""
    return any(s < end_s and e > start_s for s, e in spec.speaking)


class WorldAudio:
    """Blocks of stereo audio (channel 0 left) heard by the robot's microphones in ``world``.

    ``cfg`` gives the microphones' spacing and sample rate; ``seed`` (with the world's seed)
    the noises and the late tails. Pure: the same arguments give the same block (the caches of
    voices, reverberation and noise chunks only save work).
    """

    def __init__(self, world: World, cfg: RobotConfig, seed: int = 0) -> None:
        self.world = world
        self.fs = int(cfg.microphones.sample_rate_hz)
        self.spacing_m = float(cfg.microphones.spacing_m)
        self.seed = int(seed)
        self.noise_rms = 10.0 ** (world.spec.noise_level_db / 20.0)
        room = world.spec.room
        lo, hi = room.bounds_m
        self.lo_m, self.hi_m = np.array(lo), np.array(hi)
        self.rt60_s = float(room.rt60_s)
        self.beta = ra.reflection_coefficient(self.rt60_s, self.lo_m, self.hi_m)
        self.order = ra.EARLY_ORDER
        self.ambient_rms = (None if room.ambient_noise_db is None
                            else 10.0 ** (room.ambient_noise_db / 20.0))
        diagonal_m = float(np.linalg.norm(self.hi_m - self.lo_m))
        # the farthest image of the included orders is nearer than (order + 1) diagonals
        self._travel_s = _TRAVEL_S if self.beta == 0 else max(
            _TRAVEL_S, (self.order + 1) * diagonal_m / SPEED_OF_SOUND_M_S)
        self._voices: dict[int, np.ndarray] = {}
        self._padded_voices: dict[int, np.ndarray] = {}  # as _lagrange4 reads them
        self._late: dict[int, np.ndarray] = {}
        self._knots: dict[int, tuple[np.ndarray, np.ndarray] | None] = {}
        self._wall: np.ndarray | None = None  # the images' wall gains (K, 1), made once
        self._spans: dict[int, tuple[float, float]] = {}  # first start, last end of speech
        self._ambient: dict[int, np.ndarray] = {}
        self._ambient_window = np.sin(np.pi * np.arange(_AMBIENT_CHUNK) / _AMBIENT_CHUNK)

    def release(self) -> None:
        """Forget the cached voices, reverberation and noise chunks (made again if asked):
        a run's outputs need the memory once its audio is all heard."""
        for cache in (self._voices, self._padded_voices, self._late, self._ambient):
            cache.clear()

    def prepare(self) -> None:
        """Make every person's voice and late reverberation now (else at the first block)."""
        for index, spec in enumerate(self.world.spec.people):
            if spec.speaking:  # as ``block`` asks for them
                self.voice(index)
                if self.beta > 0:
                    self.late_field(index)

    def voice(self, index: int) -> np.ndarray:
        """Person ``index``'s voice at 1 m, from world time 0 (made once, then cached)."""
        if index not in self._voices:
            spec = self.world.spec.people[index]
            padded = _padded(dry_voice(spec.voice, spec.voice_seed, spec.speaking,
                                       self.world.duration_s + _MARGIN_S, self.fs)
                             ).astype(np.float32)  # float32: a long world's voices are large
            self._padded_voices[index] = padded
            self._voices[index] = padded[2:-3]  # a view: the voice is kept once
        return self._voices[index]

    def late_tail(self, index: int) -> np.ndarray:
        """The room's late impulse responses (L, 2) for person ``index`` (seeded per person)."""
        rng = np.random.default_rng([self.seed, self.world.spec.seed, _TAIL_TAG, index])
        return ra.late_tail(self.rt60_s, self.lo_m, self.hi_m, self.spacing_m, self.fs, rng,
                            self.order)

    def late_field(self, index: int) -> np.ndarray:
        """Person ``index``'s late reverberation (samples, 2) by world time of hearing: the
        gated voice (one period of it in a repeating world) convolved with ``late_tail``;
        diffuse, so the same wherever the person stands (made once, then cached)."""
        if index not in self._late:
            spec = self.world.spec.people[index]
            voice = self.voice(index)
            if self.world.repeat:
                voice = voice[: int(round(self.world.duration_s * self.fs))]
            dry = voice * _gate(spec, np.arange(voice.size) / self.fs)
            tail = self.late_tail(index)
            # float32, filled channel by channel: a long world's fields are large, and
            # only one channel's float64 convolution is alive at a time
            field = np.empty((dry.size + tail.shape[0] - 1, 2), dtype=np.float32)
            for ch in range(2):
                field[:, ch] = oaconvolve(dry, tail[:, ch])
            self._late[index] = field
        return self._late[index]

    def microphones_m(self, origin_m: Sequence[float],
                      axis_m: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """Left and right microphone positions: origin +- axis * spacing / 2."""
        o = np.asarray(origin_m, dtype=float)
        a = np.asarray(axis_m, dtype=float)
        half = 0.5 * self.spacing_m * a / max(float(np.linalg.norm(a)), 1e-12)
        return o + half, o - half

    def _early(self, index: int, voice: np.ndarray, p0: np.ndarray, p1: np.ndarray,
               mics: tuple[np.ndarray, np.ndarray], t: np.ndarray,
               ramp: np.ndarray) -> np.ndarray:
        """The wall reflections (n, 2) of a person moving from ``p0`` to ``p1`` over the block:
        every image read from the voice at its own (linearly ramped) delay, as the direct
        path, with gain beta ** reflections / distance; all images at once, one microphone
        after the other (its arrays then stay in the core's cache: a third faster)."""
        im0, reflections = ra.image_positions(p0, self.lo_m, self.hi_m, self.order)
        im1, _ = ra.image_positions(p1, self.lo_m, self.hi_m, self.order)
        m = np.stack(mics)[:, None, :]  # (2, 1, 3)
        d0 = np.linalg.norm(im0[None] - m, axis=2)[..., None]  # (2, K, 1)
        d1 = np.linalg.norm(im1[None] - m, axis=2)[..., None]
        if self._wall is None:
            self._wall = (self.beta ** reflections)[:, None]  # (K, 1)
        wall = self._wall
        spec = self.world.spec.people[index]
        if index not in self._knots:
            self._knots[index] = _gate_knots(spec)
        knots = self._knots[index]
        out = np.empty((t.size, 2))
        for ch in range(2):
            # the same operations on the same numbers as for both microphones at once
            dist = d1[ch] - d0[ch]
            dist = dist * ramp  # (K, n)
            dist += d0[ch]
            emitted = np.divide(dist, SPEED_OF_SOUND_M_S)
            np.subtract(t, emitted, out=emitted)
            if self.world.repeat:
                np.fmod(emitted, self.world.duration_s, out=emitted)
            gain = np.maximum(dist, MIN_DISTANCE_M)
            np.divide(wall, gain, out=gain)
            pos = np.multiply(emitted, self.fs, out=dist)  # the distances are no longer needed
            if knots is None or not _on_plateau(knots, float(emitted.min()),
                                                float(emitted.max())):
                gate = (_gate(spec, emitted.ravel()) if knots is None
                        else np.interp(emitted.ravel(), knots[0], knots[1], left=0.0,
                                       right=0.0))
                gain = gate.reshape(gain.shape) * gain
                live = gain != 0.0
            else:  # wholly within an utterance's full voice: the gate is 1, every image speaks
                live = None
            if live is None or live.all():  # inside an utterance: every image speaks
                heard = _lagrange4(voice, pos)
                heard *= gain
            else:  # near its edges: read only the images that do
                heard = np.zeros(gain.shape)
                heard[live] = gain[live] * _lagrange4(voice, pos[live])
            out[:, ch] = heard.sum(axis=0)
        return out

    def _direct(self, spec: PersonSpec, voice: np.ndarray, p0: np.ndarray, p1: np.ndarray,
                mics: tuple[np.ndarray, np.ndarray], t: np.ndarray, ramp: np.ndarray,
                out: np.ndarray) -> None:
        """Add to ``out`` (n, 2) the direct sound of a person moving from ``p0`` to ``p1``:
        the voice read at the ramped delay, gated, over the distance; both microphones in
        one read (the same numbers as one after the other), a silent one left out."""
        d0 = np.array([[np.linalg.norm(p0 - mic)] for mic in mics])  # (2, 1)
        d1 = np.array([[np.linalg.norm(p1 - mic)] for mic in mics])
        dist = d0 + (d1 - d0) * ramp  # (2, n): people move little within a block
        emitted = t - dist / SPEED_OF_SOUND_M_S
        if self.world.repeat:
            emitted = np.fmod(emitted, self.world.duration_s)  # as scenario_time
        gain = _gate(spec, emitted.ravel()).reshape(dist.shape)
        gain /= np.maximum(dist, MIN_DISTANCE_M)
        speaks = gain.any(axis=1)
        if not speaks.any():
            return
        heard = _lagrange4(voice, emitted * self.fs)
        for ch in range(2):
            if speaks[ch]:
                out[:, ch] += gain[ch] * heard[ch]

    def _late_at(self, index: int, t0_s: float, n: int) -> np.ndarray:
        """Person ``index``'s late reverberation (n, 2) over the block from ``t0_s``."""
        late = self.late_field(index)
        idx = int(round(t0_s * self.fs)) + np.arange(n)
        out = np.zeros((n, 2))
        if self.world.repeat:
            period = int(round(self.world.duration_s * self.fs))
            scenario = idx % period
            out += late[scenario]
            ringing = (idx >= period) & (scenario + period < late.shape[0])  # the last period
            out[ringing] += late[scenario[ringing] + period]
        else:  # the block's samples within the field, a slice of both
            first = int(idx[0])
            lo, hi = max(first, 0), min(first + n, late.shape[0])
            if lo < hi:
                out[lo - first:hi - first] = late[lo:hi]
        return out

    def _ambient_chunk(self, k: int) -> np.ndarray:
        """Ambient noise chunk ``k`` (samples k H .. k H + 2 H, H half a chunk), windowed so
        overlapping chunks add up to unit power (made once, the last few cached)."""
        if k not in self._ambient:
            rng = np.random.default_rng([self.seed, self.world.spec.seed, _AMBIENT_TAG,
                                         k % (1 << 62)])
            noise = ra.diffuse_noise(_AMBIENT_CHUNK, self.fs, self.spacing_m, rng)
            if len(self._ambient) >= 4:
                self._ambient.pop(next(iter(self._ambient)))
            self._ambient[k] = noise * self._ambient_window[:, None]
        return self._ambient[k]

    def _ambient_at(self, t0_s: float, n: int) -> np.ndarray:
        """The room's diffuse noise (n, 2), unit RMS, over the block from ``t0_s``."""
        hop = _AMBIENT_CHUNK // 2
        first = int(round(t0_s * self.fs))
        out = np.zeros((n, 2))
        for k in range(first // hop - 1, (first + n - 1) // hop + 1):
            # the block's samples within chunk k: a slice of both
            lo, hi = max(first, k * hop), min(first + n, k * hop + _AMBIENT_CHUNK)
            out[lo - first:hi - first] += self._ambient_chunk(k)[lo - k * hop:hi - k * hop]
        return out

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
                                           (w0 < self._travel_s <= t0_s))
        for i, spec in enumerate(self.world.spec.people):
            if not spec.speaking:
                continue
            if self.beta > 0 and n > 0:
                out += self._late_at(i, t0_s, n)
            if i not in self._spans:
                self._spans[i] = (min(s for s, _ in spec.speaking),
                                  max(e for _, e in spec.speaking))
            first, last = self._spans[i]
            if not near_wrap and (w1 < first or w0 > last + self._travel_s):
                continue
            p0 = np.asarray(self.world.position_at(i, t0_s))
            p1 = np.asarray(self.world.position_at(i, t_end))
            self.voice(i)
            voice = self._padded_voices[i]
            if self.beta > 0 and (near_wrap or _speaks_within(spec, w0 - self._travel_s, w1)):
                out += self._early(i, voice, p0, p1, mics, t, ramp)
            self._direct(spec, voice, p0, p1, mics, t, ramp, out)
        start = int(round(t0_s * self.fs)) % (1 << 62)
        if self.ambient_rms is not None and n > 0:
            out += self.ambient_rms * self._ambient_at(t0_s, n)
        rng = np.random.default_rng([self.seed, self.world.spec.seed, start])
        out += self.noise_rms * rng.standard_normal((n, 2))
        np.clip(out, -1.0, 1.0, out=out)
        return out.astype(np.float32)
