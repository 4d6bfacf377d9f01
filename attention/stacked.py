"""The belief's filter steps for many tracks at once: prediction and face updates on stacked
state (N, 6) and covariance (N, 6, 6) arrays, so a crowd costs a few numpy calls per batch
instead of a few per person.

Each step is the same equations, in the same order, as the one-track filter
(``PersonEKF.predict``, ``PersonEKF.update`` with ``face_jacobian``/``face_hx``), and gives the
same floats: numpy's stacked ``matmul`` and ``inv`` run the per-matrix BLAS/LAPACK routine on
every item. The predicted measurement alone is taken per track with ``math`` (``face_hx``):
numpy's vectorised ``arctan2`` and ``hypot`` round differently in the last bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import repeat
from operator import attrgetter, is_, itemgetter

import numpy as np

from attention.association import Pairing, face_arrays
from attention.face_geometry import TrackGeometry, symmetric_inverse
from attention.gating import offset_jacobians
from attention.track import (
    COAST_AFTER_S,
    LINEAR_BEARING_RAD,
    MIN_CORRELATION_DET,
    MotionModel,
    Track,
)
from perception.measurements import FaceMeasurement

TWO_PI = 2.0 * math.pi


Rows = tuple[np.ndarray, np.ndarray, list[np.ndarray], list[np.ndarray]]
# the per-track fields the stacked steps read, fetched over a crowd at C speed
_T_S, _LAST_SEEN_S = attrgetter("t_s"), attrgetter("last_seen_s")
_KF, _KF_X, _KF_P = attrgetter("kf"), attrgetter("kf.x"), attrgetter("kf.P")
_UNSEEN = attrgetter("unseen_speaker")
_OWNER, _FACE, _KIND = itemgetter(0), itemgetter(1), itemgetter(2)


def predict_all(tracks: Sequence[Track], t_s: float, model: MotionModel,
                rows: Rows | None = None, write: bool = True
                ) -> tuple[np.ndarray, np.ndarray] | None:
    """``Track.predict_to(t_s)`` for every track: those sharing a step length and motion
    (F, Q) are predicted together; tracks already at or past ``t_s`` stay. Returns the
    states (N, 6) and covariances (N, 6, 6) stacked in the order of ``tracks`` when all of
    them were predicted together (the usual case), or with ``write`` False when all of them
    were predicted, else None. ``rows``: stacked states and
    covariances and their row views (``face_updates``' ``rows_out``); where every track
    still holds exactly those views, in order, they are taken as they are, not stacked
    again. ``write`` False: stacked states returned are not given to the tracks (only
    their times are), for a caller that replaces them all or else ``write_states`` them."""
    if len(tracks) == 1:  # one person: the track's own prediction, the same floats
        tracks[0].predict_to(t_s, model)
        return None
    groups: dict[tuple[float, bool], list[Track]] = {}
    times = list(map(_T_S, tracks))
    # Track.coasting; t_s - last_seen_s falls as last_seen_s grows (rounding is monotone),
    # so every track coasts alike when the least and the most recently seen ones do (a
    # last sighting is a face's stamp, and the belief takes finite stamps only)
    last = list(map(_LAST_SEEN_S, tracks))
    coast_first = t_s - min(last, default=0.0) > COAST_AFTER_S
    if times and times.count(times[0]) == len(times) \
            and coast_first == (t_s - max(last) > COAST_AFTER_S):  # the usual case: one group
        if t_s - times[0] > 0.0:
            groups[t_s - times[0], coast_first] = list(tracks)
    else:
        apart: dict[tuple[float, bool], list[int]] = {}  # the groups' rows
        for k, (t0, seen) in enumerate(zip(times, last)):
            if t_s - t0 > 0.0:
                apart.setdefault((t_s - t0, t_s - seen > COAST_AFTER_S), []).append(k)
        if not write and sum(map(len, apart.values())) == len(tracks):
            return _predicted_apart(tracks, t_s, model, apart, rows)
        groups = {key: [tracks[k] for k in at] for key, at in apart.items()}
    x = p = None
    stacked = len(groups) == 1 and len(next(iter(groups.values()))) == len(tracks)
    for (dt, coasting), group in groups.items():
        f, q = model.matrices(dt, coasting)
        x, p = propagate(f, q, *_held_or_stacked(group, rows))
        if write or not stacked:
            write_states(group, x, p)
        for tr in group:
            tr.t_s = t_s
    return (x, p) if stacked else None  # type: ignore[return-value]


def _predicted_apart(tracks: Sequence[Track], t_s: float, model: MotionModel,
                     groups: dict[tuple[float, bool], list[int]], rows: Rows | None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """``predict_all`` of tracks all predicted, in several groups (their rows in
    ``tracks``, by step and motion), stacked in the order of ``tracks`` and not written:
    each group's products on its own rows, as ``predict_all`` takes them."""
    xs, ps = _held_or_stacked(tracks, rows)
    x, p = np.empty_like(xs), np.empty_like(ps)
    for (dt, coasting), at in groups.items():
        f, q = model.matrices(dt, coasting)
        x[at], p[at] = propagate(f, q, xs[at], ps[at])
    for tr in tracks:
        tr.t_s = t_s
    return x, p


def _held_or_stacked(tracks: Sequence[Track], rows: Rows | None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """The states and covariances of ``tracks`` stacked: ``rows``' own arrays where every
    track still holds exactly their row views, in order, else stacked anew."""
    if rows is not None and len(tracks) == len(rows[2]) \
            and all(map(is_, map(_KF_X, tracks), rows[2])) \
            and all(map(is_, map(_KF_P, tracks), rows[3])):
        return rows[0], rows[1]
    return stack(tracks)


def propagate(f: np.ndarray, q: np.ndarray, xs: np.ndarray, ps: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """F x and F P F' + Q of stacked states (N, 6) and covariances (N, 6, 6): the floats of
    ``PersonEKF.predict`` on each."""
    x = (f @ xs[..., None])[..., 0]
    fp = f @ ps  # (F P) F' then as one product of all the rows: the same floats
    return x, (fp.reshape(-1, 6) @ f.T).reshape(fp.shape) + q


def write_states(tracks: Sequence[Track], x: np.ndarray, p: np.ndarray) -> None:
    """Give each track its row of the stacked states (N, 6) and covariances (N, 6, 6)."""
    for kf, xi, pi in zip(map(_KF, tracks), x, p):  # (row views, as list(x) gives them)
        kf.x, kf.P = xi, pi


def healthy_all(x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``track.healthy`` for stacked states (N, 6) and covariances (N, 6, 6): all finite, a
    positive velocity diagonal and a well-conditioned position block (the same leading
    minors of the correlation matrix). A boolean array (N,)."""
    p36 = p.reshape(-1, 36)
    g = p36.T[_HEALTH_TERMS]  # every entry the tests read, a row of all the tracks' each
    with np.errstate(all="ignore"):
        # the sum is finite only if every entry is (nan and inf propagate), as in healthy
        return (np.isfinite(np.add.reduce(p36, axis=1) + np.add.reduce(x, axis=1))
                & (np.minimum.reduce(g[_MINOR_TERMS:], axis=0) > 0.0)
                & minors_above_floor(g))


# of a 3x3 matrix (row-major as 9), the products a00 a11, a01 a10 (the leading 2x2 minor),
# a11 a22, a12 a21, a10 a22, a12 a20, a10 a21, a11 a20 (the minors of the first row) as
# a[left] a[right], in pairs whose differences are those minors; then the first row and
# a22: the entries ``minors_above_floor`` reads, gathered at once
_LEFT = np.array([0, 1, 4, 5, 3, 5, 3, 4])
_RIGHT = np.array([4, 3, 8, 7, 8, 6, 7, 6])
MINOR_COLUMNS = np.concatenate([_LEFT, _RIGHT, [0, 1, 2, 8]])
_MINOR_TERMS = len(MINOR_COLUMNS)
_DIAGONAL = np.array([0, 4, 8])
# of a 6x6 matrix as 36: the position block's MINOR_COLUMNS, then the six variances
_POSITION = np.array([0, 1, 2, 6, 7, 8, 12, 13, 14])
_HEALTH_TERMS = np.concatenate([_POSITION[MINOR_COLUMNS], [0, 7, 14, 21, 28, 35]])


def minors_above_floor(g: np.ndarray) -> np.ndarray:
    """Whether the leading minors of the correlation matrices of K 3x3 matrices exceed
    ``MIN_CORRELATION_DET`` (``track.well_conditioned``'s floats; the diagonal is not
    checked here), given their ``MINOR_COLUMNS`` as the first rows of ``g`` (>= 20, K):
    an entry's row of all K matrices (contiguous, cheaper than a column each)."""
    products = g[:8] * g[8:16]
    minors = products[0::2] - products[1::2]  # leading 2x2, then the first row's
    d01 = products[0]
    t = g[16:19] * minors[1:]
    # both above the floor when the lesser is (a nan is carried through, and fails)
    return np.minimum(minors[0] / d01,
                      (t[0] - t[1] + t[2]) / (d01 * g[19])) > MIN_CORRELATION_DET


def conditioned_minors(a: np.ndarray) -> np.ndarray:
    """``minors_above_floor`` of (K, >= 9) matrices (row-major in the first 9 columns)."""
    return minors_above_floor(a.T[MINOR_COLUMNS])


def well_conditioned_all(a: np.ndarray) -> np.ndarray:
    """``track.well_conditioned`` of (K, 3, 3) matrices (the same floats): a boolean (K,)."""
    a9 = a.reshape(-1, 9)
    with np.errstate(all="ignore"):
        return (a9[:, _DIAGONAL].min(axis=1) > 0.0) & conditioned_minors(a9)


FaceUpdate = tuple[np.ndarray, np.ndarray] | None  # the new (x, P), or None: refused


def face_updates(x: np.ndarray, p: np.ndarray, faces: Sequence[FaceMeasurement],
                 covs: Sequence[np.ndarray], rows: np.ndarray | None = None,
                 rows_out: list | None = None, geometry: TrackGeometry | None = None
                 ) -> list[FaceUpdate | str]:
    """The EKF updates of the tracks whose states (K, 6) and covariances (K, 6, 6) are
    stacked in ``x`` and ``p``, row k with ``faces[k]`` (covariance ``covs[k]``), all at
    once; each track at most once. Per pair: the new (x, P) as ``Track.update_face`` would
    set them, None where that would refuse (an unhealthy result), or "iterate" where the
    prediction is off the face by more than ``LINEAR_BEARING_RAD`` (the caller runs
    ``Track.update_face``, which iterates). ``rows``: the faces' ``face_arrays``, if the
    caller has them (then ``covs`` is not read). When every pair is updated here,
    ``rows_out`` (if given) gets the new states and covariances stacked and the views
    returned for them (``predict_all``'s ``rows``). ``geometry``: the tracks'
    ``face_geometry.track_geometry`` from the faces' shared origin, if the caller has it
    (then h(x), P H' and H P H' are taken from it: numpy's angles, not ``math``'s, so the
    floats can differ from the one-track update's in the last bit). Nothing is changed."""
    out: list[FaceUpdate | str] = ["iterate"] * len(faces)
    if rows is None:
        rows = face_arrays(faces)
        covs_given = True
    else:
        covs_given = False
    if geometry is None:
        # face_hx_floats of every pair: its angles by math's atan2 and hypot over the lists
        # (numpy's round differently in the last bit), the rest the same floats in numpy
        d = x[:, :3] - rows[:, 3:6]
        dx, dy, dz = d.T.tolist()
        rxy = list(map(math.hypot, dx, dy))
        hx = np.array((list(map(math.atan2, dy, dx)), list(map(math.atan2, dz, rxy)), rxy))
        hx[2] = np.sqrt(hx[2] * hx[2] + d[:, 2] * d[:, 2])
        hx_all, y_all = hx.T, None
        lim = LINEAR_BEARING_RAD
        linear = ((np.abs((rows[:, 0] - hx_all[:, 0] + math.pi) % TWO_PI - math.pi) <= lim)
                  & (np.abs(rows[:, 1] - hx_all[:, 1]) <= lim))
    else:  # the innovations first, wrapped (if they can need it) for the test and update
        hx_all = geometry.predicted
        y_all = rows[:, :3] - hx_all
        if geometry.wraps(rows[:, 0]):
            y_all[:, :2] = (y_all[:, :2] + math.pi) % TWO_PI - math.pi
        off = np.abs(y_all[:, :2])
        # None: all linear, as the largest is (a nan is carried through the max, and fails)
        linear = None if len(off) and np.maximum.reduce(off, axis=None) <= LINEAR_BEARING_RAD \
            else np.maximum.reduce(off, axis=1) <= LINEAR_BEARING_RAD
    if linear is None or all(linear.tolist()):
        idx: list[int] = list(range(len(faces)))
        x0, p0, sel, pred = x, p, rows, hx_all
    else:
        idx = np.flatnonzero(linear).tolist()
        if not idx:
            return out
        x0, p0, sel, pred = x[idx], p[idx], rows[idx], hx_all[idx]
        if geometry is not None:
            geometry, y_all = geometry.take(idx), y_all[idx]
    # R as a row of all the faces' each of its entries (a copy, contiguous: rescaled here)
    r_rows = np.array([covs[k] for k in idx], dtype=float).reshape(-1, 9).T.copy() \
        if covs_given else sel[:, 6:].T.copy()
    z, origin = sel[:, :3], sel[:, 3:6]
    # proportional_range: the range sd rescaled from the measured to the predicted range
    scale = (pred[:, 2] / z[:, 2]).clip(0.5, 2.0)  # (minimum of maximum)
    r_rows[6:9] *= scale  # R's range row, then its range column (the variance twice)
    r_rows[2::3] *= scale
    r = r_rows.T.reshape(-1, 3, 3)
    if geometry is None:
        h = _face_jacobians(x0, origin)
        pht = p0 @ h.transpose(0, 2, 1)
        s = h @ pht + r
        try:
            si = np.linalg.inv(s)
        except np.linalg.LinAlgError:  # one singular S: take the pairs one by one
            return out
        y = z - pred
        y[:, :2] = (y[:, :2] + math.pi) % TWO_PI - math.pi
    else:
        pht, y = geometry.pht, y_all
        assert y is not None
        si = symmetric_inverse(geometry.hph + r)
        if si is None:  # one singular S: take the pairs one by one
            return out
    k_gain = pht @ si
    x1 = x0 + (k_gain @ y[..., None])[..., 0]
    p1 = p0 - k_gain @ pht.transpose(0, 2, 1)
    p1 = 0.5 * (p1 + p1.transpose(0, 2, 1))
    ok = healthy_all(x1, p1).tolist()
    xv, pv = list(x1), list(p1)
    if len(idx) == len(faces) and all(ok):  # every pair, all healthy
        if rows_out is not None:
            rows_out.extend((x1, p1, xv, pv))
        return list(zip(xv, pv))
    for k, xj, pj, good in zip(idx, xv, pv, ok):
        out[k] = (xj, pj) if good else None
    return out


def _face_jacobians(x: np.ndarray, origin_m: np.ndarray) -> np.ndarray:
    """``face_jacobian`` for stacked states (N, 6) and origins (N, 3): (N, 3, 6)."""
    h = np.zeros((len(x), 3, 6))
    offset_jacobians(x[:, :3] - origin_m, h)
    return h


STACKED_FROM = 2  # faces of one camera updated in stacked arrays from this many on


def stack(tracks: Sequence[Track]) -> tuple[np.ndarray, np.ndarray]:
    """The tracks' states (N, 6) and covariances (N, 6, 6), stacked."""
    return (np.array([tr.kf.x for tr in tracks]).reshape(-1, 6),
            np.array([tr.kf.P for tr in tracks]).reshape(-1, 6, 6))


def camera_updates(tracks: Sequence[Track], pairs: Sequence[Pairing], x_all: np.ndarray,
                   p_all: np.ndarray, rows: np.ndarray | None = None,
                   rows_out: list | None = None, geometry: TrackGeometry | None = None
                   ) -> dict[int, FaceUpdate | str]:
    """``face_updates`` of one camera's pairs (``association.associate_faces``) that give a
    face's bearing and range to a seen track, by pair index; ``x_all`` and ``p_all`` are the
    states and covariances of ``tracks`` stacked, in order; ``rows`` the pairs' faces'
    ``face_arrays`` (a pair per face, in order), if the caller has them; ``rows_out`` as in
    ``face_updates``, when the pairs update every track (then in the tracks' order, whatever
    the pairs' order; if it gets every pair's update, the dict returned is empty);
    ``geometry`` the tracks' ``face_geometry.track_geometry``, in order, if the faces share an
    origin."""
    n = len(tracks)
    owners = list(map(_OWNER, pairs))
    if len(pairs) == n >= STACKED_FROM and list(map(_KIND, pairs)).count("full") == n \
            and None not in owners and not any(map(_UNSEEN, owners)):
        # the usual case: every track has a face's bearing and range, taken in the tracks'
        # order (list == and dict compare Tracks by identity)
        order: Sequence[int] | None = None
        if owners == list(tracks):
            order = range(n)
        else:
            at = list(map(dict(zip(tracks, range(n))).get, owners, repeat(-1)))
            if sorted(at) == list(range(n)):  # each track once
                order = sorted(range(n), key=at.__getitem__)
        if order is not None:
            in_order = type(order) is range
            faces = list(map(_FACE, pairs)) if in_order else [pairs[k][1] for k in order]
            if rows is None:
                done = face_updates(x_all, p_all, faces, [pairs[k][3] for k in order], None,
                                    rows_out, geometry)
            else:
                done = face_updates(x_all, p_all, faces, (), rows if in_order
                                    else rows[order], rows_out, geometry)
            if rows_out:  # every pair's update is there (and taken from there)
                return {}
            return dict(zip(order, done))
    full = [k for k, (tr, _, kind, _) in enumerate(pairs)
            if kind == "full" and tr is not None and not tr.unseen_speaker]
    if len(full) < STACKED_FROM:
        return {}  # the track's own update: the same floats, sooner for one
    if len(full) == len(tracks) and all(pairs[k][0] is tr for k, tr in zip(full, tracks)):
        at = None  # every track in order: no copies
    else:
        row = {id(tr): i for i, tr in enumerate(tracks)}
        at = [row[id(pairs[k][0])] for k in full]
        if len(at) == len(tracks) and sorted(at) == list(range(len(tracks))):
            # every track, in another order: its pairs taken in the tracks' order instead
            full = [full[i] for i in sorted(range(len(full)), key=at.__getitem__)]
            at = None
    if at is not None:
        x_all, p_all, rows_out = x_all[at], p_all[at], None
        geometry = None if geometry is None else geometry.take(at)
    if geometry is not None and geometry.faces_wrap is not None:
        geometry = geometry._replace(faces_wrap=None)  # (for some of the faces)
    faces = [pairs[k][1] for k in full]
    if rows is None:
        done = face_updates(x_all, p_all, faces, [pairs[k][3] for k in full], None, rows_out,
                            geometry)
    else:
        done = face_updates(x_all, p_all, faces, (), rows[full], rows_out, geometry)
    return dict(zip(full, done))


def apply_face(tr: Track, m: FaceMeasurement, kind: str, r: np.ndarray,
               done: FaceUpdate | str) -> bool:
    """Apply a face to ``tr``: ``done``, the stacked update's result for it (refused if
    None), or else the track's own update ('iterate': off the linear range, or a bearing
    alone: ``kind`` 'bearing'); False if refused."""
    if isinstance(done, tuple):
        tr.kf.x, tr.kf.P = done
        return True
    if done is None:
        return False
    return tr.update_face(m, r) if kind == "full" else tr.update_bearing(m)
