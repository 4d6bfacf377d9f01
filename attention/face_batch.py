"""A face batch as arrays: the validity tests of ``association.valid_face`` on one array of
all the batch's faces, so a crowd costs a few numpy calls instead of a dozen Python ones per
face; the array is then the faces' ``association.face_arrays``, made once."""

from __future__ import annotations

import math
from collections.abc import Sequence
from operator import attrgetter

import numpy as np

from attention.association import MAX_RANGE_M, face_arrays, valid_face
from attention.stacked import MINOR_COLUMNS, minors_above_floor
from perception.measurements import FaceMeasurement

_BIG = float(np.finfo(float).max)  # v <= this: v is finite (and v > -inf)
_FOUR_PI = 4.0 * math.pi
# valid_face's bounds on each column of the batch's array as LOW < v <= HIGH (a bound
# that valid_face takes as inclusive below, or exclusive above, is moved by one float):
# stamp, azimuth, elevation, range, origin x y z, then the covariance row by row (its
# diagonal as plausible_covariance bounds it; the range variance's range-relative bounds
# and the symmetry and conditioning tests are separate)
_LOW = np.array([-math.inf, np.nextafter(-_FOUR_PI, -math.inf), -0.5 * math.pi, 0.0,
                 *[np.nextafter(-MAX_RANGE_M, -math.inf)] * 3,
                 np.nextafter(1e-12, 0.0), -math.inf, -math.inf,
                 -math.inf, np.nextafter(1e-12, 0.0), -math.inf,
                 -math.inf, -math.inf, 0.0])
_HIGH = np.array([_BIG, _FOUR_PI, np.nextafter(0.5 * math.pi, 0.0), MAX_RANGE_M,
                  MAX_RANGE_M, MAX_RANGE_M, MAX_RANGE_M,
                  0.25, _BIG, _BIG, _BIG, 0.25, _BIG, _BIG, _BIG, _BIG])
# the covariance's ``stacked.MINOR_COLUMNS``, then a01 a02 a12 and a10 a20 a21 (the
# symmetry test's): the columns of the covariance tests, gathered at once
_COVARIANCE_TERMS = np.concatenate([7 + MINOR_COLUMNS, [8, 9, 12], [10, 13, 14]])
_SYMMETRY = len(MINOR_COLUMNS)
_FIELDS = attrgetter("stamp_s", "azimuth_rad", "elevation_rad", "range_m", "origin_m",
                     "covariance")


def valid_faces(faces: Sequence[FaceMeasurement]
                ) -> tuple[list[FaceMeasurement], np.ndarray]:
    """The faces that pass ``valid_face`` and their ``face_arrays``: the same tests, on one
    array of the batch (one numpy call per test, not a dozen Python ones per face). Faces
    whose fields are not all numbers are judged one by one."""
    fields: list = []  # the faces' 16 numbers each, in one flat list (one conversion)
    add = fields.extend
    try:  # (the unpacking checks the origin's and the covariance's shapes)
        for st, az, el, rg, (ox, oy, oz), ((a00, a01, a02), (a10, a11, a12),
                                           (a20, a21, a22)) in map(_FIELDS, faces):
            add((st, az, el, rg, ox, oy, oz, a00, a01, a02, a10, a11, a12, a20, a21, a22))
        flat = np.array(fields)
    except (TypeError, ValueError, OverflowError):
        flat = None
    if flat is None or flat.dtype != np.float64 or flat.shape != (16 * len(faces),):
        kept = [m for m in faces if valid_face(m)]
        return kept, face_arrays(kept)
    a = flat.reshape(-1, 16)
    rng, c00, c11, c22 = a[:, 3], a[:, 7], a[:, 11], a[:, 15]
    g = a.T[_COVARIANCE_TERMS]  # a row of all the faces' each
    sym = _SYMMETRY
    with np.errstate(all="ignore"):
        ok = (np.logical_and.reduce((a > _LOW) & (a <= _HIGH), axis=1)
              & ((1e-5 * rng) ** 2 <= c22) & (c22 <= rng**2)
              # symmetric: c00, c11 and c22 are positive here, their abs() themselves
              & np.logical_and.reduce(np.abs(g[sym:sym + 3] - g[sym + 3:])
                                      <= 1e-9 * (c00 + c11 + c22), axis=0)
              & minors_above_floor(g))
    keep = ok.tolist()
    if all(keep):
        return list(faces), a[:, 1:]
    return [m for m, k in zip(faces, keep) if k], a[ok, 1:]
