"""The per-camera track geometry gives the gating and the updates of the per-pair and the
one-track computations, to rounding: the same pairs gated, the same d^2, the same filters."""

from __future__ import annotations

import math

import numpy as np

from attention.association import RANGE_GATE_INFLATION, face_arrays
from attention.belief import Belief
from attention.face_geometry import shared_origin, symmetric_inverse, track_geometry
from attention.gating import face_gating
from attention.measurement_models import face_hx, face_jacobian, face_residual
from attention.stacked import face_updates, predict_all
from tests.test_belief import DT, SETTINGS, face, wide
from tests.test_belief_stacked import MODEL, ORIGIN, copies, crowd, face_at, stacked


def noisy_faces(tracks: list, seed: int, off_every: int = 0) -> list:
    """A face near each track (every ``off_every``-th far off in bearing: iterated)."""
    rng = np.random.default_rng(seed)
    faces = []
    for k, tr in enumerate(tracks):
        noise = (rng.normal(0.0, 0.004), rng.normal(0.0, 0.004), rng.normal(0.0, 0.2))
        if off_every and k % off_every == 3:
            noise = (0.08, 0.0, 0.0)
        faces.append(face_at(tr.kf.x[:3], 0.1, noise))
    return faces


def behind(tracks: list) -> None:
    """Move the tracks behind the robot, about azimuth +-pi (the differences wrap)."""
    for tr in tracks:
        tr.kf.x = tr.kf.x * np.array([-1.0, 0.3, 1.0, 1.0, 1.0, 1.0])


def test_updates_from_the_geometry_match_the_one_track_filter() -> None:
    for seed in range(6):
        tracks = crowd(25, 10 + seed)
        if seed % 2:
            behind(tracks)
        predict_all(tracks, 0.1, MODEL)
        faces = noisy_faces(tracks, seed, off_every=7)
        rows = face_arrays(faces)
        x, p = stacked(tracks)
        origin = shared_origin(rows)
        assert origin is not None
        done = face_updates(x, p, faces, (), rows, None, track_geometry(x, p, origin))
        ref = copies(tracks)
        for k, (tr, m, got) in enumerate(zip(ref, faces, done)):
            if k % 7 == 3:
                assert got == "iterate"
                continue
            assert tr.update_face(m, np.array(m.covariance))  # filterpy's equations
            assert isinstance(got, tuple)
            assert np.allclose(got[0], tr.kf.x, rtol=1e-9, atol=1e-12)
            assert np.allclose(got[1], tr.kf.P, rtol=1e-9, atol=1e-15)


def test_gating_from_the_geometry_matches_the_per_pair_gating() -> None:
    for seed in range(6):
        tracks = crowd(30, 20 + seed)
        if seed % 2:
            behind(tracks)
        predict_all(tracks, 0.1, MODEL)
        faces = noisy_faces(tracks[::2], seed)  # half the tracks seen, the rest not
        rows = face_arrays(faces)
        x, p = stacked(tracks)
        r = rows[:, 6:].reshape(-1, 3, 3).copy()
        r[:, 2, 2] *= RANGE_GATE_INFLATION
        args = (x[:, :3], p[:, :3, :3], rows[:, 3:6], rows[:, :3], r, 16.0)
        want = face_gating(*args)
        got = face_gating(*args, track_geometry(x, p, np.asarray(ORIGIN)))
        for a, b in zip(got, want):
            assert np.array_equal(np.isinf(a), np.isinf(b))
            assert np.allclose(a[np.isfinite(b)], b[np.isfinite(b)], rtol=1e-9, atol=1e-9)


def test_faces_from_two_origins_share_none() -> None:
    tracks = crowd(3, 4)
    faces = noisy_faces(tracks, 0)
    rows = face_arrays(faces)
    assert np.array_equal(shared_origin(rows), np.asarray(ORIGIN))
    rows[1, 4] += 0.01
    assert shared_origin(rows) is None
    assert shared_origin(rows[:0]) is None


def test_symmetric_inverse_is_numpys_and_refuses_what_is_no_covariance() -> None:
    rng = np.random.default_rng(7)
    a = rng.normal(size=(50, 3, 3))
    s = a @ a.transpose(0, 2, 1) * 10.0 ** rng.uniform(-6, 2, (50, 1, 1)) + 1e-9 * np.eye(3)
    got = symmetric_inverse(s)
    assert got is not None
    assert np.allclose(got @ s, np.eye(3), atol=1e-7)
    assert np.allclose(got, np.linalg.inv(s), rtol=1e-7, atol=0.0)
    singular = s.copy()
    singular[3] = np.outer(a[3, 0], a[3, 0])
    assert symmetric_inverse(singular) is None
    s[5, 0, 0] = np.nan
    assert symmetric_inverse(s) is None


def test_gating_distances_are_the_one_pair_quadratic_forms() -> None:
    tracks = crowd(12, 30)
    predict_all(tracks, 0.1, MODEL)
    faces = noisy_faces(tracks, 1)
    rows = face_arrays(faces)
    x, p = stacked(tracks)
    r = rows[:, 6:].reshape(-1, 3, 3)
    d2, cost, d2_bearing = face_gating(x[:, :3], p[:, :3, :3], rows[:, 3:6], rows[:, :3], r,
                                       math.inf, track_geometry(x, p, np.asarray(ORIGIN)))
    for i, tr in enumerate(tracks):
        h = face_jacobian(tr.kf.x, ORIGIN)
        for j in range(len(faces)):
            s = h @ tr.kf.P @ h.T + r[j]
            y = face_residual(rows[j, :3].copy(), face_hx(tr.kf.x, ORIGIN))
            want = float(y @ np.linalg.solve(s, y))
            assert math.isclose(d2[i, j], want, rel_tol=1e-9)
            assert math.isclose(cost[i, j], want + math.log(np.linalg.det(s)), rel_tol=1e-9)
            bearing = float(y[:2] @ np.linalg.solve(s[:2, :2], y[:2]))
            assert math.isclose(d2_bearing[i, j], bearing, rel_tol=1e-9)


def test_a_batch_in_any_order_updates_every_track_alike() -> None:
    rng = np.random.default_rng(8)
    people = [np.array([2.0 + 0.3 * k, 0.4 * (k - 3), 1.6]) for k in range(7)]
    ordered, shuffled = Belief(SETTINGS), Belief(SETTINGS)
    for k in range(40):
        t = k * DT
        v = wide(t)
        faces = [face(p + np.array([0.0, 0.01 * k, 0.0]), v.origin_m, t,
                      noise=tuple(rng.normal(0.0, (0.002, 0.002, 0.05))))
                 for p in people]
        ordered.update_faces(t, faces, [v])
        shuffled.update_faces(t, [faces[j] for j in rng.permutation(len(faces))], [v])
    a, b = ordered.persons(t), shuffled.persons(t)
    assert len(a) == len(b) == len(people) and all(p.status == "confirmed" for p in a)
    by_place = sorted(b, key=lambda p: p.position_m[1])
    for p, q in zip(sorted(a, key=lambda p: p.position_m[1]), by_place):
        assert p.position_m == q.position_m and p.covariance == q.covariance
