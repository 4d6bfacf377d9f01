"""Mahalanobis gating of track-face pairs in measurement space (azimuth, elevation, range),
vectorised over the pairs that could gate (``attention.association`` assigns them): the
Jacobians of the bearing and range, the innovation covariances' inverses by cofactors."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from attention.face_geometry import TrackGeometry


def offset_jacobians(d: np.ndarray, h: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """d(azimuth, elevation, range) / d(x, y, z) of points at offsets ``d`` (K, 3) from their
    camera: (K, 3, 3), with the horizontal distance and the range (K,); entry by entry the
    one-track ``face_jacobian``'s floats, an entry (or a row) of the Jacobian per numpy call.
    Written into the first three columns of ``h`` (K, 3, >= 3; zeros) if given."""
    sq = d * d
    rxy2 = np.maximum(sq[:, 0] + sq[:, 1], 1e-12)
    rxy = np.sqrt(rxy2)
    r2 = rxy2 + sq[:, 2]
    rng = np.sqrt(r2)
    if h is None:
        h = np.zeros((len(d), 3, 3))
    # entry by entry (a column of h each: cheaper than broadcasting into two of them)
    dx, dy, dz = d[:, 0], d[:, 1], d[:, 2]
    h00 = h[:, 0, 0]
    np.divide(dy, rxy2, out=h00)  # -dy / rxy2, negated after (exact)
    np.negative(h00, out=h00)
    np.divide(dx, rxy2, out=h[:, 0, 1])
    ndz, den = -dz, r2 * rxy  # -dx dz / (r2 rxy) as dx (-dz) / (r2 rxy) (exact)
    h10, h11 = h[:, 1, 0], h[:, 1, 1]
    np.multiply(dx, ndz, out=h10)
    np.divide(h10, den, out=h10)
    np.multiply(dy, ndz, out=h11)
    np.divide(h11, den, out=h11)
    np.divide(rxy, r2, out=h[:, 1, 2])
    np.divide(d, rng[:, None], out=h[:, 2, :3])
    return h, rxy, rng


# S (3x3 symmetric, row-major as 9) -> its cofactors c00, c11, c22, c01, c02, c12: each is
# S[a] S[b] - S[c] S[d] with (a, b, c, d) the columns of these index rows
COFACTORS = np.array([[4, 0, 0, 2, 1, 1], [8, 8, 4, 5, 5, 2],
                       [5, 2, 1, 1, 2, 0], [5, 2, 1, 8, 4, 5]]).ravel()
_D2_WEIGHTS = np.array([1.0, 1.0, 1.0, 2.0, 2.0, 2.0])  # y' adj(S) y = these . (q * c)
# the bearing's y' adj(S_2x2) y = y0^2 S11 - 2 y0 y1 S01 + y1^2 S00: products q, S, weights
_BEARING_S = np.array([4, 1, 0])
_BEARING_WEIGHTS = np.array([1.0, -2.0, 1.0])
# S's columns for the cofactors, then the bearing's; the products y_a y_b: those of the
# cofactors (y0 y0, y1 y1, y2 y2, y0 y1, y0 y2, y1 y2), then the bearing's (y0 y0, y0 y1,
# y1 y1): each gathered at once
_S_TERMS = np.concatenate([COFACTORS, _BEARING_S])
_PRODUCTS = np.array([[0, 1, 2, 0, 0, 1, 0, 0, 1], [0, 1, 2, 1, 2, 2, 0, 1, 1]]).ravel()
_S00, _S01, _S02 = (_S_TERMS.tolist().index(k) for k in range(3))  # rows of S[0, :]


def face_gating(positions_m: np.ndarray, position_covs: np.ndarray, origins_m: np.ndarray,
                z: np.ndarray, r: np.ndarray, max_gate: float = math.inf,
                geometry: TrackGeometry | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mahalanobis d^2, cost d^2 + ln det S and the bearing-only d^2 (azimuth and elevation,
    2 dof) of every track-face pair.

    ``positions_m`` (N, 3) and ``position_covs`` (N, 3, 3) are the tracks' predicted positions;
    ``origins_m`` (M, 3), ``z`` (M, 3: azimuth, elevation, range) and ``r`` (M, 3, 3) the
    faces. Returns three (N, M) arrays, ``inf`` where not computed or not finite. Pairs
    whose azimuths alone put them beyond ``max_gate`` are not computed: with many people
    most pairs are far apart, so the cost grows with the pairs that could gate.
    ``geometry``: the tracks' ``face_geometry.track_geometry`` from the one origin every
    face shares, if the caller has it: then the pre-gate and S are made per track, not per
    pair (the same quantities; rounding can differ in the last bit).
    """
    return spread_pairs(len(positions_m), len(z), gated_pairs(positions_m, position_covs,
                                                          origins_m, z, r, max_gate, geometry))


GatedPairs = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def spread_pairs(n: int, m: int, pairs: GatedPairs | None
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``face_gating``'s three (N, M) arrays of its valid pairs' values, inf elsewhere."""
    out = np.empty((3, n, m))  # d2, cost, bearing d2
    out.fill(math.inf)
    if pairs is not None:
        ii, jj, vals, ok = pairs
        if all(ok.tolist()):
            out[:, ii, jj] = vals
        else:
            out[:, ii[ok], jj[ok]] = vals[:, ok]
    return out[0], out[1], out[2]


def gated_pairs(positions_m: np.ndarray, position_covs: np.ndarray, origins_m: np.ndarray,
                 z: np.ndarray, r: np.ndarray, max_gate: float,
                 geometry: TrackGeometry | None) -> GatedPairs | None:
    """The pairs ``face_gating`` computes, before they are spread over its (N, M) arrays:
    their track and face indices (row-major order), their d2, cost and bearing d2 (3, K)
    and which of them are valid; None if none passes the azimuth pre-gate."""
    if geometry is not None:
        # (the tracks' states and the faces are finite here: no errstate needed)
        pred, hph = geometry.predicted, geometry.hph
        daz = z[None, :, 0] - pred[:, None, 0]
        wrap = geometry.wraps(z[:, 0])
        if wrap:
            daz = (daz + math.pi) % (2 * math.pi) - math.pi
        ii, jj = _nonzero(daz * daz <= max_gate * (hph[:, None, 0, 0] + r[None, :, 0, 0]))
        if ii.size == 0:
            return None
        s = (hph[ii] + r[jj]).reshape(-1, 9)
        y = z[jj] - pred[ii]
        return _pair_distances(ii, jj, s, y, wrap)
    # Pre-gate on azimuth alone: any quadratic form y' S^-1 y >= y_az^2 / S_az,az (the
    # marginal), so pairs beyond the gate in azimuth cannot gate in any of the three.
    sx = positions_m[:, 0:1] - origins_m[None, :, 0]
    sy = positions_m[:, 1:2] - origins_m[None, :, 1]
    sx2, sy2 = sx * sx, sy * sy
    rxy2 = np.maximum(sx2 + sy2, 1e-12)
    p = position_covs.reshape(-1, 9)
    with np.errstate(all="ignore"):
        daz = (z[None, :, 0] - np.arctan2(sy, sx) + math.pi) % (2 * math.pi) - math.pi
        # h = (-sy, sx) / rxy2: h P h' in the terms (and the rounding) of h_a^2 P00 + 2 h_a
        # h_b P01 + h_b^2 P11 with h_a = -sy, h_b = sx
        s_az = (sy2 * p[:, None, 0] - (2.0 * sy) * sx * p[:, None, 1]
                + sx2 * p[:, None, 4]) / (rxy2 * rxy2) + r[None, :, 0, 0]
        ii, jj = _nonzero(daz * daz <= max_gate * s_az)
        if ii.size == 0:
            return None
        d = positions_m[ii] - origins_m[jj]  # (K, 3)
        h, rxy, rng = offset_jacobians(d)
        s = (h @ position_covs[ii] @ h.transpose(0, 2, 1) + r[jj]).reshape(-1, 9)
        y = z[jj] - np.column_stack((np.arctan2(d[:, 1], d[:, 0]), np.arctan2(d[:, 2], rxy),
                                     rng))
    return _pair_distances(ii, jj, s, y)


def _nonzero(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.nonzero`` of an (N, M) mask: for a big one by the flat indices (numpy's
    multi-index costs more than the division from some thousand entries on)."""
    if mask.size < NONZERO_FLAT_FROM:
        return np.nonzero(mask)  # type: ignore[return-value]
    return np.divmod(np.flatnonzero(mask), mask.shape[1])


NONZERO_FLAT_FROM = 1000


def _pair_distances(ii: np.ndarray, jj: np.ndarray, s: np.ndarray, y: np.ndarray,
                    wrap: bool = True) -> GatedPairs:
    """``face_gating``'s three values of the pairs (``ii``, ``jj``) with innovation
    covariances ``s`` (K, 9) and innovations ``y`` (K, 3; its angles wrapped here unless
    ``wrap`` is False: none can need it), and which are valid."""
    with np.errstate(all="ignore"):
        if wrap:
            y[:, :2] = (y[:, :2] + math.pi) % (2.0 * math.pi) - math.pi
        # S^-1 by cofactors (S symmetric 3x3): cheaper than batched solves for few pairs
        # (as rows of all the pairs' each: contiguous operands)
        terms = s.T[_S_TERMS]
        c = terms[0:6] * terms[6:12] - terms[12:18] * terms[18:24]  # c00 c11 c22 c01 c02 c12
        s00, s01, s02 = terms[_S00], terms[_S01], terms[_S02]
        det = s00 * c[0] + s01 * c[3] + s02 * c[4]  # (in add.reduce's order)
        yy = y.T[_PRODUCTS]
        q = yy[:9] * yy[9:]  # the cofactors' six, then the bearing's three
        vals = np.empty((3, len(ii)))  # d2, cost, bearing d2
        # d2's weighted sum over each pair's row, a (K, 6) product as before (over the
        # (6, K) rows it rounds otherwise); the bearing's three terms round alike either way
        d2 = np.divide(np.ascontiguousarray((q[:6] * c).T) @ _D2_WEIGHTS, det, out=vals[0])
        d2_bearing = np.divide(_BEARING_WEIGHTS @ (q[6:] * terms[24:]), c[2], out=vals[2])
        cost = np.add(d2, np.log(det), out=vals[1])
        # a finite cost has det S > 0 (its log is finite)
        ok = (np.isfinite(cost) & (np.minimum(c[2], s00) > 0.0)
              & (np.minimum(d2, d2_bearing) >= 0.0))
    return ii, jj, vals, ok
