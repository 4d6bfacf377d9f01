"""One tracked person: a filterpy extended Kalman filter in the global frame and its motion
model; its measurement models (a face's bearing and range, a sound's cone angle) are in
``attention.measurement_models``.

State [x, y, z, vx, vy, vz] (m, m/s), constant velocity driven by white acceleration. Q is
the exact discretisation of continuous white acceleration, spectral density q = sigma_a^2 *
``ACCEL_CORRELATION_S`` per horizontal axis (``accel_sigma_m_s2`` held about a quarter second;
0.25 s was chosen on the synthetic scenarios: 1 s let standing people drift out of view, 0.1 s
broke the gate when walkers turned), and ``VERTICAL_NOISE_FRACTION``^2 of it vertically, as
heads move little up and down. Being exact, the uncertainty grown over an interval does not
depend on how often the filter was predicted on the way.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from attention.measurement_models import (
    bearing_hx,
    bearing_jacobian,
    cone_hx,
    cone_jacobian,
    face_hx,
    face_hx_floats,
    face_jacobian,
    face_residual,
    proportional_range,
    range_xy_hx,
    range_xy_jacobian,
)
from perception.measurements import FaceMeasurement

VERTICAL_NOISE_FRACTION = 0.15  # vertical acceleration and initial speed, relative
ACCEL_CORRELATION_S = 0.25  # white acceleration: q = sigma_a^2 * this
UNSEEN_HEIGHT_SIGMA_M = 0.25  # height uncertainty of a speaker heard but not seen
MIN_COS_CONE = 0.2  # cone angles beyond ~78 deg: bearing sigma no longer grows
COAST_AFTER_S = 0.3  # a track unseen this long is coasting ...
COAST_VELOCITY_DECAY_S = 1.0  # ... and its velocity decays with this time constant
LINEAR_BEARING_RAD = 0.03  # bearing innovations beyond this are iterated (IEKF)
IEKF_ITERATIONS = 6


class MotionModel:
    """F and Q of the constant-velocity model for a time step, cached per step length."""

    def __init__(self, accel_sigma_m_s2: float, initial_speed_sigma_m_s: float) -> None:
        q = accel_sigma_m_s2**2 * ACCEL_CORRELATION_S  # spectral density (m^2/s^3)
        self.q_axes = np.array([q, q, q * VERTICAL_NOISE_FRACTION**2])
        v = initial_speed_sigma_m_s**2
        self.initial_velocity_cov = np.diag([v, v, v * VERTICAL_NOISE_FRACTION**2])
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def matrices(self, dt_s: float, coasting: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Transition F and process noise Q over ``dt_s`` (read-only: shared by the cache);
        ``coasting``: of a track unseen for a while (``coast_transition``)."""
        key = (round(dt_s, 6), coasting)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        if coasting:
            f, q = coast_transition(dt_s, self.q_axes, COAST_VELOCITY_DECAY_S)
        else:
            f, q = transition(dt_s, self.q_axes)
        f.flags.writeable = False
        q.flags.writeable = False
        if len(self._cache) > 512:
            self._cache.clear()
        self._cache[key] = (f, q)
        return f, q


def transition(dt_s: float, q_axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Constant-velocity F and exact white-acceleration Q for step ``dt_s`` and per-axis
    spectral densities ``q_axes``: Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]] per axis."""
    f = np.eye(6)
    f[0, 3] = f[1, 4] = f[2, 5] = dt_s
    q = np.zeros((6, 6))
    for k, qk in enumerate(q_axes):
        q[k, k] = qk * dt_s**3 / 3.0
        q[k, k + 3] = q[k + 3, k] = qk * dt_s**2 / 2.0
        q[k + 3, k + 3] = qk * dt_s
    return f, q


def coast_transition(dt_s: float, q_axes: np.ndarray, tau_s: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """F and exact Q of a velocity that decays with time constant ``tau_s`` under white
    acceleration (an integrated Ornstein-Uhlenbeck velocity): people who are not seen stop
    rather than drift, so their velocity variance levels off at q tau / 2 and their position
    variance grows about linearly (q tau^2 per second), not as dt^3. At tau -> inf it is
    ``transition``."""
    x = dt_s / tau_s
    decay = -math.expm1(-x)  # 1 - phi, without cancellation for short steps
    phi = 1.0 - decay
    f = np.eye(6)
    q = np.zeros((6, 6))
    gain = tau_s * decay
    if x < 0.1:  # 2x - 3 + 4 phi - phi^2 cancels to x^3: its series
        growth = x**3 * (2.0 / 3.0 - x / 2.0 + 7.0 * x * x / 30.0 - x**3 / 12.0)
    else:
        growth = 2.0 * x - 3.0 + 4.0 * phi - phi * phi
    pp = tau_s**3 / 2.0 * growth
    pv = tau_s**2 / 2.0 * decay * decay
    vv = tau_s / 2.0 * -math.expm1(-2.0 * x)
    for k, qk in enumerate(q_axes):
        f[k, k + 3] = gain
        f[k + 3, k + 3] = phi
        q[k, k] = qk * pp
        q[k, k + 3] = q[k + 3, k] = qk * pv
        q[k + 3, k + 3] = qk * vv
    return f, q


def healthy(x: np.ndarray, p: np.ndarray) -> bool:
    """State and covariance finite, a positive diagonal and a positive-definite position
    block (leading minors, in floats: this runs after every update)."""
    a = p.tolist()
    if not math.isfinite(sum(map(sum, a)) + sum(x.tolist())):  # nan and inf propagate
        return False
    if a[3][3] <= 0.0 or a[4][4] <= 0.0 or a[5][5] <= 0.0:
        return False
    return well_conditioned(a[0][:3], a[1][:3], a[2][:3])


MIN_CORRELATION_DET = 1e-10  # of the correlation matrix: below it, numerically singular


def well_conditioned(r0: Sequence[float], r1: Sequence[float], r2: Sequence[float]) -> bool:
    """A 3x3 matrix (finite, positive diagonal assumed) is positive definite with room to
    spare: the leading minors of its correlation matrix exceed ``MIN_CORRELATION_DET``
    (Sylvester, scale-free, so tiny and huge variances are judged alike)."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = r0, r1, r2
    if not (a00 > 0.0 and a11 > 0.0 and a22 > 0.0):
        return False
    m2 = (a00 * a11 - a01 * a10) / (a00 * a11)
    det = (a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20)
           + a02 * (a10 * a21 - a11 * a20)) / (a00 * a11 * a22)
    return m2 > MIN_CORRELATION_DET and det > MIN_CORRELATION_DET


def inverse(s: np.ndarray) -> np.ndarray:
    """``np.linalg.inv(s)``; a 1x1 ``s`` (a cone angle's, a range's) as 1 / s, the float
    LAPACK's solve gives it, without numpy's checks (a zero or non-finite one by ``inv``,
    which raises or propagates as it does)."""
    if s.shape == (1, 1):
        v = s.item()
        if v != 0.0 and math.isfinite(v):
            return np.array([[1.0 / v]])
    return np.linalg.inv(s)


class PersonEKF(ExtendedKalmanFilter):
    """filterpy's extended Kalman filter, made lighter for many people at camera rate.

    ``predict_x`` (filterpy's override point) is F x alone: the default also evaluates
    dot(B, u) with B = u = 0. ``predict`` and ``update`` are filterpy's, the same equations
    and signatures, residual function included (the update's covariance in the short form
    P - K H P, which equals filterpy's Joseph form for the optimal gain, symmetrised); they
    leave out the copies of z, x and P that filterpy keeps for inspection (``x_prior``,
    ``x_post`` and the like refer to the state instead: x and P are always rebound, never
    changed in place). At 6 states these copies and calls are most of the time taken.
    """

    def predict_x(self, u: object = 0) -> None:
        self.x = self.F @ self.x

    def predict(self, u: object = 0) -> None:
        """filterpy's predict; ``x_prior``/``P_prior`` refer to the state (no copies)."""
        self.predict_x(u)
        self.P = self.F @ self.P @ self.F.T + self.Q
        self.x_prior, self.P_prior = self.x, self.P

    def update(self, z: np.ndarray, HJacobian: Callable[..., np.ndarray],
               Hx: Callable[..., np.ndarray], R: np.ndarray | float | None = None,
               args: tuple = (), hx_args: tuple = (),
               residual: Callable[[np.ndarray, np.ndarray], np.ndarray] = np.subtract) -> None:
        if not isinstance(args, tuple):
            args = (args,)
        if not isinstance(hx_args, tuple):
            hx_args = (hx_args,)
        if type(z) is not np.ndarray or z.dtype != np.float64 or z.ndim == 0:
            z = np.atleast_1d(np.asarray(z, dtype=float))  # (a float array is kept as it is)
        if R is None:
            R = self.R
        elif type(R) is not np.ndarray and np.isscalar(R):
            R = np.eye(len(z)) * R
        H = HJacobian(self.x, *args)
        PHT = self.P @ H.T
        self.S = H @ PHT + R
        self.SI = inverse(self.S)
        self.K = PHT @ self.SI
        self.y = residual(z, Hx(self.x, *hx_args))
        self.x = self.x + self.K @ self.y
        # (I - KH) P (I - KH)' + K R K' with the optimal gain is P - K (P H')', kept
        # symmetric; the belief checks every result for a positive-definite covariance
        p = self.P - self.K @ PHT.T
        self.P = 0.5 * (p + p.T)
        self._log_likelihood = self._likelihood = self._mahalanobis = None
        self.z, self.x_post, self.P_post = z, self.x, self.P


class Track:
    """A person's filter and life-cycle bookkeeping (internal to the belief: mutable)."""

    def __init__(self, track_id: int, t_s: float, position_m: np.ndarray,
                 position_cov: np.ndarray, velocity_cov: np.ndarray, window: int) -> None:
        self.id = track_id
        self.kf = PersonEKF(dim_x=6, dim_z=3)
        self.kf.x = np.concatenate([position_m, np.zeros(3)])
        self.kf.P = np.zeros((6, 6))
        self.kf.P[:3, :3] = position_cov
        self.kf.P[3:, 3:] = velocity_cov
        self.t_s = t_s
        self.status = "tentative"
        self.chances: deque[bool] = deque([True], maxlen=window)
        self.misses = 0  # consecutive misses in view since the last hit
        self.hit_batch = -2  # the face batch (by count) of the last hit
        self.first_seen_s = t_s
        self.last_seen_s = t_s
        self.speaking_until_s = -math.inf
        self.unseen_speaker = False
        self.flipped = False  # an unseen speaker moved once to the back of its cone
        self.mic: tuple[tuple[float, ...], tuple[float, ...]] | None = None  # last heard by
        self.voice_cones: deque[float] = deque(maxlen=10)  # cone angles of its last blocks
        self.voice_onset_s = -math.inf  # start of its current run of speech
        self.last_voice_s = -math.inf  # the end of its last block of speech
        self.last_cone_s = -math.inf  # ... of its last block whose direction gated
        self.mouth_only = False  # its run of speech credited by its mouth alone so far
        self.mouth_activity: float | None = None  # of its last face, if the face had one
        self.mouth_stamp_s = -math.inf  # ... and when

    @property
    def position_m(self) -> np.ndarray:
        return self.kf.x[:3]

    @property
    def position_cov(self) -> np.ndarray:
        return self.kf.P[:3, :3]

    def predict_to(self, t_s: float, model: MotionModel) -> None:
        """Advance the filter to ``t_s`` (never backwards)."""
        dt = t_s - self.t_s
        if dt <= 0.0:
            return
        self.kf.F, self.kf.Q = model.matrices(dt, self.coasting(t_s))
        self.kf.predict()
        self.t_s = t_s

    def coasting(self, t_s: float) -> bool:
        """Unseen for ``COAST_AFTER_S`` by ``t_s``: people who are not seen stop, drift does
        not (``coast_transition``)."""
        return t_s - self.last_seen_s > COAST_AFTER_S

    def reset_position(self, position_m: np.ndarray, position_cov: np.ndarray,
                       velocity_cov: np.ndarray) -> bool:
        """Start the state again at a position (a face taking over a heard speaker); False,
        and nothing changed, if that state would not be healthy."""
        x = np.concatenate([position_m, np.zeros(3)])
        p = np.zeros((6, 6))
        p[:3, :3] = position_cov
        p[3:, 3:] = velocity_cov
        if not healthy(x, p):
            return False
        self.kf.x, self.kf.P = x, p
        return True

    def widen(self, sigma_m: float) -> None:
        """Spread the horizontal position by ``sigma_m`` more (sd): the person moved unseen."""
        p = self.kf.P.copy()
        p[0, 0] += sigma_m * sigma_m
        p[1, 1] += sigma_m * sigma_m
        self.kf.P = p

    def _guarded(self, z: np.ndarray, jac, hx, r: np.ndarray, args: tuple,
                 residual=np.subtract) -> bool:
        """One EKF update, undone if it leaves a non-finite or indefinite state."""
        x0, p0 = self.kf.x, self.kf.P  # filterpy's update binds new arrays, never mutates
        try:
            self.kf.update(z, jac, hx, R=r, args=args, hx_args=args, residual=residual)
        except (np.linalg.LinAlgError, ValueError, ZeroDivisionError):
            self.kf.x, self.kf.P = x0, p0
            return False
        if not healthy(self.kf.x, self.kf.P):
            self.kf.x, self.kf.P = x0, p0
            return False
        return True

    def update_face(self, m: FaceMeasurement, r: np.ndarray | None = None) -> bool:
        """EKF update with a face's azimuth, elevation and range; False if refused.

        The EKF linearises at the prediction. When that is off in angle by more than
        ``LINEAR_BEARING_RAD`` (a track found again after coasting out of view), the range's
        direction there is wrong and the covariance would shrink the wrong way, so such an
        update is iterated (Gauss-Newton, the iterated EKF), relinearising at the estimate.
        ``r``: the face's covariance as an array, if the caller has it (it is changed).
        """
        z = np.array([m.azimuth_rad, m.elevation_rad, m.range_m])
        az, el, rng = face_hx_floats(self.kf.x, m.origin_m)
        r = proportional_range(np.array(m.covariance, dtype=float) if r is None else r,
                               m.range_m, rng)
        if (abs((m.azimuth_rad - az + math.pi) % (2 * math.pi) - math.pi) <= LINEAR_BEARING_RAD
                and abs(m.elevation_rad - el) <= LINEAR_BEARING_RAD):
            return self._guarded(z, face_jacobian, face_hx, r, (m.origin_m,), face_residual)
        return self._iterated(z, r, m.origin_m)

    def _iterated(self, z: np.ndarray, r: np.ndarray, origin_m: Sequence[float]) -> bool:
        x0, p0 = self.kf.x.copy(), self.kf.P.copy()
        xi = x0
        with np.errstate(all="ignore"):
            try:
                for _ in range(IEKF_ITERATIONS):
                    h = face_jacobian(xi, origin_m)
                    ph = p0 @ h.T
                    k = ph @ np.linalg.inv(h @ ph + r)
                    y = face_residual(z.copy(), face_hx(xi, origin_m)) - h @ (x0 - xi)
                    x_new = x0 + k @ y
                    done = float(np.abs(x_new - xi).max()) < 1e-4
                    xi = x_new
                    if done:
                        break
            except (np.linalg.LinAlgError, ValueError):
                return False
            i_kh = np.eye(6) - k @ h
            p = i_kh @ p0 @ i_kh.T + k @ r @ k.T
        p = 0.5 * (p + p.T)
        if not healthy(xi, p):
            return False
        self.kf.x, self.kf.P = xi, p
        return True

    def update_bearing(self, m: FaceMeasurement) -> bool:
        """EKF update with a face's azimuth and elevation only (its range an outlier)."""
        z = np.array([m.azimuth_rad, m.elevation_rad])
        r = np.asarray(m.covariance, dtype=float)[:2, :2]
        return self._guarded(z, bearing_jacobian, bearing_hx, r, (m.origin_m,), face_residual)

    def update_cone(self, cone_rad: float, sigma_rad: float, origin_m: Sequence[float],
                    axis_m: Sequence[float]) -> bool:
        """EKF update with a cone angle (1-D). The linearisation at the track's own position
        moves it only across the cone, so the update agrees with the front and the back
        reading alike; it never pulls the track to the front, same-height bearing."""
        return self._guarded(np.array([cone_rad]), cone_jacobian, cone_hx,
                             np.array([[sigma_rad**2]]), (origin_m, axis_m))

    def cap_range_sigma(self, origin_m: Sequence[float], cap_m: float) -> None:
        """Keep the horizontal-range sd seen from ``origin_m`` at most ``cap_m``, with a
        pseudo-measurement of the current range (the mean stays; only the spread shrinks).
        A person heard but not seen is then never lost to the range uncertainty that the
        cone angle cannot reduce."""
        h = range_xy_jacobian(self.kf.x, origin_m)
        s = float(h[0, :3] @ self.kf.P[:3, :3] @ h[0, :3])
        c2 = cap_m * cap_m
        if not s > c2 * 1.0001:
            return
        r = c2 * s / (s - c2)  # posterior variance s r / (s + r) = c2
        self._guarded(range_xy_hx(self.kf.x, origin_m), range_xy_jacobian, range_xy_hx,
                      np.array([[r]]), (origin_m,))

    def anchor(self, origin_m: Sequence[float], distance_m: float, height_m: float) -> None:
        """Put the position back at ``distance_m`` (horizontally) from ``origin_m`` and at
        ``height_m``, keeping its bearing: for a speaker only heard, range and height are the
        prior's, and cone updates would otherwise let them creep outwards along the cone."""
        x = self.kf.x.copy()
        az = math.atan2(x[1] - origin_m[1], x[0] - origin_m[0])
        x[0] = origin_m[0] + distance_m * math.cos(az)
        x[1] = origin_m[1] + distance_m * math.sin(az)
        x[2] = height_m
        self.kf.x = x

    def reflect(self, origin_m: Sequence[float], axis_m: Sequence[float]) -> None:
        """Move the track to the other side of its microphone cone: mirror it in the vertical
        plane through the microphone axis (the cone angle stays the same)."""
        n = np.cross(np.asarray(axis_m, dtype=float), (0.0, 0.0, 1.0))
        norm = float(np.linalg.norm(n))
        if norm < 1e-6:
            return
        n /= norm
        m3 = np.eye(3) - 2.0 * np.outer(n, n)
        m6 = np.zeros((6, 6))
        m6[:3, :3] = m6[3:, 3:] = m3
        o = np.concatenate([np.asarray(origin_m, dtype=float), np.zeros(3)])
        self.kf.x = m6 @ (self.kf.x - o) + o
        self.kf.P = m6 @ self.kf.P @ m6.T
