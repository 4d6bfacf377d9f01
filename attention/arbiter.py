"""The attention arbiter: whom (or which exhibit) to look at, with hysteresis, a minimum dwell,
glances at the others, engagement modes, and exhibits explained now and then.

The speaker comes first: while someone speaks, the gaze is on the person who has the floor
(the visible speaker whose speech began last; an unseen voice only while no visible person
is heard), switching at once when another begins to speak, and there are no glances. In the
pauses, each step (every ``arbiter.period_s``) every person gets an importance from weighted
terms: speaking (strongest), proximity 1/(1 + distance), neglect (seconds since last attended,
capped at 10), newly appeared (decaying over 2 s) and in view (seen within 0.5 s). The
focus moves to the most important person when that person beats the focus by the hysteresis
after the minimum dwell; a new speaker needs only a third of the dwell. Modes, after NAOqi's
engagement modes: ``engaged`` keeps the focus until that person is gone and never glances;
``semi`` switches as above and glances; ``unengaged`` lets any stimulus take the focus at once.
A glance: a person not attended for ``glance_after_s`` is looked at for ``glance_s``, then the
gaze returns (``glance_during_speech``: while someone speaks too, as the first version did).
A search: a person the belief has lost (looked for where predicted and not found), or has
not seen for ``SEARCH_UNSEEN_S``, is looked for to either side of that point, as far as their
position's spread reaches but with the point kept in the widest camera's view, first away
from where the gaze had been (where the cameras would have seen them). An explanation: the
robot turns to an exhibit, points at it with the arm on its side and names it, for
``explain_s``; then it looks at people again.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from attention.records import Decision, GazeTarget, PointingTarget, Utterance
from config.schema import Exhibit, RobotConfig

NEW_PERSON_S = 2.0
IN_VIEW_S = 0.5
NEGLECT_CAP_S = 10.0
VOICING_S = 0.3  # a speaker heard this recently is speaking now, not just in the hold after
STAMP_TOLERANCE_S = 1e-6  # block stamps are sums of floats: 16.49 - 16.39 < 0.1
SEARCH_UNSEEN_S = 1.0  # a person unseen this long is searched for, not just looked at
SEARCH_LOOK_S = 1.0  # a search looks this long to one side, then to the other
SEARCH_SIGMAS = 1.5  # ... as far as this many sd of the position, across the line of sight
SEARCH_EDGE_RAD = math.radians(8.0)  # ... keeping the point this far inside the widest view


class PersonLike(Protocol):
    """What the arbiter reads of a person estimate (``attention.belief.PersonEstimate``)."""

    track_id: int
    position_m: tuple[float, float, float]
    status: str
    speaking: bool
    first_seen_s: float
    last_seen_s: float
    unseen_speaker: bool
    voice_onset_s: float
    last_voice_s: float
    mouth_only: bool
    velocity_m_s: tuple[float, float, float]
    covariance: tuple[tuple[float, float, float], ...]


@dataclass
class _Explaining:
    exhibit: Exhibit
    until_s: float
    arm: str


class Arbiter:
    """Chooses the gaze target, the pointing target and the utterances (a small state machine
    whose ``step`` takes the time and the belief's persons)."""

    def __init__(self, cfg: RobotConfig, head_m: tuple[float, float, float] | None = None) -> None:
        self.cfg = cfg
        self.p = cfg.attention.arbiter
        k = cfg.kinematics
        self.head_m = head_m or (0.0, 0.0, k.spine_offset_m[2] + k.neck_offset_m[2]
                                 + k.left_eye_offset_m[2])
        self.mode = self.p.mode
        self.focus: int | None = None
        self.focus_since_s = -math.inf
        self.last_attended: dict[int, float] = {}
        self.glance: tuple[int, float] | None = None  # (track id, until)
        self.explaining: _Explaining | None = None
        self._explain_next = -math.inf
        self._explained: dict[str, float] = {}
        self._requested: str | None = None
        self._started = False
        self._search: tuple[int, float, float] | None = None  # (track id, start, first side)
        widest = max((c.hfov_rad for c in cfg.cameras), default=0.0)
        self._max_search_rad = max(0.5 * widest - SEARCH_EDGE_RAD, 0.0)
        self._last_gaze_m: tuple[float, float, float] | None = None
        # (stamp, track id or None) each time the gaze moves to another person or to none:
        # run lengths, so it grows with the changes, not with the steps
        self.focus_log: list[tuple[float, int | None]] = []

    # --- requests -------------------------------------------------------------------------

    def explain(self, exhibit: str | None = None) -> None:
        """Ask for an explanation (of ``exhibit``, or of the one explained longest ago)."""
        names = [e.name for e in self.cfg.exhibits]
        if exhibit is not None and exhibit not in names:
            raise ValueError(f"no exhibit {exhibit!r} (have: {', '.join(names)})")
        if not names:
            raise ValueError("the config has no exhibits")
        self._requested = exhibit or min(names, key=lambda n: self._explained.get(n, -math.inf))

    def set_mode(self, mode: str) -> None:
        if mode not in ("engaged", "semi", "unengaged"):
            raise ValueError(f"unknown engagement mode {mode!r}")
        self.mode = mode

    # --- importance -----------------------------------------------------------------------

    def importance(self, person: PersonLike, t_s: float) -> float:
        p = self.p
        dx = [a - b for a, b in zip(person.position_m, self.head_m)]
        dist = math.sqrt(sum(d * d for d in dx))
        since = t_s - self.last_attended.get(person.track_id, person.first_seen_s)
        score = p.weight_speaking * float(person.speaking)
        score += p.weight_proximity / (1.0 + dist)
        score += p.weight_neglect * min(max(since, 0.0), NEGLECT_CAP_S)
        score += p.weight_new * math.exp(-max(t_s - person.first_seen_s, 0.0) / NEW_PERSON_S)
        score += p.weight_in_view * float(t_s - person.last_seen_s < IN_VIEW_S)
        return score

    # --- the step -------------------------------------------------------------------------

    def step(self, t_s: float, persons: Sequence[PersonLike]) -> Decision:
        """Decide for time ``t_s`` given the belief's persons (predicted to ``t_s``)."""
        if not self._started:
            self._started = True
            if self.p.explain_every_s > 0:
                self._explain_next = t_s + self.p.explain_every_s
        # tentative tracks count once they speak: a voice, or the face found where it was
        people = {q.track_id: q for q in persons
                  if q.status in ("confirmed", "lost") or q.unseen_speaker or q.speaking}
        if len(self.last_attended) > 2 * len(persons) + 16:  # forget the deleted tracks
            alive = {q.track_id for q in persons}
            self.last_attended = {i: t for i, t in self.last_attended.items() if i in alive}
        utterance = self._update_explaining(t_s)
        if self.explaining is not None:
            ex = self.explaining
            gaze = GazeTarget(t_s, ex.exhibit.position_m, "exhibit", ex.exhibit.name, "explain")
            pointing = PointingTarget(t_s, ex.exhibit.position_m, ex.exhibit.name, ex.arm)
            self._log_focus(t_s, None)
            self._search = None  # a search goes on afresh afterwards, from the exhibit's side
            self._last_gaze_m = ex.exhibit.position_m
            return Decision(gaze, pointing, utterance, self.focus)
        self._choose_focus(t_s, people)
        target_id, reason = self.focus, "focus"
        if self.focus is not None:
            if people[self.focus].unseen_speaker:
                reason = "unseen speaker"
            elif people[self.focus].speaking:
                reason = "speaking"
            glance = self._glance(t_s, people)
            if glance is not None:
                target_id, reason = glance, "glance"
        if target_id is None:
            ahead = (self.head_m[0] + 2.0, self.head_m[1], self.head_m[2])
            self._log_focus(t_s, None)
            self._search = None
            self._last_gaze_m = ahead
            return Decision(GazeTarget(t_s, ahead, "idle", "", "nobody"), None, utterance, None)
        self.last_attended[target_id] = t_s
        person = people[target_id]
        self._log_focus(t_s, target_id)
        point, velocity = tuple(person.position_m), tuple(person.velocity_m_s)
        if not person.speaking and not person.unseen_speaker and (
                person.status == "lost" or t_s - person.last_seen_s > SEARCH_UNSEEN_S):
            point, velocity, reason = self._search_point(t_s, person), (0.0, 0.0, 0.0), "search"
        else:
            self._search = None
        self._last_gaze_m = point  # type: ignore[assignment]
        gaze = GazeTarget(t_s, point, "person", str(target_id), reason,  # type: ignore[arg-type]
                          target_id, velocity)  # type: ignore[arg-type]
        return Decision(gaze, None, utterance, self.focus)

    def _search_point(self, t_s: float, person: PersonLike) -> tuple[float, float, float]:
        """Where to look for a lost ``person``: their position turned about the head to one
        side, then the other, every ``SEARCH_LOOK_S``, by the bearing that ``SEARCH_SIGMAS``
        sd of their horizontal spread make at their distance (at most half the widest view
        less ``SEARCH_EDGE_RAD``: the point itself stays in view). The first side is away from
        the previous gaze: the person was not found on the side the cameras covered."""
        hx, hy, _ = self.head_m
        px, py, pz = person.position_m
        dx, dy = px - hx, py - hy
        bearing, dist = math.atan2(dy, dx), math.hypot(dx, dy)
        if self._search is None or self._search[0] != person.track_id:
            side = 1.0
            if self._last_gaze_m is not None:
                before = math.atan2(self._last_gaze_m[1] - hy, self._last_gaze_m[0] - hx)
                turn = math.remainder(bearing - before, math.tau)
                side = -1.0 if turn < 0.0 else 1.0
            self._search = (person.track_id, t_s, side)
        _, start_s, side = self._search
        if int((t_s - start_s) / SEARCH_LOOK_S) % 2 == 1:
            side = -side
        c = person.covariance
        # the position's variance across the line of sight (unit vector (-sin, cos))
        s, k = math.sin(bearing), math.cos(bearing)
        across = c[0][0] * s * s - 2.0 * c[0][1] * s * k + c[1][1] * k * k
        offset = min(math.atan2(SEARCH_SIGMAS * math.sqrt(max(across, 0.0)), max(dist, 0.1)),
                     self._max_search_rad)
        look = bearing + side * offset
        return (hx + dist * math.cos(look), hy + dist * math.sin(look), pz)

    def _log_focus(self, t_s: float, track_id: int | None) -> None:
        """Log the gaze's person (None: nobody or an exhibit) if it differs from the last."""
        if not self.focus_log or self.focus_log[-1][1] != track_id:
            self.focus_log.append((t_s, track_id))

    def _floor(self, t_s: float, people: dict[int, PersonLike]) -> PersonLike | None:
        """Who has the floor: among the speaking people (those heard within ``VOICING_S``
        first, and of them those whose speech has lasted ``speaker_confirm_s``; then the
        visible ones if any, an unseen voice only if none), the one whose speech began last,
        counted once it has lasted ``speaker_confirm_s`` (``mouth_confirm_s`` for a run only
        a moving mouth credits: a still face's mouth can score like a talking one for a
        moment); the focus keeps it unless another began later. A visible face marked
        speaking for a few blocks (by its mouth, say) does not take the floor from a voice
        that has lasted."""
        speakers = [q for q in people.values() if q.speaking]
        if not speakers:
            return None

        def lasted(q: PersonLike) -> bool:
            """Speech that has lasted the confirm time (a person known to speak but with no
            times counts as lasted)."""
            if not math.isfinite(q.last_voice_s):
                return True
            confirm = self.p.mouth_confirm_s if q.mouth_only else self.p.speaker_confirm_s
            return q.last_voice_s - q.voice_onset_s + STAMP_TOLERANCE_S >= confirm

        # heard just now; a person known to speak but with no times counts as heard now
        voicing = [q for q in speakers
                   if not math.isfinite(q.last_voice_s) or t_s - q.last_voice_s <= VOICING_S]
        settled = [q for q in voicing if lasted(q)]
        pool = ([q for q in settled if not q.unseen_speaker] or settled
                or [q for q in voicing if not q.unseen_speaker] or voicing
                or [q for q in speakers if not q.unseen_speaker] or speakers)

        def onset(q: PersonLike) -> float:
            established = math.isfinite(q.last_voice_s) and lasted(q)
            return q.voice_onset_s if established else -math.inf

        latest = max(pool, key=lambda q: (onset(q), self.importance(q, t_s)))
        focus = people.get(self.focus) if self.focus is not None else None
        if focus is not None and focus in pool and onset(latest) <= onset(focus):
            return focus
        return latest

    def _choose_focus(self, t_s: float, people: dict[int, PersonLike]) -> None:
        if self.focus is not None and self.focus not in people:
            self.focus = None  # the focus is gone (deleted)
        if not people:
            return
        speaker = self._floor(t_s, people) if self.mode != "engaged" else None
        if speaker is not None:  # the speaker first, at once: no dwell, no hysteresis
            if speaker.track_id != self.focus:
                self._set_focus(speaker.track_id, t_s)
            return
        scores = {i: self.importance(q, t_s) for i, q in people.items()}
        best = max(scores, key=scores.__getitem__)
        if self.focus is None:
            self._set_focus(best, t_s)
            return
        if best == self.focus or self.mode == "engaged":
            return
        dwell = t_s - self.focus_since_s
        margin = scores[best] - scores[self.focus]
        if self.mode == "unengaged":
            switch = margin > 0.0
        else:
            new_speaker = people[best].speaking and not people[self.focus].speaking
            need = self.p.min_dwell_s / 3.0 if new_speaker else self.p.min_dwell_s
            switch = dwell >= need and margin > self.p.hysteresis
        if switch:
            self._set_focus(best, t_s)

    def _set_focus(self, track_id: int, t_s: float) -> None:
        self.focus = track_id
        self.focus_since_s = t_s
        self.glance = None

    def _glance(self, t_s: float, people: dict[int, PersonLike]) -> int | None:
        if self.mode == "engaged":
            return None
        if not self.p.glance_during_speech and any(q.speaking for q in people.values()):
            # glances only in pauses of speech
            if self.glance is not None:
                self._end_glance(t_s)
            return None
        if self.glance is not None:
            who, until = self.glance
            if t_s < until and who in people:
                return who
            self._end_glance(t_s)
            return None
        if t_s - self.focus_since_s < self.p.min_dwell_s:
            return None
        waiting = [i for i in people if i != self.focus and people[i].status == "confirmed"
                   and t_s - self.last_attended.get(i, people[i].first_seen_s)
                   >= self.p.glance_after_s]
        if not waiting:
            return None
        who = min(waiting, key=lambda i: self.last_attended.get(i, people[i].first_seen_s))
        self.glance = (who, t_s + self.p.glance_s)
        return who

    def _end_glance(self, t_s: float) -> None:
        """The glance is over: the gaze is back on the focus, attended now."""
        self.glance = None
        self.last_attended[self.focus] = t_s  # type: ignore[index]

    def _update_explaining(self, t_s: float) -> Utterance | None:
        if self.explaining is not None and t_s >= self.explaining.until_s:
            self.explaining = None
            self.focus_since_s = t_s  # people again, with a fresh dwell
        if self.explaining is not None or not self.cfg.exhibits:
            return None
        name = self._requested
        due = self.p.explain_every_s > 0 and t_s >= self._explain_next
        if name is None and due and self.mode != "engaged":
            name = min((e.name for e in self.cfg.exhibits),
                       key=lambda n: self._explained.get(n, -math.inf))
        if name is None:
            return None
        self._requested = None
        exhibit = next(e for e in self.cfg.exhibits if e.name == name)
        arm = "left" if exhibit.position_m[1] >= 0.0 else "right"
        self.explaining = _Explaining(exhibit, t_s + self.p.explain_s, arm)
        self._explained[name] = t_s
        if self.p.explain_every_s > 0:
            self._explain_next = t_s + self.p.explain_s + self.p.explain_every_s
        return Utterance(t_s, f"This is the {exhibit.name}.", exhibit.name)
