"""A ROS 2 bag's (or topic's) audio as the robot's log has it: the audio_common message types
read (ros-drivers' ``AudioData`` with an ``AudioInfo`` topic, the newer package's ``Audio``
with its info inside), their samples as stereo float32, and runs of them resampled to the
config's rate and cut into 20 ms blocks (``AudioRun``)."""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterator
from fractions import Fraction
from typing import Any

import numpy as np

from app.logs.messages import NS_PER_S
from app.logs.ros_types import PORTAUDIO_FORMATS
from app.logs.writer import LogMessage

AUDIO_INFO = "audio_common_msgs/msg/AudioInfo"
# the audio types read, and whether each carries its own AudioInfo
AUDIO_TYPES = {
    "audio_common_msgs/msg/AudioData": False,         # ros-drivers (bytes; info on a topic)
    "audio_common_msgs/msg/AudioDataStamped": False,  # ros-drivers, with a header
    "audio_common_msgs/msg/Audio": True,              # the newer package (info inside)
    "audio_common_msgs/msg/AudioStamped": True,       # the newer package, with a header
}
BLOCK_S = 0.02  # audio blocks as the live microphone gives them
GAP_S = 0.1  # audio whose stamp is this far from where the samples before it end: a new run

# ros-drivers' AudioInfo.sample_format (GStreamer names) -> numpy dtype
_SAMPLE_FORMATS = {"S8": "i1", "U8": "u1", "S16LE": "<i2", "S16BE": ">i2", "S32LE": "<i4",
                   "S32BE": ">i4", "F32LE": "<f4", "F32BE": ">f4", "F64LE": "<f8"}


def _stereo(samples: np.ndarray) -> np.ndarray:
    """(n, channels) -> (n, 2): the first two channels (0 left), a mono channel twice."""
    if samples.shape[1] == 1:
        return np.repeat(samples, 2, axis=1)
    return samples[:, :2]


def _scaled(values: np.ndarray) -> np.ndarray:
    """Samples of any PCM type as float32 in [-1, 1] (signed integers over their maximum,
    unsigned about their middle, as the robot's log scales int16 by 32767)."""
    if values.dtype.kind == "f":
        return values.astype(np.float32)
    info = np.iinfo(values.dtype)
    if values.dtype.kind == "u":
        mid = (int(info.max) + 1) / 2
        return ((values.astype(np.float64) - mid) / mid).astype(np.float32)
    return (values.astype(np.float64) / info.max).astype(np.float32)


def audio_info_problem(info: Any) -> str:
    """Why a ros-drivers ``AudioInfo`` describes audio not read here ('' if it is read)."""
    coding = str(info.coding_format).lower()
    if coding not in ("", "wave", "wav", "raw", "pcm"):
        return (f"coded as {info.coding_format!r}; only uncompressed audio (coding_format "
                "wave) is read")
    if str(info.sample_format).upper() not in _SAMPLE_FORMATS:
        return (f"audio sample format {info.sample_format!r} is not read (only "
                + ", ".join(_SAMPLE_FORMATS) + ")")
    return ""


def audio_samples(msg: Any, info: Any) -> tuple[np.ndarray, float]:
    """One audio message's samples as (n, 2) float32 (a mono channel twice) and their rate:
    the newer package's ``Audio``/``AudioStamped`` carry their info, ros-drivers'
    ``AudioData``/``AudioDataStamped`` are bytes laid out as ``info`` (its ``AudioInfo``)
    says. ValueError for a rate or channel count that makes no sense."""
    if AUDIO_TYPES[msg.__msgtype__]:  # the newer package: Audio, or AudioStamped
        audio = msg.audio if msg.__msgtype__.endswith("Stamped") else msg
        info = audio.info
        arrays = audio.audio_data
        name = PORTAUDIO_FORMATS.get(int(info.format))
        if name is None or not hasattr(arrays, name):
            name = next((n for n in PORTAUDIO_FORMATS.values()
                         if len(getattr(arrays, n, ())) > 0), "int16_data")
        values = np.asarray(getattr(arrays, name))
        channels, rate = int(info.channels), float(info.rate)
    else:  # ros-drivers: bytes, laid out as the AudioInfo topic says
        data = msg.audio.data if msg.__msgtype__.endswith("Stamped") else msg.data
        dtype = np.dtype(_SAMPLE_FORMATS[str(info.sample_format).upper()])
        raw = np.asarray(data, dtype=np.uint8).tobytes()
        values = np.frombuffer(raw[: len(raw) // dtype.itemsize * dtype.itemsize], dtype)
        channels, rate = int(info.channels), float(info.sample_rate)
    if channels < 1 or rate <= 0:
        raise ValueError(f"audio of {channels} channels at {rate} Hz")
    values = values[: values.size // channels * channels]
    return _stereo(_scaled(values).reshape(-1, channels)), rate


class AudioRun:
    """Audio without gaps at ``rate``, resampled to ``fs`` as it comes and cut into 20 ms
    blocks, a block stamped by the message holding its first sample. Resampling goes in
    windows of ``window_s`` with ``pad`` samples of the neighbours on each side (more than
    the filter's half length, and a whole number of the ratio's denominator so that the
    output grid stays aligned), which gives what one ``resample_poly`` over the whole run
    gives, without holding it all."""

    def __init__(self, rate: float, fs: int, window_s: float = 10.0) -> None:
        self.rate = float(rate)
        self.fs = int(fs)
        ratio = Fraction(self.fs / self.rate).limit_denominator(1000)
        self.up, self.down = ratio.numerator, ratio.denominator
        half = 10 * max(self.up, self.down) / self.up  # resample_poly's, in input samples
        self.pad = self.down * math.ceil((half + 2) / self.down)
        self.window = max(self.down, round(window_s * self.rate) // self.down * self.down)
        self.block = max(1, round(BLOCK_S * self.fs))
        self._starts: list[int] = []  # the run's input index of each message's first sample
        self._stamps: list[int] = []  # and its stamp, ns
        self._n = 0  # input samples so far
        self._buf = np.zeros((0, 2), np.float32)  # input from _buf_at on
        self._buf_at = 0
        self._done = 0  # input resampled so far (a multiple of down)
        self._out = np.zeros((0, 2), np.float32)  # output not yet in blocks, from _out_at on
        self._out_at = 0

    def end_ns(self) -> float:
        """Where the samples so far end, by the last message's stamp."""
        return self._stamps[-1] + (self._n - self._starts[-1]) / self.rate * NS_PER_S

    def continued_by(self, ns: float, rate: float) -> bool:
        """Whether samples at ``rate`` stamped ``ns`` go on this run: the same rate, and
        within ``GAP_S`` of where it ends (else they start a new run)."""
        return rate == self.rate and abs(ns - self.end_ns()) <= GAP_S * NS_PER_S

    def add(self, ns: int, samples: np.ndarray) -> Iterator[LogMessage]:
        self._starts.append(self._n)
        self._stamps.append(int(ns))
        self._buf = np.concatenate([self._buf, samples.astype(np.float32)])
        self._n += samples.shape[0]
        if self._n - self._done >= self.window + self.pad:
            yield from self._resample(final=False)

    def close(self) -> Iterator[LogMessage]:
        yield from self._resample(final=True)

    def _resample(self, final: bool) -> Iterator[LogMessage]:
        if self.up == self.down:
            out, self._done = self._buf[self._done - self._buf_at:], self._n
        else:
            from scipy.signal import resample_poly

            to = self._n if final else (self._n - self.pad) // self.down * self.down
            if to <= self._done:
                return
            s = max(0, self._done - self.pad)
            e = self._n if final else min(self._n, to + self.pad)
            y = resample_poly(self._buf[s - self._buf_at:e - self._buf_at], self.up,
                              self.down, axis=0)
            skip = (self._done - s) * self.up // self.down
            count = (y.shape[0] - skip if final
                     else (to - self._done) * self.up // self.down)
            out = y[skip:skip + count].astype(np.float32)
            self._done = to
        keep = max(0, self._done - self.pad)
        self._buf, self._buf_at = self._buf[keep - self._buf_at:], keep
        self._out = np.concatenate([self._out, out])
        while self._out.shape[0] >= self.block:
            at = self._out_at * self.rate / self.fs  # the block's first sample in the input
            k = bisect.bisect_right(self._starts, at) - 1
            stamp_ns = self._stamps[k] + (at - self._starts[k]) / self.rate * NS_PER_S
            yield LogMessage("/audio", math.floor(stamp_ns) / NS_PER_S,
                             np.ascontiguousarray(self._out[:self.block]))
            self._out = self._out[self.block:]
            self._out_at += self.block
