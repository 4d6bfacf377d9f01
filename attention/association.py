"""Data association of faces to tracks: Mahalanobis gating in measurement space and a global
assignment (``scipy.optimize.linear_sum_assignment``), vectorised over all pairs; and the
checks that keep malformed measurements out of the filters.

The cost of a pair is its negative log likelihood up to a constant, d^2 + ln det S: with
d^2 alone a very uncertain track (a lost one, a heard speaker) would win every detection near
it. Pairs outside the gate cost ``FORBIDDEN``, so the assignment first takes as many gated
pairs as it can and then the cheapest of those; forbidden pairs are dropped afterwards.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import repeat
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

from attention.track import Track, well_conditioned

if TYPE_CHECKING:
    from attention.face_geometry import TrackGeometry
from perception.measurements import FaceMeasurement, SoundMeasurement

FORBIDDEN = 1e9
# Ranges from face size have heavier tails than their sd says (face sizes vary, faces turn):
# gating and assignment take the range variance this many times larger; updates do not.
RANGE_GATE_INFLATION = 4.0
# Confirmed and lost tracks more uncertain than this (sd, m) are not given faces directly: a
# single face (or a false detection) could drag them anywhere. Faces there start a track, and
# once that is confirmed it is merged into the old one, which keeps its id
# (``Belief._reacquire``). Tentative tracks always take faces: started by a face whose range
# is poor (one cut by the image's side), they would otherwise never gather the hits to
# confirm, and each next face of that person would start one more.
REACQUIRE_SIGMA_M = 0.5
MAX_RANGE_M = 100.0  # no face is this far; nor is a sensor this far from the robot's feet


@dataclass(frozen=True)
class Gates:
    """Chi-square gates (on d^2): a face (3 dof), its bearing alone (2 dof), a sound's cone
    angle (1 dof), and the wider bearing gate inside which no new track is started (a face
    that close to a seen face's bearing would be hidden behind it)."""

    face: float
    bearing: float
    sound: float
    exclusion: float

    @classmethod
    def at(cls, probability: float) -> Gates:
        return cls(gate_threshold(probability, 3), gate_threshold(probability, 2),
                   gate_threshold(probability, 1),
                   gate_threshold(1.0 - (1.0 - probability) / 100.0, 2))


def plausible_covariance(a: Sequence[Sequence[float]], range_m: float) -> bool:
    """A finite, symmetric, well-conditioned positive-definite face covariance whose sds lie
    within what any camera could report (angles 1e-6..0.5 rad, range 1e-5..1x the range)."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = a
    if not math.isfinite(a00 + a01 + a02 + a10 + a11 + a12 + a20 + a21 + a22):
        return False
    tol = 1e-9 * (abs(a00) + abs(a11) + abs(a22))
    if abs(a01 - a10) > tol or abs(a02 - a20) > tol or abs(a12 - a21) > tol:
        return False
    if not (1e-12 <= a00 <= 0.25 and 1e-12 <= a11 <= 0.25
            and (1e-5 * range_m) ** 2 <= a22 <= range_m**2):
        return False
    return well_conditioned((a00, a01, a02), (a10, a11, a12), (a20, a21, a22))


def face_position(m: FaceMeasurement) -> tuple[np.ndarray, np.ndarray]:
    """The face's position and its 3x3 covariance J R J^T (spherical -> Cartesian)."""
    ca, sa = math.cos(m.azimuth_rad), math.sin(m.azimuth_rad)
    ce, se = math.cos(m.elevation_rad), math.sin(m.elevation_rad)
    r = m.range_m
    j = np.array([[-r * ce * sa, -r * se * ca, ce * ca],
                  [r * ce * ca, -r * se * sa, ce * sa],
                  [0.0, r * ce, se]])
    cov = j @ np.asarray(m.covariance, dtype=float) @ j.T
    return np.asarray(m.position_m(), dtype=float), 0.5 * (cov + cov.T)


def valid_face(m: FaceMeasurement) -> bool:
    """Finite bearing, a range in (0, ``MAX_RANGE_M``], an origin within that of the robot,
    and a plausible covariance."""
    try:
        ox, oy, oz = m.origin_m
        if not (math.isfinite(m.stamp_s + m.azimuth_rad + m.elevation_rad + m.range_m
                              + ox + oy + oz)
                and 0.0 < m.range_m <= MAX_RANGE_M and abs(m.elevation_rad) < 0.5 * math.pi
                and abs(m.azimuth_rad) <= 4.0 * math.pi
                and max(abs(ox), abs(oy), abs(oz)) <= MAX_RANGE_M):
            return False
        return plausible_covariance(m.covariance, m.range_m)
    except (TypeError, ValueError):
        return False


def face_arrays(faces: Sequence[FaceMeasurement]) -> np.ndarray:
    """The faces' (azimuth, elevation, range, origin, covariance row by row) as one (M, 15)
    array: one conversion per batch for the gating and the updates, not one per field."""
    rows = [(m.azimuth_rad, m.elevation_rad, m.range_m, *m.origin_m, *m.covariance[0],
             *m.covariance[1], *m.covariance[2]) for m in faces]
    return np.array(rows, dtype=float).reshape(-1, 15)


def valid_sound(m: SoundMeasurement) -> bool:
    """Finite cone angle within +-pi/2, positive sd, finite origin and a unit axis."""
    try:
        ox, oy, oz = m.origin_m
        ax, ay, az = m.axis_m
        return (math.isfinite(m.stamp_s + m.cone_angle_rad + m.sigma_rad + m.azimuth_rad
                              + ox + oy + oz + ax + ay + az)
                and m.sigma_rad > 0.0 and abs(m.cone_angle_rad) <= 0.5 * math.pi
                and abs(m.azimuth_rad) <= 4.0 * math.pi
                and max(abs(ox), abs(oy), abs(oz)) <= MAX_RANGE_M
                and abs(math.sqrt(ax * ax + ay * ay + az * az) - 1.0) < 0.05)
    except (TypeError, ValueError):
        return False


def gate_threshold(probability: float, dof: int) -> float:
    """The chi-square quantile: d^2 below it holds ``probability`` of true pairs."""
    return float(chi2.ppf(probability, dof))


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
_COFACTORS = np.array([[4, 0, 0, 2, 1, 1], [8, 8, 4, 5, 5, 2],
                       [5, 2, 1, 1, 2, 0], [5, 2, 1, 8, 4, 5]]).ravel()
_D2_WEIGHTS = np.array([1.0, 1.0, 1.0, 2.0, 2.0, 2.0])  # y' adj(S) y = these . (q * c)
# the bearing's y' adj(S_2x2) y = y0^2 S11 - 2 y0 y1 S01 + y1^2 S00: products q, S, weights
_BEARING_S = np.array([4, 1, 0])
_BEARING_WEIGHTS = np.array([1.0, -2.0, 1.0])
# S's columns for the cofactors, then the bearing's; the products y_a y_b: those of the
# cofactors (y0 y0, y1 y1, y2 y2, y0 y1, y0 y2, y1 y2), then the bearing's (y0 y0, y0 y1,
# y1 y1): each gathered at once
_S_TERMS = np.concatenate([_COFACTORS, _BEARING_S])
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
    return _spread(len(positions_m), len(z), _gated_pairs(positions_m, position_covs,
                                                          origins_m, z, r, max_gate, geometry))


GatedPairs = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _spread(n: int, m: int, pairs: GatedPairs | None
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


def _gated_pairs(positions_m: np.ndarray, position_covs: np.ndarray, origins_m: np.ndarray,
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


def assign(d2: np.ndarray, cost: np.ndarray, gate: float) -> list[tuple[int, int]]:
    """Globally optimal (row, column) pairs among those with ``d2 <= gate``."""
    if d2.size == 0:
        return []
    ok = d2 <= gate
    rows, cols = np.nonzero(ok)  # in row order
    if not len(rows):
        return []
    found = _one_to_one(rows.tolist(), cols.tolist())
    return _optimal(ok, cost) if found is None else found


def _one_to_one(rows: list[int], cols: list[int]) -> list[tuple[int, int]] | None:
    """The gated pairs (``rows``, ``cols``, in row order) if no track or face is in two: the
    optimal assignment then takes them all (any other has a forbidden pair more), in row
    order as linear_sum_assignment gives; else None."""
    if len(set(rows)) == len(rows) == len(set(cols)):
        return list(zip(rows, cols))
    return None


def _optimal(ok: np.ndarray, cost: np.ndarray) -> list[tuple[int, int]]:
    """The pairs of least total cost among those ``ok`` (N, M): as many as can be, then the
    cheapest (``linear_sum_assignment`` with the others ``FORBIDDEN``)."""
    rows, cols = linear_sum_assignment(np.where(ok, cost, FORBIDDEN))
    keep = ok[rows, cols]
    return list(zip(rows[keep].tolist(), cols[keep].tolist()))


def greedy_assign(d2: np.ndarray, gate: float) -> list[tuple[int, int]]:
    """Nearest-first greedy assignment by d^2 (for comparison in tests and benchmarks)."""
    pairs = sorted((float(d2[i, j]), i, j) for i in range(d2.shape[0])
                   for j in range(d2.shape[1]) if d2[i, j] <= gate)
    used_r: set[int] = set()
    used_c: set[int] = set()
    out = []
    for _, i, j in pairs:
        if i not in used_r and j not in used_c:
            used_r.add(i)
            used_c.add(j)
            out.append((i, j))
    return out


Pairing = tuple[Track | None, FaceMeasurement, str, np.ndarray]


def associate_faces(all_tracks: list[Track], faces: list[FaceMeasurement], gates: Gates,
                    batch: int, positions: np.ndarray | None = None,
                    position_covs: np.ndarray | None = None,
                    rows: np.ndarray | None = None,
                    geometry: TrackGeometry | None = None) -> list[Pairing]:
    """The faces of one camera paired with tracks, each with how it is to be used: 'full'
    (bearing and range), 'bearing' (its bearing gates with a track seen in this or the last
    batch that has no other face of this camera, its range does not: one camera cannot see
    two faces at one bearing, so the range is an outlier), 'duplicate' (at or just outside
    the bearing of such a track that has its face: dropped) or 'new' (start a track); and
    the face's covariance as an array. ``batch`` is the number of this face batch;
    ``positions`` (N, 3) and ``position_covs`` (N, 3, 3) the tracks' positions and their
    covariances stacked, ``rows`` the faces' ``face_arrays`` and ``geometry`` the tracks'
    ``face_geometry.track_geometry`` from the faces' shared origin, if the caller has them."""
    if rows is None:
        rows = face_arrays(faces)
    r = rows[:, 6:].reshape(-1, 3, 3)
    cov = np.array([tr.kf.P[:3, :3] for tr in all_tracks]).reshape(-1, 3, 3) \
        if position_covs is None else position_covs
    # the trace (>= the largest eigenvalue), summed in np.trace's order
    spread = cov[:, 0, 0] + cov[:, 1, 1] + cov[:, 2, 2]
    limit = REACQUIRE_SIGMA_M**2
    if len(spread) and np.maximum.reduce(spread) <= limit:  # all certain enough (no nan)
        direct = list(range(len(all_tracks)))
    else:
        direct = [k for k, (tr, sp) in enumerate(zip(all_tracks, spread.tolist()))
                  if sp <= limit or tr.status == "tentative" or tr.unseen_speaker]
    if not direct:
        return [(None, m, "new", r[j]) for j, m in enumerate(faces)]
    if positions is None:
        positions = np.array([tr.kf.x[:3] for tr in all_tracks])
    if len(direct) == len(all_tracks):
        tracks = all_tracks
    else:
        tracks = [all_tracks[k] for k in direct]
        positions, cov = positions[direct], cov[direct]
        geometry = None if geometry is None else geometry.take(direct)
    r_gate = r.copy()
    r_gate[:, 2, 2] *= RANGE_GATE_INFLATION
    gated = _gated_pairs(positions, cov, rows[:, 3:6], rows[:, :3], r_gate,
                         max(gates.face, gates.exclusion), geometry)
    found: list[tuple[int, int]] | None = []
    spread = None  # face_gating's (N, M) arrays, made only when needed
    if gated is not None:  # assign's steps on the pairs computed alone
        ii, jj, vals, ok = gated
        within = ok & (vals[0] <= gates.face)
        rows_in, cols_in = ii[within].tolist(), jj[within].tolist()
        found = _one_to_one(rows_in, cols_in)  # (in row order)
        if found is None:  # a track or a face in two gated pairs
            spread = _spread(len(tracks), len(faces), gated)
            found = _optimal(spread[0] <= gates.face, spread[1])
        elif len(found) == len(faces):  # every face assigned, once (the usual case)
            owners = [tracks[0]] * len(faces)
            for i, j in found:
                owners[j] = tracks[i]
            return list(zip(owners, faces, repeat("full"), r))
    pairs = {j: i for i, j in found}
    if len(pairs) == len(faces):  # every face assigned
        owners = list(map(tracks.__getitem__, map(pairs.__getitem__, range(len(faces)))))
        return list(zip(owners, faces, repeat("full"), r))
    d2_bearing = (spread or _spread(len(tracks), len(faces), gated))[2]
    taken = set(pairs.values())
    current = None  # the tracks seen in this or the last batch, once a face needs them
    out: list[Pairing] = []
    for j, (m, rj) in enumerate(zip(faces, r)):
        if j in pairs:
            out.append((tracks[pairs[j]], m, "full", rj))
            continue
        if current is None:
            current = np.array([tr.hit_batch >= batch - 1 for tr in tracks])
        near = np.flatnonzero(current & (d2_bearing[:, j] <= gates.bearing))
        free = [i for i in near if i not in taken]
        if free:
            i = min(free, key=lambda k: d2_bearing[k, j])
            taken.add(i)
            out.append((tracks[i], m, "bearing", r[j]))
        elif (current & (d2_bearing[:, j] <= gates.exclusion)).any():
            out.append((None, m, "duplicate", r[j]))
        else:
            out.append((None, m, "new", r[j]))
    return out
