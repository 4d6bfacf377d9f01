"""A face batch as arrays: the validity tests of ``association.valid_face`` on one array of
all the batch's faces, so a crowd costs a few numpy calls instead of a dozen Python ones per
face; the array is then the faces' ``association.face_arrays``, made once."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from attention.association import MAX_RANGE_M, face_arrays, valid_face
from attention.stacked import well_conditioned_all
from perception.measurements import FaceMeasurement


def valid_faces(faces: Sequence[FaceMeasurement]
                ) -> tuple[list[FaceMeasurement], np.ndarray]:
    """The faces that pass ``valid_face`` and their ``face_arrays``: the same tests, on one
    array of the batch (one numpy call per test, not a dozen Python ones per face). Faces
    whose fields are not all numbers are judged one by one."""
    rows = []
    try:
        for m in faces:
            ox, oy, oz = m.origin_m
            (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = m.covariance
            rows.append((m.stamp_s, m.azimuth_rad, m.elevation_rad, m.range_m, ox, oy, oz,
                         a00, a01, a02, a10, a11, a12, a20, a21, a22))
        a = np.array(rows)
    except (TypeError, ValueError, OverflowError):
        a = None
    if a is None or a.dtype != np.float64 or a.shape != (len(faces), 16):
        kept = [m for m in faces if valid_face(m)]
        return kept, face_arrays(kept)
    _, az, el, rng, _, _, _, c00, c01, c02, c10, c11, c12, c20, c21, c22 = a.T
    with np.errstate(all="ignore"):
        tol = 1e-9 * (np.abs(c00) + np.abs(c11) + np.abs(c22))
        ok = (np.isfinite(a).all(axis=1) & (rng > 0.0) & (rng <= MAX_RANGE_M)
              & (np.abs(el) < 0.5 * math.pi) & (np.abs(az) <= 4.0 * math.pi)
              & (np.abs(a[:, 4:7]).max(axis=1) <= MAX_RANGE_M)
              & (np.abs(c01 - c10) <= tol) & (np.abs(c02 - c20) <= tol)
              & (np.abs(c12 - c21) <= tol)
              & (c00 >= 1e-12) & (c00 <= 0.25) & (c11 >= 1e-12) & (c11 <= 0.25)
              & ((1e-5 * rng) ** 2 <= c22) & (c22 <= rng**2)
              & well_conditioned_all(a[:, 7:].reshape(-1, 3, 3)))
    if ok.all():
        return list(faces), a[:, 1:]
    keep = ok.tolist()
    return [m for m, k in zip(faces, keep) if k], a[ok, 1:]
