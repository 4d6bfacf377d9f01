"""The belief's shortcuts give what the straightforward computations give."""

from __future__ import annotations

import math

import numpy as np

from attention.belief_life import too_uncertain
from attention.stacked import predict_all


def _covariances(rng: np.random.Generator, count: int) -> list[np.ndarray]:
    """6x6 covariances around the limit's scale: positive definite, indefinite, not quite
    symmetric, and with non-finite entries."""
    out = []
    for k in range(count):
        a = rng.normal(size=(6, 6)) * rng.choice([0.1, 0.5, 1.0, 1.5, 3.0])
        p = a @ a.T
        if k % 5 == 1:
            p[1, 0] += 0.3  # the lower triangle alone counts
        if k % 7 == 2:
            p[2, 2] = -abs(p[2, 2])  # indefinite
        if k % 11 == 3:
            p[k % 3, 0] = rng.choice([math.nan, math.inf, -math.inf])
        out.append(p)
    return out


def test_too_uncertain_is_the_eigenvalue_test() -> None:
    rng = np.random.default_rng(3)
    for limit in (0.25, 1.0, 2.25, 9.0):
        for p in _covariances(rng, 400):
            with np.errstate(all="ignore"):
                try:
                    want = float(np.linalg.eigvalsh(p[:3, :3])[-1]) > limit
                except np.linalg.LinAlgError:
                    continue
            assert too_uncertain(p, limit) == want


def test_too_uncertain_at_the_limit() -> None:
    # an eigenvalue at the limit, either side by a float: eigvalsh decides
    for lam in (np.nextafter(2.25, 0.0), 2.25, np.nextafter(2.25, 9.0)):
        p = np.diag([lam, 1e-3, 1e-3, 1.0, 1.0, 1.0])
        assert too_uncertain(p, 2.25) == (float(np.linalg.eigvalsh(p[:3, :3])[-1]) > 2.25)


def _cone_jacobian_reference(x: np.ndarray, origin_m, axis_m) -> np.ndarray:
    """The cone angle's Jacobian entry by entry, in numpy's scalars."""
    d = (x[0] - origin_m[0], x[1] - origin_m[1], x[2] - origin_m[2])
    r = max(math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]), 1e-9)
    along = d[0] * axis_m[0] + d[1] * axis_m[1] + d[2] * axis_m[2]
    u = along / r
    scale = 1.0 / math.sqrt(max(1.0 - u * u, 1e-6))
    h = np.zeros((1, 6))
    for k in range(3):
        h[0, k] = (axis_m[k] / r - along * d[k] / r**3) * scale
    return h


def test_cone_models_are_the_entrywise_ones() -> None:
    from attention.measurement_models import (
        cone_angle,
        cone_angle_gradient,
        cone_hx,
        cone_jacobian,
        range_xy_hx,
        range_xy_jacobian,
    )
    rng = np.random.default_rng(5)
    for k in range(3000):
        x = rng.normal(size=6) * rng.choice([0.01, 1.0, 5.0])
        origin = tuple(rng.normal(size=3).tolist()) if k % 2 else rng.normal(size=3)
        axis = rng.normal(size=3)
        axis = tuple((axis / np.linalg.norm(axis)).tolist())
        d = x[:3] - np.asarray(origin)
        r = max(math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]), 1e-9)
        u = (d[0] * axis[0] + d[1] * axis[1] + d[2] * axis[2]) / r
        angle = math.asin(max(-1.0, min(1.0, u)))
        assert cone_angle(x, origin, axis) == angle
        assert cone_hx(x, origin, axis).tolist() == [angle]
        want = _cone_jacobian_reference(x, origin, axis)
        assert cone_jacobian(x, origin, axis).tolist() == want.tolist()
        both = cone_angle_gradient(x, origin, axis)
        assert both[0] == angle and list(both[1]) == want[0, :3].tolist()
        dx, dy = x[0] - origin[0], x[1] - origin[1]
        rxy = max(math.hypot(dx, dy), 1e-9)
        assert range_xy_hx(x, origin).tolist() == [math.hypot(dx, dy)]
        assert range_xy_jacobian(x, origin).tolist() == [[dx / rxy, dy / rxy, 0, 0, 0, 0]]


def test_inverse_is_numpys() -> None:
    from attention.track import inverse
    rng = np.random.default_rng(9)
    values = np.exp(rng.uniform(-700.0, 700.0, 20000)) * rng.choice([-1.0, 1.0], 20000)
    for v in [*values.tolist(), 1.0, 3.0, 5e-324, -1e308]:
        s = np.array([[v]])
        assert inverse(s).tolist() == np.linalg.inv(s).tolist()
    for _ in range(200):
        s = rng.normal(size=(3, 3))
        assert inverse(s).tolist() == np.linalg.inv(s).tolist()
    with np.errstate(all="ignore"):
        for v in (math.nan, math.inf):
            assert np.array_equal(inverse(np.array([[v]])), np.linalg.inv(np.array([[v]])),
                                  equal_nan=True)


def test_face_models_are_the_entrywise_ones() -> None:
    from attention.measurement_models import face_hx, face_hx_floats, face_jacobian
    rng = np.random.default_rng(6)
    for k in range(3000):
        x = rng.normal(size=6) * rng.choice([0.01, 1.0, 5.0])
        if k % 50 == 0:
            x[:2] = 0.0  # straight above the camera: the floor of rxy^2
        origin = tuple(rng.normal(size=3).tolist()) if k % 2 else rng.normal(size=3)
        dx, dy, dz = x[0] - origin[0], x[1] - origin[1], x[2] - origin[2]
        rxy2 = max(dx * dx + dy * dy, 1e-12)
        rxy, r2 = math.sqrt(rxy2), rxy2 + dz * dz
        r = math.sqrt(r2)
        h = np.zeros((3, 6))
        h[0, 0], h[0, 1] = -dy / rxy2, dx / rxy2
        h[1, 0], h[1, 1], h[1, 2] = -dx * dz / (r2 * rxy), -dy * dz / (r2 * rxy), rxy / r2
        h[2, 0], h[2, 1], h[2, 2] = dx / r, dy / r, dz / r
        got = face_jacobian(x, origin)
        assert got.tolist() == h.tolist() and np.signbit(got).tolist() == np.signbit(h).tolist()
        hxy = math.hypot(dx, dy)
        want = (math.atan2(dy, dx), math.atan2(dz, hxy), math.sqrt(hxy * hxy + dz * dz))
        assert face_hx_floats(x, origin) == want
        assert face_hx(x, origin).tolist() == list(want)


def test_a_prediction_left_stacked_in_several_groups_is_each_track_s() -> None:
    from tests.test_belief_stacked import MODEL, copies, crowd
    for seed in range(6):
        tracks = crowd(6, seed)  # several step lengths and motions
        ref = copies(tracks)
        got = predict_all(tracks, 0.4, MODEL, write=False)
        assert got is not None
        for k, tr in enumerate(ref):
            tr.predict_to(0.4, MODEL)
            assert got[0][k].tolist() == tr.kf.x.tolist()
            assert got[1][k].tolist() == tr.kf.P.tolist()
        assert [tr.t_s for tr in tracks] == [0.4] * 6
    tracks = crowd(4, 1)
    tracks[2].t_s = 0.5  # one not predicted: nothing stacked
    assert predict_all(tracks, 0.4, MODEL, write=False) is None
