"""The belief's shortcuts give what the straightforward computations give."""

from __future__ import annotations

import math

import numpy as np

from attention.belief_life import too_uncertain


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
