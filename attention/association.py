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

from attention.gating import gated_pairs, spread_pairs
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
    gated = gated_pairs(positions, cov, rows[:, 3:6], rows[:, :3], r_gate,
                         max(gates.face, gates.exclusion), geometry)
    found: list[tuple[int, int]] | None = []
    spread = None  # face_gating's (N, M) arrays, made only when needed
    if gated is not None:  # assign's steps on the pairs computed alone
        ii, jj, vals, ok = gated
        within = ok & (vals[0] <= gates.face)
        rows_in, cols_in = ii[within].tolist(), jj[within].tolist()
        found = _one_to_one(rows_in, cols_in)  # (in row order)
        if found is None:  # a track or a face in two gated pairs
            spread = spread_pairs(len(tracks), len(faces), gated)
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
    d2_bearing = (spread or spread_pairs(len(tracks), len(faces), gated))[2]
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
