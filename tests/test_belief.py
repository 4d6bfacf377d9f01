"""The multi-person belief: views, measurement models, association, life cycle, speakers,
and robustness to bad, late and out-of-order measurements."""

from __future__ import annotations

import dataclasses
import math
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.sim.scenarios import LOOK_UP, microphone_pose, sound_measurement
from attention.association import assign, gate_threshold, greedy_assign
from attention.belief import Belief, PersonEstimate
from attention.gating import face_gating
from attention.measurement_models import (
    cone_hx,
    cone_jacobian,
    face_hx,
    face_jacobian,
    face_residual,
)
from attention.track import Track, transition
from attention.visibility import CameraView, camera_view
from config import load_config
from gaze.kinematics import GazeAngles
from perception.measurements import FaceMeasurement, SoundMeasurement

CFG = load_config()
# the life-cycle tests count hits: their faces (score 0.9) do not confirm on the first one
SETTINGS = dataclasses.replace(CFG.attention.belief, confirm_score_first=1.0)
DT = 0.05


def face(point, origin, stamp_s: float, camera: str = "wide", sigma_rad: float = 0.004,
         rel_range: float = 0.128, noise: tuple[float, float, float] = (0.0, 0.0, 0.0)
         ) -> FaceMeasurement:
    """The face at ``point`` seen from ``origin`` (optionally displaced by ``noise`` in
    azimuth, elevation and range), with perception's kind of covariance."""
    d = np.asarray(point, dtype=float) - np.asarray(origin, dtype=float)
    rng = float(np.linalg.norm(d))
    az = math.atan2(d[1], d[0]) + noise[0]
    el = math.atan2(d[2], math.hypot(d[0], d[1])) + noise[1]
    s_r = rel_range * rng
    cov = ((sigma_rad**2, 0.0, 0.0), (0.0, sigma_rad**2, 0.0), (0.0, 0.0, s_r**2))
    return FaceMeasurement(stamp_s, camera, az, el, rng + noise[2], cov,
                           tuple(float(v) for v in origin), 0.9, (0.0, 0.0, 30.0, 30.0))


def wide(t_s: float, angles: GazeAngles = LOOK_UP) -> CameraView:
    return camera_view(CFG, "wide", angles, t_s)


def see(belief: Belief, point, t_s: float, angles: GazeAngles = LOOK_UP) -> None:
    """One batch of the wide camera with the face at ``point`` in it."""
    v = wide(t_s, angles)
    belief.update_faces(t_s, [face(point, v.origin_m, t_s)], [v])


def miss(belief: Belief, t_s: float, angles: GazeAngles = LOOK_UP) -> None:
    """One batch of the wide camera that found no face."""
    belief.update_faces(t_s, [], [wide(t_s, angles)])


def confirmed_at(point, n: int = 5) -> tuple[Belief, float]:
    b = Belief(SETTINGS)
    t = 0.0
    for k in range(n):
        t = k * DT
        see(b, point, t)
    return b, t


def assert_healthy(b: Belief) -> None:
    for tr in b._tracks:
        assert np.isfinite(tr.kf.x).all()
        assert np.isfinite(tr.kf.P).all()
        np.linalg.cholesky(tr.kf.P)
    for p in b.persons(b.t_s if math.isfinite(b.t_s) else 0.0):
        assert all(math.isfinite(v) for v in p.position_m + p.velocity_m_s)


AHEAD = (2.5, 0.2, 1.65)


# --- views -----------------------------------------------------------------------------

def test_camera_view_frustum_and_range() -> None:
    v = wide(0.0, GazeAngles())
    o = np.asarray(v.origin_m)
    assert v.hfov_rad == pytest.approx(CFG.camera("wide").hfov_rad)
    w, h = CFG.camera("wide").resolution_px
    fx = 0.5 * w / math.tan(0.5 * v.hfov_rad)
    assert v.vfov_rad == pytest.approx(2 * math.atan(0.5 * h / fx))
    assert v.sees(o + (3.0, 0.0, 0.0))
    edge = 3.0 * math.tan(0.5 * v.hfov_rad)  # half the view's width 3 m ahead
    margin = SETTINGS.view_margin_m  # a face centred nearer the side is cut off: not seen
    assert margin > 0.0
    assert v.sees(o + (3.0, edge - margin - 0.01, 0.0))
    assert not v.sees(o + (3.0, edge - margin + 0.01, 0.0))
    assert not v.sees(o + (3.0, 0.0, 3.0 * math.tan(0.5 * v.vfov_rad) - margin + 0.01))
    assert not v.sees(o + (3.0, 3.0 * math.tan(0.5 * v.hfov_rad) * 1.01, 0.0))
    assert not v.sees(o + (3.0, 0.0, 3.0 * math.tan(0.5 * v.vfov_rad) * 1.01))
    assert not v.sees(o + (-3.0, 0.0, 0.0))
    assert not v.sees(o + (SETTINGS.max_view_range_m + 0.1, 0.0, 0.0))
    turned = wide(0.0, GazeAngles(neck_yaw_rad=0.5))
    assert turned.sees(turned.origin_m + np.array([3 * math.cos(0.9), 3 * math.sin(0.9), 0.0]))
    assert not v.sees(o + np.array([3 * math.cos(0.9), 3 * math.sin(0.9), 0.0]))
    pts = np.random.default_rng(0).uniform(-6, 6, (500, 3)) + o
    assert list(v.sees_many(pts)) == [v.sees(p) for p in pts]
    assert not v.sees_many(np.array([[np.nan, 0.0, 0.0]]))[0]


# --- measurement models ----------------------------------------------------------------

def _numeric_jacobian(f, x: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    cols = []
    for k in range(len(x)):
        dx = np.zeros_like(x)
        dx[k] = eps
        cols.append((f(x + dx) - f(x - dx)) / (2 * eps))
    return np.column_stack(cols)


def test_face_and_cone_jacobians_match_numerical_derivatives() -> None:
    x = np.array([2.1, 0.7, 1.7, 0.3, -0.2, 0.0])
    o = (0.08, 0.03, 0.94)
    axis = (0.0, 1.0, 0.0)
    assert np.allclose(face_jacobian(x, o), _numeric_jacobian(lambda s: face_hx(s, o), x),
                       atol=1e-6)
    assert np.allclose(cone_jacobian(x, o, axis),
                       _numeric_jacobian(lambda s: cone_hx(s, o, axis), x), atol=1e-6)


def test_cone_angle_is_the_same_front_and_back() -> None:
    """The pair cannot tell front from back: mirrored in the plane of the axis and the
    vertical, a source gives the same cone angle (so an update agrees with either)."""
    o = (0.0, 0.0, 1.0)
    axis = (0.0, 1.0, 0.0)
    front = np.array([1.5, 0.8, 1.9, 0, 0, 0])
    back = np.array([-1.5, 0.8, 1.9, 0, 0, 0])
    assert cone_hx(front, o, axis)[0] == pytest.approx(cone_hx(back, o, axis)[0])
    above = np.array([1.5 * math.cos(0.5), 1.5 * math.sin(0.5), 2.0, 0, 0, 0])
    # a mouth above the pair has a smaller cone angle than its azimuth
    assert cone_hx(above, o, axis)[0] < 0.5 - 0.05


def test_face_residual_wraps_angles() -> None:
    y = face_residual(np.array([math.pi - 0.01, 0.1, 2.0]), np.array([-math.pi + 0.01, 0.1, 2.5]))
    assert y == pytest.approx([-0.02, 0.0, -0.5])


@given(dt1=st.floats(0.001, 3.0), dt2=st.floats(0.001, 3.0))
@settings(max_examples=50, deadline=None)
def test_process_noise_does_not_depend_on_the_step_split(dt1: float, dt2: float) -> None:
    q_axes = np.array([0.64, 0.64, 0.0144])
    f1, q1 = transition(dt1, q_axes)
    f2, q2 = transition(dt2, q_axes)
    f12, q12 = transition(dt1 + dt2, q_axes)
    assert np.allclose(f2 @ f1, f12)
    assert np.allclose(f2 @ q1 @ f2.T + q2, q12, rtol=1e-9, atol=1e-12)


# --- life cycle ------------------------------------------------------------------------

def test_new_track_is_tentative_then_confirmed_with_m_of_n() -> None:
    s = dataclasses.replace(SETTINGS, confirm_hits=3, confirm_window=5, confirm_hits_isolated=3)
    b = Belief(s)
    see(b, AHEAD, 0.0)
    assert [p.status for p in b.persons(0.0)] == ["tentative"]
    miss(b, DT)
    see(b, AHEAD, 2 * DT)
    miss(b, 3 * DT)
    assert [p.status for p in b.persons(3 * DT)] == ["tentative"]  # 2 hits of 4
    see(b, AHEAD, 4 * DT)
    (p,) = b.persons(4 * DT)
    assert p.status == "confirmed" and p.track_id == 1
    assert p.first_seen_s == 0.0 and p.last_seen_s == 4 * DT


def test_a_face_far_from_everyone_confirms_sooner_than_one_beside_a_track() -> None:
    s = dataclasses.replace(SETTINGS, confirm_hits=3, confirm_window=5, confirm_hits_isolated=2)
    b = Belief(s)
    see(b, AHEAD, 0.0)
    see(b, AHEAD, DT)  # alone in the room: two hits confirm it (someone new, at once)
    assert [p.status for p in b.persons(DT)] == ["confirmed"]
    near = (AHEAD[0], AHEAD[1] + 0.5, AHEAD[2])  # a second face half a metre from the first
    for k in (2, 3):
        v = wide(k * DT, LOOK_UP)
        b.update_faces(k * DT, [face(AHEAD, v.origin_m, k * DT),
                                face(near, v.origin_m, k * DT)], [v])
    by_status = sorted(p.status for p in b.persons(3 * DT))
    assert by_status == ["confirmed", "tentative"]  # it might be the first one: 3 hits
    v = wide(4 * DT, LOOK_UP)
    b.update_faces(4 * DT, [face(AHEAD, v.origin_m, 4 * DT), face(near, v.origin_m, 4 * DT)],
                   [v])
    assert sorted(p.status for p in b.persons(4 * DT)) == ["confirmed", "confirmed"]


def test_a_sure_face_far_from_everyone_confirms_on_its_first_hit() -> None:
    b = Belief(dataclasses.replace(SETTINGS, confirm_hits_isolated=2, confirm_score_first=0.9))
    see(b, AHEAD, 0.0)  # score 0.9, alone in the room: someone new, at once
    assert [p.status for p in b.persons(0.0)] == ["confirmed"]
    near = (AHEAD[0], AHEAD[1] + 0.5, AHEAD[2])  # beside a known track, as sure: two hits
    v = wide(DT, LOOK_UP)
    b.update_faces(DT, [face(AHEAD, v.origin_m, DT), face(near, v.origin_m, DT)], [v])
    assert sorted(p.status for p in b.persons(DT)) == ["confirmed", "tentative"]
    unsure = Belief(dataclasses.replace(SETTINGS, confirm_hits_isolated=2,
                                        confirm_score_first=0.95))
    see(unsure, AHEAD, 0.0)  # alone but less sure than 0.95: it waits for a second hit
    assert [p.status for p in unsure.persons(0.0)] == ["tentative"]


def test_tentative_track_dies_once_m_of_n_is_out_of_reach() -> None:
    b = Belief(dataclasses.replace(SETTINGS, confirm_hits=3, confirm_window=5))
    see(b, AHEAD, 0.0)
    miss(b, DT)
    miss(b, 2 * DT)
    assert len(b.persons(2 * DT)) == 1  # 1 hit and 2 misses: 3 of 5 still possible
    miss(b, 3 * DT)
    assert b.persons(3 * DT) == [] and b.counts["deleted"] == 1


def test_confirmed_track_is_lost_by_misses_in_view_then_kept_a_while() -> None:
    s = dataclasses.replace(SETTINGS, lost_misses=5, delete_misses=15, lost_keep_s=1.0)
    b = Belief(s)
    for k in range(5):
        see(b, AHEAD, k * DT)
    t = 4 * DT
    statuses = []
    sigmas = []
    while t < 4 * DT + 1.5:
        t += DT
        miss(b, t)
        statuses.append([p.status for p in b.persons(t)])
        sigmas.extend(p.sigma_m for p in b.persons(t))
    assert statuses[3] == ["confirmed"] and statuses[4] == ["lost"]
    assert sigmas[4] > sigmas[3] + 0.3  # lost: the person may have moved, the spread grows
    last_face = 4 * DT
    kept = [st for k, st in enumerate(statuses) if (k + 1) * DT <= s.lost_keep_s - 1e-9]
    assert all(st in (["confirmed"], ["lost"]) for st in kept)  # misses no longer count
    assert statuses[-1] == [] and b.counts["deleted"] == 1
    assert 4 * DT + 1.5 - last_face > s.lost_keep_s


def test_a_person_who_moved_unseen_is_found_again_under_the_old_id() -> None:
    """Seen at one place, then not where the track says (they walked off while the robot
    looked elsewhere), then found 1.2 m away: the new face's track merges into the lost
    one, which keeps its id."""
    b, t = confirmed_at(AHEAD)
    (p,) = b.persons(t)
    for _ in range(SETTINGS.lost_misses + 3):
        t += DT
        miss(b, t)
    assert b.person(p.track_id, t).status == "lost"
    moved = (AHEAD[0] - 0.3, AHEAD[1] - 1.15, AHEAD[2])
    assert wide(t).sees(moved)
    for _ in range(6):
        t += DT
        see(b, moved, t)
    (q,) = [e for e in b.persons(t) if e.status == "confirmed"]
    assert q.track_id == p.track_id and math.dist(q.position_m, moved) < 0.2
    assert b.counts["reacquired"] == 1


def test_a_point_behind_a_nearer_one_is_hidden_from_that_side_only() -> None:
    from attention.visibility import hidden_behind

    o = np.zeros(3)
    pts = np.array([[2.0, 0.5, 1.5],      # a person
                    [2.6, 0.7, 1.95],     # 0.05 m off the line of sight past them: hidden
                    [2.6, 1.2, 1.95],     # 0.5 m off it: visible
                    [1.5, 0.375, 1.125]])  # on that line but nearer: hides the first two
    everyone = np.ones(4, dtype=bool)
    assert hidden_behind(pts, o, everyone, 0.2).tolist() == [True, True, False, False]
    only_front = np.array([True, False, False, False])
    assert hidden_behind(pts, o, only_front, 0.2).tolist() == [False, True, False, False]
    assert not hidden_behind(pts, o, np.zeros(4, dtype=bool), 0.2).any()
    assert not hidden_behind(pts[:1], o, everyone[:1], 0.2).any()


def test_a_person_hidden_behind_a_nearer_one_is_not_lost_while_hidden() -> None:
    front, behind = (2.0, 0.5, 1.55), (2.8, 0.72, 1.6)
    b = Belief(SETTINGS)
    t = 0.0
    for k in range(5):  # both seen
        t = k * DT
        v = wide(t)
        b.update_faces(t, [face(front, v.origin_m, t), face(behind, v.origin_m, t)], [v])
    ids = {p.track_id for p in b.persons(t)}
    assert len(ids) == 2
    for _ in range(SETTINGS.delete_misses + 5):  # only the front face is detected
        t += DT
        see(b, front, t)
    assert {p.track_id for p in b.persons(t)} == ids
    assert all(p.status == "confirmed" for p in b.persons(t))
    hidden = dataclasses.replace(SETTINGS, occlusion_radius_m=0.0)
    b2 = Belief(hidden)  # without occlusion the one behind is missed until lost
    for k in range(5):
        v = wide(k * DT)
        b2.update_faces(k * DT, [face(front, v.origin_m, k * DT),
                                 face(behind, v.origin_m, k * DT)], [v])
    for k in range(5, 5 + SETTINGS.delete_misses + 5):
        see(b2, front, k * DT)
    assert sorted(p.status for p in b2.persons(k * DT)) == ["confirmed", "lost"]


def test_lost_track_found_again_keeps_its_id() -> None:
    b, t = confirmed_at(AHEAD)
    (p0,) = b.persons(t)
    for _ in range(SETTINGS.lost_misses + 2):
        t += DT
        miss(b, t)
    assert [p.status for p in b.persons(t)] == ["lost"]
    for _ in range(SETTINGS.confirm_hits):  # its face again: confirmed, merged into it
        t += DT
        see(b, AHEAD, t)
    (p1,) = b.persons(t)
    assert p1.track_id == p0.track_id and p1.status == "confirmed"
    assert b.counts["found_again"] == 1


def test_no_miss_counts_out_of_view_and_uncertainty_ends_the_track() -> None:
    b, t = confirmed_at(AHEAD)
    away = GazeAngles(neck_yaw_rad=-0.56, spine_yaw_rad=-1.0, neck_pitch_rad=-0.25)
    assert not wide(t, away).sees(AHEAD)
    sigmas = []
    while t < 80.0 and b.persons(t):
        t += DT
        miss(b, t, away)
        if b.persons(t):
            (p,) = b.persons(t)
            assert p.status == "confirmed"  # never penalised out of view
            sigmas.append(p.sigma_m)
    assert sigmas == sorted(sigmas)  # uncertainty only grows
    assert sigmas[-1] <= SETTINGS.delete_sigma_m < sigmas[-1] + 0.1
    assert b.counts["deleted"] == 1 and len(b) == 0
    assert t > 20.0  # it persisted many seconds out of view: unseen people stop, not drift


def test_coasting_is_constant_velocity_over_short_steps_and_bounded_in_speed() -> None:
    from attention.track import coast_transition, transition

    q = np.array([0.16, 0.16, 0.0036])
    f_cv, q_cv = transition(0.01, q)
    f_c, q_c = coast_transition(0.01, q, 1e4)  # a velocity that hardly decays
    assert np.allclose(f_c, f_cv, atol=1e-6) and np.allclose(q_c, q_cv, rtol=1e-3, atol=1e-12)
    # over a long time the velocity variance levels off at q tau / 2 ...
    f, qq = coast_transition(60.0, q, 1.0)
    assert qq[3, 3] == pytest.approx(0.16 / 2.0, rel=1e-6)
    # ... and the position variance grows about q tau^2 per second
    _, q1 = coast_transition(20.0, q, 1.0)
    _, q2 = coast_transition(30.0, q, 1.0)
    assert (q2[0, 0] - q1[0, 0]) / 10.0 == pytest.approx(0.16, rel=0.01)


def test_persons_predicts_without_changing_the_state() -> None:
    b, t = confirmed_at(AHEAD)
    before = b.persons(t)
    later = b.persons(t + 1.0)
    assert b.persons(t) == before
    assert later[0].stamp_s == t + 1.0
    assert np.trace(np.asarray(later[0].covariance)) > np.trace(np.asarray(before[0].covariance))
    assert b.person(before[0].track_id, t) == before[0]
    assert b.person(99, t) is None
    assert isinstance(before[0], PersonEstimate)
    with pytest.raises(dataclasses.FrozenInstanceError):
        before[0].status = "lost"  # type: ignore[misc]
    assert b.persons(t + 100.0) == []  # too uncertain by then; the track is still stored
    assert len(b) == 1


# --- association -----------------------------------------------------------------------

def _crafted() -> tuple[Belief, float, tuple, list]:
    """Two tracks 0.06 rad apart, with wide angular uncertainty, and two faces for which the
    nearest-first choice is wrong."""
    b = Belief(SETTINGS)
    o = wide(0.0).origin_m
    a = (o[0] + 3.0, o[1], 1.65)
    c = (o[0] + 3.0 * math.cos(0.06), o[1] + 3.0 * math.sin(0.06), 1.65)
    for k in range(5):
        v = wide(k * DT)
        b.update_faces(k * DT, [face(a, o, k * DT, sigma_rad=0.02),
                                face(c, o, k * DT, sigma_rad=0.02)], [v])
    t = 5 * DT
    faces = [face(a, o, t, sigma_rad=0.02, noise=(0.035, 0.0, 0.0)),
             face(a, o, t, sigma_rad=0.02, noise=(0.10, 0.0, 0.0))]
    return b, t, (a, c), faces


def test_global_assignment_beats_greedy() -> None:
    b, t, _, faces = _crafted()
    b._advance(t)
    tracks = b._tracks
    pos = np.array([tr.kf.x[:3] for tr in tracks])
    cov = np.array([tr.kf.P[:3, :3] for tr in tracks])
    z = np.array([(m.azimuth_rad, m.elevation_rad, m.range_m) for m in faces])
    d2, cost, _ = face_gating(pos, cov, np.array([m.origin_m for m in faces]), z,
                              np.array([m.covariance for m in faces]))
    gate = gate_threshold(SETTINGS.gate_probability, 3)
    assert d2[1, 0] < d2[0, 0] < gate < d2[0, 1]  # the nearest pair is the wrong one
    assert sorted(greedy_assign(d2, gate)) == [(1, 0)]  # greedy leaves a track and a face
    assert sorted(assign(d2, cost, gate)) == [(0, 0), (1, 1)]


def test_belief_uses_the_global_assignment() -> None:
    b, t, _, faces = _crafted()
    ids = [p.track_id for p in b.persons(t)]
    b.update_faces(t, faces, [wide(t)])
    after = b.persons(t)
    assert [p.track_id for p in after] == ids  # no new track for an unassigned face
    o = wide(t).origin_m
    az = [math.atan2(p.position_m[1] - o[1], p.position_m[0] - o[0]) for p in after]
    assert az[0] > 0.01 and az[1] > 0.065  # each moved towards its own face


def test_both_cameras_seeing_one_person_make_one_track() -> None:
    b = Belief(SETTINGS)
    person = (3.0, -0.05, 1.7)
    for k in range(10):
        t = k * DT
        views = [camera_view(CFG, c, LOOK_UP, t) for c in ("wide", "narrow")]
        assert all(v.sees(person) for v in views)
        b.update_faces(t, [face(person, v.origin_m, t, camera=v.camera) for v in views], views)
        assert len(b.persons(t)) == 1
    (p,) = b.persons(t)
    assert p.status == "confirmed"
    assert math.dist(p.position_m, person) < 0.05


def test_range_outlier_updates_the_bearing_instead_of_starting_a_track() -> None:
    b, t = confirmed_at(AHEAD, 10)
    t += DT
    v = wide(t)
    b.update_faces(t, [face(AHEAD, v.origin_m, t, noise=(0.0, 0.0, 3.0))], [v])
    (p,) = b.persons(t)
    assert p.status == "confirmed" and b.counts["range_outliers"] == 1
    assert math.dist(p.position_m, AHEAD) < 0.2


def test_a_face_with_a_poor_range_starts_one_track_that_confirms() -> None:
    """A face cut by the image's side gives a range with an sd of half the range: its
    tentative track is more uncertain than ``REACQUIRE_SIGMA_M``, yet the next faces are
    given to it and it confirms (once confirmed, the next face's track is merged into it),
    instead of each face starting one more tentative track that never confirms."""
    b = Belief(SETTINGS)
    t = 0.0
    for k in range(5):
        t = k * DT
        v = wide(t)
        b.update_faces(t, [face(AHEAD, v.origin_m, t, rel_range=0.5)], [v])
        confirmed = [e for e in b.persons(t) if e.status == "confirmed"]
        assert len(confirmed) == (k >= 1)  # from the second face on, one person
    assert b.counts["created"] <= 2 and b.counts["reacquired"] >= 1
    (p,) = [e for e in b.persons(t) if e.status == "confirmed"]
    assert p.track_id == 1 and math.dist(p.position_m, AHEAD) < 0.5


def test_a_person_found_again_goes_to_the_likeliest_old_track() -> None:
    """Two people unseen a while, one for long (very uncertain), the other lost a little
    while ago; a face found 0.8 m from where the second was lost is the second, although
    the first's spread puts it nearer by Mahalanobis distance alone."""
    near, far = (2.6, -0.8, 1.6), (2.0, 0.5, 1.55)
    b = Belief(SETTINGS)
    t = 0.0
    for k in range(5):
        t = k * DT
        v = wide(t)
        b.update_faces(t, [face(near, v.origin_m, t), face(far, v.origin_m, t)], [v])
    by_place = {min((near, far), key=lambda q: math.dist(q, e.position_m)): e.track_id
                for e in b.persons(t)}
    for tr in b._tracks:  # the belief's states after long and short times unseen
        tr.widen(2.0 if tr.id == by_place[far] else 0.5)
    found = (near[0] + 0.1, near[1] - 0.8, near[2])
    for _ in range(5):
        t += DT
        see(b, found, t)
    assert b.counts["reacquired"] == 1
    p = b.person(by_place[near], t)
    assert p is not None and math.dist(p.position_m, found) < 0.2
    q = b.person(by_place[far], t)
    assert q is None or math.dist(q.position_m, far) < 0.5


def test_a_face_far_from_a_person_unseen_for_seconds_is_a_newcomer() -> None:
    """A person out of view for 5 s has a track spread wide enough to gate with a face 2 m
    off, but a newcomer there is likelier than that person having walked there: the face
    starts its own person, and the old track stays where it was. Nearer (0.8 m), the same
    face is the old person found again."""
    left = (2.0, 0.9, 1.6)
    away = GazeAngles(neck_yaw_rad=-0.35, neck_pitch_rad=-0.25)
    for offset, newcomer in (((-0.4, -1.95), True), ((-0.1, -0.8), False)):
        b, t = confirmed_at(left)
        (p,) = b.persons(t)
        assert not wide(t, away).sees(left)
        while t < 5.5:  # the robot looks to the right: the person on the left coasts unseen
            t += DT
            v = wide(t, away)
            b.update_faces(t, [], [v])
        assert b.person(p.track_id, t).status == "confirmed"
        found = (left[0] + offset[0], left[1] + offset[1], left[2])
        assert wide(t, away).sees(found)
        for _ in range(6):
            t += DT
            see(b, found, t, away)
        people = {e.track_id: e for e in b.persons(t) if e.status == "confirmed"}
        q = next(e for e in people.values() if math.dist(e.position_m, found) < 0.2)
        if newcomer:
            assert q.track_id != p.track_id and b.counts["reacquired"] == 0
            assert math.dist(people[p.track_id].position_m, left) < 0.3
        else:
            assert q.track_id == p.track_id and b.counts["reacquired"] == 1


def test_false_detection_does_not_drag_a_coasting_track() -> None:
    b, t = confirmed_at(AHEAD, 10)
    away = GazeAngles(neck_yaw_rad=-0.56, spine_yaw_rad=-1.0, neck_pitch_rad=-0.25)
    for _ in range(40):  # 2 s out of view: the track coasts, uncertain
        t += DT
        miss(b, t, away)
    (p0,) = b.persons(t)
    assert p0.sigma_m > 0.5
    t += DT
    fp = (2.6, -0.8, 1.6)  # one false face elsewhere, then the person again
    see(b, fp, t)
    for _ in range(4):
        t += DT
        see(b, AHEAD, t)
    (p,) = [q for q in b.persons(t) if q.status != "tentative"]
    assert p.track_id == p0.track_id and math.dist(p.position_m, AHEAD) < 0.3


# --- sound -----------------------------------------------------------------------------

def test_voiced_sound_marks_a_visible_person_speaking_until_the_hold_ends() -> None:
    b, t = confirmed_at(AHEAD)
    t += 0.01
    b.update_sound(sound_measurement(CFG, LOOK_UP, AHEAD, t, 0.05))
    (p,) = b.persons(t)
    assert p.speaking and not p.unseen_speaker and b.counts["unseen_speakers"] == 0
    hold = SETTINGS.speaking_hold_s
    assert b.persons(t + hold - 0.01)[0].speaking
    assert not b.persons(t + hold + 0.01)[0].speaking
    quiet = sound_measurement(CFG, LOOK_UP, AHEAD, t + 0.02, 0.05, voiced=False)
    b.update_sound(quiet)
    assert b.counts["unvoiced"] == 1 and b.counts["sounds"] == 1


def test_mouth_above_the_microphones_is_not_misplaced_by_sound() -> None:
    """A mouth 1 m above the pair, 1.5 m away: the front, same-height reading is 0.05 rad
    off, yet cone updates from the 3-D position leave the estimate where it is."""
    origin, _, _ = microphone_pose(CFG, LOOK_UP)
    az = 0.45
    mouth = (origin[0] + 1.5 * math.cos(az), origin[1] + 1.5 * math.sin(az), origin[2] + 1.0)
    b, t = confirmed_at(mouth, 10)
    cam = wide(t).origin_m
    true_az = math.atan2(mouth[1] - cam[1], mouth[0] - cam[0])
    for k in range(100):  # 2 s of exact readings, no faces
        m = sound_measurement(CFG, LOOK_UP, mouth, t + 0.02 * (k + 1), 0.05)
        b.update_sound(m)
    assert abs(m.azimuth_rad - math.atan2(mouth[1] - origin[1], mouth[0] - origin[0])) > 0.04
    (p,) = b.persons(m.stamp_s)
    assert math.dist(p.position_m, mouth) < 0.01 and p.speaking
    # noisy readings at 50 Hz among faces at 20 Hz
    rng = np.random.default_rng(1)
    t = m.stamp_s
    for k in range(200):
        t += 0.01
        if k % 5 == 0:
            see(b, mouth, t)
        if k % 2 == 0:
            noise = float(np.clip(rng.normal(0.0, 0.05), -0.1, 0.1))
            b.update_sound(sound_measurement(CFG, LOOK_UP, mouth, t, 0.05, noise))
    (p,) = b.persons(t)
    est_az = math.atan2(p.position_m[1] - cam[1], p.position_m[0] - cam[0])
    assert abs(est_az - true_az) < 0.01 and math.dist(p.position_m, mouth) < 0.2


def test_unseen_speaker_hypothesis_is_taken_over_by_a_face() -> None:
    b, t = confirmed_at(AHEAD)
    speaker = (0.6, 2.3, 1.6)
    assert not wide(t).sees(speaker)
    need = SETTINGS.unseen_speaker_blocks  # blocks no track explains before a hypothesis
    for k in range(need):
        assert not [p for p in b.persons(t) if p.unseen_speaker]
        b.update_sound(sound_measurement(CFG, LOOK_UP, speaker, t + 0.01 * (k + 1), 0.05))
    (first,) = [p for p in b.persons(t + 0.01 * need) if p.unseen_speaker]
    assert first.sigma_m == pytest.approx(SETTINGS.unseen_speaker_range_sigma_m, rel=0.05)
    for k in range(20):
        b.update_sound(sound_measurement(CFG, LOOK_UP, speaker, t + 0.02 * (k + 1), 0.05))
    t += 0.4
    heard = [p for p in b.persons(t) if p.unseen_speaker]
    assert len(heard) == 1 and b.counts["unseen_speakers"] == 1
    h = heard[0]
    origin, _, _ = microphone_pose(CFG, LOOK_UP)
    assert h.speaking and h.status == "tentative"
    assert math.hypot(h.position_m[0] - origin[0], h.position_m[1] - origin[1]) == pytest.approx(
        SETTINGS.unseen_speaker_distance_m, abs=0.05)
    assert h.position_m[2] == pytest.approx(SETTINGS.person_height_m, abs=0.05)
    bearing = math.atan2(h.position_m[1] - origin[1], h.position_m[0] - origin[0])
    assert abs(bearing - math.atan2(speaker[1] - origin[1], speaker[0] - origin[0])) < 0.1
    assert h.sigma_m > 0.5 and h.track_id == first.track_id  # the range is still a guess
    turned = GazeAngles(spine_yaw_rad=0.6, neck_yaw_rad=0.5, neck_pitch_rad=-0.25)
    for _ in range(4):
        t += DT
        see(b, speaker, t, turned)
    taken = b.person(h.track_id, t)
    assert taken is not None and not taken.unseen_speaker and taken.speaking
    assert taken.status == "confirmed" and b.counts["takeovers"] == 1
    assert math.dist(taken.position_m, speaker) < 0.3


def test_unseen_speaker_behind_is_looked_for_in_front_then_behind() -> None:
    b = Belief(SETTINGS)
    speaker = (-1.2, 1.5, 1.6)  # behind-left: the pair hears it at the mirrored front bearing
    t = 0.0
    for k in range(10):
        t = 0.02 * (k + 1)
        b.update_sound(sound_measurement(CFG, LOOK_UP, speaker, t, 0.05))
    (h,) = b.persons(t)
    assert h.unseen_speaker and h.position_m[0] > 0.0  # in front, on the mirrored bearing
    origin, _, _ = microphone_pose(CFG, LOOK_UP)
    front_az = math.atan2(h.position_m[1] - origin[1], h.position_m[0] - origin[0])
    look = GazeAngles(neck_yaw_rad=front_az - 0.1, neck_pitch_rad=-0.25)
    assert wide(t, look).sees(h.position_m)
    for _ in range(SETTINGS.confirm_window):
        t += DT
        miss(b, t, look)  # looked there, no face
    (h2,) = b.persons(t)
    assert h2.track_id == h.track_id and b.counts["flipped"] == 1
    assert h2.position_m[0] < 0.0  # moved behind, to the other side of the cone
    back = GazeAngles(spine_yaw_rad=1.1, neck_yaw_rad=0.56, eye_yaw_rad=0.3,
                      neck_pitch_rad=-0.25)
    assert wide(t, back).sees(speaker)
    for _ in range(4):
        t += DT
        see(b, speaker, t, back)
    p = b.person(h.track_id, t)
    assert p is not None and not p.unseen_speaker and math.dist(p.position_m, speaker) < 0.3


# --- bad and late measurements ---------------------------------------------------------

def test_non_finite_and_malformed_measurements_are_rejected() -> None:
    b, t = confirmed_at(AHEAD)
    before = b.persons(t)
    o = wide(t).origin_m
    good = face(AHEAD, o, t + DT)
    bad = [dataclasses.replace(good, azimuth_rad=math.nan),
           dataclasses.replace(good, range_m=math.inf),
           dataclasses.replace(good, range_m=-1.0),
           dataclasses.replace(good, origin_m=(0.0, math.nan, 0.0)),
           dataclasses.replace(good, covariance=((1.0, 0, 0), (0, -1.0, 0), (0, 0, 1.0))),
           dataclasses.replace(good, covariance=((math.nan, 0, 0), (0, 1.0, 0), (0, 0, 1.0))),
           dataclasses.replace(good, elevation_rad=2.0)]
    b.update_faces(t + DT, bad, [])
    assert b.counts["rejected"] == len(bad)
    s = sound_measurement(CFG, LOOK_UP, AHEAD, t + 2 * DT, 0.05)
    for m in (dataclasses.replace(s, cone_angle_rad=math.nan),
              dataclasses.replace(s, sigma_rad=0.0),
              dataclasses.replace(s, axis_m=(0.0, 0.0, 0.0)),
              dataclasses.replace(s, stamp_s=math.inf)):
        b.update_sound(m)
    assert b.counts["rejected"] == len(bad) + 4
    b.update_faces(math.nan, [good], [])
    assert b.counts["rejected"] == len(bad) + 5
    after = b.persons(t)
    assert [p.track_id for p in after] == [p.track_id for p in before]
    assert_healthy(b)


def test_stale_measurements_are_dropped_and_counted() -> None:
    b, t = confirmed_at(AHEAD)
    (p0,) = b.persons(t)
    see(b, (2.0, -0.5, 1.6), t - 0.1)  # older than the belief
    b.update_sound(sound_measurement(CFG, LOOK_UP, AHEAD, t - 0.1, 0.05))
    assert b.counts["stale"] == 2
    assert b.persons(t) == [p0]


def test_a_sound_block_just_older_than_the_newest_frame_still_counts() -> None:
    b, t = confirmed_at(AHEAD)
    b.update_sound(sound_measurement(CFG, LOOK_UP, AHEAD, t - 0.01, 0.05))  # centre 10 ms back
    assert b.counts["stale"] == 0 and b.counts["sounds"] == 1
    (p,) = b.persons(t)
    assert p.speaking and b.t_s == t  # applied at the belief's time: no step back


def test_reorder_window_applies_late_measurements_in_stamp_order() -> None:
    b = Belief(SETTINGS, reorder_window_s=0.12)
    order = [0.0, 0.10, 0.05, 0.15, 0.20]  # the third arrives late
    for t in order:
        see(b, AHEAD, t)
    assert b.counts["stale"] == 0
    assert b.t_s == pytest.approx(0.05)  # held back by the window
    b.flush()
    assert b.t_s == pytest.approx(0.20) and b.counts["face_batches"] == 5
    (p,) = b.persons(0.2)
    assert p.status == "confirmed"


PROPERTY_EXAMPLES = int(os.environ.get("BELIEF_PROPERTY_EXAMPLES", "60"))
WEIRD = [math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0, -1.0, 1e-300, 150.0]


@st.composite
def face_strategy(draw, stamp: float) -> FaceMeasurement:
    """Mostly plausible faces (a few people ahead), some with one field corrupted."""
    who = draw(st.integers(0, 2))
    az = (-0.3, 0.0, 0.25)[who] + draw(st.floats(-0.01, 0.01))
    fields = {"azimuth_rad": az, "elevation_rad": 0.2 + draw(st.floats(-0.01, 0.01)),
              "range_m": (1.5, 2.5, 3.5)[who] + draw(st.floats(-0.3, 0.3)), "stamp_s": stamp,
              "origin_m": (0.08, draw(st.sampled_from([0.03, -0.03])), 0.94)}
    s_a, s_r = draw(st.floats(1e-3, 0.05)), draw(st.floats(0.05, 1.0))
    fields["covariance"] = ((s_a**2, 0.0, 0.0), (0.0, s_a**2, 0.0), (0.0, 0.0, s_r**2))
    bad = draw(st.sampled_from([None, None, None, "azimuth_rad", "elevation_rad", "range_m",
                                "origin_m", "covariance"]))
    if bad == "origin_m":
        fields[bad] = (0.08, draw(st.sampled_from(WEIRD)), 0.94)
    elif bad == "covariance":
        c = draw(st.sampled_from(WEIRD + [1e150]))
        fields[bad] = ((c, 0.0, 0.0), (0.0, 1e-150, 0.0), (0.0, 0.0, s_r**2))
    elif bad is not None:
        fields[bad] = draw(st.sampled_from(WEIRD))
    return FaceMeasurement(camera=draw(st.sampled_from(["wide", "narrow"])), score=0.9,
                           box_px=(0.0, 0.0, 10.0, 10.0), **fields)


@st.composite
def stream_strategy(draw) -> list:
    """A stream of face batches and sound blocks, mostly in stamp order, some late, some
    stamped NaN."""
    t = 0.0
    out = []
    for _ in range(draw(st.integers(1, 60))):
        t += draw(st.sampled_from([0.02, 0.02, 0.05, 0.0, -0.03, 0.5]))
        stamp = draw(st.sampled_from([t] * 9 + [math.nan]))
        if draw(st.booleans()):
            out.append(("faces", stamp, [draw(face_strategy(stamp))
                                         for _ in range(draw(st.integers(0, 3)))]))
        else:
            cone = draw(st.one_of(st.floats(-1.5, 1.5), st.sampled_from(WEIRD)))
            out.append(("sound", SoundMeasurement(
                stamp, cone, draw(st.sampled_from([0.05, 0.2, 0.0, math.nan])), 0.8,
                draw(st.booleans()), (0.0, draw(st.sampled_from([0.0, 0.0, math.inf])), 1.0),
                draw(st.sampled_from([(0.0, 1.0, 0.0), (0.6, 0.8, 0.0), (0.0, 0.0, 0.0)])),
                (1.0, 0.0, 0.0), cone)))
    return out


@settings(max_examples=PROPERTY_EXAMPLES, deadline=None)
@given(stream=stream_strategy(), window=st.sampled_from([0.0, 0.1]))
def test_random_streams_never_crash_or_corrupt_the_belief(stream, window: float) -> None:
    b = Belief(SETTINGS, reorder_window_s=window)
    views = [wide(0.0), camera_view(CFG, "narrow", LOOK_UP, 0.0)]
    for ev in stream:
        if ev[0] == "sound":
            b.update_sound(ev[1])
        else:
            b.update_faces(ev[1], ev[2], views)
        assert_healthy(b)
    b.flush()
    assert_healthy(b)
    for p in b.persons(b.t_s + 1.0 if math.isfinite(b.t_s) else 1.0):
        np.linalg.cholesky(np.asarray(p.covariance))
        assert p.status in ("tentative", "confirmed", "lost")


def test_an_unseen_track_slows_down_instead_of_drifting_away() -> None:
    from attention.track import COAST_AFTER_S, MotionModel, Track

    model = MotionModel(SETTINGS.accel_sigma_m_s2, SETTINGS.initial_speed_sigma_m_s)
    tr = Track(1, 0.0, np.array(AHEAD), np.eye(3) * 0.01, model.initial_velocity_cov, 5)
    tr.kf.x = np.r_[AHEAD, 0.5, 0.0, 0.0]  # walking away at 0.5 m/s when last seen
    for k in range(1, 101):  # 2 s unseen, predicted at 50 Hz
        tr.predict_to(k * 0.02, model)
    travelled = tr.kf.x[0] - AHEAD[0]
    assert COAST_AFTER_S * 0.5 < travelled < 0.5 * 2.0 * 0.75  # short of constant velocity
    assert abs(tr.kf.x[3]) < 0.5 * 0.25  # most of its speed is gone


def test_a_speaker_taken_over_by_a_face_and_found_again_keeps_their_speech() -> None:
    """A lost person speaks where no track is (an unseen-speaker hypothesis), then their face
    takes the hypothesis over and it is found again as the old track: the old track goes on
    with the speech, from its onset, and with the voice's attribution, not speaking with no
    onset (which let the arbiter prefer anyone with one)."""
    b, t = confirmed_at(AHEAD)
    (p,) = b.persons(t)
    for _ in range(SETTINGS.lost_misses + 3):
        t += DT
        miss(b, t)
    moved = (AHEAD[0] - 0.3, AHEAD[1] - 1.15, AHEAD[2])
    for _ in range(SETTINGS.unseen_speaker_blocks + 5):
        t += 0.02
        b.update_sound(sound_measurement(CFG, LOOK_UP, moved, t, 0.05))
    (h,) = [q for q in b.persons(t) if q.unseen_speaker]
    assert math.isfinite(h.voice_onset_s) and h.track_id != p.track_id
    for _ in range(6):
        t += DT
        see(b, moved, t)
    assert b.counts["takeovers"] == 1 and b.counts["reacquired"] == 1
    (q,) = b.persons(t)
    assert q.track_id == p.track_id and q.speaking
    assert (q.voice_onset_s, q.last_voice_s) == (h.voice_onset_s, h.last_voice_s)
    assert h.track_id not in b.voices.posterior and b.voices.posterior[p.track_id] > 0.0


def test_a_carried_run_of_speech_is_a_mouths_alone_only_if_no_part_was_the_voices() -> None:
    """One person's two tracks join their speech: the run stays mouth-only (a longer confirm
    for the floor) only if both parts were; a run of the gone track alone keeps its own."""
    b, _ = confirmed_at(AHEAD)

    def track(onset_s: float, until_s: float, mouth_only: bool) -> Track:
        tr = Track(90, 0.0, np.zeros(3), np.eye(3), np.eye(3), 5)
        tr.voice_onset_s, tr.last_voice_s, tr.speaking_until_s = onset_s, until_s, until_s
        tr.mouth_only = mouth_only
        return tr

    for into_mouth, gone_mouth, joined, expected in [
            (True, True, True, True), (True, False, True, False), (False, True, True, False),
            (False, True, False, True), (True, False, False, False)]:
        into = track(1.0, 2.0 if joined else 1.5, into_mouth)
        b._carry_voice(track(1.8, 2.2, gone_mouth), into)
        assert into.mouth_only is expected
