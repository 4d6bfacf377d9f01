"""The stacked filter steps give the same floats as the one-track filter: prediction, face
updates (refusals and the iterated case included) and the health check."""

from __future__ import annotations

import math

import numpy as np

from attention.association import face_position
from attention.stacked import face_updates, healthy_all, predict_all, write_states
from attention.track import MotionModel, Track, healthy
from config import load_config
from perception.measurements import FaceMeasurement

SETTINGS = load_config().attention.belief
MODEL = MotionModel(SETTINGS.accel_sigma_m_s2, SETTINGS.initial_speed_sigma_m_s)
ORIGIN = (0.05, 0.0, 1.3)


def face_at(point: np.ndarray, stamp_s: float, noise: tuple[float, float, float],
            sigma_rad: float = 0.004) -> FaceMeasurement:
    """A face at ``point`` seen from ``ORIGIN``, displaced by ``noise`` (az, el, range)."""
    d = point - np.asarray(ORIGIN)
    rng = float(np.linalg.norm(d))
    s_r = 0.128 * rng
    cov = ((sigma_rad**2, 0.0, 0.0), (0.0, sigma_rad**2, 0.0), (0.0, 0.0, s_r**2))
    return FaceMeasurement(stamp_s, "wide", math.atan2(d[1], d[0]) + noise[0],
                           math.atan2(d[2], math.hypot(d[0], d[1])) + noise[1],
                           rng + noise[2], cov, ORIGIN, 0.9, (0.0, 0.0, 30.0, 30.0))


def crowd(n: int, seed: int) -> list[Track]:
    """``n`` tracks started from noisy faces at different times, some coasting."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        p = np.array([1.5 + 3.0 * rng.random(), rng.uniform(-2.0, 2.0), 1.6])
        pos, cov = face_position(face_at(p, 0.0, (0.0, 0.0, 0.0)))
        tr = Track(k + 1, float(rng.choice([0.0, 0.02, 0.05])), pos, cov,
                   MODEL.initial_velocity_cov, 5)
        tr.last_seen_s = float(rng.choice([0.0, -1.0]))  # -1: coasting by now
        tr.kf.x = tr.kf.x + np.concatenate([np.zeros(3), rng.normal(0.0, 0.3, 3)])
        out.append(tr)
    return out


def stacked(tracks: list[Track]) -> tuple[np.ndarray, np.ndarray]:
    """The tracks' states and covariances stacked."""
    return np.array([tr.kf.x for tr in tracks]), np.array([tr.kf.P for tr in tracks])


def copies(tracks: list[Track]) -> list[Track]:
    """Independent tracks with the same state, time and last sighting."""
    out = []
    for tr in tracks:
        c = Track(tr.id, tr.t_s, tr.kf.x[:3], tr.kf.P[:3, :3], tr.kf.P[3:, 3:], 5)
        c.kf.x, c.kf.P, c.last_seen_s = tr.kf.x.copy(), tr.kf.P.copy(), tr.last_seen_s
        out.append(c)
    return out


def test_prediction_matches_each_track_bit_for_bit() -> None:
    tracks = crowd(30, 1)
    ref = copies(tracks)
    ahead = Track(99, 1.0, np.ones(3), np.eye(3), np.eye(3), 5)  # newer than t: untouched
    predict_all([*tracks, ahead], 0.4, MODEL)
    for tr in ref:
        tr.predict_to(0.4, MODEL)
    for a, b in zip(tracks, ref):
        assert a.t_s == b.t_s == 0.4
        assert np.array_equal(a.kf.x, b.kf.x) and np.array_equal(a.kf.P, b.kf.P)
    assert ahead.t_s == 1.0 and np.array_equal(ahead.kf.x, np.r_[np.ones(3), np.zeros(3)])


def test_face_updates_match_each_track_bit_for_bit() -> None:
    tracks = crowd(25, 2)
    predict_all(tracks, 0.1, MODEL)
    rng = np.random.default_rng(3)
    faces = []
    for k, tr in enumerate(tracks):
        noise = (rng.normal(0.0, 0.004), rng.normal(0.0, 0.004), rng.normal(0.0, 0.2))
        if k % 7 == 3:  # far off the prediction in bearing: the iterated update
            noise = (0.08, 0.0, 0.0)
        faces.append(face_at(tr.kf.x[:3], 0.1, noise))
    covs = [np.array(m.covariance) for m in faces]
    done = face_updates(*stacked(tracks), faces, covs)
    assert done.count("iterate") == len(range(3, 25, 7))
    ref = copies(tracks)
    for k, (tr, m, got) in enumerate(zip(ref, faces, done)):
        if got == "iterate":
            assert k % 7 == 3
            continue
        assert tr.update_face(m, covs[k].copy())
        assert isinstance(got, tuple)
        assert np.array_equal(got[0], tr.kf.x) and np.array_equal(got[1], tr.kf.P)
    for tr, before in zip(tracks, copies(tracks)):  # nothing changed in place
        assert np.array_equal(tr.kf.x, before.kf.x)


def test_a_face_update_that_would_spoil_the_filter_is_refused() -> None:
    tracks = crowd(3, 4)
    tracks[1].kf.P = tracks[1].kf.P.copy()
    tracks[1].kf.P[3:, 3:] = -np.eye(3)  # an update cannot make this healthy
    faces = [face_at(tr.kf.x[:3], 0.0, (0.0, 0.0, 0.0)) for tr in tracks]
    done = face_updates(*stacked(tracks), faces, [np.array(m.covariance) for m in faces])
    assert isinstance(done[0], tuple) and done[1] is None and isinstance(done[2], tuple)
    assert not copies(tracks)[1].update_face(faces[1])


def test_health_check_agrees_with_the_one_track_check() -> None:
    rng = np.random.default_rng(5)
    xs, ps = [], []
    for k in range(200):
        a = rng.normal(size=(6, 6))
        p = a @ a.T * 10.0 ** rng.uniform(-6, 3)
        if k % 5 == 1:
            p[:3, :3] = np.outer(a[0, :3], a[0, :3])  # singular position block
        elif k % 5 == 2:
            p[4, 4] = -1.0
        elif k % 5 == 3:
            p[2, 1] = np.nan
        x = rng.normal(size=6)
        if k % 11 == 4:
            x[0] = np.inf
        xs.append(x)
        ps.append(p)
    got = healthy_all(np.array(xs), np.array(ps))
    want = [healthy(x, p) for x, p in zip(xs, ps)]
    assert got.tolist() == want
    assert 0 < sum(want) < len(want)


def test_one_track_is_predicted_on_its_own_with_the_same_floats() -> None:
    (tr,) = crowd(1, 6)
    (ref,) = copies([tr])
    assert predict_all([tr], 0.3, MODEL) is None  # nothing stacked for one
    ref.predict_to(0.3, MODEL)
    assert tr.t_s == 0.3 and np.array_equal(tr.kf.x, ref.kf.x)
    assert np.array_equal(tr.kf.P, ref.kf.P)


def test_a_prediction_left_stacked_is_the_one_written() -> None:
    tracks = crowd(12, 7)
    for tr in tracks:  # one step length and motion: predicted together, stacked
        tr.t_s, tr.last_seen_s = 0.0, 0.0
    ref = copies(tracks)
    before = [(tr.kf.x, tr.kf.P) for tr in tracks]
    got = predict_all(tracks, 0.1, MODEL, write=False)
    want = predict_all(ref, 0.1, MODEL)
    assert got is not None and want is not None
    assert all(tr.t_s == 0.1 and tr.kf.x is x and tr.kf.P is p
               for tr, (x, p) in zip(tracks, before))  # only the times are the tracks'
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
    write_states(tracks, *got)
    for a, b in zip(tracks, ref):
        assert np.array_equal(a.kf.x, b.kf.x) and np.array_equal(a.kf.P, b.kf.P)
