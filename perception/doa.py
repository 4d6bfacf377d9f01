"""Sound direction from the stereo pair: the time difference of arrival and its cone angle.

Sign convention: ``tau_s`` > 0 means the right channel lags the left one, i.e. the sound
reached the LEFT microphone (channel 0) first, so the source is on the left; the cone angle
``asin(c tau / d)`` is then positive, like an azimuth (positive to the left).

``gcc_phat`` is the textbook estimator on one pair of frames: the cross-spectrum weighted by
PHAT-beta (1 / |G|^beta), limited to a band and optionally by each bin's SNR, evaluated
directly as a band-limited function of the lag on a quarter-sample grid within
+-``max_tau_s`` and refined by Newton steps on that exact function (no parabola bias; the
search is ``perception.doa_lag``).

``DoaTracker`` is the estimator for a stream of blocks in a room. Echoes pull a plain GCC-PHAT
peak toward broadside, the floor and ceiling reflections most: they come from the source's
azimuth but elevated, so their delay is shorter, and they arrive 2-5 ms after the direct
sound, inside any frame. Three things counter that:

* the band reaches 7.8 kHz, not 4: the GCC peak is half as wide, so direct and reflected
  peaks separate instead of merging into one between them;
* onset weighting (the precedence effect): in frames of 32 ms every 8 ms, each bin is
  weighted by the share of its power that is new, power minus the reverberant tail predicted
  from the previous frames (their power decayed at ``rt60_s``) minus the noise floor, raised
  to ``onset_power``; onsets, where the direct sound dominates, count, tails hardly;
* coherence weighting: a frame whose weighted cross-spectrum one delay explains well (its own
  GCC peak over its largest possible value, raised to ``coherence_power``) is dominated by one
  path and counts more than a frame where paths mix.

The weighted, PHAT-normalised cross-spectra of voiced frames are accumulated with a
forgetting time ``memory_s``, and the lag is read from the accumulated cross-spectrum; its
normalised peak is the confidence. The echoes' remaining pull toward broadside is undone and
the standard deviation modelled in ``perception.doa_sigma`` from the confidence, the spread
of the frames' own peaks, the voiced frames accumulated and their direct share.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from perception.doa_evidence import Evidence, SecondTalker, age_factors
from perception.doa_lag import gcc_lags_s as gcc_lags_s  # re-exported: part of this API
from perception.doa_lag import lag_search
from perception.doa_sigma import broadside_correction, cone_sigma_rad

SPEED_OF_SOUND_M_S = 343.0
_EPS = 1e-20
_NOISE_BIAS = 4.0  # per-bin power minima lie about 6 dB below the noise's mean power
# A change of talker: 8 coherent frames (32 ms, one every 8 ms) peak this far from the
# reported delay (3 samples at 16 kHz: about 27 deg near broadside, 14 cm pair) with none in
# between this close to it, and all but one of them this close to their median
CHANGE_FRAMES = 8
CHANGE_LAG_SAMPLES = 3.0
CHANGE_KEEP_SAMPLES = 1.5
CHANGE_AGREE_SAMPLES = 1.5
CHANGE_COHERENCE = 0.3
_total = np.add.reduce  # ndarray.sum without its Python layers: the same sums
_NONE = np.empty((0, 0), dtype=complex)  # no voiced frames in a block
_NONE_1D = np.empty(0)


def cone_angle_rad(tau_s: float, spacing_m: float,
                   speed_of_sound_m_s: float = SPEED_OF_SOUND_M_S) -> float:
    """The angle from the pair's broadside plane, positive toward the left microphone:
    asin(c tau / d), the argument clipped to [-1, 1]."""
    return math.asin(max(-1.0, min(1.0, speed_of_sound_m_s * tau_s / spacing_m)))


def max_tau_s(spacing_m: float, speed_of_sound_m_s: float = SPEED_OF_SOUND_M_S) -> float:
    """The largest physical time difference: the spacing over the speed of sound."""
    return spacing_m / speed_of_sound_m_s


def gcc_nfft(n: int, fs: float, max_tau_s: float) -> int:
    """The FFT length ``gcc_phat`` uses for frames of ``n`` samples (zero-padded past the
    largest lag, so the correlation does not wrap around)."""
    return 1 << int(math.ceil(math.log2(n + int(math.ceil(max_tau_s * fs)) + 1)))


def phat_weights(cross: np.ndarray, beta: float) -> np.ndarray:
    """PHAT-beta: 1 / |G|^beta (beta 1 is PHAT, 0 the plain cross-correlation)."""
    return 1.0 / (np.abs(cross) + _EPS) ** beta


def gcc_phat(x_left: np.ndarray, x_right: np.ndarray, fs: float, max_tau_s: float,
             beta: float = 1.0, band_hz: tuple[float, float] = (200.0, 7800.0),
             noise_psd: np.ndarray | None = None, window: bool = True,
             ) -> tuple[float, float, np.ndarray]:
    """Time difference of arrival of one frame pair by GCC-PHAT-beta.

    Returns ``(tau_s, confidence, correlation)``: tau > 0 when the left channel leads;
    confidence in [0, 1], the GCC peak over its largest possible value (the weighted
    cross-spectrum's total magnitude: 1 when every bin agrees on one delay, about
    1/sqrt(bins) for noise); correlation the GCC on the grid ``gcc_lags_s(fs, max_tau_s)``.
    The band is clipped below the Nyquist frequency. ``noise_psd``, the mean noise power of
    both channels per bin of an rfft of length ``gcc_nfft(n, fs, max_tau_s)`` (windowed like
    the frames), adds an SNR weight snr / (1 + snr) per bin.
    """
    xl = np.asarray(x_left, dtype=float)
    xr = np.asarray(x_right, dtype=float)
    if xl.shape != xr.shape or xl.ndim != 1:
        raise ValueError("x_left and x_right must be 1-D and of the same length")
    n = xl.size
    nfft = gcc_nfft(n, fs, max_tau_s)
    if window:
        w = np.hanning(n)
        xl, xr = xl * w, xr * w
    spec_l, spec_r = np.fft.rfft(xl, nfft), np.fft.rfft(xr, nfft)
    search = lag_search(nfft, fs, max_tau_s, (band_hz[0], min(band_hz[1], 0.49 * fs)))
    cross = (spec_l * np.conj(spec_r))[search.bins]
    weights = phat_weights(cross, beta)
    if noise_psd is not None:
        noise = np.asarray(noise_psd, dtype=float)[search.bins] + _EPS
        power = 0.5 * (np.abs(spec_l[search.bins]) ** 2 + np.abs(spec_r[search.bins]) ** 2)
        snr = np.maximum(power / noise - 1.0, 0.0)
        weights = weights * snr / (1.0 + snr)
    weighted = cross * weights
    tau, value, corr = search.peak(weighted)
    total = float(np.abs(weighted).sum())
    confidence = max(0.0, min(1.0, value / total)) if total > 0 else 0.0
    return tau, confidence, corr


@dataclass(frozen=True)
class DoaEstimate:
    """The direction of one block: time difference (> 0: left first), cone angle (> 0: left),
    its standard deviation, and a confidence in [0, 1] (0: nothing accumulated yet)."""

    tau_s: float
    cone_angle_rad: float
    sigma_rad: float
    confidence: float
    evidence: float = 0.0  # voiced frames in the accumulator, each weighted by its age
    coherence: float = 0.0  # their mean single-frame coherence (GCC peak over its maximum)
    direct_share: float = 0.0  # their mean share of new power (onset weight before the power)
    lag_spread_s: float = 0.0  # weighted spread of the frames' own GCC peaks about their mean
    frames_eff: float = 0.0  # effective number of frames behind it: (sum w)^2 / sum w^2
    bias_rad: float = 0.0  # the broadside correction added to the raw cone angle asin(c tau / d)
    # the tracker turned to another talker in this block (their frames agreed on another
    # delay, or a second talker took over), not after a silence
    new_talker: bool = False


class DoaTracker:
    """Reverberation-robust direction over consecutive stereo blocks (see the module text).

    ``step(samples, voiced)`` takes an (n, 2) block (channel 0 left) and the voice activity of
    that block; only voiced blocks are accumulated (pass True to use every block). The audio is
    analysed in frames of ``frame_s`` every ``hop_s``, whatever the block length, so onsets are
    timed to a few milliseconds. ``reset`` forgets everything (e.g. after the head turned
    fast); ``memory_s`` is how long accumulated evidence lasts, and a voice that follows
    ``silence_reset_s`` of silence starts afresh, for it may be another speaker's (inf: never),
    as does one whose frames agree on another delay for ``change_frames`` (0: never).
    ``second_talker`` tracks a second delay beside the reported one, from the frames that
    peak away from it (``perception.doa_evidence.SecondTalker``): a new talker who begins
    while the last one still talks, or still echoes, takes over the report with their own
    evidence once their frames weigh half as much as the reported talker's.
    The cone angle is corrected
    for the echoes' pull toward broadside (``correct_broadside``; False keeps the raw asin(c tau /
    d)) and its sigma comes from ``perception.doa_sigma``, times ``sigma_scale`` (1: as fitted
    on simulated rooms; larger where real rooms prove worse).
    """

    def __init__(self, spacing_m: float, sample_rate_hz: int, frame_s: float = 0.032,
                 hop_s: float = 0.008, memory_s: float = 0.4, rt60_s: float = 1.0,
                 beta: float = 1.0, band_hz: tuple[float, float] = (200.0, 7800.0),
                 onset_power: float = 3.0, coherence_power: float = 3.0,
                 speed_of_sound_m_s: float = SPEED_OF_SOUND_M_S, correct_broadside: bool = True,
                 sigma_scale: float = 1.0, silence_reset_s: float = 0.2,
                 change_frames: int = CHANGE_FRAMES, second_talker: bool = True) -> None:
        if spacing_m <= 0 or sample_rate_hz <= 0:
            raise ValueError("spacing and sample rate must be > 0")
        self.spacing_m = spacing_m
        self.fs = int(sample_rate_hz)
        self.c = speed_of_sound_m_s
        self.max_tau = max_tau_s(spacing_m, speed_of_sound_m_s)
        self.frame = int(round(frame_s * self.fs))
        self.hop = max(1, min(self.frame, int(round(hop_s * self.fs))))
        # no zero padding: the lags (a few samples) are tiny against the Hann-windowed frame,
        # so circular wrap-around is negligible and the FFT half as long
        self.nfft = 1 << int(math.ceil(math.log2(self.frame)))
        self.window = np.hanning(self.frame)
        self.beta = beta
        self.onset_power = onset_power
        self.coherence_power = coherence_power
        self.correct_broadside = correct_broadside
        self.silence_reset_s = silence_reset_s
        self.change_frames = change_frames
        self.sigma_scale = sigma_scale
        top = min(band_hz[1], 0.49 * self.fs)
        self.search = lag_search(self.nfft, self.fs, self.max_tau, (band_hz[0], top))
        hop_s = self.hop / self.fs
        self.memory_s = memory_s
        self._forget = math.exp(-hop_s / memory_s)
        self._tail = 10.0 ** (-6.0 * hop_s / rt60_s)  # reverberant power left after a hop
        self._rise = 10.0 ** (0.3 * hop_s)  # the noise floor may rise 3 dB per second
        self.second_talker = second_talker
        self.second = SecondTalker(self.search.bins.size, self.fs, hop_s)
        self.takeovers = 0  # times a second talker took over the report
        self.reset()

    def reset(self) -> None:
        """Forget the audio history and the accumulated cross-spectrum."""
        k = self.search.bins.size
        self._buf = np.zeros((self.frame, 2))
        self._pending = 0
        self._reverb = np.zeros(k)
        self._noise: np.ndarray | None = None
        self._forget_evidence()

    def _forget_evidence(self) -> None:
        """Forget the accumulated cross-spectrum and its statistics (not the noise floor nor
        the reverberant tail, which describe the room)."""
        k = self.search.bins.size
        self._tau: float | None = None  # the delay last reported
        self._run: list[float] = []  # lags of the coherent frames that disagree, in a row
        self._ev = Evidence(k)
        self.second.reset()
        self._quiet_s = 0.0

    def _changed(self, lags_s: np.ndarray, coherence: np.ndarray) -> bool:
        """Whether the talker changed: ``change_frames`` coherent frames peak more than
        ``CHANGE_LAG_SAMPLES`` from the reported delay with none in between within
        ``CHANGE_KEEP_SAMPLES`` of it, and all but one of them within
        ``CHANGE_AGREE_SAMPLES`` of their median (one new source, not echoes at random)."""
        if self._tau is None or self.change_frames <= 0:
            return False
        run = self._run
        for lag, coh in zip(lags_s.tolist(), coherence.tolist()):
            if coh < CHANGE_COHERENCE:
                continue
            off = abs(lag - self._tau) * self.fs
            if off > CHANGE_LAG_SAMPLES:
                run.append(lag)
            elif off <= CHANGE_KEEP_SAMPLES:
                run.clear()
        if len(run) < self.change_frames:
            return False
        recent = run[-self.change_frames:]
        centre = float(np.median(recent))
        agree = sum(1 for lag in recent if abs(lag - centre) * self.fs <= CHANGE_AGREE_SAMPLES)
        if agree < self.change_frames - 1:
            return False
        run.clear()
        return True

    def _direct_share(self, power: np.ndarray) -> np.ndarray:
        """Per frame and bin, the share of the power that is neither reverberant tail nor
        noise floor: large at onsets, where the direct sound dominates. ``power`` is
        (frames, bins) in time order; the tail and floor states run through them."""
        # the floor and the tail each frame meets, run through the frames; the share then
        # for all frames at once (the layout of ``power`` kept: the sums over bins follow it)
        noise, tail = np.empty_like(power), np.empty_like(power)
        for i, p in enumerate(power):
            if i:
                np.multiply(noise[i - 1], self._rise, out=noise[i])
            elif self._noise is None:
                noise[i] = p
            else:
                np.multiply(self._noise, self._rise, out=noise[i])
            if i or self._noise is not None:  # a minimum tracker: drops at once, rises slowly
                np.minimum(p, noise[i], out=noise[i])
            tail[i] = self._reverb
            np.maximum(self._reverb, p, out=self._reverb)
            np.multiply(self._reverb, self._tail, out=self._reverb)
        self._noise = noise[-1].copy()
        # 1 - (tail + bias x floor) / (p + eps), clipped to [0, 1] (never -0, so maximum and
        # minimum clip alike)
        share = np.multiply(noise, _NOISE_BIAS, out=noise)
        np.add(tail, share, out=share)
        np.divide(share, np.add(power, _EPS, out=tail), out=share)
        np.subtract(1.0, share, out=share)
        np.maximum(share, 0.0, out=share)
        np.minimum(share, 1.0, out=share)
        return share

    def _frames(self, samples: np.ndarray) -> np.ndarray:
        """The analysis frames completed by this block, windowed and channel-major: shape
        (frames, 2, frame), each channel's frame contiguous for the FFT."""
        x = np.asarray(samples, dtype=float)
        if x.ndim != 2 or x.shape[1] < 2:
            raise ValueError("a DOA block must have shape (n, 2)")
        data = np.concatenate((self._buf, x[:, :2]))
        self._pending += x.shape[0]
        count = self._pending // self.hop
        self._pending -= count * self.hop
        end = data.shape[0] - self._pending
        self._buf = data[-self.frame:]
        out = np.empty((count, 2, self.frame))
        # every frame lies inside ``data``: the oldest one this block completes starts at
        # least one sample into the kept buffer, a hop after the last block's newest frame
        for i in range(count):
            start = end - self.frame - self.hop * (count - 1 - i)
            np.multiply(data[start:start + self.frame].T, self.window, out=out[i])
        return out

    def step(self, samples: np.ndarray, voiced: bool = True) -> DoaEstimate:
        """The direction after this block."""
        if voiced and self._quiet_s >= self.silence_reset_s:
            self._forget_evidence()  # a voice after a silence: maybe another speaker
        new_talker = False
        frames = self._frames(samples)
        if frames.shape[0]:
            # bins outermost in memory, frames next, as a gather of the bins lays them out:
            # the sums over bins below then run in that order
            out = np.empty((self.nfft // 2 + 1, frames.shape[0], 2), dtype=complex)
            np.fft.rfft(frames, self.nfft, out=out.transpose(1, 2, 0))
            spec = out[self.search.band].transpose(1, 0, 2)
            spec_l, spec_r = spec[..., 0], spec[..., 1]
            power = 0.5 * (spec_l.real ** 2 + spec_l.imag ** 2
                           + spec_r.real ** 2 + spec_r.imag ** 2)
            share = self._direct_share(power)
            self._ev.decay(self._forget ** frames.shape[0])
            if voiced:
                cross = spec_l * np.conj(spec_r)
                onset = share ** self.onset_power if self.onset_power != 1.0 else share
                weighted = cross * onset * phat_weights(cross, self.beta)
                corr = self.search.correlation(weighted)
                best = corr.argmax(axis=1)
                peak = corr[np.arange(best.size), best]
                total = _total(np.abs(weighted), axis=1) + _EPS
                coherence = np.clip(peak / total, 0.0, 1.0)
                if self.coherence_power > 0:
                    weighted = weighted * (coherence ** self.coherence_power)[:, None]
                lag = self.search.lags_s[best]
                mean_share = _total(share, axis=1) / share.shape[1]  # share.mean(axis=1)
                if self._changed(lag, coherence):
                    self._forget_evidence()  # another talker: their own frames from now on
                    new_talker = True
                ages = age_factors(self._forget, frames.shape[0])
                self._ev.add(weighted, ages, lag, coherence, mean_share)
                if self.second_talker and self.second.step(
                        frames.shape[0], weighted, lag, coherence, mean_share, self._tau,
                        self.search):
                    self._take_over()
                    new_talker = True
            elif self.second_talker:
                self.second.step(frames.shape[0], _NONE, _NONE_1D, _NONE_1D, _NONE_1D,
                                 None, self.search)
        self._quiet_s = 0.0 if voiced else self._quiet_s + np.shape(samples)[0] / self.fs
        ev = self._ev
        if ev.abs <= 0.0:
            return DoaEstimate(0.0, 0.0, math.pi / 2, 0.0)
        tau, value, _ = self.search.peak(ev.acc)
        self._tau = tau
        # evidence ages: after a silence the last direction is reported with less confidence
        freshness = math.exp(-self._quiet_s / self.memory_s)
        confidence = max(0.0, min(1.0, value / ev.abs)) * freshness
        raw = cone_angle_rad(tau, self.spacing_m, self.c)
        angle = broadside_correction(raw, confidence) if self.correct_broadside else raw
        n = max(ev.n, _EPS)
        spread = ev.lag_spread_s()
        share = ev.share / n
        frames_eff = ev.frames_eff()
        sigma = min(math.pi / 2, self.sigma_scale * cone_sigma_rad(
            angle, confidence, spread, frames_eff, ev.n, share, abs(angle - raw),
            self.spacing_m, self.c))
        return DoaEstimate(tau, angle, sigma, confidence, ev.n, ev.coh / n,
                           share, spread, frames_eff, angle - raw, new_talker)

    def _take_over(self) -> None:
        """The second talker's evidence becomes the reported one's; the second starts over."""
        ev = self.second.evidence
        self.second.reset(taken_from_s=self._tau)
        self.takeovers += 1
        self._ev = ev
        self._run.clear()
