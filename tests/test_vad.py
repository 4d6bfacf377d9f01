"""Voice activity: synthetic speech (and espeak-ng's, where installed) is found; white, pink,
fan and mains-hum noise at any level is not."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
from scipy.io import wavfile
from scipy.signal import resample_poly

from app.sim.signals import NOISES, noise, speech_like
from perception.vad import SlidingMinimum, VadResult, VoiceActivityDetector, voice_activity

FS = 16000
BLOCK = 320


def _vowel_blocks(mask: np.ndarray) -> np.ndarray:
    """Blocks at least half inside a vowel."""
    n = mask.size // BLOCK
    return mask[: n * BLOCK].reshape(n, BLOCK).mean(axis=1) >= 0.5


def _voiced(x: np.ndarray) -> np.ndarray:
    return np.array([r.voiced for r in voice_activity(x, FS)])


@pytest.mark.parametrize("kind", NOISES)
@pytest.mark.parametrize("level_db", [-60.0, -35.0, -10.0])
def test_noise_alone_is_not_voice(kind: str, level_db: float) -> None:
    rng = np.random.default_rng(int(-level_db) + 7 * NOISES.index(kind))
    x = noise(kind, 4.0, FS, rng, rms=10.0 ** (level_db / 20.0))
    voiced = _voiced(np.stack([x, np.roll(x, 3)], axis=1))
    assert voiced.mean() <= 0.005, f"{kind} at {level_db} dBFS: {voiced.sum()} voiced blocks"


@pytest.mark.parametrize("kind", ["white", "pink", "fan", "hum50"])
@pytest.mark.parametrize("snr_db", [20.0, 10.0])
def test_speech_in_noise_is_voice(kind: str, snr_db: float) -> None:
    rng = np.random.default_rng(11 + int(snr_db))
    speech, mask = speech_like(6.0, FS, rng)
    rms = np.sqrt(np.mean(speech[mask] ** 2) / 10.0 ** (snr_db / 10.0))
    x = speech + noise(kind, 6.0, FS, rng, rms=rms)
    voiced = _voiced(x)
    vowels = _vowel_blocks(mask)[: voiced.size]
    active = mask | (np.abs(speech) > 1e-4)
    n = active.size // BLOCK
    near = np.convolve(active[: n * BLOCK].reshape(n, BLOCK).any(axis=1), np.ones(11), "same")
    quiet = near[: voiced.size] == 0  # 100 ms away from any speech
    assert voiced[vowels].mean() >= 0.75
    assert voiced[quiet].mean() <= 0.02


def test_silence_mono_input_and_the_result_record() -> None:
    vad = VoiceActivityDetector(FS)
    results = [vad.step(np.zeros(BLOCK)) for _ in range(20)]
    assert not any(r.voiced for r in results)
    assert all(isinstance(r, VadResult) and isinstance(r.voiced, bool) for r in results)
    rng = np.random.default_rng(3)
    speech, mask = speech_like(3.0, FS, rng)
    mono = _voiced(speech + 1e-4 * rng.standard_normal(speech.size))
    assert mono[_vowel_blocks(mask)[: mono.size]].mean() >= 0.8
    with pytest.raises(ValueError):
        VoiceActivityDetector(4000)


def test_a_noise_switching_on_is_learnt_within_half_a_second() -> None:
    rng = np.random.default_rng(5)
    quiet = noise("white", 2.0, FS, rng, rms=10 ** (-70 / 20))
    loud = noise("pink", 3.0, FS, rng, rms=0.1)
    voiced = _voiced(np.concatenate([quiet, loud]))
    assert not voiced[:100].any()
    assert not voiced[100 + 25:].any()  # 0.5 s after the switch


def test_pitch_and_score_of_a_vowel() -> None:
    rng = np.random.default_rng(8)
    speech, mask = speech_like(3.0, FS, rng, f0_range_hz=(140.0, 160.0))
    results = voice_activity(speech + 1e-4 * rng.standard_normal(speech.size), FS)
    voiced = [r for r, v in zip(results, _vowel_blocks(mask)) if v and r.voiced]
    pitches = np.array([r.pitch_hz for r in voiced])
    assert np.median(pitches) == pytest.approx(150.0, rel=0.1)
    assert all(0.0 < r.score <= 1.0 for r in voiced)


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")
def test_espeak_speech_is_voice(tmp_path) -> None:
    path = tmp_path / "speech.wav"
    text = "Hello, my name is Robotinho. Please follow me to the next exhibit."
    subprocess.run(["espeak-ng", "-w", str(path), text], check=True, capture_output=True)
    rate, pcm = wavfile.read(path)
    speech = resample_poly(pcm.astype(float) / 32768.0, FS, rate)
    rng = np.random.default_rng(2)
    lead = int(1.0 * FS)  # the microphone was on before the guide spoke
    x = np.concatenate([np.zeros(lead), speech])
    rms = np.sqrt(np.mean(speech[np.abs(speech) > 0.01] ** 2)) / 10.0  # 20 dB SNR
    x = x + noise("pink", x.size / FS + 0.1, FS, rng, rms=rms)[: x.size]
    voiced = _voiced(x)
    n = speech.size // BLOCK
    level = 10 * np.log10((speech[: n * BLOCK].reshape(n, BLOCK) ** 2).mean(axis=1) + 1e-12)
    loud = level > level.max() - 20.0
    assert not voiced[: lead // BLOCK - 2].any()
    assert voiced[lead // BLOCK:][: loud.size][loud[: voiced.size - lead // BLOCK]].mean() >= 0.7


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")
def test_two_voices_at_once_in_a_room_stay_voice() -> None:
    """Three people taking turns with overlaps (espeak-ng's voices, RT60 0.4 s, 20 dB SNR):
    where two talk at once their combs blur each other, and the voice goes on through that
    (more blocks voiced than without ``sustain_blocks``), while the room's quiet stays
    unvoiced."""
    from app.bench.av import scene_world
    from app.sim.scenarios import LOOK_UP
    from app.sim.voices import speech_turns
    from app.sim.world import World
    from app.sim.world_audio import WorldAudio
    from config import load_config
    from perception.sound_bearing import microphone_frame

    cfg = load_config()
    spec = scene_world("trio", 0.4, 20.0, 1, "espeak")
    audio = WorldAudio(World(spec), cfg, 1)
    origin, axis, _ = microphone_frame(cfg, LOOK_UP)
    blocks = int(spec.duration_s / 0.02) - 1
    x = np.concatenate([audio.block(b * 0.02, BLOCK, (origin, axis)) for b in range(blocks)])
    centre_s = 0.02 * np.arange(blocks) + 0.01
    turns = speech_turns(spec, spec.duration_s, repeat=False, audio=audio)
    talking = sum(((centre_s >= a) & (centre_s < b)).astype(int) for _, a, b in turns)
    both = talking >= 2
    quiet = np.ones(blocks, dtype=bool)  # no turn within 0.3 s: the room's noise alone
    for _, a, b in turns:
        quiet &= (centre_s < a - 0.3) | (centre_s > b + 0.3)
    sustained = np.array([r.voiced for r in voice_activity(x, FS)])
    plain = np.array([r.voiced for r in voice_activity(x, FS, sustain_blocks=0)])
    assert both.sum() >= 30 and quiet.sum() >= 50
    assert sustained[plain].all()  # sustaining only adds blocks
    assert sustained[both].mean() >= plain[both].mean() + 0.1  # measured 0.59 -> 0.82
    one = talking == 1
    assert sustained[one].mean() > plain[one].mean()
    assert sustained[quiet].mean() <= 0.02


def test_sliding_minimum_equals_the_minimum_over_its_window() -> None:
    """The noise floor's running minimum is exactly np.min over the arrays it holds, through
    pushes past its length and the snaps to the newest few (a noise learnt)."""
    rng = np.random.default_rng(3)
    mins, window, maxlen = SlidingMinimum(7), [], 7
    for i in range(200):
        x = rng.exponential(size=5)
        mins.append(x)
        window = (window + [x])[-maxlen:]
        if i % 13 == 0 or rng.random() < 0.2:
            keep = int(rng.integers(1, 6))
            mins.keep_last(keep)
            window = window[-keep:]
        assert len(mins) == len(window)
        assert np.array_equal(mins.minimum(), np.min(np.array(window), axis=0))


def test_the_frame_slides_in_place_over_blocks_of_any_length() -> None:
    """The frame buffer, updated in place, holds the stream's last frame (zeros before it
    began) after empty, short and over-long blocks alike."""
    rng = np.random.default_rng(4)
    vad = VoiceActivityDetector(16000)
    stream = np.zeros((vad.frame, 2))
    for n in [0, 5, 320, 0, 700, 1, 639, 640, 641, *rng.integers(0, 900, 40).tolist()]:
        x = rng.standard_normal((n, 2)).astype(np.float32)
        vad.step(x)
        stream = np.vstack((stream, x))
        assert np.array_equal(vad._buf.T, stream[-vad.frame:])
