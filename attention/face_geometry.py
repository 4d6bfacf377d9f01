"""The tracks as one camera sees them: predicted azimuth, elevation and range, and the
products P H' and H P H' of the face model's Jacobian H, for every track at once.

A batch's faces of one camera share its origin, so these depend on the track alone: made
once per camera, they serve both the gating of every track-face pair
(``association.face_gating``) and the updates of the pairs assigned
(``stacked.face_updates``), instead of being made per pair for the one and again for the
other. The angles are numpy's ``arctan2`` (the one-track filter's ``math.atan2`` can differ
in the last bit).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from attention.gating import COFACTORS, offset_jacobians

# the adjugate of a symmetric 3x3 matrix, row-major: c00 c01 c02 / c01 c11 c12 / c02 c12 c22
# of association's cofactor terms (a product difference each)
_ADJUGATE_TERMS = COFACTORS.reshape(4, 6)[:, [0, 3, 4, 3, 1, 5, 4, 5, 2]].ravel()
_S00, _S01, _S02 = (_ADJUGATE_TERMS.tolist().index(k) for k in range(3))  # rows of S[0, :]


class TrackGeometry(NamedTuple):
    """Per track (N of them) seen from ``origin_m``: ``predicted`` (N, 3) azimuth, elevation,
    range; ``pht`` (N, 6, 3) P H'; ``hph`` (N, 3, 3) H P H' (H: ``face_jacobian`` of
    ``attention.measurement_models``).
    A named tuple: made once or twice per batch, a frozen dataclass' init costs more."""

    origin_m: np.ndarray
    predicted: np.ndarray
    pht: np.ndarray
    hph: np.ndarray
    azimuth_bound: float = math.pi  # at least the largest |predicted azimuth|
    faces_wrap: bool | None = None  # may_wrap of the faces' azimuths it was made for, if known

    def take(self, rows: list[int]) -> TrackGeometry:
        """The geometry of the tracks at ``rows`` (in that order), for the same faces."""
        return TrackGeometry(self.origin_m, self.predicted[rows], self.pht[rows],
                             self.hph[rows], self.azimuth_bound, self.faces_wrap)

    def wraps(self, azimuths: np.ndarray) -> bool:
        """``may_wrap`` of the azimuths of all the faces it was made for (known once, for
        the gating and the updates alike), or else of ``azimuths``."""
        return self.may_wrap(azimuths) if self.faces_wrap is None else self.faces_wrap

    def may_wrap(self, azimuths: np.ndarray) -> bool:
        """Whether a difference of these (faces') azimuths and the predicted ones can reach
        pi, so it needs wrapping (elevations, within +-pi/2 each, never do)."""
        return _may_wrap(azimuths, self.azimuth_bound)


def _may_wrap(azimuths: np.ndarray, bound: float) -> bool:
    """``TrackGeometry.may_wrap`` with predicted azimuths within +-``bound``."""
    return len(azimuths) > 0 and not (np.maximum.reduce(np.abs(azimuths)) + bound < math.pi)


def track_geometry(x: np.ndarray, p: np.ndarray, origin_m: np.ndarray,
                   face_azimuths: np.ndarray | None = None) -> TrackGeometry:
    """The geometry of tracks with states ``x`` (N, 6) and covariances ``p`` (N, 6, 6) seen
    from ``origin_m`` (3,); P H' and H P H' in the one-track update's order (P H' first).
    ``face_azimuths``: of the faces it is for, if every use takes all of them (then
    ``wraps`` is decided once)."""
    d = x[:, :3] - origin_m
    h = np.zeros((len(x), 3, 6))
    _, rxy, rng = offset_jacobians(d, h)
    predicted = np.empty((len(x), 3))
    np.arctan2(d[:, 1], d[:, 0], out=predicted[:, 0])
    np.arctan2(d[:, 2], rxy, out=predicted[:, 1])
    predicted[:, 2] = rng
    pht = p @ h.transpose(0, 2, 1)
    bound = float(np.maximum.reduce(np.abs(predicted[:, 0]))) if len(x) else 0.0
    return TrackGeometry(origin_m, predicted, pht, h @ pht, bound,
                         None if face_azimuths is None else _may_wrap(face_azimuths, bound))


def shared_origin(rows: np.ndarray) -> np.ndarray | None:
    """The origin of faces whose ``face_arrays`` are ``rows`` if they all share it, else
    None (then the gating and updates take each pair's own)."""
    if len(rows) == 0:
        return None
    origins = rows[:, 3:6]
    first = origins[0]
    return first.copy() if np.logical_and.reduce(origins == first, axis=None) else None


def symmetric_inverse(s: np.ndarray) -> np.ndarray | None:
    """The inverses of symmetric 3x3 matrices ``s`` (K, 3, 3) by their cofactors (a few
    numpy calls, not a LAPACK call per matrix); None if any determinant is not positive
    and finite (``s`` is then no covariance: the caller takes another way)."""
    g = s.reshape(-1, 9).T[_ADJUGATE_TERMS]  # a row of all the matrices' each (contiguous)
    adj = g[0:9] * g[9:18] - g[18:27] * g[27:36]  # row-major; its first row c00, c01, c02
    det = g[_S00] * adj[0] + g[_S01] * adj[1] + g[_S02] * adj[2]  # (in add.reduce's order)
    # every determinant in (0, inf): the least above 0, the largest below inf (a nan is
    # carried through by both reductions, and compares False)
    if len(det) and not (np.minimum.reduce(det) > 0.0 and np.maximum.reduce(det) < math.inf):
        return None
    return np.ascontiguousarray((adj / det).T).reshape(-1, 3, 3)
