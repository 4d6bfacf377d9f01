"""The face batch's array steps give what their one-by-one counterparts give: the validity
test, the gating's Jacobians, the assignment's shortcut and the prediction from the last
stacked update's arrays."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import linear_sum_assignment

from attention.association import (
    FORBIDDEN,
    RANGE_GATE_INFLATION,
    Gates,
    assign,
    associate_faces,
    face_arrays,
    face_position,
    valid_face,
)
from attention.face_batch import valid_faces
from attention.face_geometry import track_geometry
from attention.gating import face_gating, offset_jacobians
from attention.measurement_models import face_jacobian
from attention.stacked import face_updates, predict_all
from attention.track import MotionModel, Track
from config import load_config
from perception.measurements import FaceMeasurement

SETTINGS = load_config().attention.belief
MODEL = MotionModel(SETTINGS.accel_sigma_m_s2, SETTINGS.initial_speed_sigma_m_s)


def face(az: float = 0.1, el: float = 0.05, rng: float = 2.0, c00: float = 1e-4,
         c22: float | None = None, off: float = 0.0, asym: float = 0.0,
         origin: tuple = (0.05, 0.0, 1.3), stamp: float = 1.0) -> FaceMeasurement:
    """A face with its fields as given (the covariance's range variance 12.8 % of the range
    by default)."""
    c22 = (0.128 * rng) ** 2 if c22 is None else c22
    cov = ((c00, off, 0.0), (off + asym, 1e-4, 0.0), (0.0, 0.0, c22))
    return FaceMeasurement(stamp, "wide", az, el, rng, cov, origin, 0.9, (0.0, 0.0, 9.0, 9.0))


def test_valid_faces_judges_each_face_as_valid_face_does() -> None:
    nx = np.nextafter
    faces = [face(), face(az=4 * math.pi), face(az=float(nx(4 * math.pi, 9.0))),
             face(el=0.5 * math.pi), face(el=float(nx(0.5 * math.pi, 0.0))),
             face(rng=100.0), face(rng=float(nx(100.0, 200.0))), face(rng=0.0),
             face(origin=(100.0, -100.0, 0.0)), face(origin=(float(nx(-100.0, -200.0)), 0, 0)),
             face(c00=1e-12), face(c00=float(nx(1e-12, 0.0))), face(c00=0.25),
             face(c00=float(nx(0.25, 1.0))), face(c22=(1e-5 * 2.0) ** 2),
             face(c22=float(nx((1e-5 * 2.0) ** 2, 0.0))), face(c22=4.0),
             face(c22=float(nx(4.0, 9.0))), face(off=9.99e-5), face(off=1e-4),
             face(asym=1e-18), face(asym=1e-12), face(stamp=math.nan),
             face(origin=(0.0, math.inf, 0.0)), face(off=math.nan)]
    kept, rows = valid_faces(faces)
    ref = [m for m in faces if valid_face(m)]
    assert kept == ref and 0 < len(ref) < len(faces)
    assert np.array_equal(rows, face_arrays(ref))
    odd = [face(), FaceMeasurement(0.0, "wide", "x", 0.1, 2.0,  # type: ignore[arg-type]
                                   ((1e-4, 0, 0), (0, 1e-4, 0), (0, 0, 0.1)), (0, 0, 1), 0.9,
                                   (0, 0, 1, 1)),
           FaceMeasurement(0.0, "wide", 0.1, 0.1, 2.0, ((1e-4, 0), (0, 1e-4)),  # type: ignore
                           (0, 0, 1), 0.9, (0, 0, 1, 1))]
    kept, rows = valid_faces(odd)  # not all numbers: one by one
    assert kept == [odd[0]] and np.array_equal(rows, face_arrays(odd[:1]))


def test_gating_jacobians_are_the_one_track_jacobians_bit_for_bit() -> None:
    rng = np.random.default_rng(4)
    d = rng.normal(size=(50, 3)) * rng.uniform(0.1, 5.0, (50, 1))
    d[0, :2] = 0.0  # straight above the camera: the floored horizontal distance
    h, rxy, r = offset_jacobians(d)
    for k in range(len(d)):
        ref = face_jacobian(d[k], (0.0, 0.0, 0.0))
        assert np.array_equal(h[k], ref[:, :3])
        assert rxy[k] == math.sqrt(max(d[k, 0] ** 2 + d[k, 1] ** 2, 1e-12))
        assert r[k] == math.sqrt(max(d[k, 0] ** 2 + d[k, 1] ** 2, 1e-12) + d[k, 2] ** 2)


def test_assign_without_shared_pairs_is_linear_sum_assignment() -> None:
    rng = np.random.default_rng(5)
    for _ in range(300):
        n, m = rng.integers(1, 9, 2)
        d2 = np.full((n, m), np.inf)
        for i, j in zip(rng.permutation(n), rng.permutation(m)):
            d2[i, j] = rng.uniform(0.0, 15.0)
        cost = d2 + rng.normal(0.0, 10.0, (n, m))
        ok = d2 <= 11.3
        rows, cols = linear_sum_assignment(np.where(ok, cost, FORBIDDEN))
        keep = ok[rows, cols]
        assert assign(d2, cost, 11.3) == list(zip(rows[keep].tolist(), cols[keep].tolist()))


def test_association_from_the_gated_pairs_is_assign_on_the_gating() -> None:
    """associate_faces assigns from the gated pairs alone, spreading them over (N, M) arrays
    only for a conflict: the pairs assign gives on face_gating's arrays, either way."""
    gates = Gates.at(SETTINGS.gate_probability)
    rng = np.random.default_rng(8)
    conflicts = 0
    for _ in range(60):
        n = int(rng.integers(2, 12))
        az = np.sort(rng.uniform(-0.4, 0.4, n))  # some close enough to gate two ways
        tracks = []
        for k, a in enumerate(az):
            pos, cov = face_position(face(float(a), 0.05, float(rng.uniform(1.5, 4.0))))
            tracks.append(Track(k + 1, 1.0, pos, cov, MODEL.initial_velocity_cov, 5))
        faces = [face(float(a + rng.normal(0.0, 0.01)), 0.05 + float(rng.normal(0.0, 0.01)),
                      float(np.linalg.norm(tr.kf.x[:3] - (0.05, 0.0, 1.3))))
                 for tr, a in zip(tracks, az) if rng.random() < 0.9]
        x, p = np.array([tr.kf.x for tr in tracks]), np.array([tr.kf.P for tr in tracks])
        rows = face_arrays(faces)
        geometry = track_geometry(x, p, rows[0, 3:6].copy()) if faces else None
        got = associate_faces(tracks, faces, gates, 5, x[:, :3].copy(), p[:, :3, :3], rows,
                              geometry)
        r_gate = rows[:, 6:].reshape(-1, 3, 3).copy()
        r_gate[:, 2, 2] *= RANGE_GATE_INFLATION
        d2, cost, _ = face_gating(x[:, :3], p[:, :3, :3], rows[:, 3:6], rows[:, :3], r_gate,
                                  max(gates.face, gates.exclusion), geometry)
        ok = d2 <= gates.face
        conflicts += bool(ok.sum(axis=0).max(initial=0) > 1 or ok.sum(axis=1).max() > 1)
        want = {j: i for i, j in assign(d2, cost, gates.face)}
        assert [k for k, (_, _, kind, _) in enumerate(got) if kind == "full"] == sorted(want)
        assert all(got[j][0] is tracks[i] and got[j][1] is faces[j] for j, i in want.items())
    assert 0 < conflicts < 60


def test_prediction_from_the_last_stacked_update_is_the_restacked_one() -> None:
    rng = np.random.default_rng(6)
    tracks, faces = [], []
    for k in range(6):
        p = np.array([1.5 + 2.0 * rng.random(), rng.uniform(-1.0, 1.0), 1.6])
        tr = Track(k + 1, 0.0, p, 0.01 * np.eye(3), MODEL.initial_velocity_cov, 5)
        d = p - np.array((0.05, 0.0, 1.3))
        faces.append(face(math.atan2(d[1], d[0]) + 0.002, math.atan2(d[2], math.hypot(*d[:2])),
                          float(np.linalg.norm(d)) + 0.05, c00=1.6e-5))
        tracks.append(tr)
    predict_all(tracks, 0.05, MODEL)
    x, p = np.array([tr.kf.x for tr in tracks]), np.array([tr.kf.P for tr in tracks])
    rows: list = []
    done = face_updates(x, p, faces, (), face_arrays(faces), rows)
    assert len(rows) == 4
    for tr, got in zip(tracks, done):
        assert isinstance(got, tuple)
        tr.kf.x, tr.kf.P = got
    twins = []
    for tr in tracks:
        c = Track(tr.id, tr.t_s, tr.kf.x[:3], tr.kf.P[:3, :3], tr.kf.P[3:, 3:], 5)
        c.kf.x, c.kf.P, c.last_seen_s = tr.kf.x.copy(), tr.kf.P.copy(), tr.last_seen_s
        twins.append(c)
    a = predict_all(tracks, 0.1, MODEL, tuple(rows))  # type: ignore[arg-type]
    b = predict_all(twins, 0.1, MODEL)
    assert a is not None and b is not None
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    tracks[2].kf.x = tracks[2].kf.x.copy()  # not the rows' views any more: restacked
    a = predict_all(tracks, 0.2, MODEL, tuple(rows))  # type: ignore[arg-type]
    b = predict_all(twins, 0.2, MODEL)
    assert a is not None and b is not None
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
