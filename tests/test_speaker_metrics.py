"""The speaker-attention figures: share of speech time on the speaker, onset to gaze, turns
away; and the world's turns as the simulation's summary counts them."""

from __future__ import annotations

import math

import pytest

from app.sim.voices import speech_turns
from app.sim.world import PersonSpec, WorldSpec
from attention.speaker_metrics import speaker_attention


def test_gaze_on_the_speaker_throughout() -> None:
    sa = speaker_attention([(0.0, "a")], [("a", 1.0, 4.0)], end_s=5.0)
    assert sa.share == pytest.approx(1.0)
    assert sa.speech_s == pytest.approx(2.5, abs=0.02)  # the first 0.5 s is left out
    assert sa.latencies_s == () and sa.away_s == ()


def test_latency_and_a_turn_away() -> None:
    log = [(0.0, "b"), (1.3, "a"), (2.5, "b"), (3.0, "a")]
    sa = speaker_attention(log, [("a", 1.0, 5.0)], end_s=5.0)
    assert sa.latencies_s == pytest.approx((0.3,), abs=0.011)
    assert sa.away_s == pytest.approx((0.5,), abs=0.011)
    assert sa.turns_away(0.3) == 1 and sa.turns_away(0.6) == 0
    assert sa.share == pytest.approx(3.0 / 3.5, abs=0.01)


def test_a_late_arrival_at_a_speaker_out_of_view_is_no_turn_away_from_a_visible_one() -> None:
    """b speaks from 1 s, out of view until 2 s: the gaze, on a until 2.2 s, was off the
    speaker 1.5-2.2 s, but turned away from a visible one only 2.0-2.2 s; a speaks again from
    3 s in view while the gaze is on b until 4 s: away 3.5-4.0 s."""
    log = [(0.0, "a"), (2.2, "b")]
    turns = [("b", 1.0, 3.0), ("a", 3.0, 5.0)]
    view = [(0.0, frozenset({"a"})), (2.0, frozenset({"a", "b"}))]
    log2 = [*log, (4.0, "a")]
    sa = speaker_attention(log2, turns, end_s=5.0, view_log=view)
    assert sa.away_s == pytest.approx((0.7, 0.5), abs=0.011)
    assert sa.away_visible_s == pytest.approx((0.2, 0.5), abs=0.011)
    assert sa.turns_away(0.3) == 2 and sa.turns_away_from_visible(0.3) == 1
    assert speaker_attention(log2, turns, end_s=5.0).away_visible_s == sa.away_s  # no log
    # nobody in view before the log's first entry
    late = speaker_attention(log2, turns, end_s=5.0, view_log=[(3.2, frozenset({"a"}))])
    assert late.away_visible_s == pytest.approx((0.5,), abs=0.011)


def test_overlapping_turns_count_either_speaker_and_a_never_reached_turn() -> None:
    log = [(0.0, "a"), (3.0, None)]
    turns = [("a", 0.0, 2.4), ("b", 1.5, 2.5), ("c", 3.5, 5.0)]
    sa = speaker_attention(log, turns, end_s=5.0)
    assert math.isinf(sa.latencies_s[-1])  # c never looked at
    # counted: 0.5-2.5 (a, then b past its first 0.5 s) and c 4.0-5.0 = 3.0 s; on a
    # speaker: 0.5-2.4, a speaking (and b with her from 1.5) = 1.9 s
    assert sa.share == pytest.approx(1.9 / 3.0, abs=0.01)


def test_turns_of_a_repeating_world() -> None:
    spec = WorldSpec("w", duration_s=10.0, people=(
        PersonSpec("a", ((0.0, 2.0, 0.0, 1.6),), speaking=((1.0, 3.0),)),
        PersonSpec("b", ((0.0, 2.0, 1.0, 1.6),), speaking=((4.0, 6.0),))))
    assert speech_turns(spec, 10.0, repeat=False) == [("a", 1.0, 3.0), ("b", 4.0, 6.0)]
    assert speech_turns(spec, 12.0, repeat=True)[-1] == ("a", 11.0, 13.0)
