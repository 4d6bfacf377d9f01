"""Voice activity per audio block: is someone speaking, as opposed to a fan, hum or hiss?

Pure numpy, nothing downloaded. Each block is analysed over the last ``frame_s`` of audio
(40 ms by default: two periods of an 80 Hz voice, and harmonics 100 Hz apart resolved), the
power spectra of both channels averaged:

1. **Adaptive noise floor.** A per-frequency noise spectrum by minimum statistics: the minimum
   of the smoothed power spectrum over the last ``floor_window_s``, times a bias correction.
   A stationary sound (white or pink noise, a fan, mains hum with its harmonics) sits at the
   floor whatever its level. When the spectrum has held still for ``stationary_s`` in four
   broad bands (speech never does: syllables come and go several times a second) the floor
   snaps to it, so a noise that switches on is learnt in that time rather than the window.
2. **SNR in the speech band**: the 300-3400 Hz power of the frame over the floor's.
3. **Harmonic contrast**: the per-bin level over the floor, in dB and clipped at 0, summed at
   the harmonics of a pitch candidate (80-400 Hz, harmonics up to 2 kHz) minus at the
   midpoints between them, divided by its standard deviation for noise (5.57 dB per bin, the
   spread of a periodogram's log): a z-score. A voice is a pulse train with a comb spectrum;
   noise is not, and stationary tones were removed with the floor.
4. **Pitch continuity**: a voice's pitch moves little from one 20 ms block to the next, noise's
   best candidate jumps. A block is voiced when it is above the floor by ``snr_min_db`` and
   its harmonic z-score reaches ``harmonic_min_z`` with the previous block's pitch within 10 %
   (or twice that alone). ``hangover_blocks`` after a voiced block stay voiced while the level
   stays above half the SNR threshold (consonants, decays), and up to ``sustain_blocks``
   while it stays twice the threshold over the floor with 0.6 of the harmonic z-score: two
   voices at once blur each other's comb and pitch track, and a voice goes on through that.
5. **Syllable-rate modulation**: the share of 2-8 Hz in the fluctuation of the speech-band
   level over the last second, reported as ``VadResult.modulation`` (a cue, not a gate).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

_EPS = 1e-12
_BANDS_HZ = ((100.0, 500.0), (500.0, 1000.0), (1000.0, 2000.0), (2000.0, 4000.0))
_WARM_BLOCKS = 6  # blocks averaged into the first floor
_MIN_BIAS = 1.8  # the minimum of a smoothed periodogram lies below its mean by about this
_LOG_SD_DB = 5.57  # standard deviation of 10 log10 of an exponential variable
_PITCH_STEP = float(np.log(1.1))  # a voice's pitch moves < 10 % per block
_total = np.add.reduce  # ndarray.sum (and mean's sum) without its Python layers: same sums


@dataclass(frozen=True)
class VadResult:
    """The voice activity of one block and the features behind it.

    ``score`` in [0, 1] grows with harmonicity and SNR (0 when not voiced); ``harmonicity``
    is the harmonic-contrast z-score (noise stays below about 2.5); ``pitch_hz`` its best
    pitch; ``snr_db`` the speech-band level over the noise floor; ``modulation`` the 2-8 Hz
    share of the level's fluctuation over the last second.
    """

    voiced: bool
    score: float
    harmonicity: float
    pitch_hz: float
    snr_db: float
    modulation: float


_SILENT = VadResult(False, 0.0, 0.0, 0.0, 0.0, 0.0)


class SlidingMinimum:
    """The element-wise minimum of the last ``maxlen`` arrays pushed, kept as two stacks
    (suffix minima of the older arrays, a running minimum of the newer) so that a block costs
    a few ``np.minimum`` instead of stacking the whole window: the minimum is exact, so the
    result equals ``np.min(np.array(window), axis=0)``."""

    def __init__(self, maxlen: int) -> None:
        self.maxlen = maxlen
        self.clear()

    def clear(self) -> None:
        """Forget every array."""
        self._new: list[np.ndarray] = []  # newer arrays, oldest first
        self._new_min: np.ndarray | None = None  # their minimum
        self._old: deque[np.ndarray] = deque()  # minima of the older arrays from each on

    def __len__(self) -> int:
        return len(self._old) + len(self._new)

    def append(self, x: np.ndarray) -> None:
        """Push ``x`` (not copied: it must not change afterwards), dropping the oldest array
        when ``maxlen`` are held."""
        self._new.append(x)
        self._new_min = x if self._new_min is None else np.minimum(self._new_min, x)
        if len(self) > self.maxlen:
            self.popleft()

    def popleft(self) -> None:
        """Drop the oldest array."""
        if not self._old:  # the newer arrays become the older ones, their suffix minima
            run = None
            for x in reversed(self._new):
                run = x if run is None else np.minimum(x, run)
                self._old.appendleft(run)
            self._new, self._new_min = [], None
        self._old.popleft()

    def keep_last(self, n: int) -> None:
        """Keep only the ``n`` newest arrays."""
        while len(self) > n:
            self.popleft()

    def minimum(self) -> np.ndarray:
        """The element-wise minimum of the arrays held (at least one)."""
        if not self._old:
            assert self._new_min is not None
            return self._new_min
        if self._new_min is None:
            return self._old[0]
        return np.minimum(self._old[0], self._new_min)


class VoiceActivityDetector:
    """Block-by-block voice activity for one stream of consecutive (n,) or (n, 2) blocks.

    State: the last ``frame_s`` of samples, the smoothed spectrum, the minimum-statistics
    buffer, the previous pitch and the level history. ``block_s`` is the expected block length
    (it sizes the history windows). The first frame and ``_WARM_BLOCKS`` after it only learn
    the floor and are reported not voiced.
    """

    def __init__(self, sample_rate_hz: int, block_s: float = 0.02, frame_s: float = 0.04,
                 floor_window_s: float = 1.5, stationary_s: float = 0.4,
                 harmonic_min_z: float = 2.5, snr_min_db: float = 4.0,
                 hangover_blocks: int = 3, sustain_blocks: int = 15) -> None:
        if sample_rate_hz < 8000:
            raise ValueError("voice activity needs a sample rate of at least 8 kHz")
        self.fs = int(sample_rate_hz)
        self.frame = int(round(frame_s * self.fs))
        self.nfft = 1 << int(np.ceil(np.log2(2 * self.frame)))
        self.harmonic_min_z = harmonic_min_z
        self.snr_min_db = snr_min_db
        self.hangover_blocks = hangover_blocks
        self.sustain_blocks = sustain_blocks
        self.window = np.hanning(self.frame)
        freqs = np.fft.rfftfreq(self.nfft, 1.0 / self.fs)
        self._speech = _span((freqs >= 300.0) & (freqs <= 3400.0))
        self._bands = [_span((freqs >= lo) & (freqs < hi)) for lo, hi in _BANDS_HZ]
        # pitch candidates 80-400 Hz in 0.5 % steps; their harmonics and midpoints to 2 kHz
        self._f0 = 80.0 * 1.005 ** np.arange(int(np.log(5.0) / np.log(1.005)) + 1)
        h = np.arange(1, 26)
        top, df = freqs.size - 1, self.fs / self.nfft
        self._harm_idx = np.minimum(np.rint(np.outer(self._f0, h) / df).astype(int), top)
        self._mid_idx = np.minimum(np.rint(np.outer(self._f0, h + 0.5) / df).astype(int), top)
        self._harm_ok = np.outer(self._f0, h + 0.5) <= 2000.0
        self._z_scale = 1.0 / (_LOG_SD_DB * np.sqrt(2.0 * self._harm_ok.sum(axis=1)))
        # harmonics and midpoints in one gather from the levels with a 0 dB bin appended,
        # which the harmonics above 2 kHz read: the same sums as masking them to 0
        self._comb_idx = np.where(self._harm_ok, np.stack((self._harm_idx, self._mid_idx)),
                                  freqs.size)
        self._comb = np.empty(self._comb_idx.shape)
        self._level = np.zeros(freqs.size + 1)
        self._floor_len = max(4, int(round(floor_window_s / block_s)))
        self._still_len = max(3, int(round(stationary_s / block_s)))
        self._mod_len = max(8, int(round(1.0 / block_s)))
        self._mod_window = np.hanning(self._mod_len)
        self._mod_band = _span((np.fft.rfftfreq(self._mod_len, block_s) >= 2.0)
                               & (np.fft.rfftfreq(self._mod_len, block_s) <= 8.0))
        self._block_s = block_s
        self._windowed = np.empty((2, self.frame))
        self.reset()

    def reset(self) -> None:
        """Forget all history (a new stream)."""
        self._buf = np.zeros((2, self.frame))  # channel-major: each channel's frame contiguous
        self._filled = 0
        self._blocks = 0
        self._smooth = np.zeros(self.nfft // 2 + 1)
        self._mins = SlidingMinimum(self._floor_len)
        # the last stationary_s of band levels, a ring: only their max and min matter
        self._band_db = np.zeros((self._still_len, len(self._bands)))
        self._band_n = 0
        # the last second of levels, written twice so that it reads in time order unbroken
        self._level_db = np.zeros(2 * self._mod_len)
        self._level_n = 0
        self._prev = (0.0, 0.0)
        self._since_voiced = 10**9
        self._last_voiced = False

    def _push(self, samples: np.ndarray) -> None:
        x = np.asarray(samples, dtype=float)
        if x.ndim == 1:
            x = np.repeat(x[:, None], 2, axis=1)
        x = x[:, :2]
        n = x.shape[0]
        self._filled += n
        if n == 0:
            return
        if n >= self.frame:
            self._buf[:] = x[-self.frame:].T
        else:  # the frame slides on by n samples, in place
            self._buf[:, :-n] = self._buf[:, n:]
            self._buf[:, -n:] = x.T

    def _noise_floor(self, power: np.ndarray) -> np.ndarray | None:
        """Update the smoothed spectrum and the minimum statistics; the floor, or None while
        the first floor is being averaged."""
        self._blocks += 1
        if self._blocks <= _WARM_BLOCKS:
            self._smooth += (power - self._smooth) / self._blocks
            if self._blocks == _WARM_BLOCKS:
                self._mins.append(self._smooth / _MIN_BIAS)
            return None
        self._smooth = 0.7 * self._smooth + 0.3 * power
        row = self._band_db[self._band_n % self._still_len]
        for j, b in enumerate(self._bands):
            row[j] = _total(self._smooth[b])
        row += _EPS  # log10 of the four at once: each exactly as it is alone
        np.log10(row, out=row)
        row *= 10.0
        self._band_n += 1
        self._mins.append(self._smooth)  # a new array every block, never changed
        if self._band_n >= self._still_len:
            spread = (np.maximum.reduce(self._band_db, axis=0)
                      - np.minimum.reduce(self._band_db, axis=0))
            if (spread < 3.0).all():  # held still: that is the noise now
                self._mins.keep_last(self._still_len)
        return _MIN_BIAS * self._mins.minimum() + _EPS

    def _harmonic_z(self, level_db: np.ndarray) -> tuple[float, float]:
        """The best pitch's harmonic-contrast z-score, and that pitch; ``level_db`` has one
        0 dB bin appended."""
        np.take(level_db, self._comb_idx, out=self._comb, mode="clip")  # in range: no checks
        peaks, mids = _total(self._comb, axis=2)
        z = (peaks - mids) * self._z_scale
        i = int(z.argmax())
        return float(z[i]), float(self._f0[i])

    def _modulation(self, level_db: float) -> float:
        """Share of 2-8 Hz in the level's fluctuation over the last second."""
        i = self._level_n % self._mod_len
        self._level_db[i] = self._level_db[i + self._mod_len] = level_db
        self._level_n += 1
        if self._level_n < self._mod_len:
            return 0.0
        x = self._level_db[i + 1:i + 1 + self._mod_len]
        spec = np.abs(np.fft.rfft((x - _total(x) / x.size) * self._mod_window)) ** 2
        total = _total(spec[1:])
        return float(_total(spec[self._mod_band]) / total) if total > _EPS else 0.0

    def step(self, samples: np.ndarray) -> VadResult:
        """Voice activity of the next block."""
        self._push(samples)
        if self._filled < self.frame:
            return _SILENT
        np.multiply(self._buf, self.window, out=self._windowed)
        spec = np.fft.rfft(self._windowed, self.nfft)
        both = spec.real ** 2 + spec.imag ** 2
        power = 0.5 * (both[0] + both[1])  # the channels' sum, as a sum of two in any order
        floor = self._noise_floor(power)
        if floor is None:
            return _SILENT
        snr_db = float(10.0 * np.log10((_total(power[self._speech]) + _EPS)
                                       / _total(floor[self._speech])))
        level = self._level[:-1]  # 10 log10 of the bins over the floor, at least 0 dB
        np.divide(power, floor, out=level)
        np.maximum(level, 1.0, out=level)
        np.log10(level, out=level)
        np.multiply(level, 10.0, out=level)
        z, pitch = self._harmonic_z(self._level)
        modulation = self._modulation(snr_db)
        prev_z, prev_pitch = self._prev
        self._prev = (z, pitch)
        steady = (prev_z >= 0.6 * self.harmonic_min_z and prev_pitch > 0
                  and abs(np.log(pitch / prev_pitch)) < _PITCH_STEP)
        core = snr_db >= self.snr_min_db and (
            (z >= self.harmonic_min_z and steady) or z >= 2.0 * self.harmonic_min_z)
        # a voice goes on while it stays well over the floor with some comb left: two
        # overlapping voices blur each other's comb and pitch track
        sustained = (self._last_voiced and self._since_voiced < self.sustain_blocks
                     and snr_db >= 2.0 * self.snr_min_db
                     and z >= 0.6 * self.harmonic_min_z)
        self._since_voiced = 0 if core else self._since_voiced + 1
        voiced = core or sustained or (self._since_voiced <= self.hangover_blocks
                                       and snr_db >= 0.5 * self.snr_min_db)
        self._last_voiced = voiced
        score = 0.0
        if voiced:
            score = float((1.0 - np.exp(-max(z, 0.0) / self.harmonic_min_z))
                          * (1.0 - np.exp(-max(snr_db, 0.0) / 10.0)))
        return VadResult(bool(voiced), score, z, pitch, snr_db, modulation)


def _span(mask: np.ndarray) -> slice:
    """The slice of a mask's run of True bins (one run: a band of frequencies)."""
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return slice(0, 0)
    assert idx[-1] - idx[0] + 1 == idx.size, "a band must be one run of bins"
    return slice(int(idx[0]), int(idx[-1]) + 1)


def voice_activity(samples: np.ndarray, sample_rate_hz: int, block_s: float = 0.02,
                   **options: float) -> list[VadResult]:
    """``VoiceActivityDetector`` over a whole signal in blocks of ``block_s`` (a partial last
    block is dropped); ``options`` go to the detector."""
    vad = VoiceActivityDetector(sample_rate_hz, block_s, **options)  # type: ignore[arg-type]
    n = int(round(block_s * sample_rate_hz))
    return [vad.step(samples[i:i + n]) for i in range(0, len(samples) - n + 1, n)]
