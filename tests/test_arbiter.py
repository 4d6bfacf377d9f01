"""The arbiter on scripted persons: speakers, dwell and hysteresis, glances, modes, exhibits."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import pytest

from attention.arbiter import VOICING_S, Arbiter
from config import RobotConfig, load_config


@dataclass(frozen=True)
class Person:
    """A person estimate as the belief gives it (the fields the arbiter reads)."""

    track_id: int
    position_m: tuple[float, float, float]
    status: str = "confirmed"
    speaking: bool = False
    first_seen_s: float = 0.0
    last_seen_s: float = 1e9
    unseen_speaker: bool = False
    voice_onset_s: float = -math.inf
    last_voice_s: float = -math.inf
    mouth_only: bool = False
    velocity_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    covariance: tuple[tuple[float, float, float], ...] = ((0.01, 0.0, 0.0), (0.0, 0.01, 0.0),
                                                          (0.0, 0.0, 0.01))


def talking(person: Person, onset_s: float, now_s: float) -> Person:
    """``person`` speaking since ``onset_s``, heard last at ``now_s``."""
    return replace(person, speaking=True, voice_onset_s=onset_s, last_voice_s=now_s)


def arbiter(**arbiter_settings) -> Arbiter:
    cfg = load_config()
    settings = replace(cfg.attention.arbiter, explain_every_s=0.0, **arbiter_settings)
    return Arbiter(replace(cfg, attention=replace(cfg.attention, arbiter=settings)))


def run(arb: Arbiter, people, t0: float, t1: float, dt: float = 0.08):
    out = []
    t = t0
    while t < t1:
        out.append((t, arb.step(t, people(t) if callable(people) else people)))
        t += dt
    return out


A = Person(1, (1.5, 0.5, 1.5))
B = Person(2, (1.8, -0.6, 1.5))


def test_focus_goes_to_the_speaker_within_a_second() -> None:
    arb = arbiter(glance_after_s=100.0)
    run(arb, [A, B], 0.0, 5.0)
    first = arb.focus
    other = B if first == A.track_id else A
    speaker = replace(other, speaking=True)
    quiet = A if other is B else B
    steps = run(arb, [quiet, speaker], 5.0, 7.0)
    switched = next(t for t, d in steps if d.gaze.track_id == speaker.track_id)
    assert switched - 5.0 <= 1.0
    assert steps[-1][1].gaze.reason == "speaking"


def test_dwell_and_hysteresis_hold_the_focus() -> None:
    arb = arbiter(glance_after_s=100.0)
    run(arb, [A], 0.0, 3.0)
    speaker_b = replace(B, speaking=True)
    run(arb, [A, speaker_b], 3.0, 3.1)
    assert arb.focus == 2 and arb.focus_since_s == pytest.approx(3.0)
    # B's speech took the focus; after it, a closer, newer person is more important, but
    # the focus dwells 1.5 s first
    arb = arbiter(glance_after_s=100.0, weight_neglect=0.0)
    run(arb, [A], 0.0, 3.0)
    run(arb, lambda t: [A, talking(B, 3.0, t)], 3.0, 3.2)
    since = arb.focus_since_s
    assert arb.focus == 2 and 3.0 <= since < 3.2
    c = Person(3, (0.8, 0.1, 1.5), first_seen_s=3.2)
    steps = run(arb, [A, B, c], 3.2, 6.0)
    assert {d.focus_id for t, d in steps if t < since + 1.5 - 1e-9} == {2}
    assert steps[-1][1].focus_id == 3
    # within the hysteresis nobody takes over
    arb = arbiter(glance_after_s=100.0, weight_neglect=0.0, weight_new=0.0, hysteresis=0.5)
    far = Person(5, (3.0, 0.0, 0.94))  # at head height: proximity 1/(1+d) = 0.25
    run(arb, [far], 0.0, 3.0)
    nearer = Person(6, (0.9, 0.0, 0.94), first_seen_s=3.0)  # 0.53: +0.28 < hysteresis
    assert all(d.focus_id == 5 for _, d in run(arb, [far, nearer], 3.0, 8.0))
    close = Person(7, (0.1, 0.0, 0.94), first_seen_s=8.0)  # 0.91: +0.66 > hysteresis
    assert run(arb, [far, nearer, close], 8.0, 8.2)[-1][1].focus_id == 7


def test_glances_at_the_configured_rate() -> None:
    arb = arbiter(glance_after_s=2.0, glance_s=0.6, weight_neglect=0.0)
    steps = run(arb, [A, B], 0.0, 30.0)  # nobody speaks; A, nearer, keeps the focus
    glances = [t for (t, d), (_, prev) in zip(steps[1:], steps) if d.gaze.reason == "glance"
               and prev.gaze.reason != "glance"]
    assert 6 <= len(glances) <= 12  # one every ~ dwell + glance_after + glance
    lengths = []
    run_len = 0
    for _, d in steps:
        if d.gaze.reason == "glance":
            run_len += 1
        elif run_len:
            lengths.append(run_len * 0.08)
            run_len = 0
    assert all(0.5 <= length <= 0.8 for length in lengths)
    assert all(d.focus_id == 1 for _, d in steps[5:])


def test_engaged_mode_never_switches_nor_glances() -> None:
    arb = arbiter(mode="engaged", glance_after_s=1.0)
    run(arb, [A], 0.0, 2.0)
    steps = run(arb, [A, replace(B, speaking=True)], 2.0, 10.0)
    assert all(d.gaze.track_id == 1 for _, d in steps)


def test_unengaged_mode_follows_any_stimulus() -> None:
    arb = arbiter(mode="unengaged", glance_after_s=100.0)
    run(arb, [A, B], 0.0, 0.5)
    before = arb.focus
    other = B if before == 1 else A
    steps = run(arb, [A if other is B else B, replace(other, speaking=True)], 0.5, 0.7)
    assert steps[0][1].focus_id == other.track_id


def test_unseen_speaker_takes_the_gaze() -> None:
    arb = arbiter()
    run(arb, [A], 0.0, 3.0)
    voice = Person(9, (0.5, 2.0, 1.6), status="tentative", speaking=True, first_seen_s=3.0,
                   last_seen_s=-1.0, unseen_speaker=True)
    steps = run(arb, [A, voice], 3.0, 4.0)
    assert steps[-1][1].gaze.track_id == 9 and steps[-1][1].gaze.reason == "unseen speaker"


def test_explaining_an_exhibit_points_and_names(cfg: RobotConfig) -> None:
    arb = arbiter(explain_s=2.0)
    run(arb, [A], 0.0, 2.0)
    arb.explain("poster")
    steps = run(arb, [A], 2.0, 5.0)
    said = [d.utterance for _, d in steps if d.utterance is not None]
    assert [u.text for u in said] == ["This is the poster."]
    during = [d for t, d in steps if t < 3.9]
    assert all(d.gaze.kind == "exhibit" and d.pointing is not None for d in during)
    poster = next(e for e in cfg.exhibits if e.name == "poster")
    assert during[0].pointing.arm == "right" and during[0].gaze.position_m == poster.position_m
    after = steps[-1][1]
    assert after.gaze.kind == "person" and after.pointing is None
    with pytest.raises(ValueError):
        arb.explain("statue")


def test_exhibits_are_explained_now_and_then() -> None:
    arb = arbiter()
    arb = Arbiter(replace(arb.cfg, attention=replace(
        arb.cfg.attention, arbiter=replace(arb.p, explain_every_s=10.0, explain_s=2.0))))
    steps = run(arb, [A], 0.0, 40.0)
    said = [d.utterance.exhibit for _, d in steps if d.utterance is not None]
    assert len(said) == 3 and len(set(said)) == 3  # each exhibit in turn


def test_nobody_looks_ahead() -> None:
    d = arbiter().step(0.0, [])
    assert d.gaze.kind == "idle" and d.gaze.position_m[0] > 1.0


def test_people_who_came_and_went_are_forgotten() -> None:
    arb = arbiter(glance_after_s=100.0)
    for k in range(300):  # one passer-by after another, each looked at, then gone
        run(arb, [replace(A, track_id=10 + k, first_seen_s=k * 0.4)], k * 0.4, (k + 1) * 0.4)
    assert arb.focus == 309
    assert len(arb.last_attended) <= 2 + 16  # bounded by the people present, not the past


def test_the_gaze_stays_on_a_visible_speaker_without_glances() -> None:
    """While A speaks, neither a nearer, newer person, nor an unseen voice that began
    earlier, nor the urge to glance takes the gaze away."""
    arb = arbiter(glance_after_s=1.0, glance_s=0.5)
    near = Person(3, (0.7, -0.2, 1.5), first_seen_s=2.0)
    voice = Person(9, (0.5, 2.0, 1.6), status="tentative", first_seen_s=0.5, last_seen_s=-1.0,
                   unseen_speaker=True)

    def people(t: float) -> list:
        speaking = t < 10.0
        return [talking(A, 1.0, t) if speaking else A, B, near,
                talking(voice, 0.5, t) if speaking else voice]

    steps = run(arb, people, 1.0, 14.0)
    during = [d for t, d in steps if 1.2 <= t < 10.0]
    assert all(d.gaze.track_id == 1 and d.gaze.reason == "speaking" for d in during)
    # in the pause the gaze goes round the others again
    assert any(d.gaze.track_id != 1 for t, d in steps if t >= 10.0)
    # the watchful profile glances while A speaks too, and A keeps the focus
    arb = arbiter(glance_after_s=1.0, glance_s=0.5, glance_during_speech=True)
    steps = run(arb, people, 1.0, 10.0)
    during = [d for t, d in steps if 1.2 <= t < 10.0]
    assert {d.gaze.track_id for d in during if d.gaze.reason == "glance"} >= {2, 3}
    assert all(d.focus_id == 1 for d in during)


def test_an_unseen_voice_has_the_floor_only_while_no_visible_person_speaks() -> None:
    arb = arbiter(glance_after_s=100.0)
    voice = Person(9, (0.5, 2.0, 1.6), status="tentative", first_seen_s=0.0, last_seen_s=-1.0,
                   unseen_speaker=True)
    steps = run(arb, lambda t: [A, talking(voice, 0.0, t)], 0.0, 1.0)
    assert steps[-1][1].gaze.track_id == 9
    steps = run(arb, lambda t: [talking(A, 1.0, t), talking(voice, 0.0, t)], 1.0, 2.0)
    assert steps[-1][1].gaze.track_id == 1 and steps[-1][1].gaze.reason == "speaking"


def test_a_few_blocks_on_a_visible_face_do_not_take_the_floor_from_a_voice_that_lasted(
) -> None:
    """An unseen voice has spoken for a second; a visible face is marked speaking for 40 ms
    (its mouth, say, or a stray block): the gaze stays with the voice. Once the face's
    speech has lasted the confirm time, the visible speaker comes first."""
    arb = arbiter(glance_after_s=100.0)
    voice = Person(9, (0.5, 2.0, 1.6), status="tentative", first_seen_s=0.0, last_seen_s=-1.0,
                   unseen_speaker=True)
    confirm = arb.p.speaker_confirm_s
    run(arb, lambda t: [A, talking(voice, 0.0, t)], 0.0, 1.0)
    blip = replace(A, speaking=True, voice_onset_s=1.0, last_voice_s=1.04)
    steps = run(arb, lambda t: [blip, talking(voice, 0.0, t)], 1.04, 1.3)
    assert all(d.gaze.track_id == 9 for _, d in steps)
    steps = run(arb, lambda t: [talking(A, 1.3, t), talking(voice, 0.0, t)], 1.3, 1.8)
    taken = next(t for t, d in steps if d.gaze.track_id == 1)
    assert taken >= 1.3 + confirm - 1e-9 and steps[-1][1].gaze.reason == "speaking"


def test_a_new_speaker_takes_the_gaze_at_once() -> None:
    """B starts to speak while A still talks: once B's speech has lasted
    ``speaker_confirm_s`` the gaze goes to B, with no dwell; a blip shorter than that does
    not take it."""
    arb = arbiter(glance_after_s=100.0)
    confirm = arb.p.speaker_confirm_s
    run(arb, lambda t: [talking(A, 0.0, t), B], 0.0, 3.0)
    assert arb.focus == 1
    blip = run(arb, lambda t: [talking(A, 0.0, t), talking(B, 3.0, 3.0)], 3.0, 4.0)
    assert all(d.gaze.track_id == 1 for _, d in blip)
    steps = run(arb, lambda t: [talking(A, 0.0, t), talking(B, 4.0, t)], 4.0, 5.0)
    first = next(t for t, d in steps if d.gaze.track_id == 2)
    assert first - 4.0 <= confirm + 0.08 + 1e-9  # within one arbiter period of confirmation
    assert all(d.gaze.track_id == 2 for t, d in steps if t > first)


def test_a_run_only_a_moving_mouth_credits_takes_the_floor_after_the_mouth_confirm_time(
) -> None:
    """B is marked speaking while A's voice fills the direction, for B's mouth alone: the
    gaze stays on A until B's run has lasted ``mouth_confirm_s`` (a still face's mouth can
    score like a talking one for a moment), then goes to B; once the voice's direction
    credits B too, the ordinary confirm time applies."""
    arb = arbiter(glance_after_s=100.0)
    mouth = arb.p.mouth_confirm_s
    assert mouth > arb.p.speaker_confirm_s
    run(arb, lambda t: [talking(A, 0.0, t), B], 0.0, 3.0)
    steps = run(arb, lambda t: [talking(A, 0.0, t), replace(talking(B, 3.0, t),
                                                             mouth_only=True)], 3.0, 4.0)
    first = next(t for t, d in steps if d.gaze.track_id == 2)
    assert 3.0 + mouth - 1e-9 <= first <= 3.0 + mouth + 0.08 + 1e-9
    arb = arbiter(glance_after_s=100.0)
    run(arb, lambda t: [talking(A, 0.0, t), B], 0.0, 3.0)
    steps = run(arb, lambda t: [talking(A, 0.0, t), talking(B, 3.0, t)], 3.0, 4.0)
    assert next(t for t, d in steps if d.gaze.track_id == 2) < 3.0 + mouth - 1e-9


def test_a_new_speaker_takes_the_floor_when_stamps_summed_in_blocks_fall_short() -> None:
    """Block stamps are sums of 20 ms: B's speech from 16.39 to 16.49 lasts a hair under
    0.1 s in floats, and still counts as having lasted ``speaker_confirm_s``."""
    arb = arbiter(glance_after_s=100.0, speaker_confirm_s=0.1)
    run(arb, lambda t: [talking(A, 0.0, t), B], 0.0, 3.0)
    onset, last = 16.38999999999974, 16.48999999999974  # two block centres of a run
    assert last - onset < 0.1
    d = arb.step(last + 0.02, [talking(A, 0.0, last), talking(B, onset, last)])
    assert d.gaze.track_id == 2 and d.gaze.reason == "speaking"


def test_an_unseen_voice_takes_the_floor_once_the_visible_speaker_has_stopped() -> None:
    """A's turn ended 0.2 s ago (A is still 'speaking' in the belief's hold): an unseen voice
    that begins now is heard, A is not, so the voice takes the gaze without waiting out the
    hold."""
    arb = arbiter(glance_after_s=100.0)
    voice = Person(9, (0.5, 2.0, 1.6), status="tentative", first_seen_s=3.0, last_seen_s=-1.0,
                   unseen_speaker=True)
    run(arb, lambda t: [talking(A, 0.0, t), B], 0.0, 3.0)
    ended = replace(talking(A, 0.0, 2.8), speaking=True)  # last heard at 2.8, held
    steps = run(arb, lambda t: [ended, B, talking(voice, 3.0, t)], 3.0, 3.6)
    first = next(t for t, d in steps if d.gaze.track_id == 9)
    assert first - 2.8 <= VOICING_S + 0.08 + 1e-9  # one period after A is no longer heard


def _bearing_deg(point, head) -> float:
    return math.degrees(math.atan2(point[1] - head[1], point[0] - head[0]))


def test_a_lost_person_is_searched_for_away_from_where_the_gaze_was_then_the_other_side(
) -> None:
    arb = arbiter(glance_after_s=100.0, weight_neglect=0.0)
    head = arb.head_m
    left = Person(1, (1.8, 0.6, 1.5))
    run(arb, [left], 0.0, 2.0)  # the gaze is on the left person
    spread = ((0.3, 0.0, 0.0), (0.0, 0.3, 0.0), (0.0, 0.0, 0.01))  # 0.55 m sd
    gone = Person(2, (1.6, -0.55, 1.45), status="lost", covariance=spread, last_seen_s=0.0,
                  first_seen_s=-10.0)
    steps = run(arb, [gone], 2.0, 6.0)  # the left person walked off; the other is lost
    looks = [(t, _bearing_deg(d.gaze.position_m, head)) for t, d in steps
             if d.gaze.track_id == 2]
    assert looks and all(d.gaze.reason == "search" for t, d in steps if d.gaze.track_id == 2)
    own = _bearing_deg(gone.position_m, head)
    t0, first = looks[0]
    # first to the right, away from the left person the cameras had in view ...
    assert first < own - 10.0
    # ... never so far that the lost person's own point leaves the wide camera's view ...
    half = math.degrees(0.5 * max(c.hfov_rad for c in arb.cfg.cameras))
    assert all(abs(b - own) <= half - 7.9 for _, b in looks)
    # ... then, a look later, to the other side; the looks stand still (no velocity)
    later = [b for t, b in looks if t0 + 1.05 <= t < t0 + 1.95]
    assert later and all(b > own + 10.0 for b in later)
    assert all(d.gaze.velocity_m_s == (0.0, 0.0, 0.0) for _, d in steps
               if d.gaze.track_id == 2)


def test_after_an_explanation_the_search_starts_away_from_the_exhibit() -> None:
    """The gaze was last on the exhibit, so the cameras covered the side towards it: a lost
    person is first looked for on the other side, and a search from before the explanation
    starts afresh."""
    arb = arbiter(glance_after_s=100.0, weight_neglect=0.0, explain_s=2.0)
    head = arb.head_m
    spread = ((0.3, 0.0, 0.0), (0.0, 0.3, 0.0), (0.0, 0.0, 0.01))
    gone = Person(2, (1.6, -0.55, 1.45), status="lost", covariance=spread, last_seen_s=0.0,
                  first_seen_s=-10.0)
    run(arb, [Person(1, (1.8, 0.6, 1.5))], 0.0, 2.0)  # the gaze on someone to the left
    run(arb, [gone], 2.0, 2.5)  # searched for: first to the right, away from that gaze
    arb.explain("poster")  # to the right of the lost person
    steps = run(arb, [gone], 2.5, 6.0)
    assert steps[0][1].gaze.kind == "exhibit"
    looks = [(t, _bearing_deg(d.gaze.position_m, head)) for t, d in steps
             if d.gaze.track_id == 2]
    assert looks and all(d.gaze.reason == "search" for _, d in steps if d.gaze.track_id == 2)
    own = _bearing_deg(gone.position_m, head)
    t0, first = looks[0]
    assert first > own + 10.0  # to the left, away from the poster
    later = [b for t, b in looks if t0 + 1.05 <= t < t0 + 1.95]  # a look from its own start
    assert later and all(b < own - 10.0 for b in later)


def test_a_person_seen_just_now_is_looked_at_not_searched_for() -> None:
    arb = arbiter(glance_after_s=100.0, weight_neglect=0.0)
    seen = Person(2, (1.6, -0.55, 1.45), last_seen_s=0.0)
    steps = run(arb, lambda t: [replace(seen, last_seen_s=t)], 0.0, 3.0)
    assert all(d.gaze.reason == "focus" and d.gaze.position_m == seen.position_m
               for _, d in steps)
    # unseen for over a second (out of view, say): searched for around its point
    steps = run(arb, [seen], 3.0, 4.0)
    assert {d.gaze.reason for _, d in steps} == {"search"}
