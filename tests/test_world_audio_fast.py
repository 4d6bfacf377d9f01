"""The world audio's faster arithmetic gives the very bits of the plain formulas: the
in-place cubic Lagrange read and the gate that skips the intervals far from its times."""

from __future__ import annotations

import numpy as np

from app.sim.world import PersonSpec
from app.sim.world_audio import FADE_S, _gate, _gate_knots, _lagrange4, _on_plateau, _padded


def _plain_lagrange4(padded: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """The read as first written: four weight products and four taps, one after another."""
    base = np.floor(pos).astype(np.int64)
    f = pos - base
    out = -f * (f - 1.0) * (f - 2.0) / 6.0 * padded.take(base + 1, mode="clip")
    out += (f + 1.0) * (f - 1.0) * (f - 2.0) / 2.0 * padded.take(base + 2, mode="clip")
    out += -(f + 1.0) * f * (f - 2.0) / 2.0 * padded.take(base + 3, mode="clip")
    out += (f + 1.0) * f * (f - 1.0) / 6.0 * padded.take(base + 4, mode="clip")
    return out


def _plain_gate(spec: PersonSpec, t_s: np.ndarray) -> np.ndarray:
    """The gate with every interval evaluated."""
    g = np.zeros(t_s.size)
    for start, end in spec.speaking:
        fade = min(FADE_S, 0.5 * (end - start))
        inside = np.clip((t_s - start) / fade, 0.0, 1.0) * np.clip((end - t_s) / fade, 0.0, 1.0)
        np.maximum(g, inside, out=g)
    return g


def test_lagrange_read_is_bit_identical_in_and_outside_the_signal() -> None:
    rng = np.random.default_rng(3)
    for dtype in (np.float32, np.float64):
        padded = _padded(rng.standard_normal(5000)).astype(dtype)
        pos = np.concatenate([rng.uniform(-40.0, 5040.0, 3000), [-3.0, -1.5, 4999.5, 6000.0]])
        assert _lagrange4(padded, pos).tobytes() == _plain_lagrange4(padded, pos).tobytes()
        # wholly inside (no tap clipped, read another way), to its first and last taps
        pos = np.concatenate([rng.uniform(0.0, 5000.0, 2998), [0.0, 4999.999]])
        assert _lagrange4(padded, pos).tobytes() == _plain_lagrange4(padded, pos).tobytes()
        grid = pos.reshape(50, 60)  # the early reflections read (images, samples) at once
        assert _lagrange4(padded, grid).tobytes() == _plain_lagrange4(padded, grid).tobytes()


def test_gate_skipping_far_intervals_is_bit_identical() -> None:
    spec = PersonSpec("a", ((0.0, 1.0, 0.0, 1.5),), ((0.5, 1.0), (1.2, 1.21), (3.0, 4.0)))
    for t0 in (0.0, 0.49, 0.52, 0.7, 0.975, 0.99, 1.19, 1.205, 2.0, 2.995, 3.02, 3.5, 3.9, 5.0):
        t = t0 + np.arange(320) / 16000.0 - 0.004 * np.linspace(0.0, 1.0, 320)
        assert _gate(spec, t).tobytes() == _plain_gate(spec, t).tobytes()
    assert _gate(spec, np.array([])).size == 0


def test_on_a_plateau_the_interpolated_gate_is_exactly_one() -> None:
    spec = PersonSpec("a", ((0.0, 1.0, 0.0, 1.5),), ((0.5, 1.0), (1.2, 1.21), (3.0, 4.0)))
    knots = _gate_knots(spec)
    assert knots is not None
    rng = np.random.default_rng(5)
    seen = 0
    for first in rng.uniform(0.0, 4.5, 2000):
        t = first + np.sort(rng.uniform(0.0, 0.05, 64))
        t[0] = first
        gate = np.interp(t, knots[0], knots[1], left=0.0, right=0.0)
        if _on_plateau(knots, float(t.min()), float(t.max())):
            seen += 1
            assert np.all(gate == 1.0)
    assert seen > 100
    assert _on_plateau(knots, 0.52, 0.98) and not _on_plateau(knots, 0.51, 0.99)
    assert not _on_plateau(knots, 1.2, 1.21)  # fades only, no full voice
