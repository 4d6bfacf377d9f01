"""The direction tracker's second talker: a new talker's delay found while the reported one
still talks, the takeover rule, and no takeovers on a single talker in a room."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.bench.doa_overlap import reached_s
from app.sim.signals import speech_like
from perception.doa import DoaTracker
from perception.doa_evidence import (
    SECOND_CONCENTRATION,
    SECOND_MIN_FRAMES,
    Evidence,
    SecondTalker,
    concentrated,
    takes_over,
)
from perception.vad import VoiceActivityDetector
from tests.pra_rooms import SPACING, pra_room
from tests.test_doa import _delayed_pair

FS = 16000
BLOCK = 320


def _frames(lag_samples: float, count: int, weight: float = 1.0, coherence: float = 0.8
            ) -> list[tuple[float, float, float, float]]:
    """``count`` recent frames peaking at ``lag_samples``, all of age factor 1."""
    return [(lag_samples / FS, coherence, weight, 1.0)] * count


def test_takes_over_needs_enough_agreeing_frames_and_their_weight() -> None:
    old, new = 3.0 / FS, -4.0 / FS
    few = _frames(-4.0, SECOND_MIN_FRAMES - 1) + _frames(3.0, 2)
    assert not takes_over(few, new, old, FS)
    enough = _frames(-4.0, SECOND_MIN_FRAMES) + _frames(3.0, 2 * SECOND_MIN_FRAMES)
    assert takes_over(enough, new, old, FS)  # half the reported talker's weight suffices
    outweighed = _frames(-4.0, SECOND_MIN_FRAMES) + _frames(3.0, 2 * SECOND_MIN_FRAMES + 1)
    assert not takes_over(outweighed, new, old, FS)
    incoherent = _frames(-4.0, 3 * SECOND_MIN_FRAMES, coherence=0.1)
    assert not takes_over(incoherent, new, old, FS)
    elsewhere = _frames(-6.5, 3 * SECOND_MIN_FRAMES)  # 2.5 samples off the second delay
    assert not takes_over(elsewhere, new, old, FS)
    older = [(lag, coh, w * 0.1, age * 0.1) for lag, coh, w, age in enough]
    assert not takes_over(older, new, old, FS)  # aged frames count less than fresh ones


def test_a_second_talker_gathers_most_of_the_weight_away_from_the_report() -> None:
    """A cluster at the second delay with a few echoes scattered beside it is a talker (the
    echoes would widen a spread of all the frames away from the report); echoes scattered
    alike are not; frames near the reported delay, and incoherent ones, do not count."""
    old, new = 3.0 / FS, -4.0 / FS
    talker = _frames(-4.0, 9) + _frames(-4.5, 4) + _frames(6.0, 1) + _frames(-1.0, 1)
    assert concentrated(np.array(talker), new, old, FS)  # 13 of 15 agree: 0.87
    echoes = _frames(-4.0, 4) + _frames(-1.0, 3) + _frames(6.5, 3) + _frames(-6.5, 3)
    assert not concentrated(np.array(echoes), new, old, FS)  # 4 of 13
    share = 0.5 * (SECOND_CONCENTRATION + 1.0)
    reported = _frames(-4.0, 9) + _frames(3.5, 50) + _frames(6.5, 1, coherence=0.1)
    assert concentrated(np.array(reported), new, old, FS, share)
    assert not concentrated(np.array(_frames(3.0, 5)), new, old, FS)  # nothing away


def test_evidence_ages_and_keeps_its_statistics() -> None:
    ev = Evidence(4)
    weighted = np.ones((2, 4), dtype=complex)
    ev.add(weighted, np.array([0.5, 1.0]), np.array([1e-4, 3e-4]), np.array([0.4, 0.8]),
           np.array([0.2, 0.6]))
    assert ev.abs == pytest.approx(6.0) and ev.n == pytest.approx(1.5)
    assert ev.coh == pytest.approx(1.0) and ev.share == pytest.approx(0.7)
    # frame weights 2 and 4 at lags 1e-4 and 3e-4: mean 2.33e-4, spread sqrt(8/9) 1e-4
    assert ev.lag_spread_s() == pytest.approx(math.sqrt(8.0 / 9.0) * 1e-4)
    assert ev.frames_eff() == pytest.approx(36.0 / 20.0)
    ev.decay(0.5)
    assert ev.abs == pytest.approx(3.0) and ev.lag_w2 == pytest.approx(5.0)
    assert ev.frames_eff() == pytest.approx(36.0 / 20.0)  # ageing keeps the proportions


def _two_talkers(seed: int, level_b: float) -> np.ndarray:
    """Talker A (white noise, +3 samples) for 3 s, talker B (-4 samples, ``level_b`` times
    A's amplitude) from 1 s on: an overlap of 2 s."""
    rng = np.random.default_rng(seed)
    a = np.stack(_delayed_pair(rng.standard_normal(6 * FS), 3.0), axis=1)[: 3 * FS]
    b = np.stack(_delayed_pair(rng.standard_normal(6 * FS), -4.0), axis=1)
    x = a.copy()
    x[FS:] += level_b * b[: 2 * FS]
    return x


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_second_talker_is_found_while_the_first_still_talks(seed: int) -> None:
    """A slightly quieter talker B joins A: within 150 ms the second track holds B's delay,
    from the frames B dominates, and the report ends on the louder A."""
    x = _two_talkers(seed, 0.9)
    tracker = DoaTracker(SPACING, FS)
    found_s = None
    for i in range(0, x.shape[0] - BLOCK + 1, BLOCK):
        est = tracker.step(x[i:i + BLOCK], voiced=True)
        t_s = (i + BLOCK) / FS
        second = tracker.second.tau_s
        if found_s is None and t_s > 1.0 and second is not None \
                and abs(second * FS + 4.0) < 0.5:
            found_s = t_s
    assert found_s is not None and found_s - 1.0 <= 0.15
    assert est.tau_s * FS == pytest.approx(3.0, abs=0.3)


def _room_two(rt60_s: float, seed: int, snr_db: float = 20.0) -> np.ndarray:
    """``speech_like`` from +30 deg for 1.3 s and from -40 deg from 1 s to 2.5 s (an overlap
    of 0.3 s) in a 6 x 5 x 3 m shoebox, talkers 1.5 m from the pair, all at 1.2 m height."""
    pra = pytest.importorskip("pyroomacoustics")
    rng = np.random.default_rng(seed)
    dim = [6.0, 5.0, 3.0]
    centre = np.array([2.0, 2.5, 1.2])
    absorption, order = pra.inverse_sabine(rt60_s, dim)
    room = pra.ShoeBox(dim, fs=FS, materials=pra.Material(absorption), max_order=order)
    a, _ = speech_like(1.3, FS, rng)
    b, _ = speech_like(1.5, FS, rng)
    for az_deg, signal, delay_s in ((30.0, a, 0.0), (-40.0, b, 1.0)):
        az = math.radians(az_deg)
        room.add_source(centre + 1.5 * np.array([math.cos(az), math.sin(az), 0.0]),
                        signal=signal, delay=delay_s)
    room.add_microphone_array(np.array([[centre[0]] * 2,
                                        [centre[1] + SPACING / 2, centre[1] - SPACING / 2],
                                        [centre[2]] * 2]))
    room.simulate()
    x = room.mic_array.signals.T[: int(2.5 * FS)]
    power = np.mean(x[: int(0.9 * FS)] ** 2)
    return x + rng.standard_normal(x.shape) * math.sqrt(power / 10 ** (snr_db / 10))


@pytest.mark.slow  # seven simulated reverberant rooms (~27 s on a loaded machine)
def test_a_talker_who_begins_in_an_overlap_is_reported_sooner_in_a_room() -> None:
    """In reverberant rooms, a talker who begins while the last one still talks is reported
    sooner with the second track than by the accumulated evidence turning over alone."""
    rooms = [_room_two(rt60, seed) for rt60, seed in
             [(0.6, 1), (0.6, 2), (0.4, 3), (0.4, 0), (0.6, 4), (0.4, 5), (0.6, 6)]]
    with_second = [reached_s(x, SPACING, -40.0, 1.0, True) for x in rooms]
    without = [reached_s(x, SPACING, -40.0, 1.0, False) for x in rooms]
    assert all(w <= o for w, o in zip(with_second, without))
    assert sum(with_second) <= sum(without) - 0.3  # measured: 0.40 s sooner in all


@pytest.mark.parametrize(("rt60", "snr", "azimuth"), [
    (0.3, 10.0, -45.0), (0.3, 30.0, 60.0), (0.6, 10.0, 20.0), (0.6, 30.0, -45.0),
])
def test_a_single_talker_in_a_room_is_not_taken_over_by_its_echoes(
        rt60: float, snr: float, azimuth: float) -> None:
    x = pra_room(rt60, snr, azimuth, 0, 1.5, 3.0)
    vad = VoiceActivityDetector(FS, block_s=BLOCK / FS)
    tracker = DoaTracker(SPACING, FS)
    for i in range(0, x.shape[0] - BLOCK + 1, BLOCK):
        tracker.step(x[i:i + BLOCK], vad.step(x[i:i + BLOCK]).voiced)
    assert tracker.takeovers == 0


def test_the_second_track_forgets_and_waits_for_a_report() -> None:
    """Nothing reported yet: no second talker; frames away from the report are its
    evidence, which a reset forgets."""
    search = DoaTracker(SPACING, FS).search
    bins = search.bins.size
    second = SecondTalker(bins, FS, 0.008)
    weighted = np.ones((3, bins), dtype=complex)
    lags = np.full(3, -4.0 / FS)
    coherence = np.full(3, 0.9)
    share = np.full(3, 0.5)
    assert not second.step(3, weighted, lags, coherence, share, None, search)
    assert second.tau_s is None and second.evidence.abs == 0
    second.step(3, weighted, lags, coherence, share, 3.0 / FS, search)
    assert second.evidence.abs > 0 and second.tau_s is not None
    second.step(3, weighted, lags, coherence, share, 3.0 / FS, search)
    assert second.evidence.n == pytest.approx(2.0 * (1 + 0.96 + 0.96 ** 2), rel=0.1)
    second.reset()
    assert second.evidence.abs == 0 and second.tau_s is None


def test_recent_frames_are_the_last_ones_aged_as_a_running_list_would_be() -> None:
    """The second talker's recent frames, rows of an array shifted in place, equal the last
    ``_keep`` frames each aged by every block's decay, and the takeover rule reads the array
    as it reads the list of tuples."""
    from collections import deque

    from perception.doa_lag import lag_search

    rng = np.random.default_rng(6)
    search = lag_search(512, FS, SPACING / 343.0, (200.0, 7800.0))
    second = SecondTalker(search.bins.size, FS, 0.008)
    plain: deque[tuple[float, float, float, float]] = deque(maxlen=second._keep)
    for block in range(120):
        k = int(rng.integers(0, 3)) if block % 17 else 3 * second._keep // 2  # > _keep
        decay = second._forget ** k
        plain = deque(((lag, c, w * decay, a * decay) for lag, c, w, a in plain),
                      maxlen=second._keep)
        lags = rng.integers(-6, 7, k) / FS
        coherence = rng.random(k)
        weighted = rng.standard_normal((k, search.bins.size)) + 0j
        share = rng.random(k)
        second.step(k, weighted, lags, coherence, share, 0.0, search)
        if k:
            ages = second._forget ** np.arange(k - 1, -1, -1)
            mass = np.abs(weighted).sum(axis=1)
            plain.extend(zip(lags.tolist(), coherence.tolist(), (ages * mass).tolist(),
                             ages.tolist()))
        held = second._frames[:second._held]
        assert np.array_equal(held, np.array(plain).reshape(-1, 4))
        for tau in (-4.0 / FS, 3.0 / FS):
            assert takes_over(held, tau, 0.0, FS, min_frames=1.0) == takes_over(
                list(plain), tau, 0.0, FS, min_frames=1.0)


def test_age_factors_are_the_powers_of_the_forgetting_and_read_only() -> None:
    """The shared age factors of a block's frames are exactly forget^(k-1) ... 1."""
    from perception.doa_evidence import age_factors

    for forget in (math.exp(-0.008 / 0.4), math.exp(-0.008 / 0.2)):
        for k in range(0, 9):
            ages = age_factors(forget, k)
            assert np.array_equal(ages, forget ** np.arange(k - 1, -1, -1))
            assert not ages.flags.writeable
